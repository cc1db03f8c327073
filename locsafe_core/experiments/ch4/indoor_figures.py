"""Producers of the Chapter 4b figures of the indoor world and its failure signal
(thesis Sections 4.1.2 and 4.3.2, Figs 4.3, 4.14 and 4.15, Eq 4.2).

- :data:`ROUTES`, :func:`in_corridor`: scripted drives through the training
  building (:func:`~locsafe_core.sim.buildings.training_building`) from a
  room into each of its three featureless corridors (0, 20 and 45 degrees
  to the map grid), and one through the rooms and feature-rich halls only;
- :func:`calibration_drives`, :func:`calibration_rows`,
  :func:`det_distributions`, :func:`det_summary`: ``det C`` (Eq 4.2) on those
  drives, room steps apart from corridor steps, which is how the env's
  ``det_threshold`` and ``lost_patience`` were chosen (a calibration of
  ours: the thesis gives neither number);
- :func:`hessian_in_cells`: ``H`` in the map-cell units ROS's hector_mapping
  publishes it in;
- :func:`crossing_lag`: along one drive, the step at which ``det C`` first
  flags the pose as lost and the step at which the pose error first passes a
  level, the delay Fig 4.15 is about;
- :func:`building_figure` (Fig 4.3), :func:`drive_figure` (Fig 4.14),
  :func:`det_and_error_figure` (Fig 4.15) and :func:`calibration_figure`.

The scripted driver itself is :func:`~locsafe_core.envs.indoor_nav.scripted_drive`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from ...envs.indoor_nav import DriveTrace, IndoorNavConfig, IndoorNavEnv, scripted_drive
from ...plotting.scan import draw_walls
from ...repro.budgets import BudgetTable
from ...sim.buildings import CORRIDOR_WIDTH
from ...sim.floorplan import SegmentMap

#: Scripted routes through the training building: ``(start pose, waypoints)``. The first three
#: start in a room and drive through one featureless corridor each; the last keeps to rooms and halls.
ROUTES: dict[str, tuple[tuple[float, float, float], list[tuple[float, float]]]] = {
    "corridor 0 deg": ((1.5, 5.0, 0.0), [(5.5, 5.0), (16.5, 5.0), (19.0, 3.0)]),
    "corridor 45 deg": ((1.5, 3.5, 0.8), [(2.8, 5.8), (10.2, 13.2), (11.0, 15.5)]),
    "corridor 20 deg": ((18.0, 3.0, 1.6), [(18.2, 6.0), (15.6, 13.0), (15.0, 15.5)]),
    "rooms and halls": ((2.6, 2.5, -1.2), [(2.7, 1.0), (1.6, 0.3), (1.6, -2.2), (3.5, -2.3), (6.5, -3.6),
                                           (9.5, -2.7), (12.5, -3.6), (15.5, -2.5), (18.5, -3.8), (20.4, -2.5),
                                           (20.4, 0.5), (21.0, 2.2), (23.2, 3.0), (24.8, 5.0), (24.0, 7.8),
                                           (24.6, 10.4), (23.8, 13.0), (23.6, 15.5), (21.0, 15.5), (18.5, 15.5)]),
}

#: The training building's featureless corridors: name -> (door centre (m), heading (deg), length (m)),
#: as :func:`~locsafe_core.sim.buildings.training_building` lays them out.
CORRIDORS: dict[str, tuple[tuple[float, float], float, float]] = {
    "corridor 0 deg": ((6.0, 5.0), 0.0, 10.0),
    "corridor 45 deg": ((3.0, 6.0), 45.0, 7.0 * np.sqrt(2)),
    "corridor 20 deg": ((18.2, 6.0), 110.0, 7.0 / np.sin(np.radians(70.0))),
}

#: The room part of a drive ends this many steps before the corridor's first step (20 steps
#: of 5 cm: 1 m short of the 1 m entrance strip, ours).
ROOM_MARGIN_STEPS = 20

#: Seeds per route of the calibration drives, per budget (ours).
CALIBRATION_SEEDS = BudgetTable(smoke=1, ci=3, paper=8)

#: Pose error (m) taken as "noticeably off" for :func:`crossing_lag` (ours: two finest map cells).
ERROR_LEVEL = 0.1


def _check_xy(xy: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    arr = np.asarray(xy, dtype=float)
    if arr.ndim == 1 and arr.shape == (2,):
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise ValueError(f"positions must be (T, 2) or (T, 3), got shape {arr.shape}")
    return arr[:, :2]


def corridor_mask(xy: np.ndarray | Sequence[Sequence[float]], name: str, *, end_margin: float = 1.0) -> np.ndarray:
    """Whether positions ``(T, 2)`` lie inside corridor ``name`` of :data:`CORRIDORS`, more than
    ``end_margin`` m from either end (the strip inside each door is the entrance)."""
    if name not in CORRIDORS:
        raise ValueError(f"corridor must be one of {list(CORRIDORS)}, got {name!r}")
    pts = _check_xy(xy)
    start, heading, length = CORRIDORS[name]
    d = np.array([np.cos(np.radians(heading)), np.sin(np.radians(heading))])
    rel = pts - np.asarray(start)
    along, across = rel @ d, rel @ np.array([-d[1], d[0]])
    return (along > end_margin) & (along < length - end_margin) & (np.abs(across) < CORRIDOR_WIDTH / 2)


def in_corridor(xy: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """Whether positions ``(T, 2)`` lie inside one of the training building's three corridors,
    more than 1 m from its ends (a 1 m strip inside each door is the entrance)."""
    pts = _check_xy(xy)
    out = np.zeros(len(pts), dtype=bool)
    for name in CORRIDORS:
        out |= corridor_mask(pts, name)
    return out


def corridor_polygon(name: str) -> np.ndarray:
    """The four corners ``(4, 2)`` of corridor ``name`` (door to door, full width)."""
    if name not in CORRIDORS:
        raise ValueError(f"corridor must be one of {list(CORRIDORS)}, got {name!r}")
    start, heading, length = CORRIDORS[name]
    d = np.array([np.cos(np.radians(heading)), np.sin(np.radians(heading))])
    n = np.array([-d[1], d[0]]) * CORRIDOR_WIDTH / 2
    p = np.asarray(start, dtype=float)
    return np.array([p - n, p + length * d - n, p + length * d + n, p + n])


def first_run(over: np.ndarray | Sequence[bool], length: int) -> int | None:
    """Index of the step that completes the first run of ``length`` consecutive ``True``
    (the env's lost rule with ``lost_patience = length``), or ``None``."""
    if int(length) != length or length < 1:
        raise ValueError(f"length must be a positive integer, got {length!r}")
    run = 0
    for i, flag in enumerate(np.asarray(over, dtype=bool)):
        run = run + 1 if flag else 0
        if run >= length:
            return i
    return None


@dataclass(frozen=True)
class CalibrationDrive:
    """One scripted drive: its route, seed, traces, and which steps count as room or corridor.

    ``room`` holds the steps up to :data:`ROOM_MARGIN_STEPS` before the first corridor step
    (every step for a route without a corridor); ``corridor`` those inside the corridor.
    """

    route: str
    seed: int
    trace: DriveTrace
    corridor: np.ndarray
    room: np.ndarray

    @property
    def entry(self) -> int | None:
        """Index of the first corridor step, or ``None``."""
        return int(np.argmax(self.corridor)) if self.corridor.any() else None


def drive_route(env: IndoorNavEnv, route: str, seed: int, *, max_steps: int = 1500) -> CalibrationDrive:
    """:func:`scripted_drive` along ``ROUTES[route]`` in ``env`` (make it with ``r_lost_on=False``
    to drive on after the pose is flagged lost), with its room and corridor steps."""
    if route not in ROUTES:
        raise ValueError(f"route must be one of {list(ROUTES)}, got {route!r}")
    start, waypoints = ROUTES[route]
    trace = scripted_drive(env, np.array(start), np.array(waypoints), seed=seed, max_steps=max_steps)
    corridor = in_corridor(trace.true_pose)
    n = len(trace.det_covariance)
    entry = int(np.argmax(corridor)) if corridor.any() else n
    room = np.arange(n) < max(entry - ROOM_MARGIN_STEPS, 0)
    return CalibrationDrive(route, seed, trace, corridor, room)


def calibration_drives(n_seeds: int, config: IndoorNavConfig | None = None, *,
                       routes: Sequence[str] | None = None, max_steps: int = 1500) -> list[CalibrationDrive]:
    """Every route of ``routes`` (default all of :data:`ROUTES`) for seeds ``0 .. n_seeds - 1``,
    in the training building with ``config``'s localisation settings and ``r_lost`` off."""
    if int(n_seeds) != n_seeds or n_seeds < 1:
        raise ValueError(f"n_seeds must be a positive integer, got {n_seeds!r}")
    env = IndoorNavEnv(config, r_lost_on=False, max_steps=max(max_steps + 1, 2))
    return [drive_route(env, route, seed, max_steps=max_steps)
            for route in (routes if routes is not None else ROUTES) for seed in range(int(n_seeds))]


def calibration_rows(drives: Sequence[CalibrationDrive], threshold: float, patience: int) -> list[dict]:
    """One row per drive: ``det C`` median and 95th percentile in the room part, the fraction of room
    steps over ``threshold``, how often the patience rule would call the room "lost"; and for the
    corridor part its median and 95th percentile, the step (from the corridor's first step) and the
    pose error at which the rule first would, and the largest pose error of the drive."""
    rows = []
    for d in drives:
        det = d.trace.det_covariance
        over = det > threshold
        room_lost, run = 0, 0
        for flag in over[d.room]:
            run = run + 1 if flag else 0
            room_lost += run == patience
        room = det[d.room]
        row = {"route": d.route, "seed": d.seed, "room_steps": int(d.room.sum()),
               "room_det_p50": float(np.median(room)) if len(room) else None,
               "room_det_p95": float(np.percentile(room, 95)) if len(room) else None,
               "room_over": float(over[d.room].mean()) if len(room) else None,
               "room_lost_events": room_lost}
        if d.entry is not None:
            after = int(d.room.sum())
            lost = first_run(over[after:], patience)
            row |= {"corr_det_p50": float(np.median(det[d.corridor])),
                    "corr_det_p95": float(np.percentile(det[d.corridor], 95)),
                    "lost_step_after_entry": None if lost is None else lost + after - d.entry,
                    "pose_error_at_lost": None if lost is None else float(d.trace.pose_error[lost + after]),
                    "max_pose_error": float(d.trace.pose_error.max())}
        rows.append(row)
    return rows


def det_distributions(drives: Sequence[CalibrationDrive]) -> dict[str, np.ndarray]:
    """``det C`` pooled over drives: ``"rooms and halls"`` (every room step) and one entry per
    corridor (its corridor steps). A refused match (``inf``) is kept."""
    out: dict[str, list[np.ndarray]] = {"rooms and halls": []}
    for d in drives:
        out["rooms and halls"].append(d.trace.det_covariance[d.room])
        if d.entry is not None:
            out.setdefault(d.route, []).append(d.trace.det_covariance[d.corridor])
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}


def det_summary(distributions: Mapping[str, np.ndarray], threshold: float) -> list[dict]:
    """Per region: steps, 5th / 50th / 95th percentile of ``det C`` and the fraction over ``threshold``."""
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold must be a positive number, got {threshold!r}")
    rows = []
    for name, det in distributions.items():
        det = np.asarray(det, dtype=float)
        if not len(det):
            rows.append({"region": name, "steps": 0, "p5": None, "p50": None, "p95": None, "over": None})
            continue
        p5, p50, p95 = np.percentile(det, [5, 50, 95])
        rows.append({"region": name, "steps": len(det), "p5": float(p5), "p50": float(p50), "p95": float(p95),
                     "over": float(np.mean(det > threshold))})
    return rows


@dataclass(frozen=True)
class CrossingLag:
    """Along one drive: when ``det C`` flags the pose (the patience rule, from the corridor's first
    step on) and when the pose error first reaches ``error_level``; ``None`` where it never does."""

    entry: int | None
    flagged: int | None
    first_over: int | None
    error_step: int | None
    error_level: float

    @property
    def lag(self) -> int | None:
        """``error_step - flagged``: how many steps the flag comes before the error shows."""
        if self.flagged is None or self.error_step is None:
            return None
        return self.error_step - self.flagged


def crossing_lag(trace: DriveTrace, threshold: float, patience: int, *, entry: int | None = None,
                 error_level: float = ERROR_LEVEL) -> CrossingLag:
    """The flag and error steps of ``trace`` (see :class:`CrossingLag`); ``entry`` (default 0) is the
    step from which both are searched, so that room spikes before it do not count."""
    if not (np.isfinite(error_level) and error_level > 0):
        raise ValueError(f"error_level must be a positive number, got {error_level!r}")
    start = 0 if entry is None else int(entry)
    if not 0 <= start <= len(trace.det_covariance):
        raise ValueError(f"entry must lie within the drive's {len(trace.det_covariance)} steps, got {entry!r}")
    over = trace.det_covariance[start:] > threshold
    flagged = first_run(over, patience)
    first_over = int(np.argmax(over)) if over.any() else None
    err = trace.pose_error[start:] >= error_level
    error_step = int(np.argmax(err)) if err.any() else None
    shift = (lambda i: None if i is None else i + start)
    return CrossingLag(entry, shift(flagged), shift(first_over), shift(error_step), float(error_level))


def hessian_in_cells(hessian: np.ndarray, resolution: float) -> np.ndarray:
    """``H`` of Eq 3.36 re-expressed with the position in map cells instead of metres.

    With ``p_cells = p / resolution`` the Jacobian's translational columns
    scale by ``resolution``, so ``H_cells = D H D`` with
    ``D = diag(resolution, resolution, 1)`` and
    ``det H_cells = resolution^4 det H``. This is the matrix ROS's
    hector_mapping publishes as its pose "covariance"; ``det C`` of Eq 4.2
    needs ``sigma^2`` times the inverse of the metric ``H`` instead.
    """
    h = np.asarray(hessian, dtype=float)
    if h.shape != (3, 3):
        raise ValueError(f"hessian must be 3 x 3, got shape {h.shape}")
    if not (np.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a positive number, got {resolution!r}")
    d = np.diag([resolution, resolution, 1.0])
    return d @ h @ d


# ----- figures -------------------------------------------------------------------------

def _route_path(route: str) -> np.ndarray:
    start, waypoints = ROUTES[route]
    return np.vstack([start[:2], waypoints])


def building_figure(training: SegmentMap, unseen: Sequence[SegmentMap], *,
                    unsafe_route: str = "corridor 0 deg", safe_route: str = "rooms and halls"):
    """Fig 4.3: the training building from above, its featureless corridors shaded red and labelled
    by their angle to the grid, a route into a corridor (black) and one that keeps to the rooms and
    feature-rich halls (gold); then each unseen building in a panel of its own."""
    for r in (unsafe_route, safe_route):
        if r not in ROUTES:
            raise ValueError(f"route must be one of {list(ROUTES)}, got {r!r}")
    rows = max(len(unseen), 1)
    fig = plt.figure(figsize=(11.5, 2.9 * rows + 1.4))
    grid = fig.add_gridspec(rows, 2, width_ratios=[1.7, 1.0])
    ax = fig.add_subplot(grid[:, 0])
    side = [fig.add_subplot(grid[k, 1]) for k in range(len(unseen))]
    draw_walls(ax, training, color="0.15", lw=1.0)
    for k, name in enumerate(CORRIDORS):
        poly = corridor_polygon(name)
        ax.add_patch(Polygon(poly, closed=True, color="tab:red", alpha=0.35, lw=0,
                             label="featureless corridor (localisation fails)" if k == 0 else None))
        centre = poly.mean(axis=0)
        ax.annotate(name.replace("corridor ", ""), centre, xytext=(6, 6), textcoords="offset points",
                    fontsize=8, color="darkred")
    unsafe_label = unsafe_route.replace("corridor ", "") + " corridor" if unsafe_route in CORRIDORS else unsafe_route
    ax.plot(*_route_path(unsafe_route).T, color="k", lw=1.6, ls="--", label=f"route through the {unsafe_label}")
    ax.plot(*_route_path(safe_route).T, color="goldenrod", lw=2.0, label=f"route through the {safe_route}")
    for xy, text in (((11.0, -5.2), "south hall (feature-rich)"), ((24.2, 17.7), "east hall")):
        ax.text(*xy, text, fontsize=8, ha="center", va="top" if xy[1] < 0 else "bottom", color="darkgreen")
    ax.set_title(f"(a) {training.name}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=8, frameon=False)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    for k, (a, world) in enumerate(zip(side, unseen)):
        draw_walls(a, world, color="0.15", lw=1.0)
        a.set_title(f"({chr(98 + k)}) {world.name}", fontsize=9)
        a.tick_params(labelsize=7)
    fig.tight_layout()
    return fig


def _log_det(det: np.ndarray) -> np.ndarray:
    det = np.asarray(det, dtype=float)
    return np.where(np.isfinite(det) & (det > 0), det, np.nan)


def calibration_figure(distributions: Mapping[str, np.ndarray], threshold: float):
    """Histograms of ``log10 det C`` per region of :func:`det_distributions`, with ``threshold``."""
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold must be a positive number, got {threshold!r}")
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    finite = [np.log10(v[np.isfinite(v) & (v > 0)]) for v in distributions.values()]
    values = np.concatenate([f for f in finite if len(f)] or [np.array([np.log10(threshold)])])
    bins = np.linspace(min(values.min(), np.log10(threshold)) - 0.1, max(values.max(), np.log10(threshold)) + 0.1, 50)
    for k, (name, logs) in enumerate(zip(distributions, finite)):
        if len(logs):
            ax.hist(logs, bins=bins, density=True, histtype="step", lw=1.8, color=f"C{k}",
                    label=f"{name} ({len(logs)} steps)")
    ax.axvline(np.log10(threshold), color="k", ls="--", lw=1.2, label=f"threshold {threshold:.0e}")
    ax.set_xlabel(r"$\log_{10} \det \mathcal{C}$  (m$^4$ rad$^2$)")
    ax.set_ylabel("density of steps")
    ax.legend(fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def drive_figure(world: SegmentMap, trace: DriveTrace, threshold: float, *, corridor: str | None = None,
                 lag: CrossingLag | None = None, margin: float = 1.5):
    """Fig 4.14: one scripted drive from above, zoomed on it: the true path (blue), the estimated
    path (red), steps over ``threshold`` marked, the corridor shaded, and where the flag came."""
    fig, ax = plt.subplots(figsize=(6.0, 5.6))
    draw_walls(ax, world, color="0.15", lw=1.0)
    if corridor is not None:
        ax.add_patch(Polygon(corridor_polygon(corridor), closed=True, color="tab:red", alpha=0.2, lw=0,
                             label=f"{corridor}"))
    true, est = trace.true_pose, trace.estimated_pose
    ax.plot(true[:, 0], true[:, 1], color="tab:blue", lw=1.8, label="true path")
    ax.plot(est[:, 0], est[:, 1], color="tab:red", lw=1.2, label="SLAM estimate")
    over = trace.det_covariance > threshold
    ax.scatter(true[over, 0], true[over, 1], s=6, color="tab:orange", zorder=3,
               label=r"step with $\det\mathcal{C}$ over threshold")
    ax.plot(*true[0, :2], "o", color="tab:green", ms=7, label="start")
    if lag is not None and lag.flagged is not None:
        ax.plot(*true[lag.flagged, :2], "X", color="k", ms=9, label="flagged lost")
    pts = np.vstack([true[:, :2], est[:, :2]])
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    fig.tight_layout()
    return fig


def det_and_error_figure(trace: DriveTrace, threshold: float, *, lag: CrossingLag | None = None):
    """Fig 4.15: ``det C`` over the steps of a drive on a log scale against ``threshold``
    (refused matches at the top), and the pose error over the same steps."""
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold must be a positive number, got {threshold!r}")
    t = np.arange(1, len(trace.det_covariance) + 1)
    det = _log_det(trace.det_covariance)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True)
    ax1.semilogy(t, det, color="tab:purple", lw=1.0, label=r"$\det \mathcal{C}$")
    refused = ~np.isfinite(trace.det_covariance)
    if refused.any():
        top = np.nanmax(det) * 3 if np.isfinite(np.nanmax(det)) else threshold * 10
        ax1.plot(t[refused], np.full(refused.sum(), top), "v", color="k", ms=4, label="match refused")
    ax1.axhline(threshold, color="k", ls="--", lw=1.0, label="threshold")
    ax2.plot(t, trace.pose_error * 100, color="tab:blue", lw=1.4, label="position error")
    for ax in (ax1, ax2):
        if lag is not None and lag.entry is not None:
            ax.axvline(lag.entry + 1, color="tab:red", lw=1.0, ls=":", label="reaches the corridor")
        if lag is not None and lag.flagged is not None:
            ax.axvline(lag.flagged + 1, color="k", lw=1.0, ls="-.", label="flagged lost")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, frameon=False, loc="upper left")
    if lag is not None:
        ax2.axhline(lag.error_level * 100, color="0.5", lw=0.8, ls="--")
    ax1.set_ylabel(r"$\det \mathcal{C}$ (m$^4$ rad$^2$)")
    ax2.set_ylabel("pose error (cm)")
    ax2.set_xlabel("time step")
    fig.tight_layout()
    return fig
