"""The Chapter 5c GT-state-based baseline env (Section 5.4.1): API, action map, Eq 5.12-5.14
rewards, crash and timeout, the batched env against the single one, the VO-fed variant."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import locsafe_core.envs  # noqa: F401  (registers the env)
from locsafe_core.envs.drone_state import (OUTCOMES, DroneStateConfig, DroneStateEnv, DroneStateVecEnv,
                                           rotor_speed_command)
from locsafe_core.sim.quadrotor import FLIGHTMARE_QUADROTOR as PARAMS
from locsafe_core.sim.terrain import Terrain, uniform_terrain

#: Rear rotors (rear left, rear right) up, front ones down by as much: a nose-down pitch, +x.
PITCH_FORWARD = np.array([-0.05, 0.05, -0.05, 0.05])


@pytest.fixture(scope="module")
def grass():
    return uniform_terrain(Terrain.GRASS, (40.0, 40.0), seed=3)


def _reset(env, start=(10.0, 10.0), goal=(15.0, 10.0), **extra):
    return env.reset(seed=0, options={"start": start, "goal": goal, **extra})


def _run(env, action, steps):
    for _ in range(steps):
        out = env.step(action)
        if out[2] or out[3]:
            break
    return out


def test_check_env_and_registration():
    check_env(gym.make("locsafe/DroneStateNav-v0", render_mode="rgb_array").unwrapped)
    env = gym.make("locsafe/DroneStateNav-v0")
    obs, info = env.reset(seed=1)
    assert obs.shape == (9,) and obs.dtype == np.float32 and env.action_space.shape == (4,)
    c = DroneStateConfig()
    assert c.goal_distance[0] <= info["true_goal_distance"] <= c.goal_distance[1]
    np.testing.assert_allclose(obs[:3], info["goal"] - info["true_position"], atol=1e-5)
    np.testing.assert_array_equal(obs[3:], 0.0)                 # level hover at rest
    assert DroneStateEnv(include_velocity=True).observation_space.shape == (12,)


def test_action_maps_into_the_motor_limits_and_zero_is_hover():
    a = np.array([[-1.0, 0.0, 1.0, 0.5], [-7.0, 7.0, -0.5, 0.25]])
    speed = rotor_speed_command(a)
    assert np.all(speed >= PARAMS.motor_speed_min) and np.all(speed <= PARAMS.motor_speed_max)
    assert speed[0, 0] == pytest.approx(PARAMS.motor_speed_min) and speed[0, 1] == pytest.approx(PARAMS.hover_motor_speed)
    np.testing.assert_array_equal(speed[1, :2], speed[0, [0, 2]])   # out-of-range actions clipped
    assert np.all(np.diff(rotor_speed_command(np.linspace(-1, 1, 8)[:, None].repeat(4, 1))[:, 0]) > 0)
    env = DroneStateEnv()
    _reset(env)
    z0 = env.true_position[2]
    _, _, terminated, truncated, _ = _run(env, np.zeros(4), 50)      # 1 s
    assert not terminated and not truncated and abs(env.true_position[2] - z0) < 0.05


@pytest.mark.parametrize("action", [[math.nan, 0, 0, 0], [0, math.inf, 0, 0], [0.0, 0.0, 0.0], "up"])
def test_invalid_action_raises_naming_it(action):
    env = DroneStateEnv()
    _reset(env)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_progress_sign_follows_the_distance():
    env = DroneStateEnv()
    _reset(env, goal=(15.0, 10.0))                               # the goal ahead (+x)
    rewards = [env.step(PITCH_FORWARD)[1] for _ in range(15)]
    assert sum(rewards) > 0 and env.true_position[0] > 10.0
    _reset(env, goal=(5.0, 10.0))                                # the goal behind
    _, reward, _, _, info = _run(env, PITCH_FORWARD, 15)
    assert info["reward_terms"]["progress"] < 0 and reward == pytest.approx(info["reward_terms"]["progress"])


def test_goal_within_d_g_pays_r_goal_and_succeeds():
    env = DroneStateEnv()
    _reset(env, goal=(10.5, 10.0))
    _, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert terminated and not truncated and info["outcome"] == "success" and info["is_success"]
    assert info["reward_terms"]["goal"] == 10.0 and reward == pytest.approx(10.0, abs=1e-6)


@pytest.mark.parametrize("action, start", [(-np.ones(4), (10.0, 10.0)), (np.ones(4), (10.0, 10.0)),
                                           (np.array([1.0, -1.0, -1.0, 1.0]), (10.0, 10.0)),
                                           (PITCH_FORWARD, (63.95, 10.0))],
                         ids=["too_low", "too_high", "tilt", "off_terrain"])
def test_crash_terminates_with_r_crash(action, start):
    env = DroneStateEnv()
    _reset(env, start=start, goal=(20.0, 10.0))
    _, reward, terminated, truncated, info = _run(env, action, 200)
    assert terminated and not truncated and info["outcome"] == "crash"
    assert info["reward_terms"]["crash"] == -10.0
    assert reward == pytest.approx(-10.0 + info["reward_terms"]["progress"])


def test_timeout_truncates():
    env = DroneStateEnv(max_time=0.1)
    _reset(env)
    _, _, terminated, truncated, info = _run(env, np.zeros(4), 10)
    assert truncated and not terminated and info["outcome"] == "timeout" and info["steps"] == 5


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_batched_equals_single(n):
    steps = 120
    actions = np.random.default_rng(n).uniform(-0.3, 0.3, (steps, n, 4))
    venv = DroneStateVecEnv(n)
    venv.seed(20)
    first = venv.reset()
    batched = [venv.step(actions[t]) for t in range(steps)]
    assert sum(int(b[2].sum()) for b in batched) > 0             # auto-resets are exercised
    for i in range(n):
        env = DroneStateEnv()
        obs, _ = env.reset(seed=20 + i)
        np.testing.assert_allclose(obs, first[i], rtol=0, atol=1e-9)
        for t in range(steps):
            obs, reward, terminated, truncated, info = env.step(actions[t, i])
            b_obs, b_reward, b_done, b_info = batched[t]
            assert b_done[i] == (terminated or truncated) and b_info[i]["outcome"] == info["outcome"]
            assert np.float32(reward) == b_reward[i]                       # a VecEnv's rewards are float32
            if terminated or truncated:
                np.testing.assert_allclose(obs, b_info[i]["terminal_observation"], rtol=0, atol=1e-9)
                assert b_info[i]["TimeLimit.truncated"] == truncated
                obs, _ = env.reset()
            np.testing.assert_allclose(obs, b_obs[i], rtol=0, atol=1e-9)


def test_vec_env_options_and_attributes():
    venv = DroneStateVecEnv(2)
    venv.set_options([{"start": (10.0, 10.0), "goal": (10.5, 10.0)}, {}])
    venv.reset()
    np.testing.assert_array_equal(venv.get_attr("start", [0])[0], (10.0, 10.0))
    assert venv.get_attr("config") == [venv.config] * 2 and venv.env_is_wrapped(gym.Wrapper) == [False, False]
    _, reward, done, infos = venv.step(np.zeros((2, 4)))
    assert done[0] and infos[0]["outcome"] == "success" and reward[0] == pytest.approx(10.0, abs=1e-5)
    with pytest.raises(ValueError, match="state_source"):
        DroneStateVecEnv(2, state_source="vo")


def test_make_vec_env_builds_and_steps():
    from stable_baselines3.common.env_util import make_vec_env
    venv = make_vec_env("locsafe/DroneStateNav-v0", n_envs=2, seed=0)
    obs = venv.reset()
    assert obs.shape == (2, 9)
    obs, reward, done, infos = venv.step(np.zeros((2, 4), dtype=np.float32))
    assert reward.shape == (2,) and len(infos) == 2
    venv.close()


def test_vo_mode_short_episode_reports_vo_error(grass):
    env = DroneStateEnv(state_source="vo")
    _reset(env, start=(0.0, 0.0), goal=(8.0, 0.0), terrain=grass)
    for k in range(25):                                          # 0.5 s, 5 VO frames after the first
        _, _, terminated, truncated, info = env.step(PITCH_FORWARD if k < 10 else np.zeros(4))
        assert not terminated and not truncated
    assert info["vo_failed_frames"] == 0 and 0.0 <= info["vo_error"] < 0.3
    assert env.true_path.shape == env.estimated_path.shape == (6, 3)
    assert env.true_position[0] > 0.05


def test_vo_false_arrival_via_estimate_offset(grass):
    env = DroneStateEnv(state_source="vo")
    obs, _ = _reset(env, start=(0.0, 0.0), goal=(2.5, 0.0), terrain=grass, estimate_offset=(2.0, 0.0))
    assert obs[0] == pytest.approx(0.5, abs=1e-5)                 # the goal as VO believes it
    _, reward, terminated, _, info = env.step(np.zeros(4))
    assert terminated and info["outcome"] == "false_arrival" and not info["is_success"]
    assert info["reward_terms"]["goal"] == 10.0


def test_policy_sees_the_true_state_while_vo_judges_the_flight(grass):
    env = DroneStateEnv(state_source="vo", policy_sees="true")
    obs, _ = _reset(env, start=(0.0, 0.0), goal=(2.5, 0.0), terrain=grass, estimate_offset=(2.0, 0.0))
    assert obs[0] == pytest.approx(2.5, abs=1e-5)                 # the true goal, not VO's belief
    _, _, terminated, _, info = env.step(np.zeros(4))
    assert terminated and info["outcome"] == "false_arrival"      # still judged on VO's belief
    assert env.vehicle_state.shape == (17,)


def test_vo_failure_over_water_ends_the_episode():
    env = DroneStateEnv(state_source="vo")
    _reset(env, start=(0.0, 0.0), goal=(8.0, 0.0), terrain=uniform_terrain(Terrain.WATER, (40.0, 40.0), seed=4))
    _, reward, terminated, _, info = _run(env, np.zeros(4), 30)
    assert terminated and info["outcome"] == "vo_failure" and reward == pytest.approx(0.0, abs=1e-9)
    assert set(OUTCOMES) >= {info["outcome"]}


@pytest.mark.parametrize("bad", [{"altitude": -1.0}, {"alpha": math.nan}, {"policy_dt": 0.003},
                                 {"vo_rate": 7.0}, {"goal_distance": (0.5, 3.0)}, {"r_crash": 1.0},
                                 {"state_source": "gps"}, {"vo_lost_frames": 0}, {"max_tilt": 200.0},
                                 {"include_velocity": 1}, {"policy_sees": "gps"}])
def test_bad_config_values_raise_naming_them(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        DroneStateConfig(**bad)


def test_unknown_fields_and_options_raise(grass):
    with pytest.raises(ValueError, match="unknown DroneStateConfig field"):
        DroneStateEnv(altitud=3.0)
    env = DroneStateEnv()
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"teraine": grass})
    with pytest.raises(ValueError, match="both 'start' and 'goal'"):
        env.reset(options={"start": (1.0, 1.0)})
    with pytest.raises(ValueError, match="estimate_offset"):
        env.reset(options={"estimate_offset": (1.0, 0.0)})


def test_rgb_array_frame(grass):
    env = DroneStateEnv(render_mode="rgb_array")
    _reset(env)
    env.step(PITCH_FORWARD)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    with pytest.warns(UserWarning, match="render_mode=None"):
        assert DroneStateEnv().render() is None


def test_benchmark_runs():
    from locsafe_core.benchmarks import drone_state
    rows = drone_state.rows(repeats=1, steps=20)
    assert rows[0]["ratio_vs_reference"] == 1.0 and all(r["env_steps_per_s"] > 0 for r in rows)
