"""Quadrotor dynamics (Eq 5.1-5.5): equilibria, closed forms, conventions, integrators, errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from locsafe_core.sim import quadrotor as qd
from locsafe_core.sim import quadrotor_params
from locsafe_core.sim import quaternion as quat
from locsafe_core.sim.quadrotor import (ATTITUDE, BODY_RATE, FLIGHTMARE_QUADROTOR, MOTOR_SPEED, POSITION, VELOCITY,
                                        Quadrotor, QuadrotorParams, hover_state, state_derivative)

P = FLIGHTMARE_QUADROTOR


def random_states(rng: np.random.Generator, n: int, *, rate: float = 2.0, speed: float = 2.0) -> np.ndarray:
    """Random attitudes, velocities, body rates and rotor speeds."""
    state = hover_state(n=n, position=rng.normal(size=(n, 3)))
    state[:, ATTITUDE] = quat.normalize(rng.normal(size=(n, 4)))
    state[:, VELOCITY] = speed * rng.normal(size=(n, 3))
    state[:, BODY_RATE] = rate * rng.normal(size=(n, 3))
    state[:, MOTOR_SPEED] = rng.uniform(P.motor_speed_min, P.motor_speed_max, size=(n, 4))
    return state


def test_state_layout():
    assert qd.STATE_DIM == 17
    assert [POSITION, ATTITUDE, VELOCITY, BODY_RATE, MOTOR_SPEED] == [
        slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13), slice(13, 17)]


def test_hover_holds():
    state = hover_state(position=(1.0, -2.0, 3.0), yaw=0.7)
    assert state.shape == (17,)
    np.testing.assert_allclose(state[MOTOR_SPEED], P.hover_motor_speed)
    np.testing.assert_allclose(4 * P.thrust_coefficient * P.hover_motor_speed ** 2, P.mass * P.gravity)
    derivative = state_derivative(state, state[MOTOR_SPEED], P)
    np.testing.assert_allclose(derivative, 0.0, atol=1e-12)
    sim = Quadrotor()
    x = state
    for _ in range(1000):  # two seconds
        x = sim.step(x, state[MOTOR_SPEED])
    np.testing.assert_allclose(x[POSITION], state[POSITION], atol=1e-9)
    np.testing.assert_allclose(x[ATTITUDE], state[ATTITUDE], atol=1e-12)


def test_hover_state_batched_and_validated():
    states = hover_state(n=5, position=np.arange(15.0).reshape(5, 3), yaw=np.linspace(-3, 3, 5))
    assert states.shape == (5, 17)
    np.testing.assert_allclose(quat.to_euler(states[:, ATTITUDE])[:, 2], np.linspace(-3, 3, 5), atol=1e-12)
    with pytest.raises(ValueError, match="n must be"):
        hover_state(n=0)
    with pytest.raises(ValueError, match="do not fit"):
        hover_state(n=3, position=np.zeros((4, 3)))


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
def test_free_fall_matches_half_g_t_squared(integrator):
    # No thrust (motors stopped and commanded to stop) and no drag: pure gravity.
    params = dataclasses.replace(P, motor_speed_min=0.0, drag_coefficients=(0.0, 0.0, 0.0))
    state = hover_state(params, position=(0.0, 0.0, 10.0))
    state[MOTOR_SPEED] = 0.0
    np.testing.assert_allclose(state_derivative(state, np.zeros(4), params)[VELOCITY], [0.0, 0.0, -params.gravity])
    sim = Quadrotor(params, dt=0.002, integrator=integrator)
    steps = 500
    x = state
    for _ in range(steps):
        x = sim.step(x, np.zeros(4))
    t = steps * sim.dt
    assert x[9] == pytest.approx(-params.gravity * t, rel=1e-12)
    exact = 10.0 - 0.5 * params.gravity * t ** 2
    # semi-implicit Euler uses the new velocity: it falls g dt t / 2 too far; RK4 is exact
    expected = exact - 0.5 * params.gravity * sim.dt * t if integrator == "semi_implicit_euler" else exact
    assert x[2] == pytest.approx(expected, abs=1e-9)
    np.testing.assert_allclose(x[[0, 1, 7, 8]], 0.0, atol=1e-15)


def test_free_fall_at_minimum_motor_speed_falls_almost_at_g():
    state = hover_state()
    x = state
    sim = Quadrotor()
    for _ in range(500):
        x = sim.step(x, np.zeros(4))  # clipped to motor_speed_min
    np.testing.assert_allclose(x[MOTOR_SPEED], P.motor_speed_min, rtol=1e-4)
    # level, falling: residual thrust and drag (against the fall) both push up
    up = (P.allocation_matrix[0] @ x[MOTOR_SPEED] ** 2 - P.drag_coefficients[2] * x[9]) / P.mass
    acc = state_derivative(x, np.full(4, P.motor_speed_min), P)[9]
    assert acc == pytest.approx(up - P.gravity, rel=1e-12)
    assert -P.gravity < acc < -0.7 * P.gravity


def test_pure_yaw_torque_spins_only_about_z():
    s = P.hover_motor_speed
    delta = 30.0
    # raise the rotors with positive drag torque, lower the others: same thrust, pure tau_z
    directions = P.rotor_directions
    squared = s ** 2 + directions * 2 * s * delta
    command = np.sqrt(squared)
    state = hover_state()
    state[MOTOR_SPEED] = command
    wrench = P.allocation_matrix @ command ** 2
    np.testing.assert_allclose(wrench[:3], [P.weight, 0.0, 0.0], atol=1e-12)
    assert wrench[3] > 0
    sim = Quadrotor()
    x = state
    for _ in range(500):
        x = sim.step(x, command)
    np.testing.assert_allclose(x[[10, 11]], 0.0, atol=1e-12)
    assert x[12] > 0
    np.testing.assert_allclose(x[POSITION], 0.0, atol=1e-9)
    roll, pitch, yaw = quat.to_euler(x[ATTITUDE])
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12 and yaw > 0
    np.testing.assert_allclose(x[12], wrench[3] / P.inertia[2] * 1.0, rtol=1e-3)  # tau_z t / J_z after 1 s


def test_rotor_order_and_allocation_signs():
    r = P.rotor_positions
    d = P.arm_length / np.sqrt(2)
    np.testing.assert_allclose(r, d * np.array([[1, -1, 0], [-1, 1, 0], [1, 1, 0], [-1, -1, 0]]))
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), P.arm_length)
    assert qd.MOTOR_NAMES == ("front right", "rear left", "front left", "rear right")
    np.testing.assert_array_equal(P.rotor_directions, [-1, -1, 1, 1])
    a = P.allocation_matrix
    # rows 1-2 are sum r_i x f_i, with f_i = [0, 0, c_l Omega_i^2]
    for i in range(4):
        moment = np.cross(r[i], [0.0, 0.0, P.thrust_coefficient])
        np.testing.assert_allclose(a[1:3, i], moment[:2], rtol=1e-15)
    np.testing.assert_allclose(a[0], P.thrust_coefficient)
    np.testing.assert_allclose(a[3], P.torque_coefficient * P.rotor_directions)
    hover = np.full(4, P.hover_motor_speed)

    def wrench_with_more(*rotors):
        speeds = hover.copy()
        speeds[list(rotors)] += 20.0
        return a @ speeds ** 2 - a @ hover ** 2

    assert wrench_with_more(1, 2)[1] > 0    # left pair (rear left, front left): +roll
    assert wrench_with_more(0, 3)[1] < 0    # right pair: -roll
    assert wrench_with_more(1, 3)[2] > 0    # rear pair: +pitch (nose down)
    assert wrench_with_more(0, 2)[2] < 0    # front pair: -pitch
    assert wrench_with_more(2, 3)[3] > 0    # clockwise pair: +yaw
    assert wrench_with_more(0, 1)[3] < 0
    np.testing.assert_allclose(P.inverse_allocation_matrix @ a, np.eye(4), atol=1e-9)


def test_left_rotors_roll_the_vehicle_right_side_down_in_simulation():
    command = np.full(4, P.hover_motor_speed)
    command[[1, 2]] += 20.0
    sim = Quadrotor()
    x = hover_state()
    for _ in range(100):
        x = sim.step(x, command)
    roll, pitch, _ = quat.to_euler(x[ATTITUDE])
    assert roll > 0 and x[10] > 0 and abs(pitch) < 1e-12
    assert x[8] < 0  # thrust tilted to the right: drifts towards -y


def test_drag_is_linear_in_body_velocity():
    params = dataclasses.replace(P, drag_coefficients=(0.2, 0.4, 0.8))
    state = hover_state(params)
    state[ATTITUDE] = quat.from_euler(0.3, -0.2, 1.0)
    state[MOTOR_SPEED] = 0.0
    state[VELOCITY] = [1.0, -2.0, 0.5]
    params = dataclasses.replace(params, motor_speed_min=0.0)
    acc = state_derivative(state, np.zeros(4), params)[VELOCITY]
    body_velocity = quat.rotate(quat.conjugate(state[ATTITUDE]), state[VELOCITY])
    expected = quat.rotate(state[ATTITUDE], -np.array(params.drag_coefficients) * body_velocity) / params.mass
    np.testing.assert_allclose(acc, expected + [0.0, 0.0, -params.gravity], atol=1e-14)


def test_gyroscopic_term():
    # torque-free rotation about a non-principal axis: J omega' = -omega x J omega
    state = hover_state()
    state[MOTOR_SPEED] = P.hover_motor_speed
    omega = np.array([1.0, 2.0, 3.0])
    state[BODY_RATE] = omega
    j = np.array(P.inertia)
    alpha = state_derivative(state, state[MOTOR_SPEED], P)[BODY_RATE]
    np.testing.assert_allclose(alpha, -np.cross(omega, j * omega) / j, rtol=1e-12)


def test_motor_lag_is_first_order():
    sim = Quadrotor()
    x = hover_state()
    target = np.full(4, 1200.0)
    steps = round(P.motor_time_constant / sim.dt)
    for _ in range(steps):
        x = sim.step(x, target)
    start = P.hover_motor_speed
    # after one time constant, 1 - 1/e of the step (Euler's discretisation error is O(dt / k_mot))
    fraction = (x[13] - start) / (target[0] - start)
    assert fraction == pytest.approx(1 - np.exp(-steps * sim.dt / P.motor_time_constant), abs=0.02)


def test_quaternion_stays_unit_over_long_random_runs():
    sim = {name: Quadrotor(integrator=name) for name in ("semi_implicit_euler", "rk4")}
    for seed in range(20):
        rng = np.random.default_rng(seed)
        x = random_states(rng, 8)
        integrator = sim["rk4" if seed % 4 == 0 else "semi_implicit_euler"]
        for t in range(250):
            command = rng.uniform(0.0, 1.2 * P.motor_speed_max, size=(8, 4))
            x = integrator.step(x, command)
        assert np.all(np.isfinite(x))
        np.testing.assert_allclose(quat.norm(x[:, ATTITUDE]), 1.0, atol=1e-14)


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
def test_batched_step_equals_single_steps_bit_for_bit(integrator):
    rng = np.random.default_rng(7)
    states = random_states(rng, 16)
    commands = rng.uniform(100.0, 2100.0, size=(16, 4))
    sim = Quadrotor(integrator=integrator)
    batched = states
    singles = list(states)
    for _ in range(50):
        batched = sim.step(batched, commands)
        singles = [sim.step(s, c) for s, c in zip(singles, commands)]
    np.testing.assert_array_equal(batched, np.array(singles))
    assert batched.shape == (16, 17)
    # a (17,) vehicle and an (N, 17) batch with one command for all
    shared = sim.step(states, commands[0])
    np.testing.assert_array_equal(shared[3], sim.step(states[3], commands[0]))
    np.testing.assert_array_equal(state_derivative(states, commands, P)[5], state_derivative(states[5], commands[5], P))


def test_step_accepts_batch_shapes_and_returns_new_arrays():
    rng = np.random.default_rng(8)
    states = random_states(rng, 6).reshape(2, 3, 17)
    commands = np.full((2, 3, 4), 700.0)
    sim = Quadrotor()
    before = states.copy()
    out = sim.step(states, commands)
    assert out.shape == (2, 3, 17)
    np.testing.assert_array_equal(states, before)
    np.testing.assert_array_equal(out[1, 2], sim.step(states[1, 2], commands[1, 2]))
    rolled = sim.rollout(states[0, 0], np.full((5, 4), 700.0))
    assert rolled.shape == (6, 17)
    np.testing.assert_array_equal(rolled[0], states[0, 0])


def test_rk4_and_semi_implicit_euler_agree_as_the_step_shrinks():
    rng = np.random.default_rng(9)
    start = random_states(rng, 4, rate=1.0, speed=1.0)
    command = np.full((4, 4), P.hover_motor_speed) + rng.normal(0.0, 15.0, size=(4, 4))
    duration = 0.2
    reference = start
    fine = Quadrotor(dt=2.5e-4, integrator="rk4")
    for _ in range(round(duration / fine.dt)):
        reference = fine.step(reference, command)
    errors = {}
    for integrator in ("semi_implicit_euler", "rk4"):
        for dt in (4e-3, 2e-3, 1e-3):
            sim = Quadrotor(dt=dt, integrator=integrator)
            x = start
            for _ in range(round(duration / dt)):
                x = sim.step(x, command)
            errors[integrator, dt] = np.abs(x[:, :13] - reference[:, :13]).max()
    euler = [errors["semi_implicit_euler", dt] for dt in (4e-3, 2e-3, 1e-3)]
    rk4 = [errors["rk4", dt] for dt in (4e-3, 2e-3, 1e-3)]
    # first order: halving dt about halves the error; fourth order: about 1/16
    assert 1.6 < euler[0] / euler[1] < 2.5 and 1.6 < euler[1] / euler[2] < 2.5
    assert rk4[0] / rk4[1] > 10 and rk4[2] < 1e-7


def test_bad_inputs_are_errors_naming_the_value():
    sim = Quadrotor()
    state = hover_state()
    bad = state.copy()
    bad[8] = np.nan
    with pytest.raises(ValueError, match=r"state must be finite, got np.float64\(nan\) at index \(8,\)"):
        sim.step(bad, np.full(4, 700.0))
    with pytest.raises(ValueError, match="motor_command must be finite.*inf"):
        sim.step(state, [700.0, np.inf, 700.0, 700.0])
    with pytest.raises(ValueError, match="motor_command must be finite"):
        qd.clip_motor_command([700.0, np.nan, 700.0, 700.0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 4\)"):
        sim.step(state, [700.0, 700.0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 17\)"):
        sim.step(state[:16], np.full(4, 700.0))
    with pytest.raises(ValueError, match="do not broadcast"):
        sim.step(np.tile(state, (3, 1)), np.full((2, 4), 700.0))
    skewed = state.copy()
    skewed[ATTITUDE] = [1.0, 0.1, 0.0, 0.0]
    with pytest.raises(ValueError, match="unit norm, got norm 1.00498"):
        qd.validate_state(skewed)
    many = np.tile(state, (4, 1))
    many[2, ATTITUDE] = [0.5, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"norm 0.5 at vehicle \(2,\)"):
        qd.validate_state(many)
    with pytest.raises(ValueError, match="integrator must be one of"):
        Quadrotor(integrator="euler")
    with pytest.raises(ValueError, match="dt must be"):
        Quadrotor(dt=0.0)
    with pytest.raises(ValueError, match="exceeds the motor time constant"):
        Quadrotor(dt=0.05)


def test_commands_outside_the_motor_limits_are_clipped():
    sim = Quadrotor()
    state = hover_state()
    high = sim.step(state, np.full(4, 1e5))
    np.testing.assert_array_equal(high, sim.step(state, np.full(4, P.motor_speed_max)))
    low = sim.step(state, np.full(4, -50.0))
    np.testing.assert_array_equal(low, sim.step(state, np.full(4, P.motor_speed_min)))
    np.testing.assert_array_equal(qd.clip_motor_command([-1.0, 500.0, 1e4, 150.0]), [150.0, 500.0, 2000.0, 150.0])


@pytest.mark.parametrize("field, value, message", [
    ("mass", 0.0, "mass must be a finite positive"),
    ("mass", float("nan"), "mass must be"),
    ("arm_length", -0.1, "arm_length"),
    ("inertia", (1.0, 1.0), "inertia must be three"),
    ("inertia", (1e-3, 1e-3, 5e-3), "triangle inequality"),
    ("thrust_coefficient", 0.0, "thrust_coefficient"),
    ("torque_coefficient", -1e-8, "torque_coefficient must be a finite non-negative"),
    ("motor_time_constant", 0.0, "motor_time_constant"),
    ("motor_speed_min", 3000.0, "motor_speed_min .* must be below"),
    ("motor_speed_max", 500.0, "hover needs"),
    ("drag_coefficients", (0.1, -0.1, 0.1), "drag_coefficients must be three finite non-negative"),
    ("gravity", 0.0, "gravity"),
])
def test_params_validation_names_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(P, **{field: value})


def test_book_parameters_and_their_table():
    assert P.mass == 0.73 and P.arm_length == 0.17
    # c_l reproduces Flightmare's thrust polynomial at hover
    a, b, c = quadrotor_params.FLIGHTMARE_THRUST_MAP
    w = P.hover_motor_speed
    assert a * w * w + b * w + c == pytest.approx(P.weight / 4, rel=1e-12)
    assert P.torque_coefficient == pytest.approx(0.016 * P.thrust_coefficient)
    assert 2.0 < P.thrust_to_weight < 10.0
    rows = P.table()
    assert [r["parameter"] for r in rows][:2] == ["mass", "arm_length"]
    assert all(r["source"] for r in rows)
    assert isinstance(hash(P), int) and P == qd.flightmare_quadrotor()
    with pytest.raises(ValueError):
        P.allocation_matrix[0, 0] = 1.0  # read-only
    assert isinstance(P, QuadrotorParams)


def test_library_step_matches_the_plain_python_reference():
    from locsafe_core.benchmarks.quadrotor import reference_step

    rng = np.random.default_rng(10)
    states = random_states(rng, 20)
    commands = rng.uniform(0.0, 2500.0, size=(20, 4))
    stepped = Quadrotor().step(states, commands)
    for state, command, fast in zip(states, commands, stepped):
        np.testing.assert_allclose(fast, reference_step(state.tolist(), command.tolist()), rtol=1e-13, atol=1e-13)


def test_quadrotor_benchmark_runs(tmp_path, monkeypatch):
    from locsafe_core.benchmarks import quadrotor as bench

    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(tmp_path))
    extra = bench.Case("hover, one vehicle", lambda: Quadrotor().step(hover_state(), np.full(4, 700.0)), 1, 1)
    rows = bench.main(n_batch=8, steps=3, batch_steps=2, repeats=2, extra_cases=[extra])
    assert rows[0]["ratio_vs_reference"] == 1.0 and len(rows) == 6
    assert rows[2]["vehicles"] == 8 and all(r["vehicle_steps_per_s"] > 0 for r in rows)
    assert rows[-1]["case"] == "hover, one vehicle"
    assert (tmp_path / "benchmarks" / "quadrotor.json").is_file()


def test_page_helpers_doublet_attitude_difference_and_layout_figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from locsafe_core.experiments.ch5 import quadrotor as ex
    from locsafe_core.plotting.quadrotor import motor_layout_figure

    setting = ex.DriftSetting(duration=1.6, start=0.1, pulse=0.1)
    commands = ex.roll_doublet(setting)
    assert commands.shape == (800, 4)
    # the doublet's roll torque integrates to zero; thrust changes only by the tiny delta^2 term
    torque = (P.allocation_matrix @ (commands ** 2).T).T
    assert abs(torque[:, 1].sum()) < 1e-9 and np.allclose(torque[:, 2:], 0.0, atol=1e-12)
    states = ex.fly(Quadrotor(), hover_state(), commands)
    assert states.shape == (801, 17)
    assert abs(quat.to_euler(states[-1, ATTITUDE])[0]) < 0.1 * abs(quat.to_euler(states[:, ATTITUDE])[:, 0]).max()
    small = quat.from_euler(1e-10, 0.0, 0.0)
    assert ex.attitude_difference(quat.IDENTITY, small) == pytest.approx(1e-10, rel=1e-6)
    with pytest.raises(ValueError, match="whole number of steps"):
        ex.fly(Quadrotor(dt=0.0015), hover_state(), commands[:2])
    names = [row["parameter"] for row in ex.parameter_table()]
    assert names[-4:] == ["thrust_to_weight", "camera_image_size", "camera_focal_length", "camera_principal_point"]
    assert ex.parameter_numbers()["camera_width_px"] == 480
    plt.close(motor_layout_figure(P))


def test_allocation_rows_as_evaluated_equal_the_matrix_product_per_mass_and_inertia():
    rng = np.random.default_rng(11)
    squared = rng.uniform(0.0, 4e6, size=(4, 50))
    no_yaw = dataclasses.replace(P, torque_coefficient=0.0)
    for params in (P, no_yaw):
        rows = qd._constants(params).allocation  # divided by the mass and the moments of inertia
        scale = np.array([params.mass, *params.inertia])[:, None]
        for row, expected in zip(rows, params.allocation_matrix @ squared / scale):
            np.testing.assert_allclose(row(list(squared)), expected, rtol=1e-12, atol=1e-18)
    generic = qd._Row.of(np.array([1.0, -2.0, 0.5, 0.0]))
    assert not generic.plus and generic(list(squared)) == pytest.approx(squared[0] - 2 * squared[1] + 0.5 * squared[2])


@pytest.mark.parametrize("n", [None, 5])
def test_hold_equals_repeated_steps(n):
    """Holding a command for k steps gives exactly the numbers of k calls of step()."""
    rng = np.random.default_rng(3)
    sim = Quadrotor()
    state = hover_state(FLIGHTMARE_QUADROTOR, n=n) if n else hover_state(FLIGHTMARE_QUADROTOR)
    command = FLIGHTMARE_QUADROTOR.hover_motor_speed * (1.0 + 0.1 * rng.standard_normal(state.shape[:-1] + (4,)))
    stepped = state
    for _ in range(10):
        stepped = sim.step(stepped, command)
    np.testing.assert_array_equal(sim.hold(state, command, 10), stepped)
    with pytest.raises(ValueError, match="steps must be"):
        sim.hold(state, command, 0)


def proportional_law(single: bool):
    """A rotor-speed law with memory, on components: speeds pushed towards hover against the body
    rates and the climb rate, past the motor limits now and then; it counts its calls."""
    calls = []
    hover, sqrt = P.hover_motor_speed, (np.sqrt if not single else float)

    def law(x):
        calls.append(1)
        push = 900.0 * x[9] + 0.5 * len(calls)
        return [hover - push + 2000.0 * x[10], hover - push - 2000.0 * x[11], hover - push - 2000.0 * x[10],
                hover - push + 2000.0 * x[11] + 0.0 * sqrt(4.0)]

    return law, calls


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
@pytest.mark.parametrize("n", [None, 6])
def test_closed_loop_equals_steps_of_the_law(n, integrator):
    """A law on components flown for k steps gives exactly the numbers of k rounds of step(law(state))."""
    rng = np.random.default_rng(4)
    sim = Quadrotor(integrator=integrator)
    state = random_states(rng, 6 if n else 1, rate=0.5, speed=1.0)
    state = state if n else state[0]
    law, calls = proportional_law(n is None)
    reference, _ = proportional_law(n is None)
    expected, clipped = state, False
    for _ in range(12):
        x = expected.tolist() if n is None else list(expected.T)
        command = np.array(reference(x)).T
        clipped |= bool(np.any((command > P.motor_speed_max) | (command < P.motor_speed_min)))
        expected = sim.step(expected, command)
    out = sim.closed_loop(state, law, 12)
    np.testing.assert_array_equal(out, expected)
    assert len(calls) == 12 and out.shape == state.shape and clipped


def test_closed_loop_errors():
    sim = Quadrotor()
    state = hover_state(n=3)
    law, _ = proportional_law(False)
    with pytest.raises(ValueError, match="steps must be"):
        sim.closed_loop(state, law, 0)
    with pytest.raises(ValueError, match="state must have shape"):
        sim.closed_loop(state[:, :4], law, 1)
    bad = state.copy()
    bad[0, 2] = np.inf
    with pytest.raises(ValueError, match="state must be finite"):
        sim.closed_loop(bad, law, 1)
    with pytest.raises(ValueError, match="state must be finite"):
        sim.closed_loop(bad[0], law, 1)
    with pytest.raises(ValueError, match="turned non-finite"):
        sim.closed_loop(state, lambda x: [np.nan, 0.0, 0.0, 0.0], 2)
    with pytest.raises(ValueError, match="turned non-finite"):
        sim.closed_loop(state[0], lambda x: [np.nan, 0.0, 0.0, 0.0], 2)


def test_closed_loop_keeps_any_batch_shape():
    rng = np.random.default_rng(5)
    sim = Quadrotor()
    flat = random_states(rng, 6, rate=0.5, speed=1.0)
    law, _ = proportional_law(False)
    again, _ = proportional_law(False)
    out = sim.closed_loop(flat.reshape(2, 3, 17), law, 4)
    assert out.shape == (2, 3, 17)
    np.testing.assert_array_equal(out.reshape(6, 17), sim.closed_loop(flat, again, 4))
