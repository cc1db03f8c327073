"""Chapter 5, Section 5.2.1: the quadrotor model, its parameters and its integrators.

- :func:`parameter_table`: the simulated vehicle's constants with their
  sources (the drone half of the analogue of the thesis's Fig 5.12);
- :func:`integrator_comparison`: how far the thesis's semi-implicit Euler at
  2 ms and RK4 at 2 ms drift from a fine-step RK4 reference over an
  open-loop roll manoeuvre near hover;
- :func:`hover_check` and :func:`free_fall`: the two closed-form checks of
  the model that the page runs.

Nothing here is learned: every budget runs the same small simulations, the
``smoke`` budget a shorter manoeuvre.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ...plotting import quadrotor as quad_plots
from ...repro.budgets import BudgetTable
from ...sim import quaternion as quat
from ...sim.camera import D435_LIKE, CameraIntrinsics
from ...sim.quadrotor import (ATTITUDE, FLIGHTMARE_QUADROTOR, MOTOR_SPEED, POSITION, VELOCITY, Quadrotor,
                              QuadrotorParams, hover_state, state_derivative)

#: Registry id of the parameter table (the thesis's Fig 5.12 shows the real drone).
PARAMETER_TABLE_ID = "fig5.12"
#: The thesis's integration step (Section 5.2.1), also the period at which commands change here.
CONTROL_DT = 0.002


@dataclass(frozen=True)
class DriftSetting:
    """The open-loop manoeuvre of the integrator comparison.

    A 1-2-1 roll doublet: the left rotor pair is sped up and the right pair
    slowed by ``amplitude`` rad/s for ``pulse`` seconds, the other way round
    for ``2 pulse``, and back for ``pulse``, starting at ``start``; hover
    speed the rest of the ``duration``. The rates and roll angle rise and
    come back, so the vehicle stays near hover. ``reference_dt`` is the RK4
    step of the reference trajectory.
    """

    duration: float
    start: float = 0.5
    pulse: float = 0.25
    amplitude: float = 6.0
    reference_dt: float = 2.5e-4


#: The integrator comparison per budget (one manoeuvre serves ci and paper; smoke is shorter).
DRIFT = BudgetTable(
    smoke=DriftSetting(duration=1.5),
    ci=DriftSetting(duration=4.0),
    paper=DriftSetting(duration=4.0),
)


#: Where the downward camera's intrinsics come from (the thesis states none).
CAMERA_SOURCE = "ours: a RealSense D435 colour stream (fx about 615 px at 640 x 480) scaled to 480 x 360"


def parameter_table(params: QuadrotorParams = FLIGHTMARE_QUADROTOR,
                    camera: CameraIntrinsics = D435_LIKE) -> list[dict[str, Any]]:
    """Rows ``parameter, symbol, value, unit, source``: the constants of Eq 5.1-5.5
    and, marked "derived", the hover speed, hover thrust and thrust-to-weight they
    imply; then the downward camera's intrinsics (:mod:`locsafe_core.sim.camera`),
    the other half of the thesis's Fig 5.12."""
    rows = params.table()
    derived = [
        ("hover_motor_speed", "Omega_hover", f"{params.hover_motor_speed:.4g}", "rad/s", "derived: sqrt(m g / (4 c_l))"),
        ("hover_thrust_per_rotor", "m g / 4", f"{params.weight / 4:.4g}", "N", "derived"),
        ("thrust_to_weight", "4 c_l Omega_max^2 / (m g)", f"{params.thrust_to_weight:.3g}", "-", "derived"),
    ]
    intrinsics = [
        ("camera_image_size", "W x H", f"{camera.width} x {camera.height}", "px", "thesis Section 5.3.2"),
        ("camera_focal_length", "f_x, f_y", f"{camera.fx:.6g}, {camera.fy:.6g}", "px", CAMERA_SOURCE),
        ("camera_principal_point", "c_x, c_y", f"{camera.cx:.6g}, {camera.cy:.6g}", "px", "ours: the image centre"),
    ]
    rows += [dict(zip(("parameter", "symbol", "value", "unit", "source"), row)) for row in derived + intrinsics]
    return rows


def parameter_numbers(params: QuadrotorParams = FLIGHTMARE_QUADROTOR,
                      camera: CameraIntrinsics = D435_LIKE) -> dict[str, float]:
    """The table's numbers as plain floats, for the figure record."""
    return {"camera_width_px": camera.width, "camera_height_px": camera.height, "camera_fx_px": camera.fx,
            "camera_fy_px": camera.fy, "camera_cx_px": camera.cx, "camera_cy_px": camera.cy,
            "mass_kg": params.mass, "arm_length_m": params.arm_length,
            "inertia_kg_m2": list(params.inertia), "thrust_coefficient": params.thrust_coefficient,
            "torque_coefficient": params.torque_coefficient, "motor_time_constant_s": params.motor_time_constant,
            "motor_speed_min": params.motor_speed_min, "motor_speed_max": params.motor_speed_max,
            "drag_coefficients": list(params.drag_coefficients), "hover_motor_speed": params.hover_motor_speed}


def roll_doublet(setting: DriftSetting, params: QuadrotorParams = FLIGHTMARE_QUADROTOR,
                 dt: float = CONTROL_DT) -> np.ndarray:
    """``(T, 4)`` rotor-speed commands (rad/s), one per ``dt``: the 1-2-1 doublet of :class:`DriftSetting`."""
    steps = round(setting.duration / dt)
    t = np.arange(steps) * dt
    # +1 on the rotors whose speed-up gives +tau_x (the left pair), -1 on the others
    roll_sign = np.sign(params.allocation_matrix[1])
    phase = t - setting.start
    shape = np.select([(phase >= 0) & (phase < setting.pulse),
                       (phase >= setting.pulse) & (phase < 3 * setting.pulse),
                       (phase >= 3 * setting.pulse) & (phase < 4 * setting.pulse)], [1.0, -1.0, 1.0], 0.0)
    return params.hover_motor_speed + setting.amplitude * shape[:, None] * roll_sign


def fly(sim: Quadrotor, start: np.ndarray, commands: np.ndarray, hold: float = CONTROL_DT) -> np.ndarray:
    """States ``(T + 1, ..., 17)`` at the command instants: each command is held for
    ``hold`` seconds, i.e. ``hold / sim.dt`` integration steps."""
    substeps = round(hold / sim.dt)
    if not np.isclose(substeps * sim.dt, hold, rtol=1e-9, atol=0.0) or substeps < 1:
        raise ValueError(f"hold {hold!r} s is not a whole number of steps of {sim.dt!r} s")
    states = np.empty((commands.shape[0] + 1,) + np.shape(start))
    states[0] = x = start
    for t, command in enumerate(commands):
        for _ in range(substeps):
            x = sim.step(x, command)
        states[t + 1] = x
    return states


def attitude_difference(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between unit quaternions ``q1`` and ``q2``, shape ``(...)``.

    From the relative rotation ``q1^-1 ⊗ q2`` as ``2 atan2(|vector part|, |scalar part|)``,
    which stays accurate for tiny angles (an ``arccos`` of the dot product
    cannot resolve angles below about 1e-8 rad).
    """
    relative = quat.multiply(quat.conjugate(q1), q2)
    return 2.0 * np.arctan2(np.linalg.norm(relative[..., 1:], axis=-1), np.abs(relative[..., 0]))


@dataclass(frozen=True)
class DriftResult:
    """Trajectories of one manoeuvre under several integrators, sampled every ``CONTROL_DT``."""

    setting: DriftSetting
    times: np.ndarray                 # (T + 1,) s
    commands: np.ndarray              # (T, 4) rad/s
    states: dict[str, np.ndarray]     # name -> (T + 1, 17)
    reference: str                    # the key of the fine-step RK4 run

    def position_error(self, name: str) -> np.ndarray:
        """Distance (m) from the reference position at each instant."""
        return np.linalg.norm(self.states[name][:, POSITION] - self.states[self.reference][:, POSITION], axis=-1)

    def attitude_error(self, name: str) -> np.ndarray:
        """Rotation angle (rad) between the run's attitude and the reference's at each instant."""
        return attitude_difference(self.states[name][:, ATTITUDE], self.states[self.reference][:, ATTITUDE])

    @property
    def compared(self) -> list[str]:
        return [name for name in self.states if name != self.reference]

    def summary(self) -> list[dict[str, Any]]:
        """One row per integrator: its largest and final position and attitude differences."""
        rows = []
        for name in self.compared:
            position, attitude = self.position_error(name), self.attitude_error(name)
            rows.append({"integrator": name, "max_position_m": float(position.max()),
                         "final_position_m": float(position[-1]), "max_attitude_rad": float(attitude.max()),
                         "final_attitude_rad": float(attitude[-1])})
        return rows


def integrator_name(integrator: str, dt: float) -> str:
    label = {"semi_implicit_euler": "semi-implicit Euler", "rk4": "RK4"}[integrator]
    return f"{label}, {dt * 1e3:g} ms"


def integrator_comparison(setting: DriftSetting, params: QuadrotorParams = FLIGHTMARE_QUADROTOR,
                          runs: tuple[tuple[str, float], ...] = (("semi_implicit_euler", 0.002),
                                                                ("semi_implicit_euler", 0.0005),
                                                                ("rk4", 0.002))) -> DriftResult:
    """Fly :func:`roll_doublet` open loop from hover under each ``(integrator, dt)`` of
    ``runs`` and under RK4 at ``setting.reference_dt``, the same command each 2 ms."""
    commands = roll_doublet(setting, params)
    start = hover_state(params, position=(0.0, 0.0, 1.0))
    reference = integrator_name("rk4", setting.reference_dt)
    states = {}
    for integrator, dt in (*runs, ("rk4", setting.reference_dt)):
        states[integrator_name(integrator, dt)] = fly(Quadrotor(params, dt=dt, integrator=integrator), start, commands)
    times = np.arange(commands.shape[0] + 1) * CONTROL_DT
    return DriftResult(setting, times, commands, states, reference)


def integrator_figure(result: DriftResult) -> plt.Figure:
    """(a) the reference manoeuvre's attitude, (b) the commands and rotor speeds,
    (c) position and (d) attitude differences of each integrator from the reference."""
    fig, axes = plt.subplots(2, 2, figsize=(11.0, 7.0))
    reference = result.states[result.reference]
    quad_plots.plot_attitude_trace(axes[0, 0], result.times, quat.to_euler(reference[:, ATTITUDE]))
    axes[0, 0].set_title(f"(a) attitude, {result.reference} (reference)", fontsize=10)
    quad_plots.plot_motor_commands(axes[0, 1], result.times[1:], result.commands, reference[1:, MOTOR_SPEED])
    axes[0, 1].set_title("(b) rotor speed commands and responses", fontsize=10)
    quad_plots.plot_drift(axes[1, 0], axes[1, 1], result.times,
                          {name: result.position_error(name) for name in result.compared},
                          {name: result.attitude_error(name) for name in result.compared})
    axes[1, 0].set_title("(c) position difference from the reference", fontsize=10)
    axes[1, 1].set_title("(d) attitude difference from the reference", fontsize=10)
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class HoverCheck:
    """A vehicle held at hover speed: how far it moved and its largest acceleration."""

    duration: float
    max_displacement_m: float
    max_speed_m_s: float
    acceleration_at_start: np.ndarray   # (3,) m/s^2 from Eq 5.1


def hover_check(duration: float = 5.0, params: QuadrotorParams = FLIGHTMARE_QUADROTOR) -> HoverCheck:
    """Hold the hover command for ``duration`` seconds with the book's integrator."""
    sim = Quadrotor(params)
    start = hover_state(params, position=(0.0, 0.0, 1.0))
    command = np.full((round(duration / CONTROL_DT), 4), params.hover_motor_speed)
    states = fly(sim, start, command)
    return HoverCheck(duration, float(np.linalg.norm(states[:, POSITION] - start[POSITION], axis=-1).max()),
                      float(np.linalg.norm(states[:, VELOCITY], axis=-1).max()),
                      state_derivative(start, start[MOTOR_SPEED], params)[VELOCITY])


@dataclass(frozen=True)
class FreeFall:
    """Height under no thrust and no drag against ``z0 - g t^2 / 2``, per integrator."""

    times: np.ndarray                 # (T + 1,) s
    height: dict[str, np.ndarray]     # name -> (T + 1,) m
    exact: np.ndarray                 # (T + 1,) m
    dt: float


def free_fall(duration: float = 1.0, params: QuadrotorParams = FLIGHTMARE_QUADROTOR,
              dt: float = CONTROL_DT, z0: float = 10.0) -> FreeFall:
    """Drop the vehicle with its rotors stopped (``motor_speed_min`` set to 0 so the
    zero command is not clipped) and its drag removed, under both integrators."""
    falling = dataclasses.replace(params, motor_speed_min=0.0, drag_coefficients=(0.0, 0.0, 0.0))
    start = hover_state(falling, position=(0.0, 0.0, z0))
    start[MOTOR_SPEED] = 0.0
    commands = np.zeros((round(duration / dt), 4))
    height = {}
    for integrator in ("semi_implicit_euler", "rk4"):
        height[integrator_name(integrator, dt)] = fly(Quadrotor(falling, dt, integrator), start, commands, hold=dt)[:, 2]
    times = np.arange(commands.shape[0] + 1) * dt
    return FreeFall(times, height, z0 - 0.5 * params.gravity * times ** 2, dt)
