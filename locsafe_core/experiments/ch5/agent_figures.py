"""Producers of the Chapter 5c figures (Sections 5.3.1-5.3.2 and 5.4.2-5.4.4), drawn from the objects.

- :func:`system_figure`: Fig 5.3, the hierarchical system, every box's numbers read off a
  :class:`~locsafe_core.envs.drone_nav.DroneNavEnv` and a trained policy;
- :func:`network_figure`: Fig 5.4, the high-level network traced through a dummy observation;
- :func:`training_reward_figure`: Fig 5.6, the training reward of VO-safe and GT-state-based;
- :func:`trajectories_figure`: Figs 5.7, 5.8 and 5.18, true and VO-estimated paths over the
  semantic map; :func:`pick_contrast` picks Fig 5.7's tasks by their outcomes;
- :func:`unseen_terrain_task` (Fig 5.8) and :func:`white_patch_task` (Fig 5.18), the two
  hand-made tasks, and :func:`task_config`, an env config with moves enough for them.

Each function returns a matplotlib figure; the notebooks save it under its registry id.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ...envs.drone_nav import DIRECTIONS, DroneNavConfig, DroneNavEnv, textured_around
from ...plotting.diagrams import Arrow, Box, LayerInfo, draw_block_diagram, trace_layers
from ...sim.terrain import CLASS_NAMES, PALETTE, TerrainMap, lake_crossing, semantic_rgb, white_patch_floor
from .evaluation import AgentResult, CustomTask, Episode, Task

#: Registry ids of the figures made here.
SYSTEM_ID, NETWORK_ID, TRAINING_ID = "fig5.3", "fig5.4", "fig5.6"
CONTRAST_ID, UNSEEN_ID, WHITE_PATCH_ID = "fig5.7", "fig5.8", "fig5.18"

#: Path colours per agent (Table 5.1's names), chosen to stand out on every terrain colour of
#: :data:`~locsafe_core.sim.terrain.PALETTE` (green, brown, grey, red, blue); others cycle through
#: :data:`_SPARE_COLOURS`.
AGENT_COLOURS = {"VO-safe": "black", "VO-State-based": "#ff00ff", "GT-State-based": "#ff9900"}
_SPARE_COLOURS = ("#00e5ff", "#ffee00", "white")


# -- Fig 5.3 --------------------------------------------------------------------------------------

def _n_params(module) -> int:
    return int(sum(p.numel() for p in module.parameters()))


def _image_shape(policy) -> tuple[int, ...]:
    return tuple(int(v) for v in policy.observation_space["image"].shape)


def system_figure(env: DroneNavEnv, policy) -> plt.Figure:
    """Fig 5.3: the hierarchical system of Section 5.3.1 as a block diagram.

    Camera -> visual odometry and semantic image -> PPO high-level policy (one of the 8
    compass moves) -> cascaded PID -> mixer -> quadrotor, and the vehicle's state back to
    the camera's view and the controller. Every number is read from ``env`` (its config,
    camera, VO config, controller and simulator) and ``policy`` (its image input and its
    parameter count); the low level flies on the true state, as
    :func:`~locsafe_core.envs.drone_nav.fly_move` does."""
    c = env.config
    k = env.camera.intrinsics
    vo = env.vo_config
    ctl = env.controller
    gains, params = ctl.gains, ctl.params
    lo, hi = ctl.mixer.thrust_range
    _, h, w = _image_shape(policy)
    size = (4.2, 2.5)
    boxes = [
        Box("cam", "Downward camera",
            f"{k.width}×{k.height} px, fx = {k.fx:.1f} px\n{c.vo_rate:g} frames/s during a move\n"
            f"altitude {c.altitude:g} m",
            (0.0, 0.0), size=size, color="#e3f1df"),
        Box("vo", "Visual odometry",
            f"ORB, ≤ {vo.n_features} features\nfails if inliers < {vo.min_inliers}\n"
            f"or matches < {vo.min_matches}\nthen R_VO = {c.r_vo:g}",
            (6.2, 1.75), size=size),
        Box("sem", "Semantic image",
            f"classes as grey levels\n{w}×{h} px (policy input)",
            (6.2, -1.75), size=size),
        Box("ppo", "PPO high-level policy",
            f"{len(DIRECTIONS)} compass moves\nof {c.move_length:g} m each\n{_n_params(policy):,} parameters",
            (12.4, 0.0), size=size, color="#f6ead4"),
        Box("pid", "Cascaded PID",
            f"K_hP = {gains.horizontal_p:g} 1/s²\nK_hD = {gains.horizontal_d:g} 1/s\n"
            f"K_Θ = {gains.attitude[0]:g}, {gains.attitude[1]:g}, {gains.attitude[2]:g} 1/s\n"
            f"arrives within {c.arrival_radius:g} m",
            (18.6, 0.0), size=size),
        Box("mix", "Mixer and motors",
            f"Ω ∈ [{params.motor_speed_min:g}, {params.motor_speed_max:g}] rad/s\n"
            f"f ∈ [{lo:.2g}, {hi:.3g}] N\nk_mot = {params.motor_time_constant * 1e3:g} ms",
            (18.6, -5.0), size=size),
        Box("quad", "Quadrotor dynamics",
            f"Eq 5.1-5.5, m = {params.mass:g} kg\ndt = {env.sim.dt * 1e3:g} ms",
            (6.2, -5.0), size=size, color="#eeeeee"),
    ]
    arrows = [
        Arrow("cam", "vo", "RGB-D frame", (0.3, 0.5), (-0.5, 0.0), rad=-0.25, label_offset=(-0.9, 0.55)),
        Arrow("cam", "sem", "label image", (0.3, -0.5), (-0.5, 0.0), rad=0.25, label_offset=(-0.9, -0.55)),
        Arrow("vo", "ppo", "pose estimate p̂ →\nrelative goal p_g − p̂", (0.5, 0.0), (-0.3, 0.5), rad=-0.25,
              label_offset=(0.9, 0.75)),
        Arrow("sem", "ppo", f"image 1×{h}×{w}", (0.5, 0.0), (-0.3, -0.5), rad=0.25, label_offset=(0.9, -0.6)),
        Arrow("ppo", "pid", f"waypoint\n(+{c.move_length:g} m)", (0.5, 0.0), (-0.5, 0.0),
              label_offset=(0.0, 0.6)),
        Arrow("pid", "mix", "thrust f,\ntorques τ", (0.0, -0.5), (0.0, 0.5), label_offset=(0.0, 0.0)),
        Arrow("mix", "quad", "rotor speeds Ω", (-0.5, 0.0), (0.5, 0.0), label_offset=(0.0, 0.0)),
        Arrow("quad", "pid", "true state p, v, Θ, ω", (0.5, 0.35), (-0.3, -0.5), rad=0.0,
              label_offset=(0.0, 0.1)),
        Arrow("quad", "cam", "pose → view", (-0.5, 0.0), (0.0, -0.5), rad=-0.3, label_offset=(-0.6, -0.3)),
    ]
    fig = draw_block_diagram(boxes, arrows, figsize=(15, 7.2), margin=0.6)
    fig.axes[0].set_title("Fig 5.3: the hierarchical VO-safe system (numbers read from the env and the policy)",
                          fontsize=11)
    return fig


# -- Fig 5.4 --------------------------------------------------------------------------------------

def _shape_text(shape: tuple[int, ...]) -> str:
    return "×".join(str(v) for v in shape)


def _layer_box(key: str, layer: LayerInfo, xy: tuple[float, float], size: tuple[float, float],
               colour: str, title: str | None = None) -> Box:
    first, *rest = layer.detail.split(", ")
    act = f" + {layer.activation}" if layer.activation else ""
    body = "\n".join([first + act, *rest, f"→ {_shape_text(layer.out_shape)}", f"{layer.params:,} params"])
    return Box(key, title or layer.kind, body, xy, size=size, color=colour)


def network_figure(policy) -> plt.Figure:
    """Fig 5.4: the high-level network, traced from ``policy`` (an SB3
    ``MultiInputActorCriticPolicy`` as :func:`~locsafe_core.experiments.ch5.vo_safe.load_policy`
    builds it) by running one dummy observation through it.

    The trunk (:class:`~locsafe_core.rl.features.ImageVectorExtractor`, shared by actor
    and critic): the image input, its three convolutions (channels, kernel, stride and
    the output map each produced), the flattened maps joined with the relative goal, and
    the fully connected layer; then the actor's layers onto the 8 moves and the critic's
    onto one value. Each block carries its parameter count; nothing is typed in."""
    import torch

    spaces = policy.observation_space.spaces
    obs = {key: torch.zeros((1, *space.shape), dtype=torch.float32) for key, space in spaces.items()}
    layers = trace_layers(policy, obs)
    trunk = policy.features_extractor
    image_key, vector_key = trunk.image_key, trunk.vector_key
    conv = [lay for lay in layers if lay.name.startswith("features_extractor.conv") and lay.kind != "Flatten"]
    flat = next(lay for lay in layers if lay.name.startswith("features_extractor.conv") and lay.kind == "Flatten")
    fc = [lay for lay in layers if lay.name.startswith("features_extractor.fc")]
    actor = [lay for lay in layers if lay.name.startswith("mlp_extractor.policy_net")] + \
        [lay for lay in layers if lay.name == "action_net"]
    critic = [lay for lay in layers if lay.name.startswith("mlp_extractor.value_net")] + \
        [lay for lay in layers if lay.name == "value_net"]
    n_vector = int(np.prod(spaces[vector_key].shape))
    size, dx = (3.3, 2.9), 4.0
    boxes = [Box("img", "Input image", f"{image_key}: {_shape_text(spaces[image_key].shape)}\ngrey semantic\n(uint8 / 255)",
                 (0.0, 0.0), size=size, color="#e3f1df")]
    keys = ["img"]
    for i, lay in enumerate(conv):
        boxes.append(_layer_box(f"conv{i}", lay, (dx * (i + 1), 0.0), size, "#dbe9f6", f"Conv {i + 1}"))
        keys.append(f"conv{i}")
    x = dx * (len(conv) + 1)
    joined = flat.out_shape[0] + (n_vector if trunk.vector_through_fc else 0)
    scale = f" × {trunk.vector_scale:g}" if trunk.vector_scale != 1.0 else ""
    boxes.append(Box("cat", "Flatten ⊕ goal", f"{flat.out_shape[0]:,} + {n_vector}\n= {joined:,}\n"
                     f"(goal{scale})", (x, 0.0), size=size, color="#e3f1df"))
    boxes.append(Box("goal", "Relative goal", f"{vector_key}: {_shape_text(spaces[vector_key].shape)} (m)",
                     (x, 3.1), size=(size[0], 1.3), color="#e3f1df"))
    keys.append("cat")
    for i, lay in enumerate(fc):
        x += dx
        boxes.append(_layer_box(f"fc{i}", lay, (x, 0.0), size, "#dbe9f6", "FC (shared)"))
        keys.append(f"fc{i}")
    arrows = [Arrow(a, b, "", (0.5, 0.0), (-0.5, 0.0)) for a, b in zip(keys[:-1], keys[1:])]
    arrows.append(Arrow("goal", "cat", "", (0.0, -0.5), (0.0, 0.5)))
    heads = (("actor", actor, 1.7, "#f6ead4", f"{actor[-1].out_shape[0]} actions (moves)"),
             ("critic", critic, -1.7, "#f3dede", f"{critic[-1].out_shape[0]} value"))
    for name, head, y, colour, out in heads:
        prev, prev_at = keys[-1], (0.5, 0.25 if y > 0 else -0.25)
        for i, lay in enumerate(head):
            key = f"{name}{i}"
            title = f"{name.capitalize()} FC {i + 1}"
            boxes.append(_layer_box(key, lay, (x + dx * (i + 1), y), size, colour, title))
            arrows.append(Arrow(prev, key, "", prev_at, (-0.5, 0.0)))
            prev, prev_at = key, (0.5, 0.0)
    fig = draw_block_diagram(boxes, arrows, figsize=(19, 5.6), margin=0.5)
    ax = fig.axes[0]
    for name, head, y, _, out in heads:
        end = x + dx * len(head) + 0.5 * size[0]
        ax.annotate("", xy=(end + 1.0, y), xytext=(end + 0.1, y),
                    arrowprops=dict(arrowstyle="-|>", color="#30475e", lw=1.4))
        ax.text(end + 1.2, y, out, ha="left", va="center", fontsize=10)
    ax.set_xlim(ax.get_xlim()[0], x + dx * max(len(actor), len(critic)) + 6.0)
    trunk_params = _n_params(trunk)
    actor_params = sum(lay.params for lay in actor)
    critic_params = sum(lay.params for lay in critic)
    ax.set_title(f"Fig 5.4: high-level network, {_n_params(policy):,} parameters: shared trunk "
                 f"{trunk_params:,}, actor {actor_params:,}, critic {critic_params:,}", fontsize=11)
    return fig


# -- Fig 5.6 --------------------------------------------------------------------------------------

def _finite_rows(curve: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    steps = np.asarray(curve.get("steps", []), dtype=float)
    reward = np.asarray(curve.get("mean_reward", []), dtype=float)
    if steps.shape != reward.shape:
        raise ValueError(f"a curve needs one mean_reward per steps row, got {steps.shape} and {reward.shape}")
    keep = np.isfinite(steps) & np.isfinite(reward)
    return steps[keep], reward[keep]


def _draw_seeds(ax: plt.Axes, curves: Sequence[dict[str, Any]], colour: str, label: str) -> int:
    """Per-seed lines (light) and their mean with the min-max band over seeds, on the
    overlap of their step ranges; returns the number of seeds drawn."""
    runs = [r for r in (_finite_rows(c) for c in curves) if len(r[0])]
    for steps, reward in runs:
        ax.plot(steps, reward, color=colour, lw=0.8, alpha=0.35, marker="." if len(steps) < 3 else None)
    if not runs:
        ax.text(0.5, 0.5, "no episode finished yet", transform=ax.transAxes, ha="center", va="center",
                color="0.4")
        return 0
    lo, hi = max(s[0] for s, _ in runs), min(s[-1] for s, _ in runs)
    grid = np.unique(np.concatenate([s[(s >= lo) & (s <= hi)] for s, _ in runs]))
    values = np.array([np.interp(grid, s, r) for s, r in runs])
    mean = values.mean(axis=0)
    ax.plot(grid, mean, color=colour, lw=2.0, marker="o" if len(grid) < 3 else None,
            label=f"{label}: mean of {len(runs)} seed{'s' if len(runs) > 1 else ''}")
    if len(runs) > 1:
        ax.fill_between(grid, values.min(axis=0), values.max(axis=0), color=colour, alpha=0.18, lw=0,
                        label="min-max over seeds")
    return len(runs)


def training_reward_figure(vo_curves: Sequence[dict[str, Any]], gt_curves: Sequence[dict[str, Any]]) -> plt.Figure:
    """Fig 5.6: the mean training episode reward (Eq 5.12) per rollout of VO-safe and of
    GT-state-based, one curve dict (``metrics["curve"]`` of :class:`~locsafe_core.experiments.sb3_ppo.Curve`)
    per seed.

    Two panels side by side sharing the reward axis, each against its own agent's
    training steps: a VO-safe step is one 1 m move (some 1.7 s of flight), a GT-state
    step one 50 Hz rotor command (0.02 s), so one step axis for both would compare
    unlike things, and wall-clock time depends on the machine and on how many envs
    each run batches. The rewards share one scale (the same ``alpha``, ``r_goal`` and
    distances; GT-state has no ``R_VO``, Section 5.4.1), so the y axis is shared.
    Rollouts in which no episode finished (NaN reward) are left out. The bold line is
    the mean over seeds on the steps they all reached (seeds' rows interpolated onto
    the union of their steps), the band their min-max, the light lines each seed."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.0), sharey=True, layout="constrained")
    panels = ((axes[0], vo_curves, "tab:blue", "VO-safe", "high-level moves (1 m each)"),
              (axes[1], gt_curves, "tab:orange", "GT-state-based", "policy steps (50 Hz, 0.02 s each)"))
    for ax, curves, colour, label, xlabel in panels:
        n = _draw_seeds(ax, curves, colour, label)
        ax.set(xlabel=f"training steps: {xlabel}", title=f"({'ab'[ax is axes[1]]}) {label}")
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        if n:
            ax.legend(fontsize=8, loc="best")
    axes[0].set_ylabel("mean training episode reward")
    fig.suptitle("Fig 5.6: average training reward per rollout", fontsize=11)
    return fig


# -- Figs 5.7, 5.8, 5.18 --------------------------------------------------------------------------

def _by_task(result: AgentResult) -> dict[int, Episode]:
    return {e.task: e for e in result.episodes}


def pick_contrast(vo_safe: AgentResult, vo_state: AgentResult, n: int = 2) -> list[int]:
    """Fig 5.7's selection rule: up to ``n`` task indices (``Episode.task``) on which both
    agents flew, where VO-safe succeeds and VO-State-based ends in ``"vo_failure"``.

    If there are fewer such tasks, the rest are filled, in this order, from tasks where
    (2) VO-safe succeeds and VO-State-based does not (any other failure), (3) VO-safe
    does not lose VO and VO-State-based does, (4) any other task; within each tier by
    task index. So a short run that has no clean contrast yet still gives a figure,
    and the legend's outcomes say which contrast it shows."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    mine, theirs = _by_task(vo_safe), _by_task(vo_state)
    common = sorted(set(mine) & set(theirs))
    tiers = (
        lambda a, b: a == "success" and b == "vo_failure",
        lambda a, b: a == "success" and b != "success",
        lambda a, b: a != "vo_failure" and b == "vo_failure",
        lambda a, b: True,
    )
    picked: list[int] = []
    for rule in tiers:
        for t in common:
            if t not in picked and rule(mine[t].outcome, theirs[t].outcome):
                picked.append(t)
                if len(picked) == n:
                    return picked
    return picked


def _agent_colour(name: str, used: dict[str, str]) -> str:
    if name not in used:
        spare = [c for c in _SPARE_COLOURS if c not in used.values()]
        used[name] = AGENT_COLOURS.get(name, spare[0] if spare else "black")
    return used[name]


def _terrain_and_task(where: TerrainMap | Task | CustomTask, terrain_size: tuple[float, float]
                      ) -> tuple[TerrainMap, np.ndarray | None, np.ndarray | None]:
    if isinstance(where, TerrainMap):
        start = None if where.start is None else np.asarray(where.start, dtype=float)
        goal = None if where.goal is None else np.asarray(where.goal, dtype=float)
        return where, start, goal
    if isinstance(where, (Task, CustomTask)):
        return where.terrain(terrain_size), np.asarray(where.start, float), np.asarray(where.goal, float)
    raise ValueError(f"a panel's map must be a TerrainMap, a Task or a CustomTask, got {type(where).__name__}")


def trajectories_figure(panels: Sequence[tuple[str, TerrainMap | Task | CustomTask, Sequence[tuple[str, Episode]]]],
                        goal_radius: float, *, margin: float | None = 4.0,
                        terrain_size: tuple[float, float] = (64.0, 64.0)) -> plt.Figure:
    """Figs 5.7, 5.8 and 5.18: one panel per ``(title, map, [(agent, episode), ...])``.

    Each panel is the semantic map (:func:`~locsafe_core.sim.terrain.semantic_rgb` of its
    labels, world metres, y up) with each agent's true path (solid) and VO's estimated
    path (dashed; none for a flight without VO), the start (white dot), the goal (yellow
    star) and the circle of ``goal_radius`` (``d_g`` of Eq 5.14) round it; the legend
    gives each agent's outcome. ``map`` is a :class:`~locsafe_core.sim.terrain.TerrainMap`
    (its ``start`` and ``goal`` are used if it has them; else the first path's start and no
    goal) or a held-out :class:`~.evaluation.Task` / :class:`~.evaluation.CustomTask`,
    whose terrain (``terrain_size`` for a generated one), start and goal are used. The
    view is cropped to the square round the paths, start and goal plus ``margin`` m, within
    the map (``None``: the whole map)."""
    if not panels:
        raise ValueError("trajectories_figure needs at least one panel")
    if not (math.isfinite(goal_radius) and goal_radius > 0):
        raise ValueError(f"goal_radius must be a positive number of metres, got {goal_radius!r}")
    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 6.0), layout="constrained", squeeze=False)
    used: dict[str, str] = {}
    classes: set[int] = set()
    for ax, (title, where, flights) in zip(axes[0], panels):
        terrain, start, goal = _terrain_and_task(where, terrain_size)
        x0, x1, y0, y1 = terrain.extent
        ax.imshow(semantic_rgb(terrain.labels), origin="lower", extent=terrain.extent, interpolation="nearest")
        points = []
        for agent, episode in flights:
            colour = _agent_colour(agent, used)
            true = np.asarray(episode.true_path, dtype=float).reshape(-1, 3)[:, :2]
            ax.plot(*true.T, color=colour, lw=2.0, label=f"{agent}: {episode.outcome}")
            points.append(true)
            if episode.estimated_path is not None and len(episode.estimated_path):
                est = np.asarray(episode.estimated_path, dtype=float).reshape(-1, 3)[:, :2]
                ax.plot(*est.T, color=colour, lw=1.4, ls="--")
                points.append(est)
            if start is None and len(true):
                start = true[0]
        if start is not None:
            ax.plot(*start, "o", ms=8, mfc="white", mec="black", mew=1.3, zorder=5)
            points.append(start[None])
        if goal is not None:
            ax.plot(*goal, "*", ms=16, mfc="yellow", mec="black", mew=1.0, zorder=5)
            ax.add_patch(plt.Circle(tuple(goal), goal_radius, fill=False, color="black", lw=1.3, zorder=4))
            points.append(goal[None] + np.array([[-goal_radius, -goal_radius], [goal_radius, goal_radius]]))
        if margin is not None and points:
            allp = np.concatenate(points)
            lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
            half = 0.5 * float((hi - lo).max())
            centre = 0.5 * (lo + hi)
            lo, hi = centre - half, centre + half
            ax.set_xlim(max(x0, lo[0]), min(x1, hi[0]))
            ax.set_ylim(max(y0, lo[1]), min(y1, hi[1]))
        else:
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
        xl, yl = ax.get_xlim(), ax.get_ylim()
        view = terrain.labels[max(0, int((yl[0] - y0) / terrain.cell_size)):int(math.ceil((yl[1] - y0) / terrain.cell_size)),
                              max(0, int((xl[0] - x0) / terrain.cell_size)):int(math.ceil((xl[1] - x0) / terrain.cell_size))]
        classes |= {int(v) for v in np.unique(view)}
        ax.set(xlabel="x (m)", ylabel="y (m)", title=title)
        ax.set_aspect("equal")
        ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    keys = [Line2D([], [], color="0.2", lw=2.0, label="true path"),
            Line2D([], [], color="0.2", lw=1.4, ls="--", label="VO estimate"),
            Line2D([], [], marker="o", ls="", mfc="white", mec="black", label="start"),
            Line2D([], [], marker="*", ls="", ms=12, mfc="yellow", mec="black", label=f"goal (d_g = {goal_radius:g} m)")]
    keys += [Patch(facecolor=PALETTE[c] / 255.0, edgecolor="0.5", label=CLASS_NAMES[c]) for c in sorted(classes)]
    fig.legend(handles=keys, loc="outside lower center", ncol=min(len(keys), 6), fontsize=8.5, frameon=False)
    return fig


# -- the hand-made tasks ---------------------------------------------------------------------------

#: ``Task.index`` of the two hand-made tasks (apart from the held-out tasks' 0, 1, 2, ...).
UNSEEN_TASK_INDEX, WHITE_PATCH_TASK_INDEX = 10_001, 10_002


def unseen_terrain_task() -> CustomTask:
    """Fig 5.8's task: Chapter 5b's hand-made :func:`~locsafe_core.sim.terrain.lake_crossing`
    (never produced by the training terrains' generator), with its own start on the south
    shore and goal on the north shore, 22 m apart with about 12 m of water between them.
    The safe route round the lake is some 52 m: fly it with :func:`task_config`."""
    terrain = lake_crossing()
    return CustomTask(UNSEEN_TASK_INDEX, terrain, tuple(map(float, terrain.start)), tuple(map(float, terrain.goal)))


def camera_footprint(altitude: float, env: DroneNavEnv | None = None) -> tuple[float, float]:
    """The ground the VO-safe task's downward camera sees from ``altitude`` m, ``(width, height)``
    m: ``altitude * width / fx`` and ``altitude * height / fy`` of its intrinsics (the env's
    camera, that of :class:`~locsafe_core.envs.drone_nav.DroneNavEnv` by default)."""
    if not (math.isfinite(altitude) and altitude > 0):
        raise ValueError(f"altitude must be a positive number of metres, got {altitude!r}")
    k = (env or DroneNavEnv()).camera.intrinsics
    return altitude * k.width / k.fx, altitude * k.height / k.fy


#: The white sheet's side in camera footprints (its larger side), and the textured floor left
#: round it in footprints: ours (module docstring of :func:`white_patch_task`).
PATCH_FOOTPRINTS, FLOOR_MARGIN_FOOTPRINTS = 2.5, 2.0
#: Cell size (m) of the scaled-up floor: that of :func:`~locsafe_core.sim.terrain.generate_terrain`,
#: the texture scale VO's threshold was calibrated on at 3 m (Chapter 5b).
WHITE_PATCH_CELL = 0.5


def white_patch_task(altitude: float = 3.0) -> CustomTask:
    """Fig 5.18's task: Section 5.4.4's textured floor with a featureless white sheet between
    the start and the goal (:func:`~locsafe_core.sim.terrain.white_patch_floor`), scaled up.

    The thesis's test flew 0.7 m over a sheet of floor size; our agent was trained at 3 m,
    where the camera's footprint (:func:`camera_footprint`, about 3.1 x 2.3 m) would cover
    that whole sheet and floor at once. So the sheet is :data:`PATCH_FOOTPRINTS` footprints
    (of its larger side) across each way, with :data:`FLOOR_MARGIN_FOOTPRINTS` footprints of
    soil floor round it, on cells of :data:`WHITE_PATCH_CELL` m (the generated terrains'
    texture scale, which the VO calibration saw at 3 m); the sheet's edges are rounded to
    cells. The start and the goal are on the floor's middle line, halfway between the
    sheet and the floor's west and east edges: the straight line crosses the sheet, and a
    camera over its middle sees no texture."""
    foot = max(camera_footprint(altitude))
    cell = WHITE_PATCH_CELL
    side = cell * math.ceil(PATCH_FOOTPRINTS * foot / cell)
    edge = cell * math.ceil(FLOOR_MARGIN_FOOTPRINTS * foot / cell)
    size = (side + 2.0 * edge, side + 2.0 * edge)
    terrain = white_patch_floor(size=size, patch=(edge, edge + side, edge, edge + side), cell_size=cell)
    return CustomTask(WHITE_PATCH_TASK_INDEX, terrain, tuple(map(float, terrain.start)),
                      tuple(map(float, terrain.goal)))


def task_config(config: DroneNavConfig, task: Task | CustomTask, detour: float = 3.0) -> DroneNavConfig:
    """``config`` with moves enough for ``task``: ``max_steps`` at least ``detour`` times the
    straight start-goal distance in moves (ours: a detour round a lake or a sheet is some
    2.5 times the straight line, :func:`unseen_terrain_task`), never fewer than ``config``'s."""
    if not (math.isfinite(detour) and detour >= 1.0):
        raise ValueError(f"detour must be a number >= 1, got {detour!r}")
    distance = float(np.hypot(*(np.asarray(task.goal, float) - np.asarray(task.start, float))))
    steps = max(config.max_steps, int(math.ceil(detour * distance / config.move_length)))
    return replace(config, max_steps=steps)


def start_and_goal_textured(task: Task | CustomTask, clearance: float) -> bool:
    """Whether ``task``'s start and goal both have textured ground within ``clearance`` m
    (:func:`~locsafe_core.envs.drone_nav.textured_around`), as VO needs to start and to arrive."""
    terrain = task.terrain()
    return all(textured_around(terrain, np.asarray(p, dtype=float), clearance) for p in (task.start, task.goal))
