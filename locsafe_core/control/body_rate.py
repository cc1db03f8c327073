"""Body-rate controller: collective thrust and body rates in, rotor speeds out (last line of Eq 5.19).

This is the innermost loop of the cascade of Fig 5.5 and, on its own, the
low-level controller of Chapter 6, whose policies command
``a = [f_T, w_x, w_y, w_z]``. With ``e_w = w - w_d`` (measured minus desired
body rate, rad/s) it computes, per axis,

    alpha_d = -K_wP e_w - K_wI int(e_w) dt - K_wD d(w)/dt,
    tau_d   = J alpha_d + w x J w,

so the gains are in **angular-acceleration units** (``K_wP`` in 1/s,
``K_wI`` in 1/s^2, ``K_wD`` dimensionless) and the same gains suit any
vehicle; the inertia ``J`` turns them into torques. The term ``w x J w``
cancels the gyroscopic term of Eq 5.1, so each axis sees the plain double
integrator-like plant ``J dw/dt = tau``.

- The derivative acts on the **measured** rate (the thesis's ``d e_w / dt``
  with the command's derivative left out), so a step in the command does not
  kick the motors. It is a backward difference over the control period; the
  first call after a reset has none.
- **Anti-windup**: the integral of ``e_w`` is clamped per axis to
  ``integral_limit`` (rad), and an axis's integral is frozen on every step
  at which the mixer had to cut that axis's torque back (conditional
  integration; roll and pitch share one cut-back factor, yaw has its own).

``[f, tau_d]`` then goes through the :class:`~locsafe_core.control.mixer.Mixer`.
The controller is batched: a state ``(N, 17)`` carries ``N`` vehicles, each with
its own integral and last measured rate; ``(17,)`` is one vehicle. The law is
written once, on components (:meth:`BodyRateController.rate_law`): Python
floats for one vehicle, ``(N,)`` arrays for ``N``
(:mod:`~locsafe_core.control.componentwise`), so one vehicle runs at plain-Python
speed and gets exactly what it would get inside a batch.

:meth:`BodyRateController.fly` runs the controller and the dynamics together
for ``k`` control periods under one held command (a policy slower than the
rate loop, as in Chapter 6), keeping the state and the memory in component
form from the first period to the last.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..sim import quadrotor as quad
from .componentwise import ARRAY, SCALAR, Arithmetic, columns, command_components, stack, state_components
from .mixer import Mixed, Mixer, MixerOutput


def _positive_triple(name: str, value, *, allow_zero: bool) -> tuple[float, float, float]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,))
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if np.any(bad):
        need = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be {need} and finite per axis, got {value!r}")
    return tuple(float(a) for a in arr)


def check_dt(dt: float) -> float:
    """``dt`` as a float, or a ValueError naming it."""
    if isinstance(dt, bool) or not (isinstance(dt, (int, float, np.floating)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    return float(dt)


@dataclass(frozen=True)
class BodyRateGains:
    """Gains of the rate loop (Eq 5.19, last line), per body axis ``(x, y, z)``.

    ``proportional`` K_wP (1/s) sets the loop's bandwidth: on the plant
    ``dw/dt = alpha`` the closed loop is about ``1 / (s / K_wP + 1)``;
    ``integral`` K_wI (1/s^2) removes a steady torque offset;
    ``derivative`` K_wD (dimensionless) damps the motor lag;
    ``integral_limit`` (rad) is the anti-windup clamp on ``int(e_w) dt``.
    """

    proportional: tuple[float, float, float] = (25.0, 25.0, 10.0)
    integral: tuple[float, float, float] = (5.0, 5.0, 2.0)
    derivative: tuple[float, float, float] = (0.3, 0.3, 0.0)
    integral_limit: tuple[float, float, float] = (0.5, 0.5, 0.5)
    gyroscopic_feedforward: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "proportional", _positive_triple("proportional", self.proportional, allow_zero=False))
        object.__setattr__(self, "integral", _positive_triple("integral", self.integral, allow_zero=True))
        object.__setattr__(self, "derivative", _positive_triple("derivative", self.derivative, allow_zero=True))
        object.__setattr__(self, "integral_limit",
                           _positive_triple("integral_limit", self.integral_limit, allow_zero=False))


class RateLoopState:
    """Per-vehicle memory of the rate loop: ``integral`` ``(N, 3)`` (rad), the last measured
    rate ``previous_rate`` ``(N, 3)`` (rad/s) and ``has_previous`` ``(N,)`` (bool).

    For one vehicle the controller keeps these as floats between its steps and
    builds the arrays only when they are read, so reading, assigning or
    writing into them behaves as for ``N`` vehicles.
    """

    def __init__(self, integral: np.ndarray, previous_rate: np.ndarray, has_previous: np.ndarray | None = None) -> None:
        self._integral, self._previous_rate = integral, previous_rate
        self._has_previous = np.zeros(integral.shape[0], dtype=bool) if has_previous is None else has_previous
        self._floats: tuple[list, list] | None = None  # one vehicle's memory, newer than the arrays

    @classmethod
    def zeros(cls, n: int) -> "RateLoopState":
        return cls(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, dtype=bool))

    def _arrays(self) -> None:
        if self._floats is not None:
            integral, rate = self._floats
            self._integral, self._previous_rate = np.array([integral]), np.array([rate])
            self._has_previous = np.ones(1, dtype=bool)
            self._floats = None

    @property
    def integral(self) -> np.ndarray:
        self._arrays()
        return self._integral

    @integral.setter
    def integral(self, value: np.ndarray) -> None:
        self._arrays()
        self._integral = value

    @property
    def previous_rate(self) -> np.ndarray:
        self._arrays()
        return self._previous_rate

    @previous_rate.setter
    def previous_rate(self, value: np.ndarray) -> None:
        self._arrays()
        self._previous_rate = value

    @property
    def has_previous(self) -> np.ndarray:
        self._arrays()
        return self._has_previous

    @has_previous.setter
    def has_previous(self, value: np.ndarray) -> None:
        self._arrays()
        self._has_previous = value

    @property
    def n(self) -> int:
        return 1 if self._floats is not None else self._integral.shape[0]

    def components(self, ops: Arithmetic) -> tuple[Sequence, Sequence, Any]:
        """``(integral, previous_rate, has_previous)`` as components (floats for one vehicle)."""
        if ops is SCALAR:
            if self._floats is not None:
                integral, rate = self._floats
                return integral, rate, True
            return self._integral.tolist()[0], self._previous_rate.tolist()[0], bool(self._has_previous[0])
        self._arrays()
        return list(self._integral.T), list(self._previous_rate.T), self._has_previous

    def store(self, integral: Sequence, rate: Sequence, ops: Arithmetic) -> None:
        """Keep ``integral`` and the measured ``rate`` (components) for the next step."""
        if ops is SCALAR:
            self._floats = (integral, rate)
        else:
            n = self.n
            self._integral, self._previous_rate = stack(integral, n), stack(rate, n)
            self._has_previous = np.ones(n, dtype=bool)


@dataclass
class RateCommand:
    """What one call of :meth:`BodyRateController.command` decided, per vehicle."""

    motor_speed: np.ndarray     # (N, 4) rad/s (or (4,) for one vehicle)
    torque: np.ndarray          # (N, 3) demanded body torque tau_d (N m) (or (3,))
    mixer: MixerOutput          # keeps the vehicle axis, (1, ...) for one vehicle


class BodyRateController:
    """Rate PID of Eq 5.19 (last line) followed by the mixer; see the module docstring.

    ``params``: :class:`~locsafe_core.sim.quadrotor.QuadrotorParams`; ``dt``:
    control period (s), the time between calls of :meth:`command`.
    """

    def __init__(self, params=None, gains: BodyRateGains | None = None, dt: float = 0.002) -> None:
        self.params = quad.FLIGHTMARE_QUADROTOR if params is None else params
        self.gains = BodyRateGains() if gains is None else gains
        self.dt = check_dt(dt)
        self.mixer = Mixer(self.params)
        self.inertia = np.asarray(self.params.inertia, dtype=float)
        self._inertia = tuple(float(j) for j in self.inertia)
        self.memory: RateLoopState | None = None

    def reset(self, n: int = 1) -> None:
        """Forget every integral and derivative memory; the next calls carry ``n`` vehicles."""
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ValueError(f"n must be a positive number of vehicles, got {n!r}")
        self.memory = RateLoopState.zeros(int(n))

    def reset_vehicles(self, which: np.ndarray) -> None:
        """Clear the memory of the vehicles selected by ``which`` (bool mask ``(N,)`` or indices)."""
        if self.memory is None:
            return
        self.memory.integral[which] = 0.0
        self.memory.previous_rate[which] = 0.0
        self.memory.has_previous[which] = False

    def _memory_for(self, n: int) -> RateLoopState:
        if self.memory is None:
            self.reset(n)
        elif self.memory.n != n:
            raise ValueError(f"controller holds memory for {self.memory.n} vehicle(s) but was given {n}; "
                             f"call reset({n}) first")
        return self.memory

    def rate_law(self, rate: Sequence, rate_d: Sequence, integral: Sequence, previous_rate: Sequence,
                 has_previous, ops: Arithmetic = SCALAR) -> tuple[tuple, tuple]:
        """Eq 5.19, last line, on components: ``(tau_d, candidate integral)``, three of each.

        ``rate``, ``rate_d`` (rad/s), ``integral`` (rad) and ``previous_rate`` are
        ``(x, y, z)`` components, floats for one vehicle (``ops`` :data:`SCALAR`) or
        ``(N,)`` arrays (:data:`ARRAY`); ``has_previous`` is a bool or ``(N,)`` bools, and the
        Python ``True`` says every vehicle has a previous rate. Nothing is stored.
        """
        g, dt, clip, where = self.gains, self.dt, ops.clip, ops.where
        (kpx, kpy, kpz), (kix, kiy, kiz), (kdx, kdy, kdz) = g.proportional, g.integral, g.derivative
        (lx, ly, lz), (jx, jy, jz) = g.integral_limit, self._inertia
        wx, wy, wz = rate
        # e_w = w - w_d, its integral clamped to the anti-windup limit
        ex, ey, ez = wx - rate_d[0], wy - rate_d[1], wz - rate_d[2]
        ix, iy, iz = (clip(integral[0] + ex * dt, -lx, lx), clip(integral[1] + ey * dt, -ly, ly),
                      clip(integral[2] + ez * dt, -lz, lz))
        # backward difference of the measured rate (none on the first call after a reset)
        dx, dy, dz = (wx - previous_rate[0]) / dt, (wy - previous_rate[1]) / dt, (wz - previous_rate[2]) / dt
        if has_previous is not True:  # True: every vehicle has one, nothing to select
            dx, dy, dz = where(has_previous, dx, 0.0), where(has_previous, dy, 0.0), where(has_previous, dz, 0.0)
        # tau_d = J alpha_d, alpha_d = -K_wP e_w - K_wI int(e_w) - K_wD d(w)/dt
        tau_x = -(kpx * ex + kix * ix + kdx * dx) * jx
        tau_y = -(kpy * ey + kiy * iy + kdy * dy) * jy
        tau_z = -(kpz * ez + kiz * iz + kdz * dz) * jz
        if g.gyroscopic_feedforward:  # + w x J w, written out
            jwx, jwy, jwz = wx * jx, wy * jy, wz * jz
            tau_x, tau_y, tau_z = (tau_x + (wy * jwz - wz * jwy), tau_y + (wz * jwx - wx * jwz),
                                   tau_z + (wx * jwy - wy * jwx))
        return (tau_x, tau_y, tau_z), (ix, iy, iz)

    def period(self, rate: Sequence, thrust, rate_d: Sequence, integral: Sequence, previous_rate: Sequence,
               has_previous, ops: Arithmetic) -> tuple[tuple, Mixed, tuple]:
        """One control period on components, the memory passed in rather than kept: rate law,
        mixer, conditional integration. Returns ``(tau_d, mixed, integral)``, the last being the
        integral to keep; the rate to keep is ``rate`` itself."""
        tau, candidate = self.rate_law(rate, rate_d, integral, previous_rate, has_previous, ops)
        mixed = self.mixer.allocate(thrust, *tau, ops=ops)
        # conditional integration: an axis whose torque the mixer cut back keeps its integral
        # (a scale that is the float 1.0 cut nothing back for any vehicle: nothing to select)
        cut_rp, cut_yaw = mixed.roll_pitch_scale < 1.0, mixed.yaw_scale < 1.0
        where, (ix, iy, iz) = ops.where, candidate
        if cut_rp is not False:
            ix, iy = where(cut_rp, integral[0], ix), where(cut_rp, integral[1], iy)
        if cut_yaw is not False:
            iz = where(cut_yaw, integral[2], iz)
        return tau, mixed, (ix, iy, iz)

    def control(self, x: Sequence, thrust, rate_d: Sequence, ops: Arithmetic, n: int) -> tuple[tuple, Mixed]:
        """One control period on components of the state ``x`` (17), the thrust and the rates:
        rate law, mixer, conditional integration; returns ``(tau_d, mixed)`` and advances the memory."""
        memory = self._memory_for(n)
        rate = (x[10], x[11], x[12])
        tau, mixed, integral = self.period(rate, thrust, rate_d, *memory.components(ops), ops)
        memory.store(integral, rate, ops)
        return tau, mixed

    def fly(self, sim: quad.Quadrotor, state: np.ndarray, collective_thrust, body_rate_d, steps: int) -> np.ndarray:
        """The state(s) after ``steps`` control periods of this controller and ``sim``'s dynamics
        with the command (collective thrust ``f`` and body rates ``w_d``, shaped as for
        :meth:`command`) held: the numbers, state and memory, of ``steps`` rounds of
        ``state = sim.step(state, self(state, f, w_d))``, with the state kept in component form
        in between (:meth:`~locsafe_core.sim.quadrotor.Quadrotor.closed_loop`; the Chapter 6
        policies act every 10 control periods so). ``sim.dt`` should be this controller's ``dt``.

        The state and the command are checked once, on entry; a state that turns non-finite
        on the way is a ``ValueError`` at the end, and the memory is then left as it was.
        """
        state = np.asarray(state, dtype=float)
        if state.ndim not in (1, 2) or state.shape[-1] != quad.STATE_DIM:
            raise ValueError(f"state must have shape ({quad.STATE_DIM},) or (N, {quad.STATE_DIM}), got {state.shape}")
        ops, n = (SCALAR, 1) if state.ndim == 1 else (ARRAY, state.shape[0])
        thrust = command_components("collective_thrust", collective_thrust, n, 0, ops)
        rate_d = command_components("body_rate_d", body_rate_d, n, 3, ops)
        memory = self._memory_for(n)
        integral, previous_rate, has_previous = memory.components(ops)
        if ops is ARRAY and has_previous.all():
            has_previous = True
        sqrt, period = ops.sqrt, self.period
        kept = [integral, previous_rate, has_previous]

        def law(x: list) -> list:
            rate = (x[10], x[11], x[12])
            mixed, kept[0] = period(rate, thrust, rate_d, *kept, ops)[1:]
            kept[1], kept[2] = rate, True
            s1, s2, s3, s4 = mixed.squared
            return [sqrt(s1), sqrt(s2), sqrt(s3), sqrt(s4)]

        out = sim.closed_loop(state, law, steps)
        memory.store(kept[0], kept[1], ops)
        return out

    def torque(self, state: np.ndarray, body_rate_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(tau_d, candidate integral)`` for a ``(N, 17)`` state; does not update the memory."""
        n = state.shape[0]
        integral, previous_rate, has_previous = self._memory_for(n).components(ARRAY)
        rate = list(state[:, quad.BODY_RATE].T)
        tau, candidate = self.rate_law(rate, list(body_rate_d.T), integral, previous_rate, has_previous, ARRAY)
        return stack(tau, n), stack(candidate, n)

    def command(self, state: np.ndarray, collective_thrust, body_rate_d) -> RateCommand:
        """Rotor speeds for collective thrust ``f`` (N; ``()`` or ``(N,)``) and body rates
        ``w_d`` (rad/s; ``(3,)`` or ``(N, 3)``) at ``state`` ``(17,)`` or ``(N, 17)``.

        Advances the integral and derivative memory by one control period.
        """
        x, n, ops = state_components(state, quad.STATE_DIM)
        thrust = command_components("collective_thrust", collective_thrust, n, 0, ops)
        rate_d = command_components("body_rate_d", body_rate_d, n, 3, ops)
        tau, mixed = self.control(x, thrust, rate_d, ops, n)
        mixer = mixed.output(ops, n)
        if ops is SCALAR:
            return RateCommand(motor_speed=mixer.motor_speed[0], torque=np.array(tau), mixer=mixer)
        return RateCommand(motor_speed=mixer.motor_speed, torque=stack(tau, n), mixer=mixer)

    def command_batch(self, states: np.ndarray, thrust: np.ndarray, rate_d: np.ndarray) -> RateCommand:
        """:meth:`command` for checked ``(N, 17)`` states, ``(N,)`` or ``(1,)`` thrust and
        ``(N, 3)`` or ``(1, 3)`` rates (no validation; outputs keep the vehicle axis)."""
        n = states.shape[0]
        tau, mixed = self.control(columns(states), thrust, list(rate_d.T), ARRAY, n)
        return RateCommand(motor_speed=(mixer := mixed.output(ARRAY, n)).motor_speed, torque=stack(tau, n),
                           mixer=mixer)

    def __call__(self, state: np.ndarray, collective_thrust, body_rate_d) -> np.ndarray:
        """Rotor speeds ``(4,)`` or ``(N, 4)`` (rad/s); see :meth:`command`."""
        x, n, ops = state_components(state, quad.STATE_DIM)
        thrust = command_components("collective_thrust", collective_thrust, n, 0, ops)
        rate_d = command_components("body_rate_d", body_rate_d, n, 3, ops)
        return self.control(x, thrust, rate_d, ops, n)[1].motor_speed(ops, n)
