"""BodyRateController.fly: the rate loop and the dynamics held for k control periods give exactly
the numbers, states and controller memory, of k rounds of ``sim.step(state, controller(...))``."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.control.body_rate import BodyRateController
from locsafe_core.sim import quadrotor as quad

PARAMS = quad.FLIGHTMARE_QUADROTOR
SUBSTEPS = 10


def unfused(sim, ctl, state, thrust, rates, substeps):
    """The reference: one conversion and one check per control period; also returns the commands."""
    motors = []
    for _ in range(substeps):
        motors.append(ctl(state, thrust, rates))
        state = sim.step(state, motors[-1])
    return state, np.array(motors)


def assert_same_memory(a: BodyRateController, b: BodyRateController) -> None:
    for name in ("integral", "previous_rate", "has_previous"):
        assert np.array_equal(getattr(a.memory, name), getattr(b.memory, name)), name


def random_command(rng, n):
    """Thrusts from near zero to twice the weight and body rates up to 6 rad/s: many saturate the motors."""
    shape = () if n is None else (n,)
    thrust = PARAMS.weight * rng.uniform(0.05, 2.0, shape)
    rates = rng.uniform(-6.0, 6.0, shape + (3,)) * rng.choice([0.02, 1.0], shape + (1,))
    return (float(thrust) if n is None else thrust), rates


def start(n, rng):
    state = quad.hover_state(PARAMS, n=n)
    state[..., quad.POSITION] = rng.uniform(-5.0, 5.0, state[..., quad.POSITION].shape)
    return state


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
@pytest.mark.parametrize("n", [None, 64])
def test_fly_equals_the_loop_of_steps_with_resets_between(n, integrator):
    rng = np.random.default_rng(7)
    sim = quad.Quadrotor(PARAMS, integrator=integrator)
    fused, reference = BodyRateController(PARAMS, dt=sim.dt), BodyRateController(PARAMS, dt=sim.dt)
    fused.reset(1 if n is None else n)
    reference.reset(1 if n is None else n)
    state = expected = start(n, rng)
    saturated = False
    for policy_step in range(12):
        thrust, rates = random_command(rng, n)
        expected, motors = unfused(sim, reference, expected, thrust, rates, SUBSTEPS)
        state = fused.fly(sim, state, thrust, rates, SUBSTEPS)
        assert np.array_equal(state, expected), policy_step
        assert_same_memory(fused, reference)
        saturated |= bool(np.any((motors == PARAMS.motor_speed_max) | (motors == PARAMS.motor_speed_min)))
        if policy_step % 4 == 3:  # some vehicles start a new episode, as in TrackingVecEnv
            fresh = start(n, rng)
            if n is None:
                fused.reset(1)
                reference.reset(1)
                state, expected = fresh, fresh.copy()
            else:
                which = rng.random(n) < 0.3
                state, expected = state.copy(), expected.copy()
                state[which], expected[which] = fresh[which], fresh[which]
                fused.reset_vehicles(np.flatnonzero(which))
                reference.reset_vehicles(np.flatnonzero(which))
    assert saturated  # the commands did drive the motors to their limits


def test_fly_with_one_command_shared_by_a_batch():
    rng = np.random.default_rng(1)
    sim = quad.Quadrotor(PARAMS)
    fused, reference = BodyRateController(PARAMS), BodyRateController(PARAMS)
    state = expected = start(8, rng)
    for _ in range(3):
        rates = rng.uniform(-2.0, 2.0, 3)
        expected, _ = unfused(sim, reference, expected, PARAMS.weight, rates, 5)
        state = fused.fly(sim, state, PARAMS.weight, rates, 5)
        assert np.array_equal(state, expected)
        assert_same_memory(fused, reference)


def test_one_vehicle_flies_as_it_does_in_a_batch():
    rng = np.random.default_rng(2)
    sim = quad.Quadrotor(PARAMS)
    batch = start(16, rng)
    thrust, rates = random_command(rng, 16)
    together = BodyRateController(PARAMS).fly(sim, batch, thrust, rates, SUBSTEPS)
    for i in (0, 5, 15):
        alone = BodyRateController(PARAMS).fly(sim, batch[i], float(thrust[i]), rates[i], SUBSTEPS)
        assert np.array_equal(alone, together[i])


def test_fly_returns_a_new_writable_array_and_leaves_the_input_alone():
    sim, ctl = quad.Quadrotor(PARAMS), BodyRateController(PARAMS)
    state = quad.hover_state(PARAMS, n=4)
    before = state.copy()
    out = ctl.fly(sim, state, np.full(4, PARAMS.weight), np.zeros((4, 3)), 3)
    out[0] = 0.0
    assert np.array_equal(state, before)


def test_bad_inputs_are_clear_errors_and_leave_the_memory_alone():
    sim, ctl = quad.Quadrotor(PARAMS), BodyRateController(PARAMS)
    state = quad.hover_state(PARAMS, n=3)
    ctl.fly(sim, state, PARAMS.weight, np.zeros(3), 2)
    memory = [m.copy() for m in (ctl.memory.integral, ctl.memory.previous_rate, ctl.memory.has_previous)]
    bad = state.copy()
    bad[1, 8] = np.nan
    with pytest.raises(ValueError, match="state must be finite"):
        ctl.fly(sim, bad, PARAMS.weight, np.zeros(3), 2)
    with pytest.raises(ValueError, match="collective_thrust must be finite"):
        ctl.fly(sim, state, np.array([PARAMS.weight, np.inf, PARAMS.weight]), np.zeros(3), 2)
    with pytest.raises(ValueError, match="body_rate_d must be finite"):
        ctl.fly(sim, state, PARAMS.weight, np.array([0.0, np.nan, 0.0]), 2)
    with pytest.raises(ValueError, match="body_rate_d must have shape"):
        ctl.fly(sim, state, PARAMS.weight, np.zeros((2, 3)), 2)
    with pytest.raises(ValueError, match="state must have shape"):
        ctl.fly(sim, state[:, :16], PARAMS.weight, np.zeros(3), 2)
    with pytest.raises(ValueError, match="steps must be"):
        ctl.fly(sim, state, PARAMS.weight, np.zeros(3), 0)
    with pytest.raises(ValueError, match="call reset"):
        ctl.fly(sim, state[:2], PARAMS.weight, np.zeros(3), 2)
    wild = state.copy()
    wild[2, quad.BODY_RATE] = 1e200  # finite, but the gyroscopic products overflow
    with np.errstate(all="ignore"), pytest.raises(ValueError, match="turned non-finite"):
        ctl.fly(sim, wild, PARAMS.weight, np.zeros(3), 2)
    for kept, now in zip(memory, (ctl.memory.integral, ctl.memory.previous_rate, ctl.memory.has_previous)):
        assert np.array_equal(kept, now)
    with pytest.raises(ValueError, match="state must be finite"):
        BodyRateController(PARAMS).fly(sim, np.full(17, np.nan), PARAMS.weight, np.zeros(3), 2)


@pytest.mark.parametrize("n", [None, 64])
def test_the_tracking_env_flight_is_the_loop_of_steps(n):
    """envs.tracking.fly, one 50 Hz policy step of the Chapter 6 env, against the per-substep loop."""
    from locsafe_core.envs.tracking import TrackingConfig, fly, rate_command

    rng = np.random.default_rng(11)
    config = TrackingConfig()
    sim = quad.Quadrotor(PARAMS, dt=config.control_dt)
    fused, reference = (BodyRateController(PARAMS, dt=config.control_dt) for _ in range(2))
    state = expected = start(n, rng)
    for _ in range(5):
        thrust, rates = rate_command(rng.uniform(-1.0, 1.0, (4,) if n is None else (n, 4)), config)
        state = fly(sim, fused, state, thrust, rates, config.substeps)
        expected, _ = unfused(sim, reference, expected, float(thrust) if n is None else thrust, rates,
                              config.substeps)
        assert np.array_equal(state, expected)
        assert_same_memory(fused, reference)
