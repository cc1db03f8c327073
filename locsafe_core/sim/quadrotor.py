"""Quadrotor rigid-body dynamics (thesis Section 5.2.1, Eq 5.1-5.5), batched over vehicles.

A state is 17 numbers ``[p, q, v, omega, Omega]`` (Eq 5.1):

- ``p`` position (m) and ``v`` velocity (m/s) in the world frame (z up);
- ``q`` the attitude, a unit quaternion ``[w, x, y, z]`` taking body-frame
  vectors to the world frame (:mod:`locsafe_core.sim.quaternion`);
- ``omega`` the body rates (rad/s) in the body frame (x forward, y left, z up);
- ``Omega`` the four rotor speeds (rad/s), in the motor order of
  :mod:`locsafe_core.sim.quadrotor_params`.

``(17,)`` is one vehicle, ``(N, 17)`` (or any ``(..., 17)``) is N vehicles
stepped by the same vectorised code; there is no loop over vehicles. The
input is four commanded rotor speeds ``Omega_cmd`` (rad/s), ``(..., 4)``.

Eq 5.1 written out (``R`` the rotation matrix of ``q``, ``J = diag(J_x, J_y, J_z)``):

- ``p' = v``
- ``q' = q ⊗ [0, omega / 2]``
- ``v' = R (f_prop + f_drag) / m + g``, with ``f_prop = [0, 0, c_l sum Omega_i^2]``
  (Eq 5.3, 5.5) and the body-frame linear drag ``f_drag = -diag(k_v) R^T v`` (Eq 5.4)
- ``omega' = J^{-1} (tau_prop - omega × J omega)``, with ``tau_prop`` the arm
  moments ``sum r_P,i × f_i`` plus the rotor drag torques ``± c_d Omega_i^2`` (Eq 5.3, 5.5)
- ``Omega' = (Omega_cmd - Omega) / k_mot``

Thrust and torques come from the rotor speeds in the state, so a change of
command reaches the vehicle through the motor lag.

:class:`Quadrotor` integrates this with the thesis's semi-implicit Euler at
2 ms (rates first, then positions and attitude with the new rates) or with
classic RK4. Every formula is written out component by component: the
arithmetic for one vehicle is the same sequence of IEEE operations as for
each vehicle of a batch, so a batched step equals N single steps bit for bit.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Callable, Literal, NamedTuple, Sequence

import numpy as np

from .quadrotor_params import FLIGHTMARE_QUADROTOR, GRAVITY, MOTOR_NAMES, QuadrotorParams, flightmare_quadrotor

__all__ = [
    "STATE_DIM", "POSITION", "ATTITUDE", "VELOCITY", "BODY_RATE", "MOTOR_SPEED",
    "QuadrotorParams", "FLIGHTMARE_QUADROTOR", "GRAVITY", "MOTOR_NAMES", "flightmare_quadrotor",
    "hover_state", "validate_state", "clip_motor_command", "state_derivative", "Quadrotor", "Integrator",
]

STATE_DIM = 17
POSITION = slice(0, 3)
ATTITUDE = slice(3, 7)
VELOCITY = slice(7, 10)
BODY_RATE = slice(10, 13)
MOTOR_SPEED = slice(13, 17)

Integrator = Literal["semi_implicit_euler", "rk4"]
INTEGRATORS: tuple[str, ...] = ("semi_implicit_euler", "rk4")

# A unit quaternion at reset may be off by this much (rounding in user code).
UNIT_NORM_TOLERANCE = 1e-6


class _Constants(NamedTuple):
    """The numbers one step needs, as Python floats, divided through once by the mass
    or the inertia they end up divided by (read once per params, not per step)."""

    gravity: float
    # rows of diag(1/m, 1/J_x, 1/J_y, 1/J_z) @ A: thrust acceleration and angular accelerations
    allocation: tuple["_Row", "_Row", "_Row", "_Row"]
    drag: tuple[float, float, float]            # k_v / m
    gyro: tuple[float, float, float]            # ((J_z - J_y) / J_x, (J_x - J_z) / J_y, (J_y - J_x) / J_z)
    inv_motor_time_constant: float

    @classmethod
    def of(cls, params: QuadrotorParams) -> "_Constants":
        m = params.mass
        jx, jy, jz = params.inertia
        scaled = params.allocation_matrix / np.array([m, jx, jy, jz])[:, None]
        return cls(params.gravity, tuple(_Row.of(row) for row in scaled),
                   tuple(k / m for k in params.drag_coefficients),
                   ((jz - jy) / jx, (jx - jz) / jy, (jy - jx) / jz), 1.0 / params.motor_time_constant)


class _Row(NamedTuple):
    """One allocation row, ``sum_i a_i s_i``. When its non-zero entries share one
    magnitude and one is positive (every row of the symmetric X frame), it is
    evaluated as ``scale * (s_p1 + ... - s_m1 - ...)``: half the array operations."""

    weights: tuple[float, ...]
    scale: float
    plus: tuple[int, ...]
    minus: tuple[int, ...]

    @classmethod
    def of(cls, row: np.ndarray) -> "_Row":
        weights = tuple(float(v) for v in row)
        magnitudes = {abs(v) for v in weights if v != 0.0}
        plus = tuple(i for i, v in enumerate(weights) if v > 0)
        if len(magnitudes) != 1 or not plus:
            return cls(weights, 0.0, (), ())
        return cls(weights, magnitudes.pop(), plus, tuple(i for i, v in enumerate(weights) if v < 0))

    def __call__(self, s):
        if self.plus:
            first, *rest = self.plus
            total = s[first]
            for i in rest:
                total = total + s[i]
            for i in self.minus:
                total = total - s[i]
            return self.scale * total
        w = self.weights
        return w[0] * s[0] + w[1] * s[1] + w[2] * s[2] + w[3] * s[3]


@lru_cache(maxsize=64)
def _cached_constants(params: QuadrotorParams) -> _Constants:
    return _Constants.of(params)


def _constants(params: QuadrotorParams) -> _Constants:
    if not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    return _cached_constants(params)


# --------------------------------------------------------------------------- validation

def _check_shape(name: str, value: np.ndarray, size: int) -> None:
    if value.ndim == 0 or value.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got {value.shape}")


def _check_finite(name: str, value: np.ndarray) -> None:
    # One sum is far cheaper than isfinite(...).all() and is non-finite whenever an
    # entry is; only then (or on overflow of huge but finite values) look closer.
    with np.errstate(over="ignore", invalid="ignore"):
        total = value.sum()
    if not math.isfinite(total) and not np.all(np.isfinite(value)):
        bad = np.argwhere(~np.isfinite(value))[0]
        raise ValueError(f"{name} must be finite, got {value[tuple(bad)]!r} at index {tuple(int(i) for i in bad)}")


def _all_finite(value: np.ndarray) -> bool:
    """Whether every entry of ``value`` is finite (one sum, and a closer look only if that is not)."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = value.sum()
    return math.isfinite(total) or bool(np.all(np.isfinite(value)))


def validate_state(state: np.ndarray, *, tolerance: float = UNIT_NORM_TOLERANCE) -> np.ndarray:
    """``state`` as a float array after checking it can start a simulation.

    Raises ``ValueError`` for a shape other than ``(..., 17)``, a non-finite
    entry, or an attitude quaternion whose norm is off 1 by more than
    ``tolerance`` (the message gives the norm). :class:`Quadrotor.step`
    does not repeat the norm check: it renormalises after every step.
    """
    state = np.asarray(state, dtype=float)
    _check_shape("state", state, STATE_DIM)
    _check_finite("state", state)
    q = state[..., ATTITUDE]
    norms = np.sqrt(np.sum(q * q, axis=-1))
    off = np.abs(norms - 1.0)
    if np.any(off > tolerance):
        worst = np.unravel_index(np.argmax(off), off.shape) if off.ndim else ()
        raise ValueError(f"state attitude quaternion must have unit norm, got norm {float(norms[worst])!r}"
                         + (f" at vehicle {tuple(int(i) for i in worst)}" if off.ndim else ""))
    return state


def clip_motor_command(motor_command: np.ndarray, params: QuadrotorParams = FLIGHTMARE_QUADROTOR) -> np.ndarray:
    """Commanded rotor speeds clipped to ``[motor_speed_min, motor_speed_max]`` (rad/s).

    Non-finite commands are a ``ValueError``, not clipped: a NaN from a
    controller is a bug to report, not a command to saturate.
    """
    motor_command = np.asarray(motor_command, dtype=float)
    _check_shape("motor_command", motor_command, 4)
    _check_finite("motor_command", motor_command)
    return np.minimum(np.maximum(motor_command, params.motor_speed_min), params.motor_speed_max)


# --------------------------------------------------------------------------- states

def hover_state(params: QuadrotorParams = FLIGHTMARE_QUADROTOR, position: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
                yaw: float | np.ndarray = 0.0, n: int | None = None) -> np.ndarray:
    """A vehicle at rest, level, heading ``yaw`` (rad), rotors at hover speed.

    Shape ``(17,)``, or ``(n, 17)`` when ``n`` is given (``position`` may then
    be ``(n, 3)`` and ``yaw`` ``(n,)``).
    """
    if n is not None and (not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1):
        raise ValueError(f"n must be a positive integer or None, got {n!r}")
    position = np.asarray(position, dtype=float)
    yaw = np.asarray(yaw, dtype=float)
    shape = (STATE_DIM,) if n is None else (int(n), STATE_DIM)
    try:
        state = np.zeros(shape)
        state[..., POSITION] = position
        state[..., 3] = np.cos(0.5 * yaw)
        state[..., 6] = np.sin(0.5 * yaw)
    except ValueError:
        raise ValueError(f"position {position.shape} and yaw {yaw.shape} do not fit {n!r} vehicles") from None
    state[..., MOTOR_SPEED] = params.hover_motor_speed
    return validate_state(state)


# --------------------------------------------------------------------------- Eq 5.1

def _component_major(array: np.ndarray) -> np.ndarray:
    flipped = array.T if array.ndim == 2 else np.moveaxis(array, -1, 0)
    return flipped if flipped.flags.c_contiguous else np.ascontiguousarray(flipped)


def _inputs(state: np.ndarray, motor_command: np.ndarray, limits: tuple[float, float] | None = None):
    """Checked inputs as components: ``(x, u, sqrt, batch_shape, single)``.

    For one vehicle (both inputs 1-D) the 17 + 4 components are Python floats,
    several times faster to compute with than numpy scalars; otherwise they
    are the rows of component-major copies, ``(...)`` arrays that the ufuncs
    run through faster than strided columns. ``limits`` clips the command.
    """
    state = np.asarray(state, dtype=float)
    motor_command = np.asarray(motor_command, dtype=float)
    _check_shape("state", state, STATE_DIM)
    _check_shape("motor_command", motor_command, 4)
    if state.ndim == 1 and motor_command.ndim == 1:
        x, u = state.tolist(), motor_command.tolist()
        # a sum is non-finite whenever an entry is; only then look closer
        if not math.isfinite(sum(x)):
            _check_finite("state", state)
        if not math.isfinite(sum(u)):
            _check_finite("motor_command", motor_command)
        if limits is not None:
            lo, hi = limits
            u = [min(max(c, lo), hi) for c in u]
        return x, u, math.sqrt, (), True
    _check_finite("state", state)
    _check_finite("motor_command", motor_command)
    try:
        batch = np.broadcast_shapes(state.shape[:-1], motor_command.shape[:-1])
    except ValueError:
        raise ValueError(f"state {state.shape} and motor_command {motor_command.shape} batch shapes do not broadcast") from None
    if limits is not None:
        motor_command = np.minimum(np.maximum(motor_command, limits[0]), limits[1])
    return list(_component_major(state)), list(_component_major(motor_command)), np.sqrt, batch, False


def _rates(x, u, k: _Constants):
    """Linear acceleration, angular acceleration and motor acceleration of Eq 5.1 (components)."""
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    vx, vy, vz = x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    o1, o2, o3, o4 = x[13], x[14], x[15], x[16]
    # Eq 5.5: rotor forces and drag torques go with the squared rotor speeds.
    squared = (o1 * o1, o2 * o2, o3 * o3, o4 * o4)
    # [f_z, tau_x, tau_y, tau_z] = A @ Omega^2 (the allocation matrix of QuadrotorParams),
    # each row already divided by the mass or the moment of inertia it accelerates.
    row_f, row_x, row_y, row_z = k.allocation
    thrust, tau_x, tau_y, tau_z = row_f(squared), row_x(squared), row_y(squared), row_z(squared)
    # Rotation matrix of q (body -> world), from the products of q with 2 q.
    x2, y2, z2 = qx + qx, qy + qy, qz + qz
    xx, yy, zz = qx * x2, qy * y2, qz * z2
    xy, xz, yz = qx * y2, qx * z2, qy * z2
    wx_, wy_, wz_ = qw * x2, qw * y2, qw * z2
    r00, r01, r02 = 1.0 - (yy + zz), xy - wz_, xz + wy_
    r10, r11, r12 = xy + wz_, 1.0 - (xx + zz), yz - wx_
    r20, r21, r22 = xz - wy_, yz + wx_, 1.0 - (xx + yy)
    # Eq 5.4: linear drag on the body-frame velocity R^T v; thrust along body z.
    kx, ky, kz = k.drag
    fx = -kx * (r00 * vx + r10 * vy + r20 * vz)
    fy = -ky * (r01 * vx + r11 * vy + r21 * vz)
    fz = thrust - kz * (r02 * vx + r12 * vy + r22 * vz)
    ax = r00 * fx + r01 * fy + r02 * fz
    ay = r10 * fx + r11 * fy + r12 * fz
    az = r20 * fx + r21 * fy + r22 * fz - k.gravity
    # Euler's equation with the gyroscopic term omega × J omega.
    gx, gy, gz = k.gyro
    alpha_x = tau_x - gx * wy * wz
    alpha_y = tau_y - gy * wz * wx
    alpha_z = tau_z - gz * wx * wy
    # First-order motors.
    km = k.inv_motor_time_constant
    return ((ax, ay, az), (alpha_x, alpha_y, alpha_z),
            ((u[0] - o1) * km, (u[1] - o2) * km, (u[2] - o3) * km, (u[3] - o4) * km))


def _quaternion_rate(qw, qx, qy, qz, wx, wy, wz):
    """``q ⊗ [0, omega / 2]`` (Eq 5.1 with the product of Eq 5.2)."""
    return (-0.5 * (qx * wx + qy * wy + qz * wz),
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy + qz * wx - qx * wz),
            0.5 * (qw * wz + qx * wy - qy * wx))


def _assemble(components: list, batch_shape: tuple[int, ...], single: bool) -> np.ndarray:
    if single:
        return np.array(components)
    # Filled component-major and returned as a (..., 17) view of it: the next step's
    # component-major copy of this array is then free.
    out = np.empty((len(components),) + batch_shape)
    for i, value in enumerate(components):
        out[i] = value
    return out.T if out.ndim == 2 else np.moveaxis(out, 0, -1)


def _derivative(x, u, k: _Constants) -> list:
    """Eq 5.1 on components: the 17 components of ``x'``."""
    acc, alpha, motor = _rates(x, u, k)
    return [x[7], x[8], x[9], *_quaternion_rate(x[3], x[4], x[5], x[6], x[10], x[11], x[12]), *acc, *alpha, *motor]


def state_derivative(state: np.ndarray, motor_command: np.ndarray,
                     params: QuadrotorParams = FLIGHTMARE_QUADROTOR) -> np.ndarray:
    """``x' = f(x, Omega_cmd)`` of Eq 5.1, shape ``(..., 17)``.

    ``motor_command`` is used as given (no clipping: :class:`Quadrotor`
    clips before integrating). The quaternion is not renormalised here.
    """
    x, u, _, batch, single = _inputs(state, motor_command)
    return _assemble(_derivative(x, u, _constants(params)), batch, single)


def _normalized(q: list, sqrt) -> list:
    qw, qx, qy, qz = q
    inv_norm = 1.0 / sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return [qw * inv_norm, qx * inv_norm, qy * inv_norm, qz * inv_norm]


def _rk4(x, u, k: _Constants, dt: float, sqrt) -> list:
    """One classic Runge-Kutta step on components, the command held; quaternion renormalised."""
    h = 0.5 * dt
    k1 = _derivative(x, u, k)
    k2 = _derivative([a + h * b for a, b in zip(x, k1)], u, k)
    k3 = _derivative([a + h * b for a, b in zip(x, k2)], u, k)
    k4 = _derivative([a + dt * b for a, b in zip(x, k3)], u, k)
    sixth = dt / 6.0
    out = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    out[3:7] = _normalized(out[3:7], sqrt)
    return out


def _semi_implicit_euler(x, u, k: _Constants, dt: float, sqrt):
    """One semi-implicit Euler step on components: velocities, rates and motor speeds
    first (from the forces at the start of the step), then position and attitude
    with the new velocity and rates; the quaternion is renormalised."""
    acc, alpha, motor = _rates(x, u, k)
    vx, vy, vz = x[7] + dt * acc[0], x[8] + dt * acc[1], x[9] + dt * acc[2]
    wx, wy, wz = x[10] + dt * alpha[0], x[11] + dt * alpha[1], x[12] + dt * alpha[2]
    o = (x[13] + dt * motor[0], x[14] + dt * motor[1], x[15] + dt * motor[2], x[16] + dt * motor[3])
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    # q + dt q ⊗ [0, omega / 2], the factor dt / 2 taken out of the product.
    h = 0.5 * dt
    qw, qx, qy, qz = (qw - h * (qx * wx + qy * wy + qz * wz), qx + h * (qw * wx + qy * wz - qz * wy),
                      qy + h * (qw * wy + qz * wx - qx * wz), qz + h * (qw * wz + qx * wy - qy * wx))
    return [x[0] + dt * vx, x[1] + dt * vy, x[2] + dt * vz, *_normalized([qw, qx, qy, qz], sqrt),
            vx, vy, vz, wx, wy, wz, *o]


class Quadrotor:
    """The quadrotor of Eq 5.1 stepped at a fixed ``dt`` (seconds).

    ``integrator="semi_implicit_euler"`` (the thesis's, at its 2 ms) or
    ``"rk4"`` (classic fourth-order Runge-Kutta, the command held over the step).
    """

    def __init__(self, params: QuadrotorParams = FLIGHTMARE_QUADROTOR, dt: float = 0.002,
                 integrator: Integrator = "semi_implicit_euler") -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        if dt > params.motor_time_constant:
            # Explicit Euler on the motor lag overshoots for dt > k_mot and diverges for dt > 2 k_mot.
            raise ValueError(f"dt {dt!r} s exceeds the motor time constant {params.motor_time_constant!r} s; "
                             "use a smaller step")
        self.params = params
        self.dt = float(dt)
        self.integrator: str = integrator
        self._k = _constants(params)
        self._limits = (params.motor_speed_min, params.motor_speed_max)
        self._integrate = _semi_implicit_euler if integrator == "semi_implicit_euler" else _rk4

    def __repr__(self) -> str:
        return f"Quadrotor(dt={self.dt}, integrator={self.integrator!r})"

    def step(self, state: np.ndarray, motor_command: np.ndarray) -> np.ndarray:
        """The state ``dt`` seconds later under ``motor_command`` (rad/s) held over the step.

        ``state``: ``(..., 17)``; ``motor_command``: ``(..., 4)``, broadcast
        against the state's batch shape. Commands outside
        ``[motor_speed_min, motor_speed_max]`` are clipped to that range
        here, before integrating (:func:`clip_motor_command`): it is the
        motor's limit, and the vehicle never sees the unclipped value. A
        non-finite state or command is a ``ValueError``. The attitude
        quaternion is renormalised after every step. Returns a new array.
        """
        x, u, sqrt, batch, single = _inputs(state, motor_command, self._limits)
        return _assemble(self._integrate(x, u, self._k, self.dt, sqrt), batch, single)

    def hold(self, state: np.ndarray, motor_command: np.ndarray, steps: int) -> np.ndarray:
        """The state ``steps * dt`` seconds later under ``motor_command`` held throughout:
        the same numbers as ``steps`` calls of :meth:`step`, without converting the state
        to and from its component form between them (a policy that acts every ``k``
        integration steps, as Chapter 5's GT-state-based agent does, holds its command so).
        A state that turns non-finite on the way is a ``ValueError``."""
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        x, u, sqrt, batch, single = _inputs(state, motor_command, self._limits)
        for _ in range(int(steps)):
            x = self._integrate(x, u, self._k, self.dt, sqrt)
        out = _assemble(x, batch, single)
        if not _all_finite(out):
            raise ValueError(f"the state turned non-finite while holding motor_command for {steps} steps")
        return out

    def closed_loop(self, state: np.ndarray, law: Callable[[list], Sequence], steps: int) -> np.ndarray:
        """The state ``steps * dt`` seconds later under Eq 5.1 with the motor command recomputed
        before every step by a control law on the state's components: the same numbers as ``steps`` calls of
        ``step(state, command(state))``, without converting the state to and from its component
        form between them (a controller running at ``1 / dt`` under a slower policy flies so).

        ``law(x)`` takes the 17 components of the state, Python floats for one vehicle
        (``state`` ``(17,)``) or ``(...)`` arrays for a batch ``(..., 17)``, and returns the four
        commanded rotor speeds (rad/s) in the same form; it is called once per step, in order, so
        it may keep memory. Each command is clipped to ``[motor_speed_min, motor_speed_max]`` as in
        :meth:`step`. The state is checked (shape, finite) once on entry and once on the way out:
        a law that returns a non-finite command shows as a state that turned non-finite, a
        ``ValueError``."""
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        state = np.asarray(state, dtype=float)
        _check_shape("state", state, STATE_DIM)
        (lo, hi), k, dt, integrate = self._limits, self._k, self.dt, self._integrate
        single = state.ndim == 1
        if single:
            x = state.tolist()
            if not math.isfinite(sum(x)):
                _check_finite("state", state)
            for _ in range(int(steps)):
                u1, u2, u3, u4 = law(x)
                x = integrate(x, [min(max(u1, lo), hi), min(max(u2, lo), hi), min(max(u3, lo), hi),
                                  min(max(u4, lo), hi)], k, dt, math.sqrt)
        else:
            _check_finite("state", state)
            x = list(_component_major(state))
            minimum, maximum = np.minimum, np.maximum
            for _ in range(int(steps)):
                u1, u2, u3, u4 = law(x)
                x = integrate(x, [minimum(maximum(u1, lo), hi), minimum(maximum(u2, lo), hi),
                                  minimum(maximum(u3, lo), hi), minimum(maximum(u4, lo), hi)], k, dt, np.sqrt)
        out = _assemble(x, state.shape[:-1], single)
        if not _all_finite(out):
            raise ValueError(f"the state turned non-finite under the control law within {steps} steps")
        return out

    def rollout(self, state: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """States after each of ``T`` commands: ``commands`` ``(T, ..., 4)`` -> ``(T + 1, ..., 17)``,
        the first row being ``state`` itself."""
        state = validate_state(state)
        commands = np.asarray(commands, dtype=float)
        if commands.ndim < 2 or commands.shape[-1] != 4:
            raise ValueError(f"commands must have shape (T, ..., 4), got {commands.shape}")
        first = np.broadcast_to(state, np.broadcast_shapes(state.shape[:-1], commands.shape[1:-1]) + (STATE_DIM,))
        out = np.empty((commands.shape[0] + 1,) + first.shape)
        out[0] = first
        for t in range(commands.shape[0]):
            out[t + 1] = self.step(out[t], commands[t])
        return out
