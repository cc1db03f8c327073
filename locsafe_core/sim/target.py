"""The target of Chapter 6: a 2-D ground vehicle with decoupled x/y acceleration control (Eq 6.8).

Section 6.2.2 models the target as a point that moves freely along the world
``x`` and ``y`` axes at the fixed altitude ``z = 0`` m, driven by an
acceleration ``(a_x, a_y)`` per axis. A target state is ``[x, y, v_x, v_y]``
(m, m/s); ``(4,)`` is one target, ``(N, 4)`` is N targets stepped by the same
array code. Eq 6.8 over one step ``dT`` (s):

    x(t)   = x(t-1) + v_x(t-1) dT + a_x dT^2 / 2
    y(t)   = y(t-1) + v_y(t-1) dT + a_y dT^2 / 2
    v_x(t) = v_x(t-1) + a_x dT
    v_y(t) = v_y(t-1) + a_y dT

The thesis's position rows print only the increment ``v dT + a dT^2 / 2``;
the previous position is added here (:func:`target_step`), which is what a
constant-acceleration step means.

The thesis says only that the target navigates to a random goal "without
colliding with obstacles". Our steering rule (:func:`steering_acceleration`,
:class:`TargetLimits`):

- the desired velocity points at the goal at ``cruise_speed`` (1.5 m/s, ours),
  slowing linearly inside ``slow_radius`` (2 m) of the goal;
- each sphere whose surface is within ``influence`` (2 m) of the target's
  footprint (its ``radius``, 0.3 m) pushes it away, with a magnitude
  ``repulsion (1/g - 1/influence)`` m/s for a gap ``g``, plus an equal
  sideways push (the away direction turned 90 degrees to the side that
  makes progress towards the goal), so a sphere straight ahead is skirted instead of stalling the
  target in front of it, the known trap of a pure potential field;
- the desired velocity is limited to ``max_speed`` (2 m/s) per axis, the
  acceleration ``(v_desired - v) / response_time`` (0.5 s) to
  ``max_acceleration`` (2 m/s^2) per axis: the control is decoupled, as
  Eq 6.8's, so the speed limit holds per axis too.

All of it is deterministic: the target's path depends only on its start,
goal and the spheres, so a seeded world gives a seeded path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The target's altitude (m, Section 6.2.2).
TARGET_ALTITUDE = 0.0
STATE_DIM = 4


def _finite_positive(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
            math.isfinite(value) and value > 0):
        raise ValueError(f"{owner}.{name} must be a finite positive number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class TargetLimits:
    """The target's steering rule and its limits (module docstring); all ours, in m, m/s, m/s^2, s.

    Cruise 1.5 m/s (a brisk ground robot, and well inside what a quadrotor at a
    few degrees of tilt follows), per-axis limits of 2 m/s and 2 m/s^2, a
    2 m influence range for spheres and a 0.5 s velocity response.
    """

    cruise_speed: float = 1.5
    max_speed: float = 2.0
    max_acceleration: float = 2.0
    response_time: float = 0.5
    influence: float = 2.0
    repulsion: float = 1.0
    slow_radius: float = 2.0
    radius: float = 0.3

    def __post_init__(self) -> None:
        for name in ("cruise_speed", "max_speed", "max_acceleration", "response_time", "influence",
                     "repulsion", "slow_radius", "radius"):
            _finite_positive("TargetLimits", name, getattr(self, name))
        if self.cruise_speed > self.max_speed * math.sqrt(2.0):
            raise ValueError(f"TargetLimits.cruise_speed ({self.cruise_speed!r}) cannot exceed the per-axis "
                             f"max_speed's diagonal ({self.max_speed * math.sqrt(2.0)!r})")


def target_step(state: np.ndarray, acceleration: np.ndarray, dt: float) -> np.ndarray:
    """Eq 6.8 (with the previous position added, module docstring): states ``(..., 4)`` and
    accelerations ``(..., 2)`` (m/s^2, held over the step) -> the states ``dt`` s later."""
    state = np.asarray(state, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    if state.shape[-1:] != (STATE_DIM,) or a.shape[-1:] != (2,):
        raise ValueError(f"state must be (..., 4) [x, y, v_x, v_y] and acceleration (..., 2), "
                         f"got {state.shape} and {a.shape}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    p, v = state[..., :2], state[..., 2:]
    return np.concatenate([p + v * dt + 0.5 * a * dt * dt, v + a * dt], axis=-1)


def desired_velocity(state: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                     limits: TargetLimits) -> np.ndarray:
    """The steering rule's velocity ``(N, 2)`` (m/s) for targets ``(N, 4)``, goals ``(N, 2)`` and the
    spheres of each target's world, ``centres`` ``(N, M, 2 or 3)`` (only x, y used) and ``radii``
    ``(N, M)``: goal attraction plus repulsion and a sideways push from nearby spheres, per-axis
    limited to ``max_speed``."""
    p = state[:, :2]
    to_goal = goal - p
    dist = np.sqrt(to_goal[:, 0] * to_goal[:, 0] + to_goal[:, 1] * to_goal[:, 1])
    heading = to_goal / np.maximum(dist, 1e-9)[:, None]
    speed = limits.cruise_speed * np.minimum(1.0, dist / limits.slow_radius)
    v = heading * speed[:, None]
    if centres.shape[1]:
        # per component, (N, M) each: "away" from every sphere, its length and direction
        away_x, away_y = p[:, 0:1] - centres[:, :, 0], p[:, 1:2] - centres[:, :, 1]
        d = np.sqrt(away_x * away_x + away_y * away_y)
        scale = np.maximum(d, 1e-9)
        unit_x, unit_y = away_x / scale, away_y / scale
        gap = np.maximum(d - radii - limits.radius, 1e-3)
        push = np.where(gap < limits.influence, limits.repulsion * (1.0 / gap - 1.0 / limits.influence), 0.0)
        # "away" turned by 90 deg, (-unit_y, unit_x), to whichever side makes progress towards the goal
        side = np.sign(-unit_y * heading[:, 0:1] + unit_x * heading[:, 1:2])
        side = np.where(side == 0.0, 1.0, side)
        pushed = np.stack([(unit_x + -unit_y * side) * push, (unit_y + unit_x * side) * push], axis=-1)
        v = v + np.add.reduce(pushed, axis=1)
    return np.minimum(np.maximum(v, -limits.max_speed), limits.max_speed)           # np.clip's numbers


def steering_acceleration(state: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                          limits: TargetLimits) -> np.ndarray:
    """Per-axis acceleration ``(N, 2)`` (m/s^2) towards :func:`desired_velocity`, within
    ``max_acceleration`` (the decoupled x/y control of Eq 6.8)."""
    v_d = desired_velocity(state, goal, centres, radii, limits)
    a = (v_d - state[:, 2:]) / limits.response_time
    return np.minimum(np.maximum(a, -limits.max_acceleration), limits.max_acceleration)


class Targets:
    """N targets stepped together: :func:`steering_acceleration` then :func:`target_step`.

    ``state`` ``(N, 4)``, ``goal`` ``(N, 2)``; the spheres ``centres`` ``(N, M, 3)`` and
    ``radii`` ``(N, M)`` are those of each target's world.
    """

    def __init__(self, start: np.ndarray, goal: np.ndarray, limits: TargetLimits | None = None) -> None:
        start = np.atleast_2d(np.asarray(start, dtype=float))
        goal = np.atleast_2d(np.asarray(goal, dtype=float))
        if start.shape[-1] != 2 or goal.shape != start.shape or not (np.all(np.isfinite(start))
                                                                    and np.all(np.isfinite(goal))):
            raise ValueError(f"start and goal must be finite (N, 2) arrays of the same shape, "
                             f"got {start.shape} and {goal.shape}")
        self.limits = TargetLimits() if limits is None else limits
        self.state = np.concatenate([start, np.zeros_like(start)], axis=1)
        self.goal = goal

    def step(self, dt: float, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Advance every target by ``dt`` s; returns the new states ``(N, 4)``."""
        a = steering_acceleration(self.state, self.goal, centres, radii, self.limits)
        self.state = target_step(self.state, a, dt)
        return self.state

    @property
    def position(self) -> np.ndarray:
        """3-D positions ``(N, 3)`` at :data:`TARGET_ALTITUDE`."""
        return np.concatenate([self.state[:, :2], np.full((len(self.state), 1), TARGET_ALTITUDE)], axis=1)

    def goal_distance(self) -> np.ndarray:
        """Distance ``(N,)`` from each target to its goal (m, in the plane)."""
        d = self.goal - self.state[:, :2]
        return np.sqrt(np.sum(d * d, axis=-1))
