"""Chapter 3, Section 3.3.1: FastSLAM 1.0 on a loop, an open-space excursion and back.

The scenario a robot of Chapter 4 lives through: it circles a landmark field
(landmarks always in range), drives out into open ground where no landmark is
within the 5 m sensor range, turns, and comes back. While it is blind the
weights never change and the estimate is dead reckoning; when landmarks come
back into range the weights collapse and resampling pulls the estimate back.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

from ...plotting import slam as slam_plots
from ...repro.budgets import BudgetTable
from ...sim import landmarks as lm
from ...sim import unicycle
from ...slam.fastslam import FastSlam, FastSlamConfig


@dataclass(frozen=True)
class FastSlamRun:
    """What a budget means here: particles, control period (sets the step count) and seeds."""

    n_particles: int
    control_period: float
    n_seeds: int


#: Section 3.3.1: particles, control period (s) and seeds of the simulated run.
FASTSLAM_RUN = BudgetTable(
    smoke=FastSlamRun(n_particles=30, control_period=0.2, n_seeds=1),
    ci=FastSlamRun(n_particles=100, control_period=0.1, n_seeds=5),
    paper=FastSlamRun(n_particles=100, control_period=0.1, n_seeds=20),
)

#: Odometry error of the simulated robot, also the filter's motion model (m/s, rad/s).
CONTROL_STD = (0.1, 0.1)
#: Range-bearing sensor noise, also the filter's R (m, rad).
MEASUREMENT_STD = (0.2, float(np.deg2rad(3.0)))
#: Landmark ellipses are centimetres across after a lap; panel (b) draws them this much larger.
ELLIPSE_MAGNIFY = 20.0
#: Landmark field: a square of this side (m) with this many landmarks.
FIELD_SIZE, FIELD_LANDMARKS = 16.0, 30


@dataclass(frozen=True)
class Scenario:
    """A world and the commanded controls ``(T, 2)`` of one route through it."""

    landmarks: np.ndarray
    start: np.ndarray
    controls: np.ndarray
    dt: float
    max_range: float = lm.CH4_MAX_RANGE

    @property
    def steps(self) -> int:
        return self.controls.shape[0]


def loop_and_excursion(dt: float, *, excursion: float = 30.0, world_seed: int = 0) -> Scenario:
    """A lap of radius 5 m inside the landmark field, ``excursion`` metres straight
    east into open ground, a 1 m U-turn, straight back and half a lap more.

    Speed is 1 m/s throughout; segment lengths are rounded to whole control periods.
    """
    landmarks = lm.landmark_field(np.random.default_rng(world_seed), FIELD_LANDMARKS,
                                  xlim=(0.0, FIELD_SIZE), ylim=(0.0, FIELD_SIZE), min_separation=1.8)
    centre = FIELD_SIZE / 2
    segments = [  # (duration s, v m/s, omega rad/s)
        (2 * np.pi / 0.2, 1.0, 0.2),   # one lap, radius 5 m
        (excursion, 1.0, 0.0),         # out east
        (np.pi, 1.0, 1.0),             # U-turn to the left
        (excursion, 1.0, 0.0),         # back west
        (np.pi / 0.2, 1.0, -0.2),      # half a lap, now clockwise
    ]
    controls = np.concatenate([np.tile([v, omega], (int(round(duration / dt)), 1))
                               for duration, v, omega in segments])
    return Scenario(landmarks=landmarks, start=np.array([centre, centre - 5.0, 0.0]),
                    controls=controls, dt=dt)


@dataclass
class FastSlamTrace:
    """One simulated run; time index t = 0 is the start, t = 1..T after each step."""

    true_poses: np.ndarray         # (T+1, 3)
    estimates: np.ndarray          # (T+1, 3) weighted-mean pose
    spread: np.ndarray             # (T+1,) weighted std of particle positions (m)
    log_weights: np.ndarray        # (T+1, N)
    n_eff: np.ndarray              # (T,) before resampling (Eq 3.33)
    resampled: np.ndarray          # (T,) bool
    landmarks_in_range: np.ndarray  # (T,)
    particles_blind: np.ndarray    # (N, 3) particles just before landmarks came back
    particles_final: np.ndarray    # (N, 3)
    landmark_estimate: np.ndarray  # (L, 2), NaN where never seen
    landmark_cov: np.ndarray       # (L, 2, 2) marginal over particles
    n_particles: int

    @property
    def position_error(self) -> np.ndarray:
        """``(T+1,)`` distance (m) between estimated and true position."""
        return np.hypot(*(self.estimates[:, :2] - self.true_poses[:, :2]).T)

    @property
    def blind(self) -> np.ndarray:
        """``(T,)`` steps at which no landmark was in range."""
        return self.landmarks_in_range == 0


def _weighted_spread(poses: np.ndarray, log_weights: np.ndarray) -> float:
    w = np.exp(log_weights)
    centred = poses[:, :2] - w @ poses[:, :2]
    return float(np.sqrt(w @ np.sum(centred**2, axis=1)))


def _marginal_landmark_cov(slam: FastSlam) -> np.ndarray:
    """Covariance of the particle mixture per landmark: E[Sigma] + Cov[mu]."""
    s, w = slam.state, slam.state.weights
    mean = np.einsum("k,kld->ld", w, s.landmark_mean)
    centred = s.landmark_mean - mean
    return (np.einsum("k,klij->lij", w, s.landmark_cov)
            + np.einsum("k,kli,klj->lij", w, centred, centred))


def simulate(scenario: Scenario, n_particles: int, seed: int, *, sensing: bool = True) -> FastSlamTrace:
    """Drive the scenario once: noisy truth, noisy sensor, FastSLAM from the known start.

    ``sensing=False`` hands the filter empty observations (pure odometry).
    """
    world_rng = np.random.default_rng([seed, 0])
    config = FastSlamConfig(n_particles=n_particles, dt=scenario.dt, control_std=CONTROL_STD,
                            measurement_std=MEASUREMENT_STD)
    slam = FastSlam(len(scenario.landmarks), config, rng=np.random.default_rng([seed, 1]),
                    initial_pose=scenario.start)
    T = scenario.steps
    truth = np.empty((T + 1, 3))
    estimates = np.empty((T + 1, 3))
    spread = np.empty(T + 1)
    log_weights = np.empty((T + 1, n_particles))
    n_eff, resampled, in_range = np.empty(T), np.zeros(T, bool), np.zeros(T, int)
    truth[0], estimates[0] = scenario.start, slam.pose_estimate()
    spread[0], log_weights[0] = 0.0, slam.state.log_weights
    particles_blind = slam.state.poses.copy()
    for t, control in enumerate(scenario.controls):
        truth[t + 1] = unicycle.step(truth[t], control, scenario.dt, CONTROL_STD, world_rng)
        obs = lm.observe(truth[t + 1], scenario.landmarks, max_range=scenario.max_range,
                         noise_std=MEASUREMENT_STD, rng=world_rng)
        if t > 0 and in_range[t - 1] == 0 and obs.landmarks_in_range:
            particles_blind = slam.state.poses.copy()  # the last blind moment wins
        indices, z = (obs.indices, obs.measurements) if sensing else (obs.indices[:0], obs.measurements[:0])
        info = slam.step(control, indices, z)
        estimates[t + 1], n_eff[t], resampled[t] = info.pose_estimate, info.n_eff, info.resampled
        in_range[t] = obs.landmarks_in_range
        spread[t + 1] = _weighted_spread(slam.state.poses, slam.state.log_weights)
        log_weights[t + 1] = slam.state.log_weights
    return FastSlamTrace(
        true_poses=truth, estimates=estimates, spread=spread, log_weights=log_weights, n_eff=n_eff,
        resampled=resampled, landmarks_in_range=in_range, particles_blind=particles_blind,
        particles_final=slam.state.poses.copy(), landmark_estimate=slam.landmark_estimate(),
        landmark_cov=_marginal_landmark_cov(slam), n_particles=n_particles)


def run(budget: "str | None" = None) -> tuple[Scenario, list[FastSlamTrace]]:
    """The budget's run: one scenario, ``n_seeds`` simulated traces."""
    cfg = FASTSLAM_RUN.pick(budget)
    scenario = loop_and_excursion(cfg.control_period)
    return scenario, [simulate(scenario, cfg.n_particles, seed) for seed in range(cfg.n_seeds)]


def summary(traces: list[FastSlamTrace]) -> dict[str, float]:
    """Numbers the notebook quotes, averaged over seeds (errors in metres)."""
    def per_seed(fn):
        return float(np.mean([fn(tr) for tr in traces]))

    return {
        "rmse_in_range_m": per_seed(lambda tr: np.sqrt(np.mean(tr.position_error[1:][~tr.blind] ** 2))),
        "max_error_blind_m": per_seed(lambda tr: tr.position_error[1:][tr.blind].max()),
        "final_error_m": per_seed(lambda tr: tr.position_error[-1]),
        "blind_steps": per_seed(lambda tr: tr.blind.sum()),
        "resampling_events": per_seed(lambda tr: tr.resampled.sum()),
        "resampled_fraction_in_range": per_seed(lambda tr: tr.resampled[~tr.blind].mean()),
    }


def fastslam_figure(scenario: Scenario, traces: list[FastSlamTrace]) -> plt.Figure:
    """ch3.fastslam: map with particles, landmark ellipses and paths; a zoom on
    the landmark field; N_eff with resampling events; pose error over time."""
    first = traces[0]
    t = np.arange(scenario.steps + 1) * scenario.dt
    fig = plt.figure(figsize=(12, 8.4), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=[1.15, 1.0])
    ax_map, ax_zoom = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_neff, ax_err = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1], sharex=None)

    for ax, magnify in ((ax_map, 1.0), (ax_zoom, ELLIPSE_MAGNIFY)):
        slam_plots.plot_paths(ax, first.true_poses, first.estimates)
        slam_plots.plot_landmark_map(ax, scenario.landmarks, first.landmark_estimate, first.landmark_cov,
                                     magnify=magnify)
        slam_plots.plot_particles(ax, first.particles_final, color="tab:green",
                                  label=f"particles at the end (N={first.n_particles})")
    slam_plots.plot_particles(ax_map, first.particles_blind, label="particles as landmarks return",
                              color="tab:purple")
    slam_plots.sensor_range(ax_map, first.true_poses[-1], scenario.max_range)
    ax_map.set_title("(a) seed 0: paths, particles and landmark estimates")
    ax_map.legend(loc="upper right", fontsize=7.5, frameon=True, framealpha=0.9)
    pad = 1.5
    ax_zoom.set_xlim(-pad, scenario.landmarks[:, 0].max() + pad)
    ax_zoom.set_ylim(-pad, scenario.landmarks[:, 1].max() + 2.5 * pad)  # room for the legend
    ax_zoom.set_title(f"(b) the landmark field; ellipses drawn x{ELLIPSE_MAGNIFY:g}")
    handles = [h for h, label in zip(*ax_zoom.get_legend_handles_labels()) if "landmarks" in label]
    ax_zoom.legend(handles=handles, loc="upper right", fontsize=7.5, frameon=True, framealpha=0.9)

    slam_plots.plot_n_eff(ax_neff, t[1:], first.n_eff, first.n_particles, first.resampled)
    slam_plots.shade_blind(ax_neff, t[1:], first.blind)
    ax_neff.legend(loc="lower right", fontsize=8, frameon=True, framealpha=0.9)
    ax_neff.set_title("(c) seed 0: effective sample size (Eq 3.33)")

    errors = np.stack([tr.position_error for tr in traces])
    spreads = np.stack([tr.spread for tr in traces])
    slam_plots.shade_blind(ax_err, t[1:], first.blind, label="no landmark in range (seed 0)")
    slam_plots.plot_pose_error(ax_err, t, errors, spreads)
    seeds = f"{len(traces)} seed" + ("s" if len(traces) > 1 else "")
    ax_err.set_title(f"(d) position error and particle spread, mean over {seeds}")
    return fig
