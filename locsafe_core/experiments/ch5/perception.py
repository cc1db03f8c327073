"""Chapter 5, Section 5.2.2: the downward camera, visual odometry and its failure signal.

The experiments of the perception page (thesis Sections 5.1, 5.2.2, 5.4.3,
5.4.4; Eq 5.6-5.8), each a plain function the page calls:

- camera flights: :func:`line_poses` (a straight line or polyline at a given
  height and speed), :func:`hover_poses`, :func:`wobble_poses` (a straight line
  with a rocking tilt of a stated peak angular rate) and :func:`flight_poses`
  (the camera of a Chapter 5a flight, sampled at the frame rate through
  :func:`~locsafe_core.sim.camera.camera_pose`);
- :func:`fly_vo`: render every pose and run :class:`VisualOdometry` along it,
  returning a :class:`VOTrace` (truth, estimate, counts, ok and reason per frame);
- :func:`with_imu_fallback`: what a VO + IMU system (the thesis's VINS-mono)
  reports while vision is lost: the last good pose carried on by integrating a
  biased accelerometer, so the estimate drifts (Figs 5.15, 5.19);
- :func:`calibrate_thresholds`: inliers per frame over one terrain class at a
  time (:func:`~locsafe_core.sim.terrain.uniform_terrain`) at a few heights
  and speeds, and the ``min_inliers`` threshold of the failure signal that
  separates textured ground from water, trees and the white patch;
- :func:`motion_sweep` (VO error and failures against angular rate) and
  :func:`square_task` (the four-corner task of Fig 5.10 flown by the cascaded
  controller with 1 m legs and with 5 m direct legs);
- figure functions for Figs 5.1, 5.2, 5.9, 5.10 and the simulated stand-ins
  of the thesis's real-world Figs 5.13-5.17 and 5.19.

VO runs at the policy's 240 x 180 (:data:`~locsafe_core.sim.camera.POLICY_SIZE`)
and 20 frames per second; views for the eye are rendered at the thesis's 480 x 360.
Nothing is learned; a budget only sets how many frames and flights are run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

import cv2
import matplotlib.pyplot as plt
import numpy as np

from ...control.waypoints import Flight, fly_waypoints
from ...repro.budgets import BudgetTable
from ...sim import quaternion as quat
from ...sim.camera import D435_LIKE, DOWNWARD_MOUNT, POLICY_SIZE, CameraPose, DownwardCamera, camera_pose
from ...sim.quadrotor import hover_state
from ...sim.terrain import (CLASS_NAMES, PALETTE, TEXTURED, Terrain, TerrainMap, semantic_rgb,
                            uniform_terrain)
from ...slam.visual_odometry import VisualOdometry, VOConfig, pose_matrix, rotation_angle, trajectory_rmse
from .controller import make_controller

#: Seconds between camera frames (20 frames per second).
FRAME_DT = 0.05
#: The camera VO runs on (the policy's 240 x 180) and the one views are drawn with (480 x 360).
VO_CAMERA = DownwardCamera(D435_LIKE.scaled(*POLICY_SIZE))
VIEW_CAMERA = DownwardCamera(D435_LIKE)
#: Thresholds low enough never to fire: VO with them reports the raw counts of every frame.
PERMISSIVE = VOConfig(min_features=0, min_matches=4, min_inliers=4, min_inlier_ratio=0.0,
                      max_translation=1e3, max_rotation=math.pi)
#: Classes the failure signal must pass (static texture) and must flag.
PASS_CLASSES: tuple[Terrain, ...] = TEXTURED
FAIL_CLASSES: tuple[Terrain, ...] = (Terrain.WATER, Terrain.TREE, Terrain.WHITE)
#: The IMU fallback's accelerometer bias (m/s^2) and white noise (m/s^2 per frame): a
#: consumer-grade unit, a stated choice (the thesis gives none).
IMU_BIAS, IMU_NOISE = 0.05, 0.02
#: Flight height (m) of the outdoor flights, and the indoor height of Section 5.4.4.
OUTDOOR_HEIGHT, INDOOR_HEIGHT = 3.0, 0.7


# -- camera flights -----------------------------------------------------------------------------------


def _times(duration: float, dt: float) -> np.ndarray:
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    return np.arange(int(math.floor(duration / dt + 1e-9)) + 1) * dt


def line_poses(waypoints: Sequence[Sequence[float]], height: float, speed: float, *, dt: float = FRAME_DT,
               yaw: float = 0.0) -> tuple[np.ndarray, list[CameraPose]]:
    """A level camera flying the polyline ``waypoints`` (``(K, 2)`` world x, y) at ``height``
    (m) and constant ``speed`` (m/s), heading ``yaw``: ``(times, poses)`` every ``dt``."""
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2 or not np.all(np.isfinite(wp)):
        raise ValueError(f"waypoints must be a finite (K >= 2, 2) polyline, got shape {wp.shape}")
    if not (math.isfinite(height) and height > 0):
        raise ValueError(f"height must be a positive number of metres, got {height!r}")
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be a positive number of m/s, got {speed!r}")
    legs = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(legs)])
    times = _times(along[-1] / speed, dt)
    s = np.minimum(times * speed, along[-1])
    xy = np.column_stack([np.interp(s, along, wp[:, 0]), np.interp(s, along, wp[:, 1])])
    leg = np.clip(np.searchsorted(along, s, side="right") - 1, 0, len(legs) - 1)
    direction = np.diff(wp, axis=0)[leg] / np.maximum(legs[leg], 1e-12)[:, None]
    poses = [CameraPose.looking_down((x, y, height), yaw, velocity=(speed * d[0], speed * d[1], 0.0))
             for (x, y), d in zip(xy, direction)]
    return times, poses


def hover_poses(xy: Sequence[float], height: float, duration: float, *, dt: float = FRAME_DT,
                yaw: float = 0.0) -> tuple[np.ndarray, list[CameraPose]]:
    """A camera holding still at ``(x, y, height)`` for ``duration`` seconds."""
    times = _times(duration, dt)
    pose = CameraPose.looking_down((float(xy[0]), float(xy[1]), height), yaw)
    return times, [pose] * len(times)


def wobble_poses(start: Sequence[float], height: float, speed: float, duration: float, peak_rate: float, *,
                 amplitude: float = math.radians(20.0), dt: float = FRAME_DT) -> tuple[np.ndarray, list[CameraPose]]:
    """A camera flying along +x from ``start`` at ``speed`` while rocking in roll and pitch,
    ``phi = A sin(w t)``, ``theta = A sin(w t + pi / 2) / 2``, with ``w = peak_rate / A``
    so that the roll rate peaks at ``peak_rate`` (rad/s): the body motion of a violent
    manoeuvre without its translation. ``peak_rate = 0`` is a level flight."""
    if not (math.isfinite(peak_rate) and peak_rate >= 0):
        raise ValueError(f"peak_rate must be a finite angular rate >= 0 rad/s, got {peak_rate!r}")
    times = _times(duration, dt)
    w = peak_rate / amplitude
    roll = amplitude * np.sin(w * times)
    pitch = 0.5 * amplitude * np.cos(w * times) - 0.5 * amplitude if w > 0 else np.zeros_like(times)
    rates = np.column_stack([amplitude * w * np.cos(w * times), -0.5 * amplitude * w * np.sin(w * times),
                             np.zeros_like(times)])
    poses = []
    for k, t in enumerate(times):
        r_wb = quat.to_rotation_matrix(quat.from_euler(roll[k], pitch[k], 0.0))
        poses.append(CameraPose((start[0] + speed * t, start[1], height), r_wb @ DOWNWARD_MOUNT,
                                (speed, 0.0, 0.0), r_wb @ rates[k]))
    return times, poses


def flight_poses(flight: Flight, *, dt: float = FRAME_DT, vehicle: int | None = None) -> tuple[np.ndarray, list[CameraPose]]:
    """The downward camera of a Chapter 5a :class:`Flight` (one vehicle, or ``vehicle`` of a
    batch), sampled every ``dt`` seconds with :func:`camera_pose`."""
    step = max(1, int(round(dt / float(flight.time[1] - flight.time[0]))))
    states = flight.states if vehicle is None else flight.states[:, vehicle]
    if states.ndim != 2:
        raise ValueError(f"flight holds {states.shape[1]} vehicles: pass vehicle=")
    index = np.arange(0, len(flight.time), step)
    return flight.time[index], [camera_pose(states[i]) for i in index]


# -- visual odometry along a flight -------------------------------------------------------------------


@dataclass
class VOTrace:
    """Visual odometry along one camera flight, per frame ``k`` of ``K``.

    ``time`` (s); ``true_position``, ``estimated_position`` ``(K, 3)`` m (the
    estimate holds the last good pose while lost); ``rotation_error`` (rad, the
    angle between estimated and true camera rotation); ``ok``, ``reason``
    (``""`` when tracked), ``n_features``, ``n_matches``, ``n_inliers``;
    ``label`` the class under the image centre; ``blur_px``; ``angular_rate``
    (rad/s, the camera's)."""

    time: np.ndarray
    true_position: np.ndarray
    estimated_position: np.ndarray
    rotation_error: np.ndarray
    ok: np.ndarray
    reason: np.ndarray
    n_features: np.ndarray
    n_matches: np.ndarray
    n_inliers: np.ndarray
    label: np.ndarray
    blur_px: np.ndarray
    angular_rate: np.ndarray
    true_velocity: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """Position error per frame (m)."""
        return np.linalg.norm(self.estimated_position - self.true_position, axis=1)

    @property
    def rmse(self) -> float:
        """Trajectory RMSE (m) over all frames (Table 5.1's measure)."""
        return float(trajectory_rmse(self.estimated_position, self.true_position))

    @property
    def failure_rate(self) -> float:
        """Share of frames after the first that VO failed on."""
        return float(1.0 - self.ok[1:].mean()) if len(self.ok) > 1 else 0.0

    @property
    def first_failure(self) -> float:
        """Time (s) of the first failed frame; NaN if none."""
        bad = np.flatnonzero(~self.ok)
        return float(self.time[bad[0]]) if bad.size else math.nan


def fly_vo(terrain: TerrainMap, times: Sequence[float], poses: Sequence[CameraPose], *,
           config: VOConfig | None = None, camera: DownwardCamera = VO_CAMERA) -> VOTrace:
    """Render ``poses`` over ``terrain`` at ``times`` and run VO from the first (known) pose."""
    times = np.asarray(times, dtype=float)
    if len(times) != len(poses) or len(poses) < 1:
        raise ValueError(f"times ({len(times)}) and poses ({len(poses)}) must be as many, at least one")
    vo = VisualOdometry(camera.intrinsics, config)
    vo.reset(pose_matrix(poses[0].rotation, poses[0].position))
    k = len(poses)
    est, rot_err = np.empty((k, 3)), np.empty(k)
    ok, counts = np.empty(k, dtype=bool), np.empty((k, 3), dtype=int)
    reason, label, blur = np.empty(k, dtype=object), np.empty(k, dtype=np.uint8), np.empty(k)
    ci, cj = int(round(camera.intrinsics.cy)), int(round(camera.intrinsics.cx))
    for i, (t, pose) in enumerate(zip(times, poses)):
        frame = camera.render(terrain, pose, float(t))
        step = vo.step(frame.rgb, frame.depth)
        est[i] = step.position
        rot_err[i] = rotation_angle(step.rotation.T @ pose.rotation)
        ok[i], reason[i] = step.ok, step.reason or ""
        counts[i] = step.n_features, step.n_matches, step.n_inliers
        label[i], blur[i] = frame.labels[ci, cj], frame.blur_px
    return VOTrace(times, np.array([p.position for p in poses]), est, rot_err, ok, reason.astype(str),
                   counts[:, 0], counts[:, 1], counts[:, 2], label, blur,
                   np.array([np.linalg.norm(p.angular_velocity) for p in poses]),
                   np.array([p.velocity for p in poses]))


def with_imu_fallback(trace: VOTrace, *, bias: float = IMU_BIAS, noise: float = IMU_NOISE,
                      seed: int = 0) -> np.ndarray:
    """Positions ``(K, 3)`` a VO + IMU system reports: VO's where it tracks; while it is lost,
    the last good position carried on by dead reckoning, integrating the true
    acceleration plus an accelerometer bias of ``bias`` m/s^2 (a fixed random
    horizontal direction) and white noise ``noise``, from the velocity at the loss.

    The thesis's VINS-mono falls back on IMU integration when vision fails and
    drifts (Figs 5.15, 5.19); our VO alone holds its last pose instead."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0.0, 2.0 * np.pi)
    b = bias * np.array([math.cos(heading), math.sin(heading), 0.0])
    out = trace.estimated_position.copy()
    dt = np.diff(trace.time, prepend=trace.time[0])
    accel = np.gradient(trace.true_velocity, trace.time, axis=0) if len(trace.time) > 1 else np.zeros((1, 3))
    p, v = out[0].copy(), trace.true_velocity[0].copy()
    for k in range(len(out)):
        if trace.ok[k]:
            p, v = out[k].copy(), trace.true_velocity[k].copy()
            continue
        v = v + (accel[k] + b + noise * rng.standard_normal(3) * np.array([1.0, 1.0, 0.0])) * dt[k]
        p = p + v * dt[k]
        out[k] = p
    return out


# -- calibration of the failure signal ---------------------------------------------------------------


@dataclass(frozen=True)
class CalibrationRun:
    """Heights (m), speeds (m/s) and frames per flight of the per-class calibration."""

    heights: tuple[float, ...]
    speeds: tuple[float, ...]
    frames: int


CALIBRATION = BudgetTable(
    smoke=CalibrationRun(heights=(3.0,), speeds=(1.0,), frames=8),
    ci=CalibrationRun(heights=(2.0, 4.0), speeds=(0.5, 2.0), frames=16),
    paper=CalibrationRun(heights=(1.5, 3.0, 5.0), speeds=(0.5, 1.5, 3.0), frames=30),
)


@dataclass
class Calibration:
    """Raw per-frame counts per class (with :data:`PERMISSIVE`), the threshold chosen from them,
    the config that carries it, and the failure rate per class of that config's full signal."""

    inliers: dict[str, np.ndarray]
    features: dict[str, np.ndarray]
    pass_floor: float           # 1st percentile of inliers over the classes that must pass
    fail_ceiling: float         # 99th percentile over the classes that must fail
    threshold: int
    config: VOConfig
    failure_rate: dict[str, float]
    run: CalibrationRun

    def table(self) -> list[dict[str, Any]]:
        rows = []
        for name, inl in self.inliers.items():
            rows.append({"class": name, "frames": int(inl.size), "inliers_p1": float(np.percentile(inl, 1)),
                         "inliers_median": float(np.median(inl)), "inliers_p99": float(np.percentile(inl, 99)),
                         "features_median": float(np.median(self.features[name])),
                         "below_threshold": float(np.mean(inl < self.threshold)),
                         "failure_rate": self.failure_rate[name]})
        return rows


def calibrate_thresholds(budget: "str | None" = None, *, seed: int = 0) -> Calibration:
    """Fly every class of :class:`Terrain` alone at each height and speed of the budget's
    :class:`CalibrationRun`; record inliers per frame with the permissive config; choose
    ``min_inliers`` in the gap between the classes that must pass and those that must
    fail (the geometric mean of the gap's ends, so it sits as many times above the
    one as below the other); then fly again with the chosen config and report each
    class's failure rate (the ``R_VO`` signal of Eq 5.15)."""
    run = CALIBRATION.pick(budget)
    inliers: dict[str, list[int]] = {CLASS_NAMES[int(c)]: [] for c in Terrain}
    features: dict[str, list[int]] = {CLASS_NAMES[int(c)]: [] for c in Terrain}
    flights = []
    for c in Terrain:
        terrain = uniform_terrain(c, (40.0, 40.0), seed=seed + int(c))
        for h in run.heights:
            for v in run.speeds:
                duration = (run.frames - 1) * FRAME_DT
                times, poses = line_poses([(-0.5 * v * duration, 0.0), (0.5 * v * duration, 0.0)], h, v, yaw=0.4)
                flights.append((c, terrain, times, poses))
                trace = fly_vo(terrain, times, poses, config=PERMISSIVE)
                inliers[CLASS_NAMES[int(c)]] += trace.n_inliers[1:].tolist()
                features[CLASS_NAMES[int(c)]] += trace.n_features[1:].tolist()
    arr = {k: np.asarray(v) for k, v in inliers.items()}
    floor = float(np.percentile(np.concatenate([arr[CLASS_NAMES[int(c)]] for c in PASS_CLASSES]), 1))
    ceiling = float(np.percentile(np.concatenate([arr[CLASS_NAMES[int(c)]] for c in FAIL_CLASSES]), 99))
    if not floor > ceiling:
        raise RuntimeError(f"no threshold separates the classes: textured ground's 1st percentile of inliers "
                           f"({floor:g}) is not above the failing classes' 99th ({ceiling:g})")
    threshold = max(4, int(round(math.sqrt(max(ceiling, 1.0) * floor))))
    base = VOConfig()
    config = replace(base, min_inliers=threshold, min_matches=max(base.min_matches, threshold))
    fails: dict[str, list[float]] = {CLASS_NAMES[int(c)]: [] for c in Terrain}
    for c, terrain, times, poses in flights:
        fails[CLASS_NAMES[int(c)]].append(1.0 - fly_vo(terrain, times, poses, config=config).ok[1:].mean())
    return Calibration(arr, {k: np.asarray(v) for k, v in features.items()}, floor, ceiling, threshold, config,
                       {k: float(np.mean(v)) for k, v in fails.items()}, run)


def calibration_figure(cal: Calibration) -> plt.Figure:
    """Histograms of inliers per frame per class, with the gap and the chosen threshold."""
    fig, ax = plt.subplots(figsize=(8.5, 3.6))
    top = max(int(max(v.max() for v in cal.inliers.values())), cal.threshold) + 10
    bins = np.arange(0, top + 5, 5)
    for c in Terrain:
        name = CLASS_NAMES[int(c)]
        colour = PALETTE[int(c)] / 255.0 if c != Terrain.WHITE else (0.6, 0.6, 0.6)
        ax.hist(cal.inliers[name], bins=bins, histtype="step", lw=1.8, color=colour,
                label=f"{name} (fails {cal.failure_rate[name]:.0%})")
    ax.axvspan(cal.fail_ceiling, cal.pass_floor, color="0.9", zorder=0, label="gap (p99 of failing, p1 of textured)")
    ax.axvline(cal.threshold, color="k", ls="--", label=f"min_inliers = {cal.threshold}")
    ax.set_yscale("log")
    ax.set_xlabel("RANSAC inliers per frame (permissive thresholds)")
    ax.set_ylabel("frames")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"Per-class calibration: heights {cal.run.heights} m, speeds {cal.run.speeds} m/s")
    fig.tight_layout()
    return fig


# -- gentle and violent motion ------------------------------------------------------------------------


@dataclass(frozen=True)
class MotionRun:
    rates_deg_s: tuple[float, ...]
    duration: float


MOTION = BudgetTable(
    smoke=MotionRun(rates_deg_s=(0.0, 200.0), duration=1.0),
    ci=MotionRun(rates_deg_s=(0.0, 30.0, 60.0, 120.0, 240.0, 480.0), duration=3.0),
    paper=MotionRun(rates_deg_s=(0.0, 15.0, 30.0, 60.0, 90.0, 120.0, 180.0, 240.0, 360.0, 480.0, 720.0), duration=6.0),
)
#: The gentle, the rough and the violent rocking of Fig 5.9 (deg/s).
GENTLE_RATE, ROUGH_RATE, VIOLENT_RATE = 30.0, 120.0, 240.0


def motion_sweep(budget: "str | None" = None, config: VOConfig | None = None,
                 terrain: TerrainMap | None = None) -> dict[float, VOTrace]:
    """VO along a 1 m/s flight over grass rocking at each peak rate of the budget (deg/s)."""
    run = MOTION.pick(budget)
    terrain = uniform_terrain(Terrain.GRASS, (40.0, 40.0)) if terrain is None else terrain
    rates = sorted(set(run.rates_deg_s) | {GENTLE_RATE, ROUGH_RATE, VIOLENT_RATE})
    out = {}
    for r in rates:
        times, poses = wobble_poses((-0.5 * run.duration, 0.0), OUTDOOR_HEIGHT, 1.0, run.duration, math.radians(r))
        out[r] = fly_vo(terrain, times, poses, config=config)
    return out


def motion_numbers(sweep: dict[float, VOTrace]) -> dict[str, Any]:
    g, r, v = sweep[GENTLE_RATE], sweep[ROUGH_RATE], sweep[VIOLENT_RATE]
    return {"gentle_rate_deg_s": GENTLE_RATE, "rough_rate_deg_s": ROUGH_RATE, "violent_rate_deg_s": VIOLENT_RATE,
            "rmse_gentle_m": round(g.rmse, 4), "rmse_rough_m": round(r.rmse, 4), "rmse_violent_m": round(v.rmse, 4),
            "failure_rate_gentle": round(g.failure_rate, 4), "failure_rate_rough": round(r.failure_rate, 4),
            "failure_rate_violent": round(v.failure_rate, 4),
            "sweep": [{"rate_deg_s": r, "rmse_m": round(t.rmse, 4), "failure_rate": round(t.failure_rate, 4),
                       "median_blur_px": round(float(np.median(t.blur_px)), 3)} for r, t in sweep.items()]}


def motion_figure(sweep: dict[float, VOTrace]) -> plt.Figure:
    """Fig 5.9: estimate vs truth for the gentle, rough and violent rocking; error and failures vs rate."""
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
    names = {GENTLE_RATE: "gentle", ROUGH_RATE: "rough", VIOLENT_RATE: "violent"}
    for ax, rate in zip(axes[:3], names):
        tr = sweep[rate]
        ax.plot(tr.time, tr.true_position[:, 0], "k-", lw=2.5, alpha=0.35, label="truth x")
        ax.plot(tr.time, tr.estimated_position[:, 0], "C0-", label="VO x")
        ax.plot(tr.time, tr.true_position[:, 1], "k--", lw=2.5, alpha=0.35, label="truth y")
        ax.plot(tr.time, tr.estimated_position[:, 1], "C1-", label="VO y")
        bad = ~tr.ok
        ax.plot(tr.time[bad], tr.estimated_position[bad, 0], "rx", ms=4, mew=0.8, label="VO failed", zorder=1)
        ax.set_title(f"{names[rate]}: peak rate {rate:g} deg/s\n"
                     f"RMSE {tr.rmse:.2f} m, failed {tr.failure_rate:.0%} of frames", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("position (m)")
    axes[0].legend(fontsize=7)
    rates = np.array(list(sweep))
    ax = axes[3]
    ax.plot(rates, [sweep[r].rmse for r in rates], "o-", label="RMSE (m)")
    ax.set_xlabel("peak angular rate (deg/s)")
    ax.set_ylabel("RMSE (m)")
    ax2 = ax.twinx()
    ax2.plot(rates, [100 * sweep[r].failure_rate for r in rates], "s--", color="C3", label="failed frames (%)")
    ax2.set_ylabel("failed frames (%)", color="C3")
    ax.set_title("VO against angular rate", fontsize=9)
    fig.tight_layout()
    return fig


# -- the four-corner square task (Fig 5.10) -----------------------------------------------------------


SQUARE_SIDE = 5.0
#: Legs flown (of the four) and seconds between VO frames: ci films at 10 Hz, paper at 20 Hz.
SQUARE = BudgetTable(smoke=(1, 0.1), ci=(4, 0.1), paper=(4, FRAME_DT))


@dataclass
class SquareRun:
    name: str
    waypoints: np.ndarray
    flight: Flight
    trace: VOTrace
    leg: np.ndarray              # leg index (0-3) of each frame


def square_waypoints(leg_length: float, legs: int = 4, side: float = SQUARE_SIDE,
                     height: float = OUTDOOR_HEIGHT) -> np.ndarray:
    """Waypoints round the square of corners (side, 0), (side, side), (0, side), (0, 0) from the
    origin, every ``leg_length`` metres (a leg of ``side`` flies straight to the corner)."""
    corners = np.array([(0.0, 0.0), (side, 0.0), (side, side), (0.0, side), (0.0, 0.0)])[: legs + 1]
    points = []
    for a, b in zip(corners[:-1], corners[1:]):
        n = max(1, int(round(side / leg_length)))
        points += [a + (b - a) * (i / n) for i in range(1, n + 1)]
    return np.column_stack([np.array(points), np.full(len(points), height)])


def square_task(budget: "str | None" = None, config: VOConfig | None = None,
                terrain: TerrainMap | None = None) -> dict[str, SquareRun]:
    """The four goals at the corners of a square (Section 5.4.3), flown by the cascaded
    controller of Chapter 5a once with 1 m legs (the hierarchical agent's) and once
    straight to each corner, 5 m legs (the end-to-end agent's), VO along both."""
    legs, frame_dt = SQUARE.pick(budget)
    terrain = uniform_terrain(Terrain.GRASS, (40.0, 40.0)) if terrain is None else terrain
    out = {}
    for name, leg_length in (("1 m legs", 1.0), ("5 m direct legs", SQUARE_SIDE)):
        sim, ctl = make_controller()
        wp = square_waypoints(leg_length, legs)
        start = hover_state(ctl.params, position=(0.0, 0.0, OUTDOOR_HEIGHT))
        flight = fly_waypoints(sim, ctl, start, wp, radius=0.15, timeout=8.0, settle=0.5)
        times, poses = flight_poses(flight, dt=frame_dt)
        trace = fly_vo(terrain, times, poses, config=config)
        corner_times = flight.arrival_time[(np.arange(1, legs + 1) * len(wp) // legs) - 1]
        leg = np.searchsorted(np.nan_to_num(corner_times, nan=np.inf), times, side="left").clip(0, legs - 1)
        out[name] = SquareRun(name, wp, flight, trace, leg)
    return out


def square_numbers(runs: dict[str, SquareRun]) -> dict[str, Any]:
    out = {}
    for name, r in runs.items():
        tr = r.trace
        key = "legs_1m" if name.startswith("1") else "legs_5m"
        per_leg = []
        for i in range(int(r.leg.max()) + 1):
            m = r.leg == i
            per_leg.append({"leg": i + 1, "rmse_m": round(float(np.sqrt(np.mean(tr.error[m] ** 2))), 4),
                            "failure_rate": round(float(1.0 - tr.ok[m].mean()), 4)})
        out[key] = {"rmse_m": round(tr.rmse, 4), "failure_rate": round(tr.failure_rate, 4),
                    "final_error_m": round(float(tr.error[-1]), 4),
                    "peak_rate_deg_s": round(float(np.degrees(tr.angular_rate.max())), 2),
                    "peak_speed_m_s": round(float(np.linalg.norm(tr.true_velocity, axis=1).max()), 3),
                    "lost_on_last_leg": bool((~tr.ok[r.leg == r.leg.max()]).any()), "per_leg": per_leg}
    return out


def square_figure(runs: dict[str, SquareRun]) -> plt.Figure:
    """Fig 5.10: both flights' true paths coloured by VO error, estimates dashed, failures marked."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), gridspec_kw={"width_ratios": [1, 1.2, 1.2]},
                             layout="constrained")
    vmax = max(float(np.percentile(r.trace.error, 99)) for r in runs.values()) or 1.0
    for ax, r in zip(axes[:2], runs.values()):
        tr = r.trace
        sc = ax.scatter(tr.true_position[:, 0], tr.true_position[:, 1], c=tr.error, cmap="viridis", vmin=0,
                        vmax=vmax, s=10, label="true path (colour: VO error)")
        ax.plot(tr.estimated_position[:, 0], tr.estimated_position[:, 1], "C1--", lw=1, label="VO estimate")
        bad = ~tr.ok
        ax.plot(tr.true_position[bad, 0], tr.true_position[bad, 1], "rx", ms=6, label="VO failed")
        ax.plot(r.waypoints[:, 0], r.waypoints[:, 1], "k+", ms=7, label="waypoints")
        ax.set_aspect("equal")
        ax.set_title(f"{r.name}: RMSE {tr.rmse:.2f} m, failed {tr.failure_rate:.0%}\n"
                     f"peak rate {np.degrees(tr.angular_rate.max()):.0f} deg/s", fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    axes[0].legend(fontsize=7, loc="center")
    fig.colorbar(sc, ax=axes[1], label="VO position error (m)", shrink=0.8)
    ax = axes[2]
    for i, r in enumerate(runs.values()):
        ax.plot(r.trace.time, r.trace.error, f"C{i}-", label=f"{r.name}: error")
        ax.plot(r.trace.time[~r.trace.ok], r.trace.error[~r.trace.ok], f"C{i}x", ms=5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("VO position error (m)")
    ax.legend(fontsize=7)
    ax.set_title("error along the flight (x: VO failed)", fontsize=9)
    return fig


# -- the lake crossing (Fig 5.1) ----------------------------------------------------------------------


LAKE_SPEED = 2.0


def lake_flights(terrain: TerrainMap, config: VOConfig | None = None, *,
                 frame_stride: int = 1) -> dict[str, VOTrace]:
    """The straight flight over the lake and the detour round its east end (``lake_crossing``)."""
    start, goal = terrain.start, terrain.goal
    routes = {"straight, over water": [start, goal],
              "detour, over textured ground": [start, (35.0, start[1]), (35.0, goal[1]), goal]}
    out = {}
    for name, route in routes.items():
        times, poses = line_poses(route, OUTDOOR_HEIGHT, LAKE_SPEED, dt=FRAME_DT * frame_stride)
        out[name] = fly_vo(terrain, times, poses, config=config)
    return out


def _map_background(ax: plt.Axes, terrain: TerrainMap, *, semantic: bool = False, alpha: float = 1.0) -> None:
    x0, x1, y0, y1 = terrain.extent
    image = semantic_rgb(terrain.labels) if semantic else terrain.rgb(0.0)
    ax.imshow(image, origin="lower", extent=(x0, x1, y0, y1), alpha=alpha, interpolation="nearest")


def lake_numbers(traces: dict[str, VOTrace], terrain: TerrainMap) -> dict[str, Any]:
    out = {}
    for name, tr in traces.items():
        key = "straight" if name.startswith("straight") else "detour"
        length = float(np.sum(np.linalg.norm(np.diff(tr.true_position[:, :2], axis=0), axis=1)))
        out[key] = {"length_m": round(length, 2), "rmse_m": round(tr.rmse, 3),
                    "failure_rate": round(tr.failure_rate, 4),
                    "final_error_m": round(float(tr.error[-1]), 3),
                    "water_frames": int(np.sum(tr.label == Terrain.WATER))}
    return out


def lake_figure(traces: dict[str, VOTrace], terrain: TerrainMap) -> plt.Figure:
    """Fig 5.1: both routes over the map, VO estimate against truth, failures marked."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), gridspec_kw={"width_ratios": [1.25, 1]})
    ax = axes[0]
    _map_background(ax, terrain)
    colours = {"straight, over water": "C3", "detour, over textured ground": "C2"}
    for name, tr in traces.items():
        c = colours[name]
        ax.plot(tr.true_position[:, 0], tr.true_position[:, 1], "-", color=c, lw=2.5, label=f"{name} (truth)")
        ax.plot(tr.estimated_position[:, 0], tr.estimated_position[:, 1], "--", color="w", lw=1.2)
        bad = ~tr.ok
        ax.plot(tr.true_position[bad, 0], tr.true_position[bad, 1], "x", color="yellow", ms=4)
    ax.plot([], [], "w--", label="VO estimate")
    ax.plot([], [], "x", color="yellow", label="VO failed")
    ax.plot(*terrain.start, "ko", ms=8, label="start")
    ax.plot(*terrain.goal, "r*", ms=14, label="goal")
    ax.legend(fontsize=7, loc="lower left", framealpha=0.8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("lake crossing: routes, VO estimate, failures", fontsize=9)
    ax = axes[1]
    for name, tr in traces.items():
        d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tr.true_position[:, :2], axis=0), axis=1))])
        ax.plot(d, tr.error, "-", color=colours[name], label=f"{name}: RMSE {tr.rmse:.2f} m, "
                f"failed {tr.failure_rate:.0%}")
        water = tr.label == Terrain.WATER
        ax.fill_between(d, 0, 1, where=water, transform=ax.get_xaxis_transform(), color=colours[name], alpha=0.12)
    ax.set_xlabel("distance flown (m)")
    ax.set_ylabel("VO position error (m)")
    ax.set_title("error along each route (shaded: over water)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# -- views: Fig 5.2 and the stand-ins for the real-world photos -----------------------------------------


def view_figure(terrain: TerrainMap, pose: CameraPose, t: float = 0.0) -> plt.Figure:
    """Fig 5.2: (a) the rendered RGB view, (b) its semantic mask, (c) the policy's grey input."""
    frame = VIEW_CAMERA.render(terrain, pose, t)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), gridspec_kw={"width_ratios": [1, 1, 1]})
    axes[0].imshow(frame.rgb)
    axes[0].set_title("(a) rendered RGB view, 480 x 360", fontsize=9)
    axes[1].imshow(semantic_rgb(frame.labels), interpolation="nearest")
    axes[1].set_title("(b) semantic mask, same pose", fontsize=9)
    axes[2].imshow(frame.policy_image(), cmap="gray", vmin=0, vmax=255, interpolation="nearest")
    axes[2].set_title(f"(c) policy input, grey {POLICY_SIZE[0]} x {POLICY_SIZE[1]}", fontsize=9)
    present = [int(c) for c in np.unique(frame.labels) if c in set(int(k) for k in Terrain)]
    handles = [plt.Rectangle((0, 0), 1, 1, color=PALETTE[c] / 255.0, ec="k", lw=0.3) for c in present]
    axes[1].legend(handles, [CLASS_NAMES[c] for c in present], fontsize=7, loc="lower right", framealpha=0.8)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    return fig


def orb_matches(terrain: TerrainMap, pose: CameraPose, t: float, dt: float = FRAME_DT,
                config: VOConfig | None = None) -> dict[str, Any]:
    """ORB keypoints of the view at ``t`` and ``t + dt`` from a still camera, their ratio-test
    matches and the RANSAC inliers of one VO step: what VO sees of a scene."""
    cfg = VOConfig() if config is None else config
    cam = VO_CAMERA
    frames = [cam.render(terrain, pose, t), cam.render(terrain, pose, t + dt)]
    orb = cv2.ORB_create(nfeatures=cfg.n_features, scaleFactor=cfg.scale_factor, nlevels=cfg.n_levels,
                         fastThreshold=cfg.fast_threshold, scoreType=cv2.ORB_FAST_SCORE)
    kp = [orb.detectAndCompute(f.gray, None) for f in frames]
    pts = [cv2.KeyPoint_convert(k) if k else np.zeros((0, 2), np.float32) for k, _ in kp]
    pairs = np.zeros((0, 2), dtype=int)
    if kp[0][1] is not None and kp[1][1] is not None and len(kp[1][0]) >= 2:
        matches = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(kp[0][1], kp[1][1], k=2)
        pairs = np.array([(m.queryIdx, m.trainIdx) for m, n in (p for p in matches if len(p) == 2)
                          if m.distance < cfg.ratio * n.distance], dtype=int).reshape(-1, 2)
    vo = VisualOdometry(cam.intrinsics, PERMISSIVE)
    vo.reset(pose_matrix(pose.rotation, pose.position))
    vo.step(frames[0].rgb, frames[0].depth)
    step = vo.step(frames[1].rgb, frames[1].depth)
    shift = np.linalg.norm(pts[1][pairs[:, 1]] - pts[0][pairs[:, 0]], axis=1) if len(pairs) else np.zeros(0)
    return {"frames": frames, "points": pts, "pairs": pairs, "shift_px": shift, "inliers": step.n_inliers,
            "error_m": float(np.linalg.norm(step.position - pose.position))}


def _draw_features(ax: plt.Axes, m: dict[str, Any], title: str, arrows: bool = True) -> None:
    f0 = m["frames"][0]
    ax.imshow(f0.rgb)
    p0, p1 = m["points"]
    ax.plot(p0[:, 0], p0[:, 1], "o", mfc="none", mec="yellow", ms=4, mew=0.8)
    if arrows and len(m["pairs"]):
        a, b = p0[m["pairs"][:, 0]], p1[m["pairs"][:, 1]]
        ax.quiver(a[:, 0], a[:, 1], 5 * (b[:, 0] - a[:, 0]), 5 * (b[:, 1] - a[:, 1]), color="r",
                  angles="xy", scale_units="xy", scale=1, width=0.004)
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def canopy_view_figure(terrain: TerrainMap, xy: Sequence[float], height: float = 2.0) -> plt.Figure:
    """Fig 5.13 stand-in: the canopy filmed from above at two instants a second apart."""
    pose = CameraPose.looking_down((xy[0], xy[1], height), 0.3)
    frames = [VIEW_CAMERA.render(terrain, pose, t) for t in (0.0, 0.5)]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    axes[0].imshow(frames[0].rgb)
    axes[0].set_title(f"canopy from {height:g} m, t = 0 s", fontsize=9)
    axes[1].imshow(frames[1].rgb)
    axes[1].set_title("t = 0.5 s: the wind has moved the leaves", fontsize=9)
    diff = np.abs(frames[1].gray.astype(int) - frames[0].gray.astype(int))
    im = axes[2].imshow(diff, cmap="magma")
    axes[2].set_title("|difference| of the grey images (the camera is still)", fontsize=9)
    fig.colorbar(im, ax=axes[2], shrink=0.8)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    return fig


def features_figure(cases: dict[str, dict[str, Any]]) -> plt.Figure:
    """ORB features and their motion to the next frame (arrows, 5 x longer) for each case."""
    fig, axes = plt.subplots(1, len(cases), figsize=(4.4 * len(cases), 3.6))
    for ax, (name, m) in zip(np.atleast_1d(axes), cases.items()):
        _draw_features(ax, m, f"{name}: {len(m['points'][0])} keypoints, {len(m['pairs'])} matches,\n"
                              f"{m['inliers']} RANSAC inliers, median shift {np.median(m['shift_px']) if len(m['shift_px']) else 0:.1f} px")
    fig.tight_layout()
    return fig


def drift_figure(trace: VOTrace, fallback: np.ndarray, title: str, *, unchecked: VOTrace | None = None) -> plt.Figure:
    """A still camera: truth, VO (holds its last pose while lost), VO + IMU fallback (drifts)
    and, if given, VO without the failure test."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    ax = axes[0]
    origin = trace.true_position[0]
    for label, pos, style in (("truth", trace.true_position, "k-"), ("VO (holds last pose when lost)",
                                                                      trace.estimated_position, "C0-"),
                              ("VO + IMU fallback", fallback, "C3-")):
        ax.plot(pos[:, 0] - origin[0], pos[:, 1] - origin[1], style, lw=1.5, label=label)
    if unchecked is not None:
        ax.plot(unchecked.estimated_position[:, 0] - origin[0], unchecked.estimated_position[:, 1] - origin[1],
                "C2-", lw=1, label="VO without failure test")
    ax.plot(0, 0, "ko")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x - x0 (m)")
    ax.set_ylabel("y - y0 (m)")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    ax = axes[1]
    ax.plot(trace.time, np.linalg.norm(fallback - trace.true_position, axis=1), "C3-", label="VO + IMU fallback")
    ax.plot(trace.time, trace.error, "C0-", label="VO")
    if unchecked is not None:
        ax.plot(unchecked.time, unchecked.error, "C2-", label="VO without failure test")
    ax.fill_between(trace.time, 0, 1, where=~trace.ok, transform=ax.get_xaxis_transform(), color="r",
                    alpha=0.1, label="VO lost")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def floor_figure(terrain: TerrainMap, pose: CameraPose) -> plt.Figure:
    """Fig 5.16 stand-in: the textured floor with the white sheet, start and goal, and the
    camera's view at the sheet's edge from 0.7 m."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [1.4, 1]})
    _map_background(axes[0], terrain)
    axes[0].plot(*terrain.start, "ko", ms=9, label="start")
    axes[0].plot(*terrain.goal, "r*", ms=14, label="goal")
    k = VIEW_CAMERA.intrinsics
    image_corners = np.array([[-0.5, -0.5], [k.width - 0.5, -0.5], [k.width - 0.5, k.height - 0.5],
                              [-0.5, k.height - 0.5]])
    corners = cv2.perspectiveTransform(image_corners[None], np.linalg.inv(VIEW_CAMERA.homography(pose)))[0]
    axes[0].fill(corners[:, 0], corners[:, 1], fc="none", ec="C0", lw=1.5, label="camera footprint")
    axes[0].legend(fontsize=7, loc="upper left")
    axes[0].set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    axes[0].set_title("textured floor, white sheet between start and goal", fontsize=9)
    axes[1].imshow(VIEW_CAMERA.render(terrain, pose).rgb)
    axes[1].set_title(f"view from {pose.position[2]:g} m at the sheet's edge", fontsize=9)
    axes[1].set_xticks([])
    axes[1].set_yticks([])
    fig.tight_layout()
    return fig


def floor_feature_counts(m: dict[str, Any]) -> dict[str, int]:
    """Keypoints of a view on the floor and on the sheet (by the label under each)."""
    labels = m["frames"][0].labels
    p = np.rint(m["points"][0]).astype(int)
    lab = labels[p[:, 1].clip(0, labels.shape[0] - 1), p[:, 0].clip(0, labels.shape[1] - 1)] if len(p) else np.zeros(0)
    white = labels == Terrain.WHITE
    return {"keypoints_floor": int(np.sum(lab != Terrain.WHITE)), "keypoints_patch": int(np.sum(lab == Terrain.WHITE)),
            "patch_share_of_view": round(float(white.mean()), 3)}


#: Seconds of the still-camera tests (canopy, white sheet), per budget.
HOVER_SECONDS = BudgetTable(smoke=1.0, ci=4.0, paper=10.0)
#: Where the stand-ins are filmed: over the west shore's trees of ``lake_crossing``; at the
#: white sheet's edge and over its middle on ``white_patch_floor``; the view of Fig 5.2.
CANOPY_XY = (6.0, 5.0)
SHEET_EDGE_XY, SHEET_MIDDLE_XY = (2.0, 2.0), (3.0, 2.0)
FIG5_2_POSE = CameraPose.looking_down((31.0, 8.0, 8.0), 0.0)


def hover_drift(terrain: TerrainMap, xy: Sequence[float], height: float, budget: "str | None" = None,
                config: VOConfig | None = None) -> dict[str, Any]:
    """A still camera over ``xy``: VO with ``config``, the same with the IMU fallback, and VO
    without the failure test (:data:`PERMISSIVE`); their final errors."""
    times, poses = hover_poses(xy, height, HOVER_SECONDS.pick(budget))
    checked = fly_vo(terrain, times, poses, config=config)
    unchecked = fly_vo(terrain, times, poses, config=PERMISSIVE)
    fallback = with_imu_fallback(checked)
    return {"trace": checked, "unchecked": unchecked, "fallback": fallback,
            "numbers": {"seconds": float(times[-1]), "failure_rate": round(checked.failure_rate, 4),
                        "reasons": sorted(set(checked.reason[~checked.ok].tolist())),
                        "final_error_vo_m": round(float(checked.error[-1]), 4),
                        "final_error_imu_fallback_m": round(float(np.linalg.norm(fallback[-1] - checked.true_position[-1])), 4),
                        "final_error_unchecked_m": round(float(unchecked.error[-1]), 4),
                        "unchecked_accepted_frames": round(1.0 - unchecked.failure_rate, 4)}}
