import dataclasses
import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from locsafe_core.experiments.ch3 import tabular  # noqa: E402
from locsafe_core.repro.figures import load_records, save_figure  # noqa: E402
from locsafe_core.repro.memo import memo_path  # noqa: E402


def test_smoke_run_figure_and_record():
    cfg = tabular.TABULAR.pick("smoke")
    results = tabular.run(cfg, seed=0)
    assert set(results.values.histories) == set(tabular.VALUE_METHODS)
    assert set(results.gradients.histories) == set(tabular.PG_METHODS)
    assert results.optimal_return == -(tabular.GRID[1] + 1)
    for j in results.gradients.objective.values():
        assert j.shape == (cfg.pg_runs, len(range(0, cfg.pg_episodes + 1, cfg.snapshot_every)))
        assert np.allclose(j[:, 0], j[0, 0])  # every run starts from the uniform policy
    numbers = tabular.summary(results)
    assert all(v is None or math.isfinite(v) for v in numbers.values())
    assert numbers == tabular.value_summary(results.values) | tabular.gradient_summary(results.gradients)
    assert not set(tabular.value_summary(results.values)) & set(tabular.gradient_summary(results.gradients))
    fig = tabular.tabular_figure(results)
    assert len(fig.axes) >= 6
    save_figure("ch3.tabular", fig, budget="smoke", numbers=numbers)
    assert load_records()["ch3.tabular"]["numbers"]["optimal_return"] == results.optimal_return
    plt.close(fig)


def test_value_figure_has_the_top_row():
    values = tabular.run_value_methods(tabular.TABULAR.pick("smoke"), seed=0)
    fig = tabular.value_figure(values)
    assert len(fig.axes) == 3
    assert [ax.get_title(loc="left")[:3] for ax in fig.axes] == ["(a)", "(b)", "(c)"]
    plt.close(fig)


def test_compute_is_seeded():
    cfg = tabular.TABULAR.pick("smoke")
    a, b = tabular.compute_value_methods(cfg, seed=3), tabular.compute_value_methods(cfg, seed=3)
    assert tabular.value_summary(a) == tabular.value_summary(b)
    c, d = tabular.compute_policy_gradients(cfg, seed=3), tabular.compute_policy_gradients(cfg, seed=3)
    assert tabular.gradient_summary(c) == tabular.gradient_summary(d)
    other = tabular.compute_value_methods(cfg, seed=4)
    assert not np.array_equal(a.histories[tabular.VALUE_METHODS[2]].episode_returns,
                              other.histories[tabular.VALUE_METHODS[2]].episode_returns)


@pytest.mark.parametrize("run, compute, name", [
    ("run_value_methods", "compute_value_methods", "ch3.tabular.value_methods"),
    ("run_policy_gradients", "compute_policy_gradients", "ch3.tabular.policy_gradients"),
])
def test_results_are_cached_by_config_and_seed(monkeypatch, run, compute, name):
    """The second page loads what the first computed; another config or seed computes anew."""
    cfg = tabular.TABULAR.pick("smoke")
    calls = []
    real = getattr(tabular, compute)
    monkeypatch.setattr(tabular, compute, lambda c, s: calls.append((c, s)) or real(c, s))
    first = getattr(tabular, run)(cfg, seed=0)
    assert memo_path(name, tabular.cache_key(cfg, 0)).is_file()
    again = getattr(tabular, run)(cfg, seed=0)
    assert calls == [(cfg, 0)]
    assert type(again) is type(first) and again.config == cfg
    for method, history in first.histories.items():
        assert np.array_equal(again.histories[method].episode_returns, history.episode_returns)
    getattr(tabular, run)(cfg, seed=1)
    getattr(tabular, run)(dataclasses.replace(cfg, smooth=cfg.smooth + 1), seed=0)
    assert len(calls) == 3


def test_cache_key_tracks_the_code(monkeypatch):
    cfg = tabular.TABULAR.pick("smoke")
    key = tabular.cache_key(cfg, 0)
    assert key == tabular.cache_key(cfg, 0) and key["seed"] == 0
    monkeypatch.setattr(tabular, "code_fingerprint", lambda: "edited")
    assert memo_path("x", tabular.cache_key(cfg, 0)) != memo_path("x", key)


def test_value_maps_figure():
    fig = tabular.value_maps_figure(tabular.cliff())
    assert len(fig.axes) == 6  # three maps and their colour bars
    plt.close(fig)


def test_method_key():
    assert tabular.method_key("REINFORCE + learned baseline") == "reinforce_learned_baseline"
    assert tabular.method_key("Q-learning (Eq 3.16)") == "q_learning"
