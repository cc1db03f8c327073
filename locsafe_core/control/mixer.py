"""The mixer: collective thrust and body torques to four rotor speeds (thesis Section 5.3.3).

Eq 5.3 and 5.5 make the collective thrust and the three body torques linear
in the squared rotor speeds, ``[f, tau_x, tau_y, tau_z] = A @ Omega**2``,
with ``A`` the quadrotor's :attr:`~locsafe_core.sim.quadrotor.QuadrotorParams.allocation_matrix`.
The mixer inverts that matrix. The motor order and spin directions live only
in ``A``; nothing here knows which rotor sits where.

A wrench the motors cannot produce is cut back in a fixed order of priority,
per vehicle:

1. **thrust**: the squared speeds of the thrust-only solution are clipped to
   ``[Omega_min**2, Omega_max**2]`` (a symmetric quadrotor spins all four
   equally, so this clips the collective thrust to its feasible range);
2. **roll and pitch torque**: scaled by the largest factor in ``[0, 1]`` that
   keeps every rotor inside its limits on top of (1); the direction of the
   torque is kept, only its size shrinks;
3. **yaw torque**: scaled the same way on top of (1) and (2), so yaw is
   given up first (a quadrotor steers yaw weakly and a yaw error is harmless
   for the position loop);
4. a final clip of the squared speeds, which only removes round-off.

Inside the limits the mixer is the exact inverse of ``A``.

:meth:`Mixer.allocate` is the policy itself, written on components (floats
for one vehicle, ``(N,)`` arrays for ``N``; :mod:`~locsafe_core.control.componentwise`),
so that each vehicle's speeds do not depend on the batch it is mixed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Sequence

import numpy as np

from .componentwise import ARRAY, SCALAR, Arithmetic, check_finite, columns, stack

__all__ = ["Mixer", "MixerOutput", "Mixed", "check_finite"]


@dataclass
class MixerOutput:
    """One mixing step for ``N`` vehicles (``...`` is the caller's batch shape)."""

    motor_speed: np.ndarray      # (..., 4) rad/s
    wrench: np.ndarray           # (..., 4) [f, tau_x, tau_y, tau_z] the speeds really produce
    saturated: np.ndarray        # (...,) bool: some part of the demand was cut back
    torque_scale: np.ndarray     # (..., 2) factors kept of roll/pitch and of yaw torque


class Mixed(NamedTuple):
    """:meth:`Mixer.allocate` on components: floats for one vehicle, ``(N,)`` arrays for ``N``."""

    squared: list                # Omega_i^2 of the four rotors ((rad/s)^2)
    saturated: Any               # some part of the demand was cut back
    roll_pitch_scale: Any        # factor kept of the roll/pitch torque
    yaw_scale: Any               # factor kept of the yaw torque
    allocation: tuple            # the rows of A

    def motor_speed(self, ops: Arithmetic, n: int) -> np.ndarray:
        """Rotor speeds (rad/s), ``(4,)`` for one vehicle (``ops`` :data:`SCALAR`), else ``(n, 4)``."""
        speed = [ops.sqrt(s) for s in self.squared]
        return np.array(speed) if ops is SCALAR else stack(speed, n)

    def wrench(self) -> list:
        """``[f, tau_x, tau_y, tau_z]`` the speeds produce, ``A Omega^2``."""
        s1, s2, s3, s4 = self.squared
        return [s1 * a1 + s2 * a2 + s3 * a3 + s4 * a4 for a1, a2, a3, a4 in self.allocation]

    def output(self, ops: Arithmetic, n: int) -> MixerOutput:
        """As a :class:`MixerOutput` with the vehicle axis ``(n, ...)`` (``n`` is 1 for one vehicle)."""
        speed = self.motor_speed(ops, n)
        if ops is SCALAR:
            return MixerOutput(motor_speed=speed[None], wrench=np.array([self.wrench()]),
                               saturated=np.array([self.saturated]),
                               torque_scale=np.array([[self.roll_pitch_scale, self.yaw_scale]]))
        return MixerOutput(motor_speed=speed, wrench=stack(self.wrench(), n),
                           saturated=np.broadcast_to(self.saturated, (n,)).copy(),
                           torque_scale=stack((self.roll_pitch_scale, self.yaw_scale), n))


def _largest_scale(ops: Arithmetic, base: Sequence, delta: Sequence, lo: float, hi: float):
    """Largest ``s`` in ``[0, 1]`` with ``lo <= base_i + s * delta_i <= hi`` on every rotor ``i``.

    ``base`` must already be inside the limits.
    """
    # the whole of delta fits on every rotor: then s is exactly 1 and nothing is divided
    (b1, b2, b3, b4), (d1, d2, d3, d4) = base, delta
    up1, up2, up3, up4 = hi - b1, hi - b2, hi - b3, hi - b4
    down1, down2, down3, down4 = lo - b1, lo - b2, lo - b3, lo - b4
    if ops.every((up1 >= d1) & (down1 <= d1) & (up2 >= d2) & (down2 <= d2)
                 & (up3 >= d3) & (down3 <= d3) & (up4 >= d4) & (down4 <= d4)):
        return 1.0
    where, ratios = ops.where, []
    for up, down, d in zip((up1, up2, up3, up4), (down1, down2, down3, down4), delta):
        room = where(d > 0, up, down)  # signed distance to the limit being approached
        # room / d where the rotor moves (d + (d == 0) is d there, 1 elsewhere), no limit where not
        ratios.append(where(d != 0, room / (d + (d == 0)), math.inf))
    r1, r2, r3, r4 = ratios
    return ops.clip(ops.minimum(ops.minimum(r1, r2), ops.minimum(r3, r4)), 0.0, 1.0)


def _whole(scale) -> bool:
    """Whether ``scale`` is the float 1.0 (for every vehicle): then ``scale * d`` is ``d``,
    bit for bit, and the product can be skipped."""
    return type(scale) is float and scale == 1.0


class Mixer:
    """Inverse of ``params.allocation_matrix`` with the saturation policy of the module docstring.

    ``params`` is a :class:`~locsafe_core.sim.quadrotor.QuadrotorParams`.
    """

    def __init__(self, params) -> None:
        self.params = params
        self.allocation = np.asarray(params.allocation_matrix, dtype=float)
        if self.allocation.shape != (4, 4):
            raise ValueError(f"allocation_matrix must be (4, 4), got {self.allocation.shape}")
        self.inverse = np.linalg.inv(self.allocation)
        self.speed_min = float(params.motor_speed_min)
        self.speed_max = float(params.motor_speed_max)
        # the columns of A^-1 (squared speeds per unit of f, tau_x, tau_y, tau_z) and the rows of A
        self._per_unit = tuple(tuple(float(v) for v in column) for column in self.inverse.T)
        self._rows = tuple(tuple(float(v) for v in row) for row in self.allocation)

    @property
    def thrust_range(self) -> tuple[float, float]:
        """Collective thrust (N) with all four rotors at their minimum and at their maximum speed."""
        row = self.allocation[0].sum()
        return float(row * self.speed_min**2), float(row * self.speed_max**2)

    def allocate(self, f, tau_x, tau_y, tau_z, ops: Arithmetic = SCALAR) -> Mixed:
        """Squared rotor speeds for ``[f, tau_x, tau_y, tau_z]``, cut back in the order of the
        module docstring; components are floats (``ops`` :data:`SCALAR`) or ``(N,)`` arrays
        (:data:`ARRAY`), and ``i = 1..4`` are the rotors."""
        lo, hi, clip = self.speed_min**2, self.speed_max**2, ops.clip
        # squared speeds per unit of f, tau_x, tau_y, tau_z: the columns of A^-1
        (f1, f2, f3, f4), (x1, x2, x3, x4), (y1, y2, y3, y4), (z1, z2, z3, z4) = self._per_unit
        # 1. thrust alone, clipped to the motor range
        t1, t2, t3, t4 = f * f1, f * f2, f * f3, f * f4
        b1, b2, b3, b4 = clip(t1, lo, hi), clip(t2, lo, hi), clip(t3, lo, hi), clip(t4, lo, hi)
        thrust_clipped = (b1 != t1) | (b2 != t2) | (b3 != t3) | (b4 != t4)
        # 2. roll and pitch torque on top, scaled down to fit
        r1, r2, r3, r4 = (tau_x * x1 + tau_y * y1, tau_x * x2 + tau_y * y2,
                          tau_x * x3 + tau_y * y3, tau_x * x4 + tau_y * y4)
        s_rp = _largest_scale(ops, (b1, b2, b3, b4), (r1, r2, r3, r4), lo, hi)
        if not _whole(s_rp):
            r1, r2, r3, r4 = s_rp * r1, s_rp * r2, s_rp * r3, s_rp * r4
        b1, b2, b3, b4 = b1 + r1, b2 + r2, b3 + r3, b4 + r4
        # 3. yaw torque on top of both, scaled down to fit
        w1, w2, w3, w4 = tau_z * z1, tau_z * z2, tau_z * z3, tau_z * z4
        s_yaw = _largest_scale(ops, (b1, b2, b3, b4), (w1, w2, w3, w4), lo, hi)
        if not _whole(s_yaw):
            w1, w2, w3, w4 = s_yaw * w1, s_yaw * w2, s_yaw * w3, s_yaw * w4
        # 4. a last clip, which only removes round-off
        squared = [clip(b1 + w1, lo, hi), clip(b2 + w2, lo, hi), clip(b3 + w3, lo, hi), clip(b4 + w4, lo, hi)]
        saturated = thrust_clipped | (s_rp < 1.0) | (s_yaw < 1.0)
        return Mixed(squared, saturated, s_rp, s_yaw, self._rows)

    def mix(self, wrench: np.ndarray) -> MixerOutput:
        """Rotor speeds for ``wrench`` ``(..., 4)`` = ``[f (N), tau_x, tau_y, tau_z (N m)]``."""
        wrench = np.asarray(wrench, dtype=float)
        if wrench.shape[-1:] != (4,):
            raise ValueError(f"wrench must have shape (..., 4) = [f, tau_x, tau_y, tau_z], got {wrench.shape}")
        check_finite("wrench", wrench)
        batch = wrench.shape[:-1]
        out = self.mix_batch(wrench.reshape(-1, 4))
        return MixerOutput(motor_speed=out.motor_speed.reshape(*batch, 4), wrench=out.wrench.reshape(*batch, 4),
                           saturated=out.saturated.reshape(batch), torque_scale=out.torque_scale.reshape(*batch, 2))

    def mix_batch(self, u: np.ndarray) -> MixerOutput:
        """:meth:`mix` for a checked, finite ``(N, 4)`` wrench (no validation, no reshaping)."""
        return self.allocate(*columns(u), ops=ARRAY).output(ARRAY, u.shape[0])

    def __call__(self, wrench: np.ndarray) -> np.ndarray:
        """Rotor speeds ``(..., 4)`` (rad/s) for ``wrench`` ``(..., 4)``."""
        return self.mix(wrench).motor_speed
