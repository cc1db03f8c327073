"""Producers of the Chapter 4a figures and tables (Section 4.1.1 and 4.3.1).

Each function builds one registry figure from library objects; the notebooks
call them and save the result under its registry id.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np

from ...envs.outdoor_nav import OutdoorNavConfig, OutdoorNavEnv, relative_goal
from ...envs.search_waypoint import SearchWaypointConfig
from ...plotting.curves import plot_mean_band
from ...plotting.diagrams import Arrow, Box, draw_block_diagram, draw_network
from ...plotting.outdoor import draw_episode, draw_search_memory, draw_world, episode_grid
from ...sim.landmarks import range_bearing
from ...sim.outdoor_world import generate_world, path_length, safe_route, straight_line_blind_fraction
from ...slam.trilateration import likelihood_modes, range_log_likelihood
from .evaluation import Evaluation, greedy
from .tasks import make_env
from .training import TrainConfig


def _polyline(points: np.ndarray, step: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Resample a polyline every ``step`` metres; returns points and arc length."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    t = np.arange(0.0, s[-1], step)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1), t


def yard_figure(seed: int = 3, sensing_range: float = 5.0, min_landmarks: int = 1):
    """Fig 4.1 from a generated yard world: the straight path and the safe
    detour, and the number of landmarks in range along each.

    The detour is :func:`~locsafe_core.sim.outdoor_world.safe_route` with
    every segment checked, so ``min_landmarks`` landmarks stay in range all
    along it. Panel (b) samples both paths every 2 cm, fine enough to show
    the dips of a few tens of centimetres that a route checked only at its
    cell centres can have between them.

    Returns the figure and the blind fractions ``(straight, detour)`` of
    those samples.
    """
    rng = np.random.default_rng(seed)
    world = generate_world(rng, "yard", sensing_range=sensing_range, min_landmarks=min_landmarks)
    straight = np.vstack([world.start[:2], world.goal])
    detour = safe_route(world, sensing_range, min_landmarks, check_segments=True)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.1, 1]})
    draw_world(ax, world)
    ax.plot(*straight.T, "k--", lw=1.6, label="straight path")
    ax.plot(*detour.T, color="tab:green", lw=2.0, label="detour along the buildings")
    pts, _ = _polyline(straight)
    counts = world.landmarks_in_range(pts, sensing_range)
    worst = pts[np.argmin(counts)]
    ax.add_patch(plt.Circle(worst, sensing_range, fill=False, color="tab:red", lw=1.3,
                            label=f"{sensing_range:g} m sensing range mid-yard"))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8, frameon=False)
    ax.set_title("(a) a yard between two buildings")
    fractions = []
    for path, label, style in ((straight, "straight path", "k--"), (detour, "detour", "g-")):
        p, s = _polyline(path, step=0.02)
        n = world.landmarks_in_range(p, sensing_range)
        fractions.append(float(np.mean(n < min_landmarks)))
        ax2.plot(s, n, style, lw=1.6, label=f"{label} ({s[-1]:.0f} m)")
    ax2.axhline(min_landmarks - 0.5, color="tab:red", lw=1, ls=":",
                label=f"below this: lost (fewer than {min_landmarks})")
    ax2.set_xlabel("distance travelled (m)")
    ax2.set_ylabel(f"landmarks within {sensing_range:g} m")
    ax2.set_title("(b) what the sensor sees along each path")
    ax2.legend(frameon=False, fontsize=9)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    return fig, tuple(fractions)


def range_ambiguity_figure(sigma: float = 0.15, seed: int = 0):
    """Fig 4.2: the position likelihood from ranges to 1, 2 and 3 landmarks.

    Returns the figure and the number of separated likelihood modes per panel.
    """
    rng = np.random.default_rng(seed)
    truth = np.array([0.8, 1.2])
    landmarks = np.array([[-2.5, -1.0], [2.8, -0.6], [0.3, 3.8]])
    xs = np.linspace(-5, 5, 301)
    grid = np.stack(np.meshgrid(xs, xs), axis=-1)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    n_modes = []
    for k, ax in zip((1, 2, 3), axes):
        lm = landmarks[:k]
        ranges = np.linalg.norm(lm - truth, axis=1) + rng.normal(0.0, sigma, size=k)
        ll = range_log_likelihood(grid, lm, ranges, sigma)
        modes = likelihood_modes(grid, ll, threshold=-2.0, min_separation=1.0)
        n_modes.append(len(modes) if k > 1 else np.inf)
        ax.imshow(np.exp(ll - ll.max()), origin="lower", extent=(-5, 5, -5, 5), cmap="Blues")
        ax.scatter(*lm.T, marker="^", s=70, color="black", label="landmarks")
        ax.plot(*truth, "o", mfc="none", mec="tab:red", ms=11, mew=2, label="true position")
        if k > 1:
            ax.scatter(*modes.T, marker="x", color="tab:orange", s=60, lw=2, label="likelihood peaks")
        label = {1: "a ring", 2: f"{len(modes)} candidate points", 3: f"{len(modes)} point"}[k]
        ax.set_title(f"{k} landmark{'s' if k > 1 else ''}: {label}")
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y (m)")
    axes[2].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig, n_modes


def system_overview_figure(env: OutdoorNavEnv, network) -> plt.Figure:
    """Fig 4.5 drawn from the live objects: sensor, localisation, relative goal,
    agent, robot, with the shapes of what flows between them."""
    c = env.config
    slam = env.slam
    loc_body = (f"{type(slam).__name__}\n{slam.n_particles} particles" if slam is not None
                else "ground truth\n(no filter)")
    layers = [m for m in network if hasattr(m, "out_features")]
    boxes = [
        Box("robot", "Robot", f"unicycle, v = {c.linear_velocity:g} m/s\nomega in {list(c.angular_velocities)}",
            (0, 3), (4.4, 1.6), "#e3f1df"),
        Box("sensor", "Sensor", f"range & bearing\n<= {c.sensing_range:g} m, 360 deg", (5.5, 3), (3.6, 1.6),
            "#e3f1df"),
        Box("loc", "Localisation", loc_body, (10.5, 3), (3.6, 1.6)),
        Box("goal", "Relative goal", f"{relative_goal.__name__}()\nfrom the estimate", (10.5, -0.5), (3.6, 1.6)),
        Box("agent", "Agent (DQN)", f"{network[0].in_features} -> " +
            " -> ".join(str(m.out_features) for m in layers), (0, -0.5), (4.4, 1.6), "#f6ead4"),
    ]
    arrows = [
        Arrow("robot", "sensor", "moves", (0.5, 0), (-0.5, 0), label_offset=(0, 0.35)),
        Arrow("sensor", "loc", r"$z_t$ (M, 2)", (0.5, 0), (-0.5, 0), label_offset=(0, 0.35)),
        Arrow("loc", "goal", r"$\hat x_t = (\hat p_x, \hat p_y, \hat\theta)$", (0, -0.5), (0, 0.5),
              label_offset=(0, 0)),
        Arrow("goal", "agent", r"$(d_g, \beta)$", (-0.5, 0), (0.5, 0), label_offset=(0, 0.35)),
        Arrow("sensor", "agent", "36 counts + 36 nearest ranges", (-0.1, -0.5), (0.3, 0.5),
              label_offset=(0.6, 0.1)),
        Arrow("agent", "robot", r"turn rate $\omega_t$", (-0.3, 0.5), (-0.3, -0.5), label_offset=(-0.5, 0)),
    ]
    return draw_block_diagram(boxes, arrows, figsize=(11, 5.0))


def environment_snapshot(config: OutdoorNavConfig, seed: int, steps: int = 40):
    """Fig 4.7: a world part-way through an episode driven by a goal-seeking
    heuristic, with the robot, its sensing circle and FastSLAM's landmark map.

    Returns the figure and the env (for inspection).
    """
    env = OutdoorNavEnv(config)
    obs, info = env.reset(seed=seed)
    for _ in range(steps):
        beta = obs[-1]
        action = int(np.clip(np.round(beta / 0.6), -2, 2)) + 2  # turn towards the believed goal
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    fig, ax = plt.subplots(figsize=(6.4, 6.2))
    estimate = env.slam.landmark_estimate() if env.slam is not None else None
    draw_world(ax, env.world, landmark_estimate=estimate)
    pose = env.true_pose
    ax.add_patch(plt.Circle(pose[:2], config.sensing_range, fill=False, color="tab:green", lw=1.3,
                            label=f"{config.sensing_range:g} m sensing range"))
    ax.plot(*pose[:2], "o", color="tab:green", ms=9, mec="darkgreen", zorder=7, label="robot")
    ax.arrow(pose[0], pose[1], 1.2 * np.cos(pose[2]), 1.2 * np.sin(pose[2]), width=0.12,
             color="darkgreen", zorder=7)
    path = np.asarray(env.record.true_path)
    ax.plot(*path[:, :2].T, color="tab:green", lw=1, alpha=0.6)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    return fig, env


def table_4_1_rows(cfg: TrainConfig) -> list[dict]:
    """Table 4.1 from the config actually used, with our own additions marked."""
    return [
        {"parameter": "learning rate", "value": cfg.learning_rate, "source": "Table 4.1"},
        {"parameter": "discount factor", "value": cfg.gamma, "source": "Table 4.1"},
        {"parameter": "epsilon decay rate (per episode)", "value": cfg.epsilon_decay, "source": "Table 4.1"},
        {"parameter": "replay buffer", "value": cfg.replay_buffer, "source": "Table 4.1"},
        {"parameter": "target network update", "value": f"every {cfg.target_update_episodes} episodes",
         "source": "Table 4.1"},
        {"parameter": "epsilon floor", "value": cfg.epsilon_min, "source": "ours"},
        {"parameter": "minibatch size", "value": cfg.batch_size, "source": "ours"},
        {"parameter": "learning starts (steps)", "value": cfg.learning_starts, "source": "ours"},
        {"parameter": "n-step return", "value": cfg.n_steps, "source": "ours (Eq 4.3: 1)"},
        {"parameter": "gradient steps per env step", "value": cfg.gradient_steps, "source": "ours"},
        {"parameter": "reward scale seen by the learner", "value": cfg.reward_scale, "source": "ours"},
        {"parameter": "TD target", "value": "max over the target network", "source": "Eq 4.3"},
        {"parameter": "loss of the TD error",
         "value": "squared" if cfg.loss == "mse" else "Huber",
         "source": "Eq 4.4" if cfg.loss == "mse" else "ours (Eq 4.4: squared)"},
        {"parameter": "memory (Algorithm 1 line 1)", "value": "none", "source": "Fig 4.8"},
        {"parameter": "network kept",
         "value": f"best on {cfg.validation_tasks} validation tasks" if cfg.validation_tasks else "the last",
         "source": "ours"},
        {"parameter": "training episodes", "value": cfg.episodes, "source": "ours (thesis: 3000+)"},
    ]


def table_4_1_numbers(cfg: TrainConfig) -> dict:
    """The Table 4.1 values keyed as the registry keys them."""
    return {"learning_rate": cfg.learning_rate, "discount": cfg.gamma, "epsilon_decay": cfg.epsilon_decay,
            "replay_buffer": cfg.replay_buffer,
            "target_update": f"every {cfg.target_update_episodes} episodes"}


def memory_figure(network, steps: int = 3) -> plt.Figure:
    """Fig 4.6 drawn from a :class:`~locsafe_core.rl.recurrent_dqn.RecurrentQNetwork`:
    the LSTM unrolled over ``steps`` control periods, its state ``(h, c)``
    passed on from step to step and ``[o_t, h_t]`` feeding the dense Q head."""
    from ...plotting.diagrams import network_layers

    widths = [w for _, w, _ in network_layers(network.head)]
    n_in, n_mem = network.lstm.input_size, network.lstm.hidden_size
    head = " -> ".join(str(w) for w in widths)

    def at(offset: int) -> str:  # "t", "t-1", ...
        return "t" if offset == 0 else f"t{offset:+d}"

    first = 1 - steps
    boxes = [Box("zero", "earlier steps", "h = c = 0 at\nthe episode start", (-5.0, 2.6), (3.0, 1.4), "#eeeeee")]
    arrows = [Arrow("zero", "lstm0", rf"$h_{{{at(first - 1)}}}, c_{{{at(first - 1)}}}$", (0.5, 0), (-0.5, 0),
                    label_offset=(0, 0.35))]
    for k in range(steps):
        x, now = 6.0 * k, k - steps + 1
        o, h, h_before = rf"$o_{{{at(now)}}}$", rf"$h_{{{at(now)}}}$", rf"$h_{{{at(now - 1)}}}$"
        boxes += [Box(f"obs{k}", f"observation {o}", f"{n_in} numbers", (x, 0), (3.4, 1.2), "#e3f1df"),
                  Box(f"lstm{k}", "LSTM", f"{n_in} -> {n_mem}", (x, 2.6), (3.4, 1.2)),
                  Box(f"head{k}", f"Q({o}, {h_before}, .)", f"dense {head}", (x, 5.4), (4.0, 1.2),
                      "#f6ead4")]
        arrows += [Arrow(f"obs{k}", f"lstm{k}", "", (0, 0.5), (0, -0.5)),
                   Arrow(f"lstm{k}", f"head{k}", h, (0, 0.5), (0, -0.5), label_offset=(0.35, 0)),
                   Arrow(f"obs{k}", f"head{k}", "", (-0.45, 0.5), (-0.45, -0.5), rad=-0.3)]
        if k:
            arrows.append(Arrow(f"lstm{k - 1}", f"lstm{k}", rf"$h_{{{at(now - 1)}}}, c_{{{at(now - 1)}}}$",
                                (0.5, 0), (-0.5, 0), label_offset=(0, 0.35)))
    return draw_block_diagram(boxes, arrows, figsize=(12, 5.2), margin=0.6,
                              title=f"{type(network).__name__}: {sum(p.numel() for p in network.parameters()):,} "
                                    "parameters, unrolled over control periods")


def network_figure(network) -> plt.Figure:
    """Fig 4.8 drawn from the trained network's modules."""
    return draw_network(network, input_label="36 counts + 36 distances\n+ (d_g, beta)",
                        output_label="Q(s, a) for 5 turn rates")


def success_curve_figure(curves: dict[str, list[dict]], thesis_rate: float | None, budget: str,
                         kept: dict[str, list] | None = None):
    """Fig 4.12: success rate on the test tasks vs training episode, mean and
    spread over seeds, per agent; the thesis's final rate as a dotted line.
    ``kept``: per agent, the episode of each seed's kept network (``None`` for
    the last), drawn as markers on that seed's curve."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    marked = False
    for label, runs in curves.items():
        x = runs[0]["episode"]
        ys = np.array([r["success_rate"] for r in runs])
        line = plot_mean_band(ax, x, ys, label=label)
        episodes = (kept or {}).get(label) or []
        points = [(e, r["success_rate"][r["episode"].index(e)]) for e, r in zip(episodes, runs)
                  if e is not None and e in r["episode"]]
        if points:
            ax.plot(*zip(*points), ls="none", marker="o", mfc="none", ms=8, color=line.get_color())
            marked = True
    if marked:  # one legend entry for the markers of every curve
        ax.plot([], [], ls="none", marker="o", mfc="none", ms=8, color="0.3", label="kept network of each seed")
    if thesis_rate is not None:
        ax.axhline(thesis_rate, color="0.3", ls=":", lw=1.2, label=f"thesis, after 3000 episodes ({thesis_rate:.2f})")
    ax.set_xlabel("training episode")
    ax.set_ylabel("success rate on test tasks")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=9, loc="lower right")
    ax.set_title(f"success rate during training (budget {budget})", fontsize=10)
    return fig


def pose_errors(record) -> np.ndarray:
    """Position error |true - estimated| (m) at every step of an episode."""
    t = np.asarray(record.true_path)[:, :2]
    e = np.asarray(record.estimated_path)[:, :2]
    return np.linalg.norm(t - e, axis=1)


def turning_before_end(record, steps: int = 8) -> float:
    """Total absolute heading change (rad) over an episode's last ``steps``
    steps: ``steps * dt * 2`` rad means the robot was spinning at the full 2 rad/s."""
    heading = np.unwrap(np.asarray(record.true_path)[-(steps + 1):, 2])
    return float(np.abs(np.diff(heading)).sum())


def seam_crossings(record, steps: int = 8) -> int:
    """How often, over an episode's last ``steps`` steps, the bearing from the
    estimated pose to the target fed (the waypoint) jumped across the +-pi
    seam: from behind on one side to behind on the other, which Section
    4.2.2's bearing reads as hard left then hard right. Needs the record of
    a :class:`~locsafe_core.envs.search_waypoint.SearchWaypoint`
    (a :class:`~locsafe_core.envs.search_waypoint.WaypointRecord`)."""
    if not getattr(record, "waypoints", None):
        raise ValueError(f"seam_crossings needs an episode recorded with its waypoints (a SearchWaypoint's "
                         f"WaypointRecord), got a {type(record).__name__} without them")
    pose = np.asarray(record.estimated_path)[-(steps + 1):]
    target = np.asarray(record.waypoints)[-(steps + 1):]
    beta = range_bearing(pose, target[:, :2])[:, 1]
    behind = np.abs(beta) > np.pi / 2
    flips = behind[1:] & behind[:-1] & (np.sign(beta[1:]) != np.sign(beta[:-1]))
    return int(flips.sum())


@dataclass(frozen=True)
class Pick:
    index: int
    reason: str


def pick_episodes(evaluation: Evaluation, kind: str, n: int = 3) -> list[Pick]:
    """Choose episodes that show a behaviour, from an evaluation with records.

    ``kind``: ``"straight"`` (successes whose straight start-goal line is most
    blind: A cutting across open space), ``"diverged"`` (largest position
    error), ``"false_arrival"`` (believed at the goal, truly not; else largest
    final error), ``"success"`` (successes with the most blind straight line),
    ``"timeout"`` (time-outs, those ending with the goal behind a landmark
    first, then by how little the robot moved over its last 40 steps),
    ``"reconverged"`` (episodes whose estimate, after a stretch with no
    landmark in range, stayed wrong while landmarks were seen again:
    :func:`reconvergence_error`; false arrivals first, then by that error).
    """
    recs, worlds = evaluation.records, evaluation.worlds
    if recs is None:
        raise ValueError("pick_episodes needs an evaluation run with keep_records=True")
    idx = np.arange(len(recs))
    c = OutdoorNavConfig()
    blind = np.array([straight_line_blind_fraction(w, c.sensing_range, c.min_landmarks) for w in worlds])
    if kind in ("straight", "success"):
        ok = idx[evaluation.outcomes == "success"]
        order = ok[np.argsort(-blind[ok])]
        return [Pick(int(i), f"{blind[i]:.0%} of the straight line blind") for i in order[:n]]
    if kind == "diverged":
        peak = np.array([pose_errors(r).max() for r in recs])
        return [Pick(int(i), f"peak error {peak[i]:.1f} m") for i in np.argsort(-peak)[:n]]
    if kind == "false_arrival":
        final = np.array([pose_errors(r)[-1] for r in recs])
        fa = idx[evaluation.outcomes == "false_arrival"]
        rest = idx[evaluation.outcomes != "false_arrival"]
        order = np.r_[fa[np.argsort(-final[fa])], rest[np.argsort(-final[rest])]]
        return [Pick(int(i), f"{evaluation.outcomes[i].replace('_', ' ')}, final error {final[i]:.1f} m")
                for i in order[:n]]
    if kind == "reconverged":
        held = np.array([reconvergence_error(r) for r in recs])
        ok = idx[held > 0]
        fa = evaluation.outcomes[ok] == "false_arrival"
        order = ok[np.lexsort((-held[ok], ~fa))]
        return [Pick(int(i), f"{evaluation.outcomes[i].replace('_', ' ')}, error held at "
                             f"{held[i]:.1f} m with landmarks in view") for i in order[:n]]
    if kind == "timeout":
        out = idx[evaluation.outcomes == "timeout"]
        blocked = np.array([stuck_behind_wall(recs[i], worlds[i]) for i in out], dtype=bool)
        moved = np.array([net_motion(recs[i]) for i in out])
        order = np.lexsort((moved, ~blocked))[:n]
        return [Pick(int(out[k]), f"time-out{', goal behind a wall' if blocked[k] else ''}, "
                                  f"moved {moved[k]:.1f} m in 40 steps") for k in order]
    raise ValueError(f"unknown kind {kind!r}")


def reconvergence_error(record, min_steps: int = 6, min_landmarks: int = 1) -> float:
    """How wrong an estimate stayed after it was re-anchored (Fig 4.10b's mechanism).

    Looks at every stretch of at least ``min_steps`` consecutive steps with
    landmarks in range that follows a step with none: the filter weights its
    particles again there (Eq 3.31) and, had it recovered the pose, the
    position error would come back down. Returns the largest, over such
    stretches, of the *smallest* error within the stretch (m): a filter that
    converged to a wrong pose keeps it high throughout. 0 when the episode
    has no such stretch."""
    err = pose_errors(record)
    seen = np.asarray(record.landmarks_observed) >= min_landmarks
    best, start = 0.0, None
    for t in range(1, len(seen) + 1):
        if t < len(seen) and seen[t]:
            if start is None and not seen[t - 1]:
                start = t
        else:
            if start is not None and t - start >= min_steps:
                best = max(best, float(err[start:t].min()))
            start = None
    return best


def arrival_distance_figure(distances: dict[str, np.ndarray], goal_radius: float, success_radius: float,
                            n_tasks: dict[str, int] | None = None) -> plt.Figure:
    """Empirical CDF of the true distance to the goal at each believed arrival
    (estimate within d_gmin), one line per agent, with d_gmin (the strict
    success rule) and the lenient radius marked. ``n_tasks`` (per agent: the
    tasks run) scales each curve to the share of *all* tasks, so the value at
    a radius is the success rate under that radius."""
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    top = max([float(np.max(d)) for d in distances.values() if len(d)] + [success_radius])
    right = min(top * 1.05 + 0.1, 4 * success_radius)
    for name, d in distances.items():
        d = np.sort(np.asarray(d, dtype=float))
        scale = 1.0 / (n_tasks[name] if n_tasks else max(len(d), 1))
        x = np.r_[0.0, d, right]
        y = np.r_[0.0, np.arange(1, len(d) + 1) * scale, len(d) * scale]
        ax.plot(x, y, drawstyle="steps-post", lw=1.6, label=f"{name} ({len(d)} arrivals)")
    for r, text in ((goal_radius, r"$d_{g,\min}$ (strict)"), (success_radius, "lenient radius")):
        ax.axvline(r, color="0.3", ls="--" if r == goal_radius else ":", lw=1)
        ax.text(r, 1.01, text, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8)
    ax.set_xlabel("true distance to the goal at the believed arrival (m)")
    ax.set_ylabel("share of tasks" if n_tasks else "share of arrivals")
    ax.set_xlim(0, right)
    ax.set_ylim(0, None)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def net_motion(record, steps: int = 40) -> float:
    """Straight-line distance covered over the last ``steps`` steps (m): small
    for a robot that drove all that time, i.e. circled."""
    path = np.asarray(record.true_path)[:, :2]
    return float(np.linalg.norm(path[-1] - path[max(0, len(path) - 1 - steps)]))


def stuck_behind_wall(record, world) -> bool:
    """Whether the episode ended with a landmark disc on the straight line to the goal."""
    return world.segment_blocked(np.asarray(record.true_path[-1])[:2], world.goal)


def trajectories_figure(evaluation: Evaluation, picks: Sequence[Pick], *, show_estimate=True,
                        suptitle: str = ""):
    """Picked episodes of an evaluation over their worlds (Figs 4.9-4.11)."""
    worlds = [evaluation.worlds[p.index] for p in picks]
    records = [evaluation.records[p.index] for p in picks]
    titles = [p.reason for p in picks]
    return episode_grid(worlds, records, titles, ncols=len(picks), show_estimate=show_estimate,
                        suptitle=suptitle)


def divergence_figure(evaluation: Evaluation, diverged: Pick, wrong: Pick,
                      min_landmarks: int = OutdoorNavConfig().min_landmarks):
    """Fig 4.10: (a) an estimate diverging when no landmark is seen, (b) one
    that re-converged to a wrong pose; below each, error and landmarks in range."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 8.5), gridspec_kw={"height_ratios": [2.2, 1]})
    for col, (pick, tag) in enumerate(((diverged, "(a)"), (wrong, "(b)"))):
        rec, world = evaluation.records[pick.index], evaluation.worlds[pick.index]
        draw_episode(axes[0, col], world, rec, outcome=f"{tag} {pick.reason}")
        err = pose_errors(rec)
        seen = np.asarray(rec.landmarks_observed)
        ax = axes[1, col]
        t = np.arange(len(err))
        ax.plot(t, err, color="tab:red", lw=1.4, label="position error (m)")
        ax.fill_between(t, 0, err.max() * 1.05, where=seen < min_landmarks, color="0.85", step="mid",
                        label="no landmark in range" if min_landmarks == 1
                        else f"fewer than {min_landmarks} landmarks in range")
        ax.set_xlabel("step")
        ax.set_ylabel("error (m)")
        ax.grid(alpha=0.3)
        if col == 0:
            ax.legend(frameon=False, fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=5, frameon=False, fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig


def detour_ratio(record, world) -> float:
    """Length of the true path over the straight start-goal distance."""
    return path_length(np.asarray(record.true_path)[:, :2]) / max(np.linalg.norm(world.goal - world.start[:2]), 1e-9)


def search_memory_figure(network, config: OutdoorNavConfig, seed: int, *, search: SearchWaypointConfig,
                         moments: Sequence[float] = (0.2, 0.5, 1.0)) -> plt.Figure:
    """Agent C with a search memory (task ``config`` with our ``search``
    waypoint round it) on task ``seed``: the memory at the given fractions of
    the episode (cell classes, mapped landmarks, its route), the path driven
    so far (true, blue; estimated, red dashed) and the waypoint."""
    from ...planning.search_memory import SearchMemory

    if not isinstance(search, SearchWaypointConfig):
        raise TypeError(f"search must be the agent's SearchWaypointConfig, got {search!r}")
    env = make_env(config, search)
    obs, _ = env.reset(seed=seed)
    act = greedy(network)
    snapshots = [(env.memory.observed.copy(), env.memory.landmarks.copy(), env.estimated_pose.copy())]
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(int(act(obs[None])[0]))
        snapshots.append((env.memory.observed.copy(), env.memory.landmarks.copy(), env.estimated_pose.copy()))
        done = terminated or truncated
    fig, axes = plt.subplots(1, len(moments), figsize=(4.4 * len(moments), 4.6), squeeze=False)
    record, world = env.record, env.world
    for ax, moment in zip(axes[0], moments):
        k = int(round(moment * (len(snapshots) - 1)))
        observed, landmarks, pose = snapshots[k]
        memory = SearchMemory(world.bounds, env.memory.config)
        memory.observed = observed
        memory.update(pose, landmarks)
        draw_search_memory(ax, memory, world.goal)
        true, est = np.asarray(record.true_path[:k + 1]), np.asarray(record.estimated_path[:k + 1])
        ax.plot(*true[:, :2].T, color="tab:blue", lw=1.5)
        ax.plot(*est[:, :2].T, color="tab:red", lw=1.0, ls="--")
        ax.plot(*true[-1, :2], "o", color="tab:green", ms=7, mec="darkgreen", zorder=7)
        ax.plot(*record.waypoints[k], "D", color="black", ms=5, zorder=7)
        ax.plot(*world.goal, "*", color="tab:blue", ms=14, mec="navy", zorder=7)
        x0, x1, y0, y1 = world.bounds
        ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x (m)", ylabel="y (m)")
        ax.set_title(f"step {k} of {len(snapshots) - 1}" + (f": {info['outcome'].replace('_', ' ')}"
                                                          if k == len(snapshots) - 1 else ""), fontsize=10)
    fig.tight_layout()
    return fig
