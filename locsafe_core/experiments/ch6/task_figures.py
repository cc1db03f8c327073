"""Producers of the Chapter 6a figures (Sections 6.1-6.2.2, 6.3.1-6.3.2), drawn from the library's objects.

- :func:`geometry_figure`: Fig 6.3, one state of the task seen from above and from the side;
- :func:`angles_figure`: Fig 6.5, the angles ``gamma`` and ``psi`` against the FOV and the
  visibility terms of Eq 6.11-6.12 as :func:`~locsafe_core.envs.tracking.judge` computes them;
- :func:`occlusion_figure`: Fig 6.6, the occlusion test of Eq 6.15 on constructed cases
  (:func:`occlusion_cases`), each labelled with
  :func:`~locsafe_core.sim.sphere_world.occluders`'s verdict;
- :func:`camera_view_figure`: Fig 6.7, the colour view and the depth image of one state;
- :func:`layout_figure`: Fig 6.9, the top view of one episode's layout;
- :func:`training_reward_figure`: Fig 6.10, the teacher's learning curve with Table 6.1's stages;
- :func:`fly_episode` runs a policy through one :class:`~locsafe_core.envs.tracking.TrackingEnv`
  episode and records it; :func:`tracking_figure` (Figs 6.1 and 6.11) and
  :func:`angles_trace_figure` (Fig 6.12) draw the record.

Each figure function returns a matplotlib figure; the notebooks save it under its registry id.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Wedge

from ...envs.tracking import OUTCOMES, TrackingConfig, TrackingEnv, judge
from ...sim.depth_camera import camera_rotation
from ...sim.quadrotor import ATTITUDE, FLIGHTMARE_QUADROTOR, POSITION, hover_state
from ...sim.sphere_world import SphereWorld, occluders
from ...sim.target import TARGET_ALTITUDE
from .teacher import Stage, pick_stages

#: Registry ids of the figures made here.
INTRO_ID, GEOMETRY_ID, ANGLES_ID, OCCLUSION_ID, VIEW_ID = "fig6.1", "fig6.3", "fig6.5", "fig6.6", "fig6.7"
LAYOUT_ID, TRAINING_ID, TRACKING_ID, ANGLES_TRACE_ID = "fig6.9", "fig6.10", "fig6.11", "fig6.12"

SPHERE_FACE, SPHERE_EDGE = "#f0aaa5", "tab:red"
TRACKER_COLOUR, TARGET_COLOUR = "tab:blue", "black"
#: Per-step arrays of a :func:`fly_episode` record, all of one length.
TRACE_KEYS = ("time", "tracker_position", "tracker_velocity", "tracker_euler", "camera_yaw", "target_position",
              "target_velocity", "gamma", "psi", "distance", "occluded", "reward", "reward_terms")


def _camera_yaw(state: np.ndarray, config: TrackingConfig) -> float:
    """Heading (rad) of the camera's optical axis projected on the ground plane."""
    forward = camera_rotation(state[ATTITUDE], config.camera)[:, 2]
    return math.atan2(forward[1], forward[0])


def _spheres(ax: plt.Axes, world: SphereWorld, *, label: bool = True, index: np.ndarray | None = None) -> None:
    keep = np.arange(world.count) if index is None else index
    for j, i in enumerate(keep):
        c, r = world.centres[i], float(world.radii[i])
        ax.add_patch(Circle(c[:2], r, facecolor=SPHERE_FACE, edgecolor=SPHERE_EDGE, lw=1.2,
                            label="sphere (obstacle)" if label and j == 0 else None))


def _fov_wedge(ax: plt.Axes, p: np.ndarray, yaw: float, half: float, reach: float, **kw: Any) -> None:
    ax.add_patch(Wedge(p[:2], reach, math.degrees(yaw - half), math.degrees(yaw + half), **kw))


# -- Fig 6.3 --------------------------------------------------------------------------------------

def geometry_figure(env: TrackingEnv, *, view_radius: float | None = None) -> plt.Figure:
    """Fig 6.3: the geometry of ``env``'s current state (Eq 6.1), read from the env.

    (a) Top view: the tracker with its camera frame (``z`` the optical axis, ``x`` to the right,
    both projected on the ground plane) and its horizontal FOV wedge ``alpha`` out to the camera's
    range, the target, the line of sight, the distance band ``[d_l, d_u]`` of Eq 6.13 as two rings
    round the target, and the spheres within ``view_radius`` (default: the camera's range) of the
    tracker. (b) Side view in the vertical plane of the optical axis: the vertical FOV ``beta``,
    the ground and the spheres cut by that plane."""
    c = env.config
    cam = c.camera
    state, target = env.tracker_state, env.target_state
    p, pt = state[POSITION], np.array([target[0], target[1], TARGET_ALTITUDE])
    rot = camera_rotation(state[ATTITUDE], cam)
    yaw = _camera_yaw(state, c)
    reach = cam.max_range if view_radius is None else float(view_radius)
    world = env.world
    gap = np.linalg.norm(world.centres[:, :2] - p[:2], axis=1) - world.radii
    near = np.flatnonzero(gap < reach)
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5.4), layout="constrained",
                                    gridspec_kw=dict(width_ratios=[1.15, 1]))
    _spheres(top, world, index=near)
    _fov_wedge(top, p, yaw, 0.5 * cam.alpha, reach, facecolor="tab:blue", alpha=0.08, edgecolor="tab:blue",
               lw=0.8, label=f"horizontal FOV α = {cam.horizontal_fov:g}°")
    for d, style in ((c.d_lower, "--"), (c.d_upper, "-")):
        top.add_patch(Circle(pt[:2], d, fill=False, ls=style, color="tab:green", lw=1.3))
    top.plot([], [], color="tab:green", ls="--", label=f"d_l = {c.d_lower:g} m")
    top.plot([], [], color="tab:green", ls="-", label=f"d_u = {c.d_upper:g} m")
    top.plot(*zip(p[:2], pt[:2]), color="0.3", ls=":", lw=1.2, label="line of sight")
    axis_len = 0.6 * c.spawn_distance
    for column, name, colour in ((2, "z_C", "tab:blue"), (0, "x_C", "tab:purple")):
        v = rot[:2, column]
        v = v / max(float(np.linalg.norm(v)), 1e-9) * axis_len
        top.annotate("", xy=p[:2] + v, xytext=p[:2], arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.6))
        top.annotate(name, xy=p[:2] + v, xytext=(-4, -14) if column == 0 else (-22, 6), textcoords="offset points",
                     color=colour, fontsize=10)
    top.plot(*p[:2], marker="o", color=TRACKER_COLOUR, ms=8, ls="", label="tracker")
    top.plot(*pt[:2], marker="s", color=TARGET_COLOUR, ms=7, ls="", label="target")
    top.set(xlim=(p[0] - reach, p[0] + reach), ylim=(p[1] - reach, p[1] + reach), aspect="equal",
            xlabel="x (m, world)", ylabel="y (m, world)", title="(a) top view")
    top.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3)
    top.grid(alpha=0.3)

    # side view: horizontal coordinate s along the optical axis' ground projection, z up
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    lateral = np.array([-heading[1], heading[0]])
    rel = world.centres[:, :2] - p[:2]
    s_c, l_c = rel @ heading, rel @ lateral
    in_view = (s_c + world.radii > 0) & (np.abs(l_c) <= np.maximum(s_c, 0.0) * math.tan(0.5 * cam.alpha)
                                          + world.radii)
    shown = {"cut": False, "projected": False}
    for i in near:
        if abs(l_c[i]) < world.radii[i]:
            r_cut = math.sqrt(world.radii[i] ** 2 - l_c[i] ** 2)
            side.add_patch(Circle((s_c[i], world.centres[i, 2]), r_cut, facecolor=SPHERE_FACE,
                                  edgecolor=SPHERE_EDGE, lw=1.2,
                                  label=None if shown["cut"] else "sphere cut by this plane"))
            shown["cut"] = True
        elif in_view[i]:
            side.add_patch(Circle((s_c[i], world.centres[i, 2]), float(world.radii[i]), fill=False,
                                  edgecolor=SPHERE_EDGE, ls="--", lw=1.0,
                                  label=None if shown["projected"] else "sphere in the horizontal FOV, off this plane"))
            shown["projected"] = True
    forward = rot[:, 2]
    pitch = math.atan2(forward[2], math.hypot(forward[0], forward[1]))
    half_v = 0.5 * cam.beta
    side.add_patch(Wedge((0.0, p[2]), reach, math.degrees(pitch - half_v), math.degrees(pitch + half_v),
                         facecolor="tab:blue", alpha=0.08, edgecolor="tab:blue", lw=0.8))
    ground = world.ground_z
    side.axhspan(ground - 1.0, ground, color="#c9b99a")
    side.axhline(ground, color="#8a7650", lw=1.2)
    side.text(reach * 0.95, ground + 0.15, f"ground z = {ground:g} m", ha="right", va="bottom", fontsize=8)
    s_t = float((pt[:2] - p[:2]) @ heading)
    side.plot([0.0, s_t], [p[2], pt[2]], color="0.3", ls=":", lw=1.2)
    side.plot(0.0, p[2], marker="o", color=TRACKER_COLOUR, ms=8)
    side.plot(s_t, pt[2], marker="s", color=TARGET_COLOUR, ms=7)
    lo, hi = c.altitude_bounds
    for z in (lo, hi):
        side.axhline(z, color="0.5", ls="-.", lw=0.8)
    side.text(-0.3 * reach, hi + 0.1, "altitude bounds", fontsize=8, color="0.4", va="bottom")
    side.set(xlim=(-0.35 * reach, reach), ylim=(ground - 0.6, hi + 1.0), aspect="equal",
             xlabel="along the optical axis (m)", ylabel="z (m)",
             title=f"(b) side view, vertical FOV β = {math.degrees(cam.beta):.1f}°")
    side.grid(alpha=0.3)
    if any(shown.values()):
        side.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    fig.suptitle("Fig 6.3: task geometry of one state (spheres within the camera range shown)", fontsize=11)
    return fig


# -- Fig 6.5 --------------------------------------------------------------------------------------

def visibility_terms(config: TrackingConfig, gamma: np.ndarray | None = None,
                     psi: np.ndarray | None = None, distance: float | None = None) -> dict[str, np.ndarray]:
    """Eq 6.11-6.12 as :func:`~locsafe_core.envs.tracking.judge` computes them on constructed states.

    A level tracker hovering at the origin, facing ``+x``, sees the target (at its altitude)
    ``distance`` m away (default: the spawn distance). For the horizontal sweep the target lies at
    the bearing ``-gamma`` in the ground plane (the camera ``x`` axis points to the body's right);
    for the vertical sweep it lies straight ahead and the tracker is raised or lowered so that the
    target appears at ``psi`` below the image centre. Returns the angles ``judge`` measured and its
    terms: ``gamma``, ``horizontal`` (for the first sweep), ``psi``, ``vertical`` (for the second)."""
    c = config
    d = c.spawn_distance if distance is None else float(distance)
    half_a, half_b = 0.5 * c.camera.alpha, 0.5 * c.camera.beta
    gamma = np.linspace(-min(half_a + 0.6, 1.5), min(half_a + 0.6, 1.5), 241) if gamma is None else np.asarray(gamma)
    psi = np.linspace(-min(half_b + 0.5, 1.4), min(half_b + 0.5, 1.4), 241) if psi is None else np.asarray(psi)

    def run(tracker: np.ndarray, target_xy: np.ndarray):
        n = len(tracker)
        state = hover_state(FLIGHTMARE_QUADROTOR, n=n)
        state[:, POSITION] = tracker
        target = np.concatenate([target_xy, np.zeros((n, 2))], axis=1)
        goal = target_xy + 100.0
        return judge(state, target, goal, np.zeros((n, 0, 3)), np.zeros((n, 0)), np.zeros(n, bool), c)

    h = run(np.zeros((len(gamma), 3)), d * np.stack([np.cos(-gamma), np.sin(-gamma)], axis=1))
    v = run(np.stack([np.zeros_like(psi), np.zeros_like(psi), d * np.tan(psi)], axis=1),
            np.stack([np.full_like(psi, d), np.zeros_like(psi)], axis=1))
    return {"gamma": h.gamma, "horizontal": h.horizontal, "psi": v.psi, "vertical": v.vertical}


def _angle_sketch(ax: plt.Axes, half: float, angle: float, symbol: str, fov: str, lateral: str) -> None:
    """One plane of Fig 6.5: camera at the origin, optical axis ``z`` up the page, FOV edges at
    ``±half`` and a target at ``angle`` from the axis."""
    reach = 1.0
    for s in (-1, 1):
        ax.plot([0, reach * math.sin(s * half) / math.cos(half) * 0.8], [0, 0.8 * reach], color="tab:blue", lw=1)
    ax.add_patch(Wedge((0, 0), 0.25, 90 - math.degrees(half), 90 + math.degrees(half), facecolor="tab:blue",
                       alpha=0.12))
    ax.annotate("", xy=(0, 1.0), xytext=(0, 0), arrowprops=dict(arrowstyle="-|>", color="0.2"))
    ax.text(0.02, 1.0, "z (optical axis)", fontsize=9, va="bottom")
    ax.annotate("", xy=(0.6, 0), xytext=(0, 0), arrowprops=dict(arrowstyle="-|>", color="0.2"))
    ax.text(0.62, 0, lateral, fontsize=9, va="center")
    t = 0.75 * np.array([math.sin(angle), math.cos(angle)])
    ax.plot([0, t[0]], [0, t[1]], color="0.3", ls=":")
    ax.plot(*t, marker="s", color=TARGET_COLOUR, ms=7)
    ax.text(t[0] + 0.04, t[1], "target", fontsize=9, va="center")
    arc = np.linspace(0, angle, 30)
    ax.plot(0.4 * np.sin(arc), 0.4 * np.cos(arc), color="tab:orange", lw=1.5)
    ax.text(0.45 * math.sin(angle / 2), 0.45 * math.cos(angle / 2), f"{symbol} = {math.degrees(angle):.0f}°",
            color="tab:orange", fontsize=10, ha="left")
    ax.text(-0.02, 0.3, f"{fov}/2", color="tab:blue", fontsize=9, ha="right")
    ax.plot(0, 0, marker="o", color=TRACKER_COLOUR, ms=8)
    ax.set(xlim=(-0.95, 1.05), ylim=(-0.1, 1.15), aspect="equal")
    ax.axis("off")


def angles_figure(config: TrackingConfig) -> plt.Figure:
    """Fig 6.5: the target's horizontal angle ``gamma`` (camera ``x``-``z`` plane) and vertical angle
    ``psi`` (``y``-``z`` plane) against the FOV ``alpha`` and ``beta`` (top), and the visibility terms
    of Eq 6.11 and 6.12 as functions of them (bottom), computed by the library's ``judge`` on
    constructed states (:func:`visibility_terms`)."""
    cam = config.camera
    half_a, half_b = 0.5 * cam.alpha, 0.5 * cam.beta
    terms = visibility_terms(config)
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), layout="constrained",
                             gridspec_kw=dict(height_ratios=[1, 1]))
    _angle_sketch(axes[0, 0], half_a, 0.55 * half_a, "γ", "α", "x (right)")
    axes[0, 0].set_title(f"(a) camera x-z plane (from above), α = {cam.horizontal_fov:g}°")
    _angle_sketch(axes[0, 1], half_b, 0.55 * half_b, "ψ", "β", "y (down)")
    axes[0, 1].set_title(f"(b) camera y-z plane (from the side), β = {math.degrees(cam.beta):.1f}°")
    for ax, x, y, half, symbol, eq in ((axes[1, 0], terms["gamma"], terms["horizontal"], half_a, "γ", "6.11"),
                                       (axes[1, 1], terms["psi"], terms["vertical"], half_b, "ψ", "6.12")):
        ax.plot(np.degrees(x), y, color="tab:orange", lw=2, label=f"R_{'horizontal' if eq == '6.11' else 'vertical'}"
                f" (Eq {eq}, from judge)")
        for s in (-1, 1):
            ax.axvline(math.degrees(s * half), color="tab:blue", ls="--", lw=1)
        ax.axvspan(-math.degrees(half), math.degrees(half), color="tab:blue", alpha=0.07,
                   label=f"inside the FOV, |{symbol}| ≤ {math.degrees(half):.1f}°")
        ax.set(xlabel=f"{symbol} (deg)", ylabel="reward per step")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower center")
    axes[1, 0].set_title(f"(c) horizontal term, scale {config.visibility_scale:g}, weight w = "
                         f"{config.visibility_weight:g}")
    axes[1, 1].set_title("(d) vertical term: zero until the target leaves the image")
    fig.suptitle("Fig 6.5: the target's angles in the camera frame and the visibility reward", fontsize=11)
    return fig


# -- Fig 6.6 --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class OcclusionCase:
    """One constructed occlusion situation: camera ``O``, target ``p_t`` and one sphere (m)."""

    name: str
    camera: tuple[float, float, float]
    target: tuple[float, float, float]
    centre: tuple[float, float, float]
    radius: float


def occlusion_cases(config: TrackingConfig | None = None) -> list[OcclusionCase]:
    """Fig 6.6's four cases for the inflation margin of ``config``: a sphere across the line of sight,
    one well off it, one whose true radius clears the line but whose inflated radius does not, and
    one on the line's extension behind the camera (its inflated radius clear of the camera). The
    positions scale with the margin so each case stays what it is named."""
    m = (config or TrackingConfig()).occlusion_margin
    r = 0.6
    o, t = (0.0, 0.0, 0.0), (6.0, 0.0, 0.0)
    return [
        OcclusionCase("between camera and target", o, t, (3.0, 0.25 * r, 0.0), r),
        OcclusionCase("off the line of sight", o, t, (3.0, 2.0 * (r + m) + 0.5, 0.0), r),
        OcclusionCase("grazing the inflated radius", o, t, (3.5, r + 0.5 * m, 0.0), r),
        OcclusionCase("behind the camera", o, t, (-(r + m) - 0.6, 0.1, 0.0), r),
    ]


def occlusion_verdicts(cases: Sequence[OcclusionCase], margin: float) -> list[bool]:
    """:func:`~locsafe_core.sim.sphere_world.occluders`'s verdict for each case (Eq 6.15)."""
    cam = np.array([c.camera for c in cases], dtype=float)
    tgt = np.array([c.target for c in cases], dtype=float)
    centres = np.array([[c.centre] for c in cases], dtype=float)
    radii = np.array([[c.radius] for c in cases], dtype=float)
    return [bool(v) for v in occluders(cam, tgt, centres, radii, margin)[:, 0]]


def occlusion_figure(config: TrackingConfig | None = None) -> plt.Figure:
    """Fig 6.6: the occlusion test of Eq 6.15 on :func:`occlusion_cases`, one panel each: the line
    of sight ``O p_t``, the sphere (true radius, solid) and its inflated radius ``r + margin``
    (dashed), the point ``p_occ`` of the line closest to the centre, and, as the panel's title,
    the verdict of :func:`~locsafe_core.sim.sphere_world.occluders`."""
    c = config or TrackingConfig()
    m = c.occlusion_margin
    cases = occlusion_cases(c)
    verdicts = occlusion_verdicts(cases, m)
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.4), layout="constrained")
    for ax, case, occ in zip(axes.ravel(), cases, verdicts):
        o, t, ctr = (np.array(v) for v in (case.camera, case.target, case.centre))
        sight = t - o
        along = float((ctr - o) @ sight / (sight @ sight))
        foot = o + along * sight
        colour = "tab:red" if occ else "tab:green"
        ax.plot(*zip(o[:2], t[:2]), color="0.2", lw=1.5, label="line of sight O p_t")
        if along < 0 or along > 1:
            end = o if along < 0 else t
            ax.plot(*zip(end[:2], foot[:2]), color="0.5", ls=":", lw=1, label="line extended")
        ax.add_patch(Circle(ctr[:2], case.radius, facecolor=SPHERE_FACE, edgecolor=SPHERE_EDGE, lw=1.3,
                            label=f"sphere, r = {case.radius:g} m"))
        ax.add_patch(Circle(ctr[:2], case.radius + m, fill=False, ls="--", edgecolor=SPHERE_EDGE, lw=1.1,
                            label=f"inflated, r + {m:g} m"))
        ax.plot(*zip(foot[:2], ctr[:2]), color=colour, lw=1.2)
        ax.plot(*foot[:2], marker="x", color=colour, ms=8, label="p_occ (closest point)")
        ax.plot(*o[:2], marker="o", color=TRACKER_COLOUR, ms=8, ls="")
        ax.text(o[0], o[1] - 0.45, "O (camera)", ha="center", va="top", fontsize=9)
        ax.plot(*t[:2], marker="s", color=TARGET_COLOUR, ms=7, ls="")
        ax.text(t[0], t[1] - 0.45, "p_t", ha="center", va="top", fontsize=9)
        d = float(np.linalg.norm(ctr - foot))
        sign = "≥ 0" if along >= 0 else "< 0"
        ax.text(0.01, 0.03, f"d = {d:.2f} m, r + margin = {case.radius + m:.2f} m, Op_t·Op_occ {sign}",
                transform=ax.transAxes, fontsize=8.5, color="0.25")
        ax.set_title(f"{case.name}: {'occludes' if occ else 'does not occlude'}", color=colour, fontsize=10.5)
        ax.set(xlim=(-3.2, 7.0), ylim=(-1.6, 3.9), aspect="equal", xlabel="x (m)", ylabel="y (m)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7.5, loc="upper left", ncol=2)
    fig.suptitle(f"Fig 6.6: the occlusion test of Eq 6.15 (verdicts from sphere_world.occluders, margin {m:g} m)",
                 fontsize=11)
    return fig


# -- Fig 6.7 --------------------------------------------------------------------------------------

def camera_view_figure(env: TrackingEnv, width: int = 320, height: int = 240) -> plt.Figure:
    """Fig 6.7: (a) the colour view and (b) the depth image (m) of ``env``'s current state, both
    from :meth:`~locsafe_core.envs.tracking.TrackingEnv.camera_view` at ``width`` x ``height``; the
    student trains on the same depth at its own, smaller size."""
    rgb, depth = env.camera_view(width, height)
    c = env.config
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    a.imshow(rgb)
    a.set_title("(a) colour view (spheres red, target blue)")
    im = b.imshow(depth, cmap="viridis", vmin=0.0, vmax=c.max_range)
    b.set_title(f"(b) depth image, clipped at {c.max_range:g} m")
    fig.colorbar(im, ax=b, label="depth along the optical axis (m)", shrink=0.9)
    for ax in (a, b):
        ax.set(xticks=[], yticks=[])
    w, h = c.depth_size
    fig.suptitle(f"Fig 6.7: one observation at {width}×{height} px (the student's is {w}×{h})", fontsize=11)
    return fig


# -- Fig 6.9 --------------------------------------------------------------------------------------

def layout_figure(world: SphereWorld, target_start: Sequence[float], goal: Sequence[float],
                  tracker_spawn: Sequence[float], config: TrackingConfig) -> plt.Figure:
    """Fig 6.9: one episode's layout from above: the spheres (red), the target's goal (green circle
    of ``goal_radius``), and the target's and the tracker's start points (diamonds), over the
    world's extent."""
    fig, ax = plt.subplots(figsize=(6.4, 6.2), layout="constrained")
    _spheres(ax, world)
    ax.add_patch(Circle(np.asarray(goal)[:2], config.goal_radius, fill=False, edgecolor="tab:green", lw=2,
                        label=f"target's goal (radius {config.goal_radius:g} m)"))
    ax.plot(*np.asarray(target_start)[:2], marker="d", color=TARGET_COLOUR, ms=9, ls="", label="target start")
    ax.plot(*np.asarray(tracker_spawn)[:2], marker="d", color=TRACKER_COLOUR, ms=9, ls="", mfc="white",
            mew=2, label="tracker spawn")
    x0, x1, y0, y1 = config.world_extent
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x (m)", ylabel="y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", framealpha=0.9)
    ax.set_title(f"Fig 6.9: one episode's layout, {world.count} spheres", fontsize=11)
    return fig


# -- Fig 6.10 -------------------------------------------------------------------------------------

def _rows(curve: dict[str, Any], key: str) -> tuple[np.ndarray, np.ndarray]:
    steps = np.asarray(curve.get("steps", []), dtype=float)
    values = np.asarray(curve.get(key, []), dtype=float)
    if steps.shape != values.shape:
        raise ValueError(f"a curve needs one {key} per steps row, got {steps.shape} and {values.shape}")
    keep = np.isfinite(steps) & np.isfinite(values)
    return steps[keep], values[keep]


def training_reward_figure(curves: Sequence[dict[str, Any]], max_steps: int,
                           stages: Sequence[Stage] | None = None) -> plt.Figure:
    """Fig 6.10: the teacher's mean episode reward (top) and length (bottom) per PPO rollout against
    training steps, one curve dict (``metrics["curve"]`` of
    :class:`~locsafe_core.experiments.sb3_ppo.Curve`) per seed: each seed light, their mean bold
    (seeds interpolated on the steps they all reached). Rollouts in which no episode finished (NaN)
    are left out. Table 6.1's stages (default: :func:`~locsafe_core.experiments.ch6.teacher.pick_stages`
    of the first seed, ``max_steps`` the episode's step limit) are marked on both panels."""
    if not curves:
        raise ValueError("training_reward_figure needs at least one curve")
    fig, axes = plt.subplots(2, 1, figsize=(8.5, 6.4), sharex=True, layout="constrained")
    for ax, key, label in ((axes[0], "mean_reward", "mean episode reward"),
                           (axes[1], "mean_length", "mean episode length (steps)")):
        runs = [r for r in (_rows(c, key) for c in curves) if len(r[0])]
        for s, v in runs:
            ax.plot(s, v, color="tab:blue", lw=0.8, alpha=0.35 if len(runs) > 1 else 0.0)
        if runs:
            lo, hi = max(s[0] for s, _ in runs), min(s[-1] for s, _ in runs)
            grid = np.unique(np.concatenate([s[(s >= lo) & (s <= hi)] for s, _ in runs]))
            mean = np.mean([np.interp(grid, s, v) for s, v in runs], axis=0)
            ax.plot(grid, mean, color="tab:blue", lw=2, marker="." if len(grid) < 40 else None,
                    label=f"mean of {len(runs)} seed{'s' if len(runs) > 1 else ''}")
        else:
            ax.text(0.5, 0.5, "no episode finished yet", transform=ax.transAxes, ha="center", color="0.4")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].axhline(max_steps, color="0.5", ls="--", lw=1, label=f"time limit ({max_steps} steps)")
    if stages is None:
        try:
            stages = pick_stages(curves[0], max_steps)
        except ValueError:
            stages = []
    for k, st in enumerate(stages, 1):
        for ax, y in ((axes[0], st.mean_reward), (axes[1], st.mean_length)):
            ax.plot(st.steps, y, marker="D", color="tab:red", ms=8, ls="", mfc="none", mew=1.8,
                    label="Table 6.1 stages" if k == 1 else None)
            ax.annotate(f"stage {k}", (st.steps, y), textcoords="offset points", xytext=(6, 6), fontsize=8,
                        color="tab:red")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="best")
    axes[1].set_xlabel("training steps (policy steps at 50 Hz, all envs)")
    axes[1].ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
    axes[0].set_title("Fig 6.10: the state-based teacher's training curve", fontsize=11)
    return fig


# -- Figs 6.1, 6.11, 6.12 -------------------------------------------------------------------------

def _act(policy: Any) -> Callable[[np.ndarray], np.ndarray]:
    if hasattr(policy, "predict"):
        return lambda obs: policy.predict(obs, deterministic=True)[0]
    if callable(policy):
        return policy
    raise ValueError(f"policy must have predict(obs, deterministic=True) or be callable, got {type(policy).__name__}")


def fly_episode(policy: Any, config: TrackingConfig, seed: int, *, max_steps: int | None = None) -> dict[str, Any]:
    """One :class:`~locsafe_core.envs.tracking.TrackingEnv` episode (reset with ``seed``) flown by
    ``policy``: an SB3 policy or model (its deterministic ``predict``) or a callable from the
    observation to the action. Stops at the episode's end or after ``max_steps`` policy steps.

    The record holds per step (after each action, all of one length, :data:`TRACE_KEYS`): ``time``
    (s), the tracker's ``tracker_position``, ``tracker_velocity`` and ZYX ``tracker_euler``
    (rad), the optical axis' heading ``camera_yaw`` (rad), the target's ``target_position`` and
    ``target_velocity``, ``gamma`` and ``psi`` (rad, Fig 6.5), ``distance`` (m), ``occluded``,
    ``reward`` and ``reward_terms`` (one array per term of Eq 6.9); and once: the ``world``, the
    ``goal``, ``target_start``, ``tracker_spawn``, the ``config``, the ``seed`` and the ``outcome``
    (one of :data:`~locsafe_core.envs.tracking.OUTCOMES`, or ``None`` when ``max_steps`` cut the
    episode short)."""
    act = _act(policy)
    env = TrackingEnv(config)
    obs, info = env.reset(seed=int(seed))
    spawn = env.tracker_state[POSITION].copy()
    start = env.target_state[:2].copy()
    limit = config.max_steps if max_steps is None else int(max_steps)
    if limit < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps!r}")
    rows: dict[str, list[Any]] = {k: [] for k in TRACE_KEYS}
    outcome = None
    for _ in range(limit):
        obs, reward, terminated, truncated, info = env.step(np.asarray(act(obs), dtype=float))
        rows["time"].append(info["time"])
        for k in ("tracker_position", "tracker_velocity", "tracker_euler", "target_position", "target_velocity",
                  "gamma", "psi", "distance", "occluded"):
            rows[k].append(info[k])
        rows["camera_yaw"].append(_camera_yaw(env.tracker_state, config))
        rows["reward"].append(reward)
        rows["reward_terms"].append(info["reward_terms"])
        if terminated or truncated:
            outcome = info["outcome"]
            break
    record: dict[str, Any] = {k: np.asarray(v) for k, v in rows.items() if k != "reward_terms"}
    names = list(rows["reward_terms"][0]) if rows["reward_terms"] else []
    record["reward_terms"] = {n: np.array([t[n] for t in rows["reward_terms"]]) for n in names}
    if outcome is not None and outcome not in OUTCOMES:
        raise RuntimeError(f"the env returned an unknown outcome {outcome!r}")
    record.update(world=env.world, goal=info["goal"], target_start=start, tracker_spawn=spawn, config=config,
                  seed=int(seed), outcome=outcome)
    return record


def _outcome_text(record: dict[str, Any]) -> str:
    n = len(record["time"])
    return f"{record['outcome'] or 'cut short'} after {n} steps ({record['time'][-1]:.2f} s)" if n else "no step"


def tracking_figure(record: dict[str, Any], *, instants: int = 5, title: str = "a tracking run") -> plt.Figure:
    """Figs 6.1 and 6.11: a :func:`fly_episode` record from above: the spheres, the target's path
    (black) and the tracker's (blue), both starts (diamonds), the target's goal, and at
    ``instants`` evenly spread moments the tracker's horizontal FOV wedge (out to ``d_u``) and the
    line of sight to where the target was then. The view is the paths' bounding box plus a margin."""
    c: TrackingConfig = record["config"]
    p, pt, yaw = record["tracker_position"], record["target_position"], record["camera_yaw"]
    fig, ax = plt.subplots(figsize=(7.2, 6.6), layout="constrained")
    _spheres(ax, record["world"])
    ax.add_patch(Circle(record["goal"], c.goal_radius, fill=False, edgecolor="tab:green", lw=2, label="target's goal"))
    if len(p):
        picks = np.unique(np.linspace(0, len(p) - 1, instants).round().astype(int))
        labelled: list[np.ndarray] = []
        for j, i in enumerate(picks):
            _fov_wedge(ax, p[i], float(yaw[i]), 0.5 * c.camera.alpha, c.d_upper, facecolor="tab:blue", alpha=0.1,
                       edgecolor="tab:blue", lw=0.6, label="tracker FOV (to d_u)" if j == 0 else None)
            ax.plot(*zip(p[i, :2], pt[i, :2]), color="0.4", ls=":", lw=1)
            ax.plot(*p[i, :2], marker=".", color=TRACKER_COLOUR, ms=6)
            if all(np.linalg.norm(p[i, :2] - q) > 0.5 * c.d_upper for q in labelled):
                ax.text(*p[i, :2], f" {record['time'][i]:.1f} s", fontsize=7.5, color=TRACKER_COLOUR, va="top")
                labelled.append(p[i, :2])
        ax.plot(pt[:, 0], pt[:, 1], color=TARGET_COLOUR, lw=1.6, label="target path")
        ax.plot(p[:, 0], p[:, 1], color=TRACKER_COLOUR, lw=1.6, label="tracker path")
        ax.plot(*p[-1, :2], marker="o", color=TRACKER_COLOUR, ms=6, ls="")
        ax.plot(*pt[-1, :2], marker="s", color=TARGET_COLOUR, ms=6, ls="")
    ax.plot(*record["target_start"], marker="d", color=TARGET_COLOUR, ms=9, ls="", label="target start")
    ax.plot(*record["tracker_spawn"][:2], marker="d", color=TRACKER_COLOUR, ms=9, ls="", mfc="white", mew=2,
            label="tracker spawn")
    pts = np.concatenate([p[:, :2], pt[:, :2], [record["goal"], record["target_start"],
                                                record["tracker_spawn"][:2]]]) if len(p) else \
        np.array([record["goal"], record["target_start"], record["tracker_spawn"][:2]])
    lo, hi = pts.min(axis=0) - c.d_upper, pts.max(axis=0) + c.d_upper
    half = 0.5 * float(max(hi - lo))
    mid = 0.5 * (lo + hi)
    ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half), aspect="equal",
           xlabel="x (m)", ylabel="y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    ax.set_title(f"{title}: {_outcome_text(record)}", fontsize=10.5)
    return fig


def angles_trace_figure(record: dict[str, Any], *, title: str = "a tracking run") -> plt.Figure:
    """Fig 6.12: over a :func:`fly_episode` record, (a) the target's angles ``gamma`` and ``psi``
    (deg) against the FOV limits ``±alpha/2`` and ``±beta/2``, (b) the tracker's and the target's
    ground speeds (m/s) and (c) the tracker-target distance against the band ``[d_l, d_u]``."""
    c: TrackingConfig = record["config"]
    t = record["time"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.6), sharex=True, layout="constrained")
    a, b, d = axes
    a.plot(t, np.degrees(record["gamma"]), color="tab:orange", lw=1.5, label="γ (horizontal)")
    a.plot(t, np.degrees(record["psi"]), color="tab:purple", lw=1.5, label="ψ (vertical)")
    for half, colour, name in ((0.5 * c.camera.alpha, "tab:orange", "α/2"), (0.5 * c.camera.beta, "tab:purple", "β/2")):
        for s in (-1, 1):
            a.axhline(s * math.degrees(half), color=colour, ls="--", lw=0.9,
                      label=f"±{name} = {math.degrees(half):.1f}°" if s > 0 else None)
    a.set_ylabel("angle (deg)")
    v_tr = np.linalg.norm(record["tracker_velocity"][:, :2], axis=1) if len(t) else np.zeros(0)
    v_tg = np.linalg.norm(record["target_velocity"], axis=1) if len(t) else np.zeros(0)
    b.plot(t, v_tr, color=TRACKER_COLOUR, lw=1.5, label="tracker (horizontal)")
    b.plot(t, v_tg, color=TARGET_COLOUR, lw=1.5, label="target")
    b.set_ylabel("speed (m/s)")
    d.plot(t, record["distance"], color="tab:green", lw=1.5, label="tracker-target distance")
    d.axhline(c.d_lower, color="tab:green", ls="--", lw=0.9, label=f"d_l = {c.d_lower:g} m")
    d.axhline(c.d_upper, color="tab:green", ls="-", lw=0.9, label=f"d_u = {c.d_upper:g} m")
    d.set(ylabel="distance (m)", xlabel="time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    a.set_title(f"{title}: {_outcome_text(record)}", fontsize=10.5)
    return fig
