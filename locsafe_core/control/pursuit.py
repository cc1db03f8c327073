"""A hand-written pursuit tracker for the Chapter 6 task: the yardstick that shows it can be done.

The tracking task of :mod:`locsafe_core.envs.tracking` commands collective
thrust and body rates. This controller (ours; the thesis has no scripted
tracker) reads only what the student's state vector also holds, the tracker's
velocity ``v`` and attitude ``q`` and the target's relative position ``r`` and
velocity ``v_t`` (the last 13 numbers of either observation), and flies:

1. **where to be**: ``standoff`` metres short of the target along the
   horizontal line of sight, at the target's altitude;
2. **what acceleration** (a PD law on that point, world frame, z up):
   ``a_d = k_p e + k_d (v_t - v) + g e_z`` with ``e`` the position error;
3. **thrust and attitude** (geometric control on SO(3), as in Lee, Leok and
   McClamroch 2010): the body z axis along ``a_d``, so ``f_T = m |a_d|``; the
   body x axis (the camera's axis) turned toward the target in yaw;
4. **body rates** proportional to the attitude error
   ``e_R = (R_d^T R - R^T R_d)^vee / 2``: ``w = -k_R e_R``.

Thrust and rates are then written as the task's action in ``[-1, 1]^4``
(:func:`~locsafe_core.envs.tracking.rate_command` inverted) and clipped.
It does not see the spheres, so it does not avoid them: the obstacles are what
a learnt tracker can do better. It has SB3's ``predict`` signature so that the
evaluation of :mod:`locsafe_core.experiments.ch6.evaluation` flies it as it
flies a trained policy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..sim.quadrotor import FLIGHTMARE_QUADROTOR, QuadrotorParams
from ..sim.quaternion import to_rotation_matrix

#: Columns of the 13-number state ``[v, q, r, v_t]`` at the end of both tracking observations.
STATE_COLUMNS = 13


@dataclass(frozen=True)
class PursuitGains:
    """The pursuit law's gains (ours, tuned by hand on the training tasks)."""

    standoff: float = 2.5        # m behind the target, inside the [1, 4] m band
    k_position: float = 2.0      # 1/s^2
    k_velocity: float = 2.5      # 1/s
    k_attitude: float = 6.0      # 1/s


class PursuitTracker:
    """The pursuit law of the module docstring on batched tracking observations."""

    def __init__(self, body_rate_limit: tuple[float, float, float], gains: PursuitGains = PursuitGains(),
                 params: QuadrotorParams = FLIGHTMARE_QUADROTOR) -> None:
        self.gains = gains
        self._mass, self._gravity = params.mass, params.gravity
        self._thrust_unit = params.mass * params.gravity - 4.0 * params.thrust_coefficient * params.motor_speed_min ** 2
        self._rate_limit = np.asarray(body_rate_limit, dtype=float)

    def act(self, state: np.ndarray) -> np.ndarray:
        """Actions ``(N, 4)`` in ``[-1, 1]`` for the state vectors ``(N, 13)`` ``[v, q, r, v_t]``."""
        s = np.asarray(state, dtype=float)
        if s.ndim != 2 or s.shape[1] != STATE_COLUMNS:
            raise ValueError(f"PursuitTracker needs state vectors of shape (N, {STATE_COLUMNS}), got {s.shape}")
        g = self.gains
        v, q, rel, v_target = s[:, 0:3], s[:, 3:7], s[:, 7:10], s[:, 10:13]
        horizontal = np.linalg.norm(rel[:, :2], axis=1, keepdims=True) + 1e-9
        error = rel.copy()
        error[:, :2] -= g.standoff * rel[:, :2] / horizontal
        accel = g.k_position * error + g.k_velocity * (v_target - v)
        accel[:, 2] += self._gravity
        norm = np.linalg.norm(accel, axis=1, keepdims=True)
        thrust = self._mass * norm[:, 0]
        z_d = accel / norm
        yaw = np.arctan2(rel[:, 1], rel[:, 0])
        heading = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
        y_d = np.cross(z_d, heading)
        y_d /= np.linalg.norm(y_d, axis=1, keepdims=True)
        r_d = np.stack([np.cross(y_d, z_d), y_d, z_d], axis=2)
        r = to_rotation_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
        skew = np.einsum("nji,njk->nik", r_d, r) - np.einsum("nji,njk->nik", r, r_d)
        e_r = 0.5 * np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
        rates = -g.k_attitude * e_r
        action = np.concatenate([((thrust - self._mass * self._gravity) / self._thrust_unit)[:, None],
                                 rates / self._rate_limit], axis=1)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3's ``predict``: the teacher's ``Box`` observation or the student's ``Dict``."""
        state = observation["state"] if isinstance(observation, dict) else np.asarray(observation)[:, -STATE_COLUMNS:]
        return self.act(state), None
