"""The Chapter 6a figure producers: each draws, the occlusion verdicts are the library's, episodes record."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from locsafe_core.envs import tracking
from locsafe_core.envs.tracking import TrackingConfig, TrackingEnv
from locsafe_core.experiments.ch6 import task_figures as tf
from locsafe_core.sim.sphere_world import occluders

CONFIG = TrackingConfig()


@pytest.fixture(scope="module")
def env():
    e = TrackingEnv(CONFIG)
    e.reset(seed=3)
    return e


@pytest.fixture(scope="module")
def smoke_teacher(ch6_smoke_teacher):
    """The smoke-budget teacher (trained once per session) and its policy."""
    return ch6_smoke_teacher


def _closes(fig) -> plt.Figure:
    assert isinstance(fig, plt.Figure)
    plt.close(fig)
    return fig


def test_state_figures_draw(env):
    _closes(tf.geometry_figure(env))
    _closes(tf.angles_figure(CONFIG))
    _closes(tf.camera_view_figure(env, 64, 48))
    _closes(tf.layout_figure(env.world, env.target_state[:2], (10.0, 0.0), env.tracker_state[:3], CONFIG))


def test_visibility_terms_follow_eq_6_11_and_6_12():
    t = tf.visibility_terms(CONFIG)
    half_a, half_b = 0.5 * CONFIG.camera.alpha, 0.5 * CONFIG.camera.beta
    expected = -CONFIG.visibility_scale * (np.exp(np.abs(t["gamma"]) - half_a) - math.exp(-half_a))
    assert np.allclose(t["horizontal"], expected)
    assert np.all(t["vertical"][np.abs(t["psi"]) < half_b - 1e-9] == 0.0)
    assert np.all(t["vertical"][np.abs(t["psi"]) > half_b + 1e-9] < 0.0)
    assert t["gamma"].min() < -half_a and t["gamma"].max() > half_a


def test_occlusion_figure_verdicts_are_the_librarys():
    cases = tf.occlusion_cases(CONFIG)
    m = CONFIG.occlusion_margin
    library = [bool(occluders(np.array(c.camera), np.array(c.target), np.array([c.centre]), np.array([c.radius]),
                              m)[0, 0]) for c in cases]
    assert tf.occlusion_verdicts(cases, m) == library
    by_name = dict(zip((c.name for c in cases), library))
    assert by_name == {"between camera and target": True, "off the line of sight": False,
                       "grazing the inflated radius": True, "behind the camera": False}
    graze = next(c for c in cases if c.name.startswith("grazing"))
    assert not occluders(np.array(graze.camera), np.array(graze.target), np.array([graze.centre]),
                         np.array([graze.radius]), 0.0)[0, 0]          # only the inflation makes it count
    fig = tf.occlusion_figure(CONFIG)
    titles = [ax.get_title() for ax in fig.axes]
    for case, verdict in zip(cases, library):
        assert f"{case.name}: {'occludes' if verdict else 'does not occlude'}" in titles
    _closes(fig)


def test_training_figure_skips_nan_rows():
    curve = {"steps": [1000, 2000, 3000, 4000], "mean_reward": [-11.0, float("nan"), -14.0, -2.0],
             "mean_length": [40.0, float("nan"), 300.0, 470.0]}
    fig = tf.training_reward_figure([curve, curve], CONFIG.max_steps)
    for ax in fig.axes:
        for line in ax.get_lines():
            assert np.all(np.isfinite(np.asarray(line.get_ydata(), dtype=float)))
    bold = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("mean of")]
    assert list(bold[0].get_xdata()) == [1000, 3000, 4000]
    _closes(fig)
    _closes(tf.training_reward_figure([{"steps": [1], "mean_reward": [float("nan")],
                                        "mean_length": [float("nan")]}], CONFIG.max_steps))


def test_fly_episode_records_a_random_policy():
    rng = np.random.default_rng(0)
    rec = tf.fly_episode(lambda obs: rng.uniform(-1, 1, 4), CONFIG, seed=1, max_steps=60)
    n = len(rec["time"])
    assert 1 <= n <= 60
    for key in tf.TRACE_KEYS:
        if key == "reward_terms":
            assert rec[key] and all(len(v) == n for v in rec[key].values())
        else:
            assert len(rec[key]) == n, key
    assert rec["outcome"] in tracking.OUTCOMES or (rec["outcome"] is None and n == 60)
    _closes(tf.tracking_figure(rec))
    _closes(tf.angles_trace_figure(rec))


def test_fly_episode_with_the_smoke_teacher(smoke_teacher):
    res, policy = smoke_teacher
    rec = tf.fly_episode(policy, res.config.env, seed=2)
    n = len(rec["time"])
    assert n >= 1 and all(len(rec[k]) == n for k in tf.TRACE_KEYS if k != "reward_terms")
    assert rec["outcome"] in tracking.OUTCOMES
    assert np.isclose(rec["reward"].sum(), sum(v.sum() for k, v in rec["reward_terms"].items()
                                               if k not in ("horizontal", "vertical")))
    _closes(tf.training_reward_figure([res.metrics["curve"]], res.config.env.max_steps))
    _closes(tf.tracking_figure(rec))


def test_fly_episode_rejects_a_bad_policy():
    with pytest.raises(ValueError, match="policy"):
        tf.fly_episode(object(), CONFIG, seed=0, max_steps=1)
