"""Chapter 5c's figure producers (Figs 5.3, 5.4, 5.6, 5.7, 5.8, 5.18) on the smoke-budget agents."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch

from locsafe_core.envs.drone_nav import DroneNavConfig, DroneNavEnv, textured_around
from locsafe_core.experiments.ch5 import agent_figures as af
from locsafe_core.experiments.ch5 import evaluation as ev
from locsafe_core.experiments.ch5 import gt_state, vo_safe
from locsafe_core.plotting.diagrams import trace_layers
from locsafe_core.repro.experiment import train_or_load
from locsafe_core.sim.terrain import Terrain


@pytest.fixture(scope="module")
def trained(ch5_smoke_runs):
    """The smoke-budget VO-safe and GT-state runs (trained once per session)."""
    return ch5_smoke_runs


@pytest.fixture(scope="module")
def policy(trained):
    res = trained[0]
    return vo_safe.load_policy(res.state, res.config)


def _texts(fig: plt.Figure) -> str:
    return "\n".join(t.get_text() for ax in fig.axes for t in ax.texts + [ax.title])


def test_system_figure_reads_the_env_and_policy(trained, policy):
    env = DroneNavEnv(trained[0].config.env, vo_rate=7.0)
    fig = af.system_figure(env, policy)
    assert len(fig.axes) == 1
    text = _texts(fig)
    assert "7 frames/s" in text
    assert f"inliers < {env._vo_config.min_inliers}" in text
    assert f"{sum(p.numel() for p in policy.parameters()):,} parameters" in text
    assert "8 compass moves" in text and "dt = 2 ms" in text
    plt.close(fig)


def test_network_figure_is_traced_from_the_modules(policy):
    fig = af.network_figure(policy)
    assert len(fig.axes) == 1
    text = _texts(fig)
    convs = [m for m in policy.features_extractor.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 3
    for conv in convs:
        assert f"{conv.in_channels}→{conv.out_channels} ch" in text
    assert "8 actions" in text and "1 value" in text
    with torch.no_grad():
        image = torch.zeros(1, *policy.observation_space["image"].shape)
        maps = policy.features_extractor.conv[:-1](image).shape[1:]
    assert "→ " + "×".join(str(v) for v in maps) in text
    plt.close(fig)


def test_trace_layers_lists_each_layer_once_with_its_output():
    net = torch.nn.Sequential(torch.nn.Conv2d(1, 4, 3, stride=2), torch.nn.ReLU(), torch.nn.Flatten(),
                              torch.nn.Linear(4 * 3 * 3, 5), torch.nn.Tanh())
    layers = trace_layers(net, torch.zeros(1, 1, 7, 7))
    assert [lay.kind for lay in layers] == ["Conv2d", "Flatten", "Linear"]
    assert layers[0].out_shape == (4, 3, 3) and layers[0].activation == "ReLU" and layers[0].params == 40
    assert layers[2].out_shape == (5,) and layers[2].activation == "Tanh" and layers[2].params == 36 * 5 + 5


def test_training_figure_skips_nan_rows_and_takes_several_seeds(trained):
    nan = float("nan")
    vo = [trained[0].metrics["curve"],
          {"steps": [16, 32, 48, 64], "mean_reward": [nan, -3.0, 1.0, 4.0]},
          {"steps": [16, 32, 48, 64], "mean_reward": [-5.0, nan, nan, 6.0]}]
    gt = [trained[1].metrics["curve"], {"steps": [512, 1024], "mean_reward": [nan, nan]}]
    fig = af.training_reward_figure(vo, gt)
    assert len(fig.axes) == 2
    for ax in fig.axes:
        for line in ax.lines:
            assert np.isfinite(np.asarray(line.get_ydata(), dtype=float)).all()
    assert "mean of 3 seeds" in fig.axes[0].get_legend().get_texts()[0].get_text()
    plt.close(fig)
    fig = af.training_reward_figure([{"steps": [1, 2], "mean_reward": [nan, nan]}], [])
    assert len(fig.axes) == 2
    plt.close(fig)


def _episode(task: int, outcome: str) -> ev.Episode:
    return ev.Episode(task, outcome, 3, 5.0, 1.0, np.zeros((2, 3)), np.zeros((2, 3)))


def test_pick_contrast_prefers_vo_safe_success_against_vo_failure():
    safe = ev.AgentResult("vo_safe", 0, [_episode(0, "success"), _episode(1, "success"), _episode(2, "timeout"),
                                         _episode(3, "success"), _episode(4, "success")])
    state = ev.AgentResult("vo_state_based", 0, [_episode(0, "success"), _episode(1, "crash"),
                                                 _episode(2, "vo_failure"), _episode(3, "vo_failure"),
                                                 _episode(4, "vo_failure")])
    assert af.pick_contrast(safe, state) == [3, 4]
    assert af.pick_contrast(safe, state, n=3) == [3, 4, 1]
    assert af.pick_contrast(safe, state, n=5) == [3, 4, 1, 2, 0]
    with pytest.raises(ValueError, match="n must be"):
        af.pick_contrast(safe, state, n=0)


def test_custom_tasks_start_and_goal_on_textured_ground():
    clearance = DroneNavConfig().clearance
    for task in (af.unseen_terrain_task(), af.white_patch_task()):
        terrain = task.terrain()
        for point in (task.start, task.goal):
            assert textured_around(terrain, np.asarray(point), clearance), (terrain.name, point)
        assert af.start_and_goal_textured(task, clearance)


def test_white_patch_is_larger_than_the_camera_footprint():
    task = af.white_patch_task(altitude=3.0)
    terrain = task.terrain()
    white = np.argwhere(terrain.labels == Terrain.WHITE)
    side_y, side_x = (white.max(axis=0) - white.min(axis=0) + 1) * terrain.cell_size
    footprint = af.camera_footprint(3.0)
    assert min(side_x, side_y) > 2.0 * max(footprint)
    # the straight line from start to goal crosses the sheet
    line = np.linspace(task.start, task.goal, 50)
    assert (terrain.label_at(line) == Terrain.WHITE).any()
    assert af.white_patch_task(altitude=1.5).terrain().extent[1] < terrain.extent[1]


def test_task_config_gives_moves_enough_for_a_detour():
    task = af.unseen_terrain_task()
    config = af.task_config(DroneNavConfig(), task)
    assert config.max_steps >= 3 * 22
    assert af.task_config(DroneNavConfig(max_steps=500), task).max_steps == 500


def test_trajectories_figure_draws_a_flown_episode(trained, policy):
    cfg = trained[0].config.env
    assert cfg.max_steps <= 6
    task = af.white_patch_task()
    (episode,) = ev.fly_vo_safe(policy, [task], cfg)
    gt_only = ev.Episode(task.index, "crash", 2, 0.04, 5.0, episode.true_path[:3], None)
    fig = af.trajectories_figure([("white patch", task, [("VO-safe", episode), ("GT-State-based", gt_only)]),
                                  ("map only", task.terrain(), [("VO-safe", episode)])], cfg.goal_radius)
    assert len(fig.axes) == 2
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == [f"VO-safe: {episode.outcome}", "GT-State-based: crash"]
    true_line, est_line = fig.axes[0].lines[:2]
    assert np.allclose(true_line.get_xydata(), episode.true_path[:, :2])
    assert np.allclose(est_line.get_xydata(), episode.estimated_path[:, :2]) and est_line.get_linestyle() == "--"
    plt.close(fig)
    with pytest.raises(ValueError, match="at least one panel"):
        af.trajectories_figure([], 1.0)
