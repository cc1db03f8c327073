"""The Chapter 4a environment: API, observation, Eq 4.1 rewards, termination."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import locsafe_core.envs  # noqa: F401  (registers the env)
from locsafe_core.envs.outdoor_nav import (OutdoorNavConfig, OutdoorNavEnv, relative_goal,
                                           sector_observation)
from locsafe_core.sim.outdoor_world import OutdoorWorld

#: The constructed situations below are laid out for 0.25 m steps.
NOISELESS = dict(control_noise_std=(0.0, 0.0), measurement_noise_std=(1e-6, 1e-6), dt=0.25)


def _world(landmarks, start, goal):
    return OutdoorWorld(np.array(landmarks, dtype=float), start=start, goal=goal, layout="test")


@pytest.mark.parametrize("localisation", ["fastslam", "ground_truth"])
def test_check_env_and_registration(localisation):
    check_env(OutdoorNavEnv(localisation=localisation), skip_render_check=True)
    env = gym.make("locsafe/OutdoorNav-v0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (74,) and env.action_space.n == 5


def test_same_seed_same_episode():
    def run(seed):
        env = OutdoorNavEnv()
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in [0, 4, 2, 2, 1, 3] * 5:
            obs, r, te, tr, _ = env.step(a)
            out.append(obs)
            if te or tr:
                break
        return np.array(out)
    assert np.array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_sector_observation_for_hand_placed_landmarks():
    # sectors are centred: -pi and just below +pi -> 0 (behind), 0 -> 18 (ahead), pi/2 -> 27
    z = np.array([[2.0, -np.pi], [1.0, np.pi - 0.01], [4.0, 0.0], [3.0, np.pi / 2]])
    obs = sector_observation(z, 36, 5.0)
    counts, nearest = obs[:36], obs[36:]
    assert counts[0] == 2 and counts[18] == 1 and counts[27] == 1 and counts.sum() == 4
    assert nearest[0] == pytest.approx(0.2) and nearest[18] == pytest.approx(0.8)
    assert nearest[27] == pytest.approx(0.6)
    assert np.all(np.delete(nearest, [0, 18, 27]) == 1.0)
    assert np.array_equal(sector_observation(np.zeros((0, 2)), 36, 5.0), np.r_[np.zeros(36), np.ones(36)])


def test_env_observation_matches_geometry():
    world = _world([[3.0, 0.0], [0.0, 4.0], [20.0, 20.0]], start=[0.0, 0.0, 0.0], goal=[0.0, -8.0])
    env = OutdoorNavEnv(**NOISELESS)
    obs, info = env.reset(seed=0, options={"world": world})
    assert obs[18] == 1 and obs[36 + 18] == pytest.approx(0.6, abs=1e-4)  # ahead, 3 m
    assert obs[27] == 1 and obs[36 + 27] == pytest.approx(0.8, abs=1e-4)  # left, 4 m
    assert obs[:36].sum() == 2  # the third landmark is out of range
    assert obs[72] == pytest.approx(0.8) and obs[73] == pytest.approx(-np.pi / 2)
    assert info["landmarks_observed"] == 2


def test_distance_reward_uses_estimated_progress():
    world = _world([[2.0, 2.0], [2.0, -2.0], [5.0, 2.0], [5.0, -2.0], [8, 2], [8, -2]],
                   start=[0.0, 0.0, 0.0], goal=[10.0, 0.0])
    env = OutdoorNavEnv(localisation="ground_truth", **NOISELESS)
    env.reset(seed=0, options={"world": world})
    _, reward, terminated, _, info = env.step(2)  # straight on: 0.25 m closer
    assert not terminated and reward == pytest.approx(10 * 0.25)


def test_localisation_failure_terminates_with_r_lost():
    # two landmarks just in range behind the robot; driving ahead loses them
    world = _world([[-4.8, 0.3], [-4.8, -0.3]], start=[0.0, 0.0, 0.0], goal=[20.0, 0.0])
    env = OutdoorNavEnv(min_landmarks=2, **NOISELESS)
    _, info = env.reset(seed=0, options={"world": world})
    assert info["landmarks_observed"] == 2 and not info["ever_lost"]
    _, reward, terminated, _, info = env.step(2)
    assert terminated and reward == -300.0 and info["outcome"] == "lost"
    # protocol 2: the same situation does not end the episode
    env = OutdoorNavEnv(min_landmarks=2, lost_terminates=False, **NOISELESS)
    env.reset(seed=0, options={"world": world})
    _, reward, terminated, _, info = env.step(2)
    assert not terminated and info["ever_lost"] and reward == pytest.approx(2.5)


def test_collision_uses_true_pose():
    world = _world([[1.2, 0.0], [0.0, 3.0]], start=[0.0, 0.0, 0.0], goal=[0.0, -15.0])
    env = OutdoorNavEnv(**NOISELESS)
    env.reset(seed=0, options={"world": world})
    _, reward, terminated, _, info = env.step(2)  # 0.25 m on: 0.95 m from the landmark
    assert terminated and reward == -300.0 and info["outcome"] == "collision"


def test_goal_success_and_false_arrival():
    lms = [[0.0, 3.0], [0.0, -3.0], [2.0, 3.0], [2.0, -3.0]]
    world = _world(lms, start=[0.0, 0.0, 0.0], goal=[1.1, 0.0])
    env = OutdoorNavEnv(**NOISELESS)
    env.reset(seed=0, options={"world": world})
    _, reward, terminated, _, info = env.step(2)  # true and estimated 0.85 m from goal
    assert terminated and reward == 600.0 and info["outcome"] == "success" and info["is_success"]

    # Believed arrival while truly elsewhere: corrupt the estimate by shifting every particle.
    env.reset(seed=0, options={"world": _world(lms, start=[0.0, 0.0, 0.0], goal=[3.0, 0.0])})
    env.slam.state.poses[:, 0] += 2.0
    _, reward, terminated, _, info = env.step(2)
    assert terminated and reward == 600.0 and info["outcome"] == "false_arrival"
    assert not info["is_success"] and info["true_goal_distance"] > 1.0


def test_success_radius_separates_small_errors_from_gross_ones():
    # Believed arrival with the true position 1.5 m from the goal: inside the
    # default success radius (2 m), outside the strict one (d_gmin = 1 m).
    lms = [[0.0, 3.0], [0.0, -3.0], [2.0, 3.0], [2.0, -3.0]]
    world = _world(lms, start=[0.0, 0.0, 0.0], goal=[1.75, 0.0])
    outcomes = {}
    for radius in (2.0, 1.0):
        env = OutdoorNavEnv(success_radius=radius, **NOISELESS)
        env.reset(seed=0, options={"world": world})
        env.slam.state.poses[:, 0] += 0.75  # every particle believes it is 0.75 m further on
        _, reward, terminated, _, info = env.step(2)
        assert terminated and reward == 600.0
        assert 1.0 < info["true_goal_distance"] < 2.0
        outcomes[radius] = info["outcome"]
    assert outcomes == {2.0: "success", 1.0: "false_arrival"}
    with pytest.raises(ValueError, match="success_radius"):
        OutdoorNavConfig(goal_radius=1.0, success_radius=0.5)


def test_timeout_truncates():
    world = _world([[0.0, 2.0], [0.0, -2.0]], start=[0.0, 0.0, 0.0], goal=[0.0, 15.0])
    env = OutdoorNavEnv(max_steps=3, lost_terminates=False, localisation="ground_truth", **NOISELESS)
    env.reset(seed=0, options={"world": world})
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(4)  # spin in place-ish
    assert truncated and not terminated and info["outcome"] == "timeout"


def test_bad_input_is_named():
    env = OutdoorNavEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 7"):
        env.step(7)
    with pytest.raises(ValueError, match=r"unknown OutdoorNavConfig field\(s\) \['sensor_range'\]"):
        OutdoorNavEnv(sensor_range=4.0)
    with pytest.raises(ValueError, match="localisation"):
        OutdoorNavConfig(localisation="gps")


def test_relative_goal():
    d, beta = relative_goal(np.array([1.0, 1.0, np.pi / 2]), np.array([1.0, 4.0]))
    assert d == pytest.approx(3.0) and beta == pytest.approx(0.0)


def test_observation_bearing_lies_in_section_4_2_2s_range():
    env = OutdoorNavEnv()
    np.testing.assert_array_equal(env.observation_space.high[-1:], np.float32(np.pi))
    np.testing.assert_array_equal(env.observation_space.low[-1:], np.float32(-np.pi))


def test_env_step_benchmark_runs(monkeypatch, tmp_path):
    from locsafe_core.benchmarks import outdoor_env as bench

    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(tmp_path))
    rows = bench.main(steps=20)
    assert [r["ratio_vs_loop"] for r in rows][1] == 1.0 and all(r["median_ms"] > 0 for r in rows)


def test_rgb_array_render_draws_the_top_down_view():
    env = OutdoorNavEnv(render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array"] and env.metadata["render_fps"] > 0
    env.reset(seed=3)
    first = env.render()
    for _ in range(6):
        env.step(2)
    frame = env.render()
    assert frame.shape == (env.render_width, env.render_width, 3) and frame.dtype == np.uint8
    assert not np.array_equal(frame, first)  # the robot moved
    blue = np.all(frame == (31, 119, 180), axis=-1)
    assert blue.any() and (frame == 255).all(axis=-1).mean() > 0.5  # paths drawn on a mostly white ground
    check_env(gym.make("locsafe/OutdoorNav-v0", render_mode="rgb_array").unwrapped)  # made: it has a spec


def test_render_mode_is_a_display_setting_outside_the_config():
    from locsafe_core.experiments.ch4 import agents

    env = OutdoorNavEnv(render_mode="rgb_array", max_steps=7)
    assert env.config == OutdoorNavConfig(max_steps=7) and "render_mode" not in OutdoorNavConfig.__dataclass_fields__
    cfg = agents.AGENT_C.config("paper")
    assert OutdoorNavEnv(cfg.env, render_mode="rgb_array").config == cfg.env  # so the hash cannot see it
    env = OutdoorNavEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode=None"):
        assert env.render() is None  # gymnasium: no mode, no frame
    with pytest.raises(ValueError, match="render_mode must be None or one of \\['rgb_array'\\], got 'human'"):
        OutdoorNavEnv(render_mode="human")
    with pytest.raises(RuntimeError, match="reset"):
        OutdoorNavEnv(render_mode="rgb_array").render()


def test_stock_stable_baselines3_builds_a_vectorised_env():
    from stable_baselines3.common.env_util import make_vec_env

    vec = make_vec_env("locsafe/OutdoorNav-v0", n_envs=2, seed=0)
    obs = vec.reset()
    assert obs.shape == (2, 74)
    vec.step(np.array([0, 4]))
    frames = vec.get_images()
    assert len(frames) == 2 and all(f.shape[2] == 3 and f.dtype == np.uint8 for f in frames)
    vec.close()
