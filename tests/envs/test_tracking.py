"""The Chapter 6 tracking env (Sections 6.2.2, 6.3.1): API in both observation modes, the action
map, each reward term of Eq 6.9-6.15 under its constructed condition, the terminations, reset
options, the batched env against the single one, bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env

import locsafe_core.envs  # noqa: F401  (registers the env)
from locsafe_core.envs.tracking import (ALTITUDE, COLLISION, DISTANCE, NO_OUTCOME, TARGET_ARRIVED, TIMEOUT,
                                        TrackingConfig, TrackingEnv, TrackingVecEnv, judge, rate_command)
from locsafe_core.sim import quaternion as quat
from locsafe_core.sim.quadrotor import FLIGHTMARE_QUADROTOR as PARAMS
from locsafe_core.sim.quadrotor import hover_state
from locsafe_core.sim.sphere_world import SphereWorld

CONFIG = TrackingConfig()
FAR = (np.array([[[100.0, 100.0, 0.0]]]), np.array([[0.5]]))   # one sphere out of the way


def _judge(tracker=(0.0, 0.0, 0.0), yaw=0.0, target=(2.0, 0.0), goal=(50.0, 0.0), spheres=FAR,
           out_of_time=False, config=CONFIG):
    state = hover_state(PARAMS, position=tracker, yaw=yaw)[None]
    t = np.array([[*target, 0.0, 0.0]])
    return judge(state, t, np.array([goal]), *spheres, np.array([out_of_time]), config)


def test_check_env_both_modes_and_registration():
    check_env(gym.make("locsafe/Tracking-v0", render_mode="rgb_array").unwrapped)
    check_env(gym.make("locsafe/Tracking-v0", observation="student").unwrapped)
    env = gym.make("locsafe/Tracking-v0")
    obs, info = env.reset(seed=1)
    assert obs.shape == (4 * 5 + 13,) and obs.dtype == np.float32 and env.action_space.shape == (4,)
    assert info["distance"] == pytest.approx(2.0) and all(abs(v) < 1e-12 for v in info["reward_terms"].values())
    np.testing.assert_allclose(obs[-6:-3], info["target_position"] - info["tracker_position"], atol=1e-6)
    student = TrackingEnv(observation="student")
    o, _ = student.reset(seed=1)
    assert o["depth"].shape == (1, 48, 64) and o["depth"].dtype == np.uint8 and o["state"].shape == (13,)
    # the target 2 m straight ahead fills the image centre: (2 - 0.3) m of the 10 m range
    assert o["depth"][0, 23:25, 31:33].mean() == pytest.approx(1.7 / 10 * 255, abs=2)
    frame = TrackingEnv(render_mode="rgb_array")
    frame.reset(seed=0)
    image = frame.render()
    assert image.shape == (400, 400, 3) and image.dtype == np.uint8 and (image != 255).any()


def test_sb3_make_vec_env_builds_it():
    venv = make_vec_env("locsafe/Tracking-v0", n_envs=2, seed=0)
    obs = venv.reset()
    assert obs.shape == (2, 33)
    obs, reward, done, info = venv.step(np.zeros((2, 4)))
    assert reward.shape == (2,) and "reward_terms" in info[0]


def test_action_map_clips_and_zero_is_hover():
    thrust, rates = rate_command(np.zeros(4), CONFIG)
    assert thrust == pytest.approx(PARAMS.weight) and np.all(rates == 0.0)
    t1, r1 = rate_command(np.array([[5.0, -5.0, 0.5, 9.0]]), CONFIG)
    t2, r2 = rate_command(np.array([[1.0, -1.0, 0.5, 1.0]]), CONFIG)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_allclose(r2[0], [-3.0, 1.5, 2.0])
    low, _ = rate_command(np.array([-1.0, 0, 0, 0]), CONFIG)
    assert low == pytest.approx(4 * PARAMS.thrust_coefficient * PARAMS.motor_speed_min ** 2)
    env = TrackingEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


def test_visibility_terms_eq_6_10_to_6_12():
    alpha, beta = CONFIG.camera.alpha, CONFIG.camera.beta
    v = _judge(target=(2.0, 2.0 * math.tan(math.radians(30))))   # 30 deg to the left
    assert v.gamma[0] == pytest.approx(-math.radians(30))
    assert v.horizontal[0] == pytest.approx(-0.2 * (math.exp(math.radians(30) - alpha / 2) - math.exp(-alpha / 2)))
    assert v.vertical[0] == 0.0 and v.visibility[0] == v.horizontal[0] and v.reward[0] == v.horizontal[0]
    below = _judge(tracker=(0.0, 0.0, 2.0))                        # psi = 45 deg > beta / 2
    assert below.psi[0] == pytest.approx(math.pi / 4)
    assert below.vertical[0] == pytest.approx(-0.2 * math.exp(math.pi / 4 - beta / 2))
    inside = _judge(tracker=(0.0, 0.0, 2.0 * math.tan(math.radians(30))))   # psi = 30 deg < beta / 2
    assert inside.vertical[0] == 0.0 and inside.horizontal[0] == pytest.approx(0.0, abs=1e-12)
    weighted = _judge(tracker=(0.0, 0.0, 2.0), config=TrackingConfig(visibility_weight=0.1))
    assert weighted.visibility[0] == pytest.approx(0.1 * below.vertical[0])
    assert _judge(target=(-2.0, 0.0)).horizontal[0] < -1.0          # the target behind the camera


def test_safe_distance_collision_occlusion_and_altitude_terms():
    ok = _judge()
    assert ok.reward[0] == 0.0 and ok.code[0] == NO_OUTCOME
    for target in ((0.5, 0.0), (4.5, 0.0)):
        j = _judge(target=target)
        assert j.safe_distance[0] == -10.0 and j.code[0] == DISTANCE
    hit = _judge(spheres=(np.array([[[0.0, 1.1, 0.0]]]), np.array([[0.9]])))   # 1.1 < 0.9 + 0.25
    assert hit.collision[0] == -10.0 and hit.code[0] == COLLISION
    miss = _judge(spheres=(np.array([[[0.0, 1.2, 0.0]]]), np.array([[0.9]])))
    assert miss.collision[0] == 0.0
    ground = _judge(tracker=(0.0, 0.0, -4.8), target=(1.5, 0.0), config=TrackingConfig(altitude_bounds=(-4.9, 4)))
    assert ground.collision[0] == -10.0 and ground.code[0] == COLLISION
    # a sphere 0.9 m off the line of sight: not within r = 0.6, within r_inflate = 1.1
    near = (np.array([[[1.0, 0.9, 0.0]]]), np.array([[0.6]]))
    assert _judge(spheres=near).occlusion[0] == -1.0
    assert _judge(spheres=near, config=TrackingConfig(occlusion_margin=0.2)).occlusion[0] == 0.0
    # on the line of sight extended behind the camera, within r_inflate of it: must not count
    behind = (np.array([[[-1.5, 0.0, 0.0]]]), np.array([[1.0]]))
    j = _judge(spheres=behind)
    assert j.occlusion[0] == 0.0 and j.collision[0] == 0.0 and j.reward[0] == 0.0
    high = _judge(tracker=(0.0, 0.0, 4.2), target=(1.0, 0.0), config=TrackingConfig(d_upper=10.0))
    assert high.altitude[0] == -10.0 and high.code[0] == ALTITUDE
    assert _judge(target=(2.0, 0.0), goal=(2.5, 0.0)).code[0] == TARGET_ARRIVED
    assert _judge(out_of_time=True).code[0] == TIMEOUT
    both = _judge(target=(0.5, 0.0), spheres=(np.array([[[0.0, 1.1, 0.0]]]), np.array([[0.9]])))
    assert both.code[0] == COLLISION and both.safe_distance[0] == both.collision[0] == -10.0
    assert both.reward[0] == -21.0                                 # the sphere occludes too


def test_collision_and_distance_band_terminate_the_episode():
    world = SphereWorld(np.array([[-2.0, 1.0, 0.0], [30.0, 30.0, 0.0]]), np.array([0.8, 1.0]))
    env = TrackingEnv()
    env.reset(seed=0, options={"world": world, "goal": (12.0, 0.0)})
    np.testing.assert_allclose(env.tracker_state[:3], [-2.0, 0.0, 0.0])
    _, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert terminated and not truncated and info["outcome"] == "collision"
    assert info["reward_terms"]["collision"] == -10.0 and reward <= -10.0
    env.reset(seed=0, options={"world_seed": 3, "goal": (12.0, 0.0)})
    for _ in range(400):                  # hovering while the target drives off
        _, reward, terminated, truncated, info = env.step(np.zeros(4))
        if terminated or truncated:
            break
    assert terminated and info["outcome"] == "distance" and info["reward_terms"]["safe_distance"] == -10.0
    assert info["distance"] > CONFIG.d_upper
    short = TrackingEnv(max_time=0.1)
    short.reset(seed=0)
    for _ in range(5):
        out = short.step(np.zeros(4))
    assert out[3] and not out[2] and out[4]["outcome"] == "timeout"


def test_reset_options_and_bad_input():
    env = TrackingEnv()
    _, info = env.reset(seed=0, options={"tracker_position": (1.0, -1.0, 0.5), "tracker_yaw": 0.3,
                                         "target_start": (2.0, -1.0), "goal": (9.0, 5.0), "world_seed": 4})
    np.testing.assert_allclose(env.tracker_state[:3], [1.0, -1.0, 0.5])
    np.testing.assert_allclose(quat.to_euler(env.tracker_state[3:7])[2], 0.3)
    np.testing.assert_allclose(info["target_position"], [2.0, -1.0, 0.0])
    a = env.world.centres.copy()
    env.reset(options={"world_seed": 4, "target_start": (2.0, -1.0), "goal": (9.0, 5.0),
                       "tracker_position": (1.0, -1.0, 0.5)})
    np.testing.assert_array_equal(env.world.centres, a)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"goal_xy": (1, 2)})
    with pytest.raises(ValueError, match="goal"):
        env.reset(options={"goal": (1.0, np.nan)})
    with pytest.raises(ValueError, match="spawn_distance"):
        TrackingConfig(d_lower=3.0)
    with pytest.raises(ValueError, match="unknown TrackingConfig"):
        TrackingConfig.from_dict({"dl": 1.0})
    with pytest.raises(ValueError, match="observation"):
        TrackingEnv(observation="pixels")
    with pytest.raises(ValueError, match="n_envs"):
        TrackingVecEnv(0)


@pytest.mark.parametrize("mode", ["teacher", "student"])
def test_batched_equals_single_step_for_step(mode):
    n, steps = 3, 120
    venv = TrackingVecEnv(n, observation=mode)
    venv.seed(0)
    batch_obs = venv.reset()
    envs = [TrackingEnv(observation=mode) for _ in range(n)]
    singles = [e.reset(seed=i)[0] for i, e in enumerate(envs)]
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(steps):
        actions = rng.uniform(-0.2, 0.2, (n, 4)).astype(np.float32)
        batch_obs, rewards, done, infos = venv.step(actions)
        for i, env in enumerate(envs):
            obs, reward, terminated, truncated, info = env.step(actions[i])
            assert reward == rewards[i]
            assert (terminated or truncated) == done[i] and info["outcome"] == infos[i]["outcome"]
            if done[i]:
                dones += 1
                final = infos[i]["terminal_observation"]
                if mode == "teacher":
                    np.testing.assert_array_equal(final, obs)
                else:
                    np.testing.assert_array_equal(final["state"], obs["state"])
                assert infos[i]["TimeLimit.truncated"] == truncated
                obs, _ = env.reset()
            if mode == "teacher":
                np.testing.assert_array_equal(batch_obs[i], obs)
            else:
                np.testing.assert_array_equal(batch_obs["state"][i], obs["state"])
                np.testing.assert_array_equal(batch_obs["depth"][i], obs["depth"])
    assert dones >= 1


@pytest.mark.parametrize("mode", ["teacher", "student"])
def test_batched_equals_single_envs_through_partial_resets(mode):
    """Hard actions on some envs end their episodes early and at different steps, so the batch
    restarts a few of its rows while the others fly on; every row still matches its single env
    bit for bit: observations, rewards, terms, outcomes, terminal observations and states."""
    n, steps = 6, 150
    venv = TrackingVecEnv(n, observation=mode)
    venv.seed(10)
    venv.reset()
    envs = [TrackingEnv(observation=mode) for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=10 + i)
    rng = np.random.default_rng(1)
    scale = np.array([1.2, 1.2, 0.6, 0.3, 0.1, 1.2])[:, None]    # beyond the box too: clipped alike
    partial, episodes = 0, np.ones(n, dtype=int)
    for _ in range(steps):
        actions = (rng.uniform(-1.0, 1.0, (n, 4)) * scale).astype(np.float32)
        batch_obs, rewards, done, infos = venv.step(actions)
        partial += bool(0 < done.sum() < n)
        for i, env in enumerate(envs):
            obs, reward, terminated, truncated, info = env.step(actions[i])
            assert reward == rewards[i] and (terminated or truncated) == done[i]
            assert info["outcome"] == infos[i]["outcome"]
            if done[i]:
                episodes[i] += 1
                assert infos[i]["reward_terms"] == info["reward_terms"]
                final = infos[i]["terminal_observation"]
                for key in (["depth", "state"] if mode == "student" else [None]):
                    np.testing.assert_array_equal(final if key is None else final[key],
                                                  obs if key is None else obs[key])
                obs, _ = env.reset()
            np.testing.assert_array_equal(venv.state[i], env.tracker_state)
            np.testing.assert_array_equal(venv.target[i], env.target_state)
            for key in (["depth", "state"] if mode == "student" else [None]):
                np.testing.assert_array_equal(batch_obs[i] if key is None else batch_obs[key][i],
                                              obs if key is None else obs[key])
    assert partial >= 3 and episodes.max() >= 3


def _pursuit(env: TrackingEnv, gap: float = 2.0) -> np.ndarray:
    """A scripted tracker (test helper): a PD law on the point ``gap`` behind the target, turned into
    collective thrust and body rates by a geometric attitude law, facing the target."""
    s, t = env.tracker_state, env.target_state
    p, v, rot = s[:3], s[7:10], quat.to_rotation_matrix(s[3:7])
    p_t, v_t = np.array([t[0], t[1], 0.0]), np.array([t[2], t[3], 0.0])
    rel = p_t - p
    h = rel[:2] / max(np.linalg.norm(rel[:2]), 1e-6)
    acc = 2.0 * (p_t - gap * np.array([h[0], h[1], 0.0]) - p) + 2.5 * (v_t - v)
    acc[:2] = np.clip(acc[:2], -4.0, 4.0)
    acc[2] += PARAMS.gravity
    z = acc / np.linalg.norm(acc)
    heading = np.array([h[0], h[1], 0.0])
    y = np.cross(z, heading)
    y /= np.linalg.norm(y)
    desired = np.stack([np.cross(y, z), y, z], axis=1)
    e = desired.T @ rot - rot.T @ desired
    rates = -3.0 * np.array([e[2, 1], e[0, 2], e[1, 0]])
    w = PARAMS.weight
    a0 = (PARAMS.mass * acc @ rot[:, 2] - w) / (w - 4 * PARAMS.thrust_coefficient * PARAMS.motor_speed_min ** 2)
    return np.clip(np.concatenate([[a0], rates / np.array(env.config.body_rate_limit)]), -1.0, 1.0)


@pytest.mark.parametrize("max_time, outcome", [(15.0, "target_arrived"), (None, "timeout")])
def test_a_scripted_pursuit_tracks_the_target_to_its_goal_or_to_the_time_limit(max_time, outcome):
    # the default 10 s limit ends before the target's 15-20 m drive: a good tracker runs to it
    env = TrackingEnv() if max_time is None else TrackingEnv(max_time=max_time)
    for seed in (0, 3):
        env.reset(seed=seed)
        total = 0.0
        for _ in range(env.config.max_steps):
            _, reward, terminated, truncated, info = env.step(_pursuit(env))
            total += reward
            if terminated or truncated:
                break
        assert info["outcome"] == outcome and info["is_success"]
        assert total > -1.0 and abs(info["gamma"]) < 0.2


def test_camera_view_shows_the_target_ahead():
    env = TrackingEnv()
    env.reset(seed=0)
    rgb, depth = env.camera_view(80, 60)
    assert rgb.shape == (60, 80, 3) and rgb.dtype == np.uint8 and depth.shape == (60, 80)
    assert depth[30, 40] == pytest.approx(2.0 - 0.3, abs=0.02)       # the target, 2 m ahead
    assert rgb[30, 40, 2] > rgb[30, 40, 0]                           # drawn blue
