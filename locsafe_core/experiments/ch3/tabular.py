"""Chapter 3, Sections 3.1.1-3.1.3: tabular learners on one cliff gridworld (``ch3.tabular``).

One 4 x 6 cliff walk (falls restart the episode, gamma = 1) serves every
method, so every learned number has an exact counterpart from
:mod:`locsafe_core.rl.tabular.values`:

- value-based control (Section 3.1.2): every-visit MC (Eq 3.12, and with a
  constant step), Sarsa (Eq 3.15) and Q-learning (Eq 3.16), epsilon = 0.1;
- evaluation of one fixed policy: exact V (Eq 3.10) beside MC (Eq 3.12) and
  TD(0) (Eq 3.14) estimates from the same number of episodes;
- policy gradient (Section 3.1.3): REINFORCE (Eq 3.21), REINFORCE with a
  learned baseline and one-step actor-critic (Eq 3.23), learning curves of
  the exact J(theta) (Eq 3.17), and the variance of the three gradient
  estimators against the exact gradient (Eq 3.19).

Step sizes are not budget-dependent. They were picked on this grid by
short sweeps: TD alpha in {0.1, 0.2, 0.5} (all learn; 0.5 as in Sutton &
Barto's cliff example), MC alpha in {0.05, 0.1, 0.2, 0.3}, actor step in
{0.01, 0.03, 0.1}, and for REINFORCE the largest of {5e-6, 1e-5, 2e-5,
4e-5} for which no run's policy collapsed into a loop.

Two notebooks share these results: the value-based page computes
:func:`run_value_methods` and shows its panels (:func:`value_figure`); the
policy-gradient page computes :func:`run_policy_gradients` and saves the whole
``ch3.tabular`` figure, loading the value-based results from
:mod:`locsafe_core.repro.memo` instead of training them again. Both are cached
by budget config, seed and a fingerprint of the code that computes them.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ...plotting import tabular as tabular_plots
from ...repro.budgets import BudgetTable
from ...repro.memo import cached
from ...rl import tabular as rl_tabular
from ...rl.tabular.cliff import CliffWalk, cliff_walk
from ...rl.tabular.episodes import rollout
from ...rl.tabular.montecarlo import mc_control, mc_evaluate
from ...rl.tabular.policies import epsilon_greedy_probs, softmax_probs
from ...rl.tabular.policy_gradient import (actor_critic, exact_gradient, reinforce,
                                           reinforce_gradient, td_advantage_gradient)
from ...rl.tabular.runs import RunHistory
from ...rl.tabular.td import td0_evaluate, td_control
from ...rl.tabular.values import evaluate_policy, objective, optimal_q

GRID = (4, 6)
EPSILON = 0.1
TD_ALPHA = 0.5
MC_ALPHA = 0.1
#: Value-based episodes are cut here (a greedy policy can walk in circles).
VALUE_MAX_STEPS = 200
EVAL_TD_ALPHA = 0.1
REINFORCE_ALPHA = 2e-5
BASELINE_ALPHA = 0.5
ACTOR_ALPHA = 0.1
CRITIC_ALPHA = 0.2
#: Policy-gradient episodes are cut here; uniform-policy episodes average ~440 steps.
PG_MAX_STEPS = 2_000

VALUE_METHODS = ("MC, mean of returns (Eq 3.12)", "MC, constant step", "Sarsa (Eq 3.15)",
                 "Q-learning (Eq 3.16)")
PG_METHODS = ("REINFORCE (Eq 3.21)", "REINFORCE + learned baseline", "actor-critic (Eq 3.23)")
ESTIMATORS = ("REINFORCE: G_t", "baseline: G_t - V(s_t)", "actor-critic: delta_t")
#: How the figure writes the estimators.
_ESTIMATOR_TEX = dict(zip(ESTIMATORS, ("REINFORCE: $G_t$", "baseline: $G_t - V(s_t)$",
                                       r"actor-critic: $\delta_t$")))


@dataclass(frozen=True)
class TabularConfig:
    """What a budget means for ``ch3.tabular``."""

    value_runs: int         # independent agents per value-based method
    value_episodes: int     # training episodes per agent
    eval_episodes: int      # episodes behind each MC / TD(0) estimate of V
    pg_runs: int            # independent agents per policy-gradient method
    pg_episodes: int        # training episodes per agent
    variance_episodes: int  # sampled episodes per gradient-variance estimate
    snapshot_every: int     # policy-gradient episodes between exact J evaluations
    smooth: int             # moving-average window of the value-based curves, episodes


TABULAR = BudgetTable(
    smoke=TabularConfig(value_runs=2, value_episodes=20, eval_episodes=20, pg_runs=2,
                        pg_episodes=6, variance_episodes=20, snapshot_every=3, smooth=5),
    ci=TabularConfig(value_runs=10, value_episodes=300, eval_episodes=300, pg_runs=8,
                     pg_episodes=100, variance_episodes=500, snapshot_every=5, smooth=10),
    paper=TabularConfig(value_runs=50, value_episodes=500, eval_episodes=2000, pg_runs=30,
                        pg_episodes=300, variance_episodes=4000, snapshot_every=10, smooth=10),
)


#: Section 3.1.1: sampled episodes behind the Monte-Carlo check of an exact V(s_0).
SAMPLED_RETURN_EPISODES = BudgetTable(smoke=50, ci=2_000, paper=20_000)


def cliff() -> CliffWalk:
    """The gridworld of this section: 4 x 6, step -1, fall -100 and back to the start."""
    return cliff_walk(*GRID)


def reference_policies(grid: CliffWalk) -> dict[str, np.ndarray]:
    """The three policies Section 3.1.1 evaluates exactly: uniform, optimal, epsilon-greedy optimal."""
    q_star = optimal_q(grid.mdp)
    return {"uniform random": np.full((grid.mdp.n_states, grid.mdp.n_actions), 1 / grid.mdp.n_actions),
            "optimal (greedy in Q*)": epsilon_greedy_probs(q_star, 0.0),
            f"epsilon-greedy in Q*, epsilon={EPSILON}": epsilon_greedy_probs(q_star, EPSILON)}


def value_maps_figure(grid: CliffWalk) -> plt.Figure:
    """Exact V_pi (Eq 3.10) of the reference policies, one map each, arrows for the likeliest action."""
    policies = reference_policies(grid)
    fig, axes = plt.subplots(1, len(policies), figsize=(15, 3.4))
    for ax, (name, policy) in zip(axes, policies.items()):
        v = evaluate_policy(grid.mdp, policy).v
        tabular_plots.draw_value_map(ax, grid, v, policy,
                                     fmt="{:.0f}" if v[~grid.cliff].min() < -99 else "{:.1f}")
        title = name.replace("epsilon", r"$\epsilon$").replace("Q*", "$Q^*$")
        ax.set_title(rf"{title}: $V_\pi(S)$ = {v[grid.start_state]:.1f}", fontsize=10)
    return fig


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, stream])


def train_value_methods(cfg: TabularConfig, seed: int) -> dict[str, RunHistory]:
    """The four value-based learners of Section 3.1.2, each on its own random stream."""
    mdp = cliff().mdp
    common = dict(epsilon=EPSILON, max_steps=VALUE_MAX_STEPS)
    n, runs = cfg.value_episodes, cfg.value_runs
    return {
        VALUE_METHODS[0]: mc_control(mdp, n, runs, rng=_rng(seed, 0), **common),
        VALUE_METHODS[1]: mc_control(mdp, n, runs, alpha=MC_ALPHA, rng=_rng(seed, 1), **common),
        VALUE_METHODS[2]: td_control(mdp, n, runs, method="sarsa", alpha=TD_ALPHA,
                                     rng=_rng(seed, 2), **common),
        VALUE_METHODS[3]: td_control(mdp, n, runs, method="q_learning", alpha=TD_ALPHA,
                                     rng=_rng(seed, 3), **common),
    }


def train_policy_gradient(cfg: TabularConfig, seed: int) -> dict[str, RunHistory]:
    """REINFORCE with and without a baseline, and actor-critic, from the uniform policy."""
    mdp = cliff().mdp
    common = dict(max_steps=PG_MAX_STEPS, snapshot_every=cfg.snapshot_every)
    n, runs = cfg.pg_episodes, cfg.pg_runs
    return {
        PG_METHODS[0]: reinforce(mdp, n, runs, alpha=REINFORCE_ALPHA, rng=_rng(seed, 10), **common),
        PG_METHODS[1]: reinforce(mdp, n, runs, alpha=REINFORCE_ALPHA, baseline_alpha=BASELINE_ALPHA,
                                 rng=_rng(seed, 11), **common),
        PG_METHODS[2]: actor_critic(mdp, n, runs, alpha_actor=ACTOR_ALPHA, alpha_critic=CRITIC_ALPHA,
                                    rng=_rng(seed, 12), **common),
    }


def exact_objective(history: RunHistory) -> np.ndarray:
    """``(B, K)`` exact J(theta) = V(s_0) (Eq 3.17) of every run at every snapshot."""
    mdp = cliff().mdp
    return np.array([[objective(mdp, softmax_probs(theta)) for theta in snap]
                     for snap in history.snapshots]).T


def greedy_routes(history: RunHistory) -> list[tuple[tuple[int, ...], bool, int]]:
    """Distinct greedy paths of the runs' final Q, as ``(states, reaches_goal, n_runs)``."""
    grid = cliff()
    counts: dict[tuple[tuple[int, ...], bool], int] = {}
    for q in history.final:
        path, reached = grid.greedy_path(epsilon_greedy_probs(q, 0.0))
        key = (tuple(path), reached)
        counts[key] = counts.get(key, 0) + 1
    return sorted(((p, r, c) for (p, r), c in counts.items()), key=lambda x: -x[2])


@dataclass(frozen=True)
class ValueEstimates:
    """V of one fixed policy: exact, and estimated from ``episodes`` episodes."""

    exact: np.ndarray  # (S,) Eq 3.10
    mc: np.ndarray     # (S,) Eq 3.12, nan where unvisited
    td0: np.ndarray    # (S,) Eq 3.14, nan where unvisited
    episodes: int


def estimate_values(cfg: TabularConfig, seed: int) -> ValueEstimates:
    """Evaluate the epsilon-greedy policy of Q* exactly, by MC and by TD(0)."""
    mdp = cliff().mdp
    policy = epsilon_greedy_probs(optimal_q(mdp), EPSILON)
    n = cfg.eval_episodes
    return ValueEstimates(evaluate_policy(mdp, policy).v,
                          mc_evaluate(mdp, policy, n, _rng(seed, 20)),
                          td0_evaluate(mdp, policy, n, alpha=EVAL_TD_ALPHA, rng=_rng(seed, 21)), n)


@dataclass(frozen=True)
class GradientVariance:
    """One estimator at one policy: spread and bias against the exact gradient."""

    policy: str
    estimator: str
    total_variance: float  # E ||g - E g||^2 over episodes
    signal: float          # ||grad J||^2 of the exact gradient (Eq 3.19)
    bias_over_se: float    # ||mean g - grad J|| / sqrt(total_variance / n): about 1 if unbiased
    episodes: int
    mean_gradient: np.ndarray   # (S, A) average of the n estimates
    exact_gradient: np.ndarray  # (S, A) Eq 3.19


def gradient_variance(theta: np.ndarray, label: str, n: int, rng: np.random.Generator
                      ) -> list[GradientVariance]:
    """Sample ``n`` episodes of softmax(theta) and score the three per-episode estimators.

    The baseline and the critic are the exact V_pi, so all three estimators
    are unbiased and only their variance differs.
    """
    mdp = cliff().mdp
    pi = softmax_probs(theta)
    v = evaluate_policy(mdp, pi).v
    g = exact_gradient(mdp, theta)
    episodes = rollout(mdp, pi, n, rng, max_steps=100_000)
    estimates = (reinforce_gradient(theta, episodes, mdp.gamma),
                 reinforce_gradient(theta, episodes, mdp.gamma, baseline=v),
                 td_advantage_gradient(theta, episodes, mdp.gamma, v, mdp.terminal))
    rows = []
    for name, est in zip(ESTIMATORS, estimates):
        mean = est.mean(axis=0)
        variance = float(np.mean(np.sum((est - mean) ** 2, axis=(1, 2))))
        rows.append(GradientVariance(label, name, variance, float(np.sum(g ** 2)),
                                     float(np.linalg.norm(mean - g) / np.sqrt(variance / n)), n,
                                     mean, g))
    return rows


def variance_study(cfg: TabularConfig, histories: dict[str, RunHistory], seed: int
                   ) -> list[GradientVariance]:
    """Estimator variance at the uniform start policy and at two actor-critic policies."""
    ac = histories[PG_METHODS[2]]
    picks = sorted({len(ac.snapshot_episodes) // 4, len(ac.snapshot_episodes) - 1})
    policies = [("uniform\n(episode 0)", ac.snapshots[0, 0])]
    policies += [(f"actor-critic run 0\nafter {ac.snapshot_episodes[i]} episodes", ac.snapshots[i, 0])
                 for i in picks if i > 0]
    rows: list[GradientVariance] = []
    for k, (label, theta) in enumerate(policies):
        # the uniform policy's episodes are long: fewer of them keep the cost even
        n = cfg.variance_episodes // 4 if k == 0 else cfg.variance_episodes
        rows += gradient_variance(theta, label, max(n, 10), _rng(seed, 30 + k))
    return rows


def optimal_return() -> float:
    """V*(s_0) of the cliff walk: minus the length of the shortest route."""
    mdp = cliff().mdp
    return float(optimal_q(mdp)[mdp.start > 0].max())


@dataclass(frozen=True)
class ValueResults:
    """Section 3.1.2: the value-based learners and the MC / TD(0) evaluation."""

    config: TabularConfig
    seed: int
    histories: dict[str, RunHistory]  # VALUE_METHODS -> training runs
    estimates: ValueEstimates
    optimal_return: float             # V*(s_0)


@dataclass(frozen=True)
class PolicyGradientResults:
    """Section 3.1.3: the policy-gradient learners and the estimator variance study."""

    config: TabularConfig
    seed: int
    histories: dict[str, RunHistory]  # PG_METHODS -> training runs
    objective: dict[str, np.ndarray]  # method -> (B, K) exact J at snapshot episodes
    variance: list[GradientVariance]
    optimal_return: float             # V*(s_0)


@dataclass(frozen=True)
class TabularResults:
    """Everything ``ch3.tabular`` shows: both halves, at one config and seed."""

    values: ValueResults
    gradients: PolicyGradientResults

    @property
    def config(self) -> TabularConfig:
        return self.values.config

    @property
    def optimal_return(self) -> float:
        return self.values.optimal_return


def compute_value_methods(cfg: TabularConfig, seed: int = 0) -> ValueResults:
    """Train the value-based learners and evaluate one policy (no cache)."""
    return ValueResults(cfg, seed, train_value_methods(cfg, seed), estimate_values(cfg, seed),
                        optimal_return())


def compute_policy_gradients(cfg: TabularConfig, seed: int = 0) -> PolicyGradientResults:
    """Train the policy-gradient learners, score them exactly, study the estimators (no cache)."""
    pg = train_policy_gradient(cfg, seed)
    return PolicyGradientResults(cfg, seed, pg, {name: exact_objective(h) for name, h in pg.items()},
                                 variance_study(cfg, pg, seed), optimal_return())


def code_fingerprint() -> str:
    """SHA-256 of the source the results depend on: this module and ``rl/tabular/*.py``.

    Part of the cache key, so that editing a learner (or a step size above)
    recomputes instead of showing results of the old code.
    """
    files = sorted(Path(rl_tabular.__file__).parent.glob("*.py")) + [Path(__file__)]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def cache_key(cfg: TabularConfig, seed: int) -> dict:
    """What a cached result is keyed on: the budget's config, the seed and the code."""
    return {"config": dataclasses.asdict(cfg), "seed": seed, "code": code_fingerprint()}


def run_value_methods(cfg: TabularConfig, seed: int = 0) -> ValueResults:
    """:func:`compute_value_methods`, computed once per (config, seed, code) and cached."""
    return cached("ch3.tabular.value_methods", cache_key(cfg, seed),
                  lambda: compute_value_methods(cfg, seed))


def run_policy_gradients(cfg: TabularConfig, seed: int = 0) -> PolicyGradientResults:
    """:func:`compute_policy_gradients`, computed once per (config, seed, code) and cached."""
    return cached("ch3.tabular.policy_gradients", cache_key(cfg, seed),
                  lambda: compute_policy_gradients(cfg, seed))


def run(cfg: TabularConfig, seed: int = 0) -> TabularResults:
    """Everything ``ch3.tabular`` shows, at one budget's config (both halves cached)."""
    return TabularResults(run_value_methods(cfg, seed), run_policy_gradients(cfg, seed))


def method_key(name: str) -> str:
    """``"REINFORCE + learned baseline"`` -> ``"reinforce_learned_baseline"``."""
    words = "".join(ch if ch.isalnum() else " " for ch in name.split(" (")[0].split(":")[0])
    return "_".join(words.lower().split())


def value_summary(values: ValueResults) -> dict[str, float | None]:
    """The numbers the value-based page quotes (``None``: no run's greedy policy reached the goal)."""
    cfg = values.config
    tail = max(1, cfg.value_episodes // 5)
    out: dict[str, float | None] = {"optimal_return": values.optimal_return, "tail_episodes": tail}
    for name, h in values.histories.items():
        key = method_key(name)
        out[f"{key}.return_last_episodes"] = float(h.episode_returns[:, -tail:].mean())
        routes = greedy_routes(h)
        out[f"{key}.greedy_reaches_goal"] = sum(c for _, r, c in routes if r) / cfg.value_runs
        steps = [len(p) - 1 for p, r, c in routes if r for _ in range(c)]
        out[f"{key}.greedy_steps_median"] = float(np.median(steps)) if steps else None
    est = values.estimates
    for name, v in (("mc", est.mc), ("td0", est.td0)):
        keep = np.isfinite(v)
        out[f"evaluation.{name}_rmse"] = float(np.sqrt(np.mean((v[keep] - est.exact[keep]) ** 2)))
    return out


def gradient_summary(gradients: PolicyGradientResults) -> dict[str, float | None]:
    """The numbers the policy-gradient page quotes (``None``: no finite final J)."""
    out: dict[str, float | None] = {}
    for name, j in gradients.objective.items():
        finite = j[:, -1][np.isfinite(j[:, -1])]
        out[f"{method_key(name)}.final_J_median"] = float(np.median(finite)) if len(finite) else None
    for row in gradients.variance:
        if row.policy.startswith("uniform"):
            out[f"variance_at_uniform.{method_key(row.estimator)}"] = row.total_variance
    return out


def summary(results: TabularResults) -> dict[str, float | None]:
    """The numbers of both pages, keyed for ``save_figure("ch3.tabular", numbers=...)``."""
    return value_summary(results.values) | gradient_summary(results.gradients)


_VALUE_COLORS = dict(zip(VALUE_METHODS, ("C7", "C0", "C2", "C3")))
_PG_COLORS = dict(zip(PG_METHODS, ("C3", "C1", "C0")))
_ESTIMATOR_COLORS = ("C3", "C1", "C0")


def draw_value_panels(axes, values: ValueResults) -> None:
    """Panels (a)-(c) into three axes: greedy routes, online cost, evaluation of one policy."""
    grid = cliff()
    cfg = values.config
    routes = {name: greedy_routes(h) for name, h in values.histories.items() if "Eq 3.12" not in name}
    tabular_plots.draw_cliff_routes(axes[0], grid, routes, _VALUE_COLORS)
    axes[0].set_title("(a) greedy routes after training", loc="left")

    episodes = np.arange(1, cfg.value_episodes + 1)
    curves = {name: -h.episode_returns for name, h in values.histories.items()}
    tabular_plots.cost_curves(axes[1], episodes, curves, _VALUE_COLORS, smooth=cfg.smooth,
                              optimum=-values.optimal_return)
    axes[1].set_xlabel("training episode")
    axes[1].set_ylabel(r"cost of the episode, $-\sum_t r_{t+1}$ (log)")
    axes[1].set_title(rf"(b) online cost, $\epsilon$-greedy with $\epsilon$={EPSILON}", loc="left")

    est = values.estimates
    tabular_plots.value_scatter(axes[2], est.exact, {"MC (Eq 3.12)": est.mc,
                                                     rf"TD(0), $\alpha$={EVAL_TD_ALPHA} (Eq 3.14)": est.td0})
    axes[2].set_title(rf"(c) $V_\pi$ of $\epsilon$-greedy($Q^*$) from {est.episodes} episodes",
                      loc="left")


def draw_gradient_panels(axes, gradients: PolicyGradientResults) -> None:
    """Panels (d)-(f) into three axes: exact J curves, estimator variance, estimator means."""
    some = next(iter(gradients.histories.values()))
    costs = {name: -j for name, j in gradients.objective.items()}
    tabular_plots.cost_curves(axes[0], some.snapshot_episodes, costs, _PG_COLORS, smooth=1,
                              optimum=-gradients.optimal_return)
    axes[0].set_xlabel("training episode")
    axes[0].set_ylabel(r"exact cost $-J(\theta) = -V_{\pi_\theta}(s_0)$ (log)")
    axes[0].set_title("(d) policy gradient from the uniform policy", loc="left")

    tex_rows = [dataclasses.replace(r, estimator=_ESTIMATOR_TEX[r.estimator]) for r in gradients.variance]
    tabular_plots.variance_bars(axes[1], tex_rows, list(_ESTIMATOR_TEX.values()), _ESTIMATOR_COLORS)
    axes[1].set_title("(e) variance of one episode's gradient estimate", loc="left")

    last = [r for r in gradients.variance if r.policy == gradients.variance[-1].policy]
    tabular_plots.gradient_scatter(axes[2], last[0].exact_gradient,
                                   {_ESTIMATOR_TEX[r.estimator]: r.mean_gradient for r in last},
                                   _ESTIMATOR_COLORS)
    axes[2].set_title(f"(f) mean of {last[0].episodes} estimates vs exact gradient (Eq 3.19)\n"
                      f"at the last policy of (e)", loc="left")


def value_figure(values: ValueResults) -> plt.Figure:
    """The value-based row of ``ch3.tabular`` on its own (panels a-c), for Section 3.1.2's page."""
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6), gridspec_kw=dict(wspace=0.28))
    draw_value_panels(axes, values)
    return fig


def tabular_figure(results: TabularResults) -> plt.Figure:
    """``ch3.tabular``: value-based control (top row) and policy gradient (bottom row)."""
    fig, axes = plt.subplots(2, 3, figsize=(16, 9.2), gridspec_kw=dict(hspace=0.42, wspace=0.28))
    draw_value_panels(axes[0], results.values)
    draw_gradient_panels(axes[1], results.gradients)
    return fig
