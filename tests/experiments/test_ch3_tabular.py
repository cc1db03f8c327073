import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from locsafe_core.experiments.ch3 import tabular  # noqa: E402
from locsafe_core.repro.figures import load_records, save_figure  # noqa: E402


def test_smoke_run_figure_and_record():
    cfg = tabular.TABULAR.pick("smoke")
    results = tabular.run(cfg, seed=0)
    assert set(results.value) == set(tabular.VALUE_METHODS)
    assert set(results.policy_gradient) == set(tabular.PG_METHODS)
    assert results.optimal_return == -(tabular.GRID[1] + 1)
    for j in results.objective.values():
        assert j.shape == (cfg.pg_runs, len(range(0, cfg.pg_episodes + 1, cfg.snapshot_every)))
        assert np.allclose(j[:, 0], j[0, 0])  # every run starts from the uniform policy
    numbers = tabular.summary(results)
    assert all(v is None or math.isfinite(v) for v in numbers.values())
    fig = tabular.tabular_figure(results)
    assert len(fig.axes) >= 6
    save_figure("ch3.tabular", fig, budget="smoke", numbers=numbers)
    assert load_records()["ch3.tabular"]["numbers"]["optimal_return"] == results.optimal_return
    plt.close(fig)


def test_run_is_seeded():
    cfg = tabular.TABULAR.pick("smoke")
    a, b = tabular.run(cfg, seed=3), tabular.run(cfg, seed=3)
    assert tabular.summary(a) == tabular.summary(b)


def test_value_maps_figure():
    fig = tabular.value_maps_figure(tabular.cliff())
    assert len(fig.axes) == 6  # three maps and their colour bars
    plt.close(fig)


def test_method_key():
    assert tabular.method_key("REINFORCE + learned baseline") == "reinforce_learned_baseline"
    assert tabular.method_key("Q-learning (Eq 3.16)") == "q_learning"
