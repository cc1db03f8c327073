"""The Chapter 5c VO-safe high-level environment: API, moves, Eq 5.12-5.15 rewards, termination."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import locsafe_core.envs  # noqa: F401  (registers the env)
from locsafe_core.envs.drone_nav import CALIBRATED_VO, DIRECTIONS, DroneNavConfig, DroneNavEnv, DroneNavVecEnv
from locsafe_core.sim.terrain import Terrain, uniform_terrain


@pytest.fixture(scope="module")
def grass():
    return uniform_terrain(Terrain.GRASS, (40.0, 40.0), seed=3)


def _reset(env, terrain, start, goal, **extra):
    return env.reset(seed=0, options={"terrain": terrain, "start": start, "goal": goal, **extra})


def test_check_env_and_registration():
    check_env(gym.make("locsafe/DroneNav-v0", render_mode="rgb_array").unwrapped)
    env = gym.make("locsafe/DroneNav-v0")
    obs, info = env.reset(seed=1)
    assert obs["image"].shape == (1, 48, 64) and obs["image"].dtype == np.uint8
    assert obs["goal"].shape == (2,) and env.action_space.n == 8
    c = DroneNavConfig()
    assert c.goal_distance[0] <= info["true_goal_distance"] <= c.goal_distance[1]
    np.testing.assert_allclose(obs["goal"], info["goal"] - info["estimated_position"][:2], atol=1e-5)


def test_eight_moves_go_1m_in_their_directions(grass):
    """Each action moves the set-point 1 m its way; the vehicle ends each move within the
    arrival radius of it, so a chain of moves covers 1 m each, the arrival error not adding up."""
    env = DroneNavEnv()
    r = env.config.arrival_radius
    for a in range(8):
        _reset(env, grass, (0.0, 0.0), (15.0, 15.0))
        start = env.true_position
        for k in range(1, 4):
            _, reward, terminated, truncated, info = env.step(a)
            assert not terminated and not truncated and info["outcome"] is None
            move = env.true_position - start
            assert abs(move[2]) < 0.05, f"action {a} changed the altitude by {move[2]:.3f} m"
            assert np.linalg.norm(move[:2] - k * DIRECTIONS[a]) < r + 0.02, \
                f"action {a}: {k} moves went {move[:2]}, not {k} m along {DIRECTIONS[a]}"
            assert info["reward_terms"]["goal"] == 0.0 and info["reward_terms"]["vo"] == 0.0
            assert reward == pytest.approx(info["reward_terms"]["progress"])
            assert info["vo_error"] < 0.5


def test_vo_failure_over_water_terminates_with_r_vo():
    env = DroneNavEnv()
    _reset(env, uniform_terrain(Terrain.WATER, (40.0, 40.0), seed=4), (0.0, 0.0), (8.0, 0.0))
    _, reward, terminated, truncated, info = env.step(0)
    assert terminated and not truncated and info["outcome"] == "vo_failure"
    assert info["reward_terms"]["vo"] == -10.0 and info["reward_terms"]["goal"] == 0.0
    assert reward == pytest.approx(-10.0 + info["reward_terms"]["progress"])
    assert reward == pytest.approx(-10.0, abs=1.0)


def test_goal_reward_inside_d_g_and_success(grass):
    env = DroneNavEnv()
    _reset(env, grass, (0.0, 0.0), (1.6, 0.0))
    _, reward, terminated, _, info = env.step(0)
    assert info["estimated_goal_distance"] <= env.config.goal_radius
    assert terminated and info["outcome"] == "success" and info["is_success"]
    assert info["reward_terms"]["goal"] == 10.0
    assert reward == pytest.approx(10.0 + info["reward_terms"]["progress"])


def test_believed_arrival_elsewhere_is_a_false_arrival(grass):
    env = DroneNavEnv()
    obs, _ = _reset(env, grass, (0.0, 0.0), (3.2, 0.0), estimate_offset=(2.0, 0.0))
    assert obs["goal"][0] == pytest.approx(1.2, abs=0.05)        # the goal as VO believes it
    _, reward, terminated, _, info = env.step(0)
    assert terminated and info["outcome"] == "false_arrival" and not info["is_success"]
    assert info["estimated_goal_distance"] <= 1.0 < info["true_goal_distance"]
    assert info["reward_terms"]["goal"] == 10.0


def test_timeout_truncates(grass):
    env = DroneNavEnv(max_steps=1)
    _reset(env, grass, (0.0, 0.0), (10.0, 0.0))
    _, _, terminated, truncated, info = env.step(4)
    assert truncated and not terminated and info["outcome"] == "timeout"


@pytest.mark.parametrize("bad", [{"altitude": 6.0}, {"altitude": -1.0}, {"alpha": math.nan},
                                 {"image_size": (4, 4)}, {"max_steps": 0}, {"goal_distance": (0.5, 3.0)},
                                 {"goal_distance": (10.0, 5.0)}, {"r_vo": 1.0}, {"vo_rate": 0.0},
                                 {"vo_lost_frames": 0}])
def test_bad_config_values_raise_naming_them(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        DroneNavConfig(**bad)


def test_unknown_fields_and_options_raise(grass):
    with pytest.raises(ValueError, match="unknown DroneNavConfig field"):
        DroneNavConfig.from_dict({"altitud": 3.0})
    with pytest.raises(ValueError, match="unknown DroneNavConfig field"):
        DroneNavEnv(altitud=3.0)
    env = DroneNavEnv()
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"teraine": grass})


@pytest.mark.parametrize("action", [math.nan, 8, -1, 1.5, "north"])
def test_invalid_action_raises(grass, action):
    env = DroneNavEnv()
    _reset(env, grass, (0.0, 0.0), (10.0, 0.0))
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_make_vec_env_builds_and_steps():
    from stable_baselines3.common.env_util import make_vec_env
    venv = make_vec_env("locsafe/DroneNav-v0", n_envs=2, seed=0)
    obs = venv.reset()
    assert obs["image"].shape == (2, 1, 48, 64) and obs["goal"].shape == (2, 2)
    obs, reward, done, infos = venv.step(np.array([0, 2]))
    assert reward.shape == (2,) and len(infos) == 2
    venv.close()


def test_rgb_array_frame(grass):
    env = DroneNavEnv(render_mode="rgb_array")
    _reset(env, grass, (0.0, 0.0), (10.0, 0.0))
    env.step(0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    with pytest.warns(UserWarning, match="render_mode=None"):
        assert DroneNavEnv().render() is None


def test_same_seed_same_episode():
    def run(seed):
        env = DroneNavEnv()
        obs, info = env.reset(seed=seed)
        out = [obs["goal"], obs["image"], info["start"]]
        for a in (0, 2):
            obs, _, te, tr, _ = env.step(a)
            out += [obs["goal"], obs["image"]]
            if te or tr:
                break
        return out

    for a, b in zip(run(7), run(7)):
        np.testing.assert_array_equal(a, b)


def test_benchmark_runs():
    from locsafe_core.benchmarks import drone_nav
    rows = drone_nav.rows(repeats=1, vec_envs=2)
    assert rows[0]["ratio_vs_reference"] == 1.0
    assert all(r["median_ms"] > 0 for r in rows) and any("steps_per_s" in r for r in rows)


def test_vec_env_flies_each_move_as_if_alone():
    """DroneNavVecEnv's one batched flight gives each env the episode it would have had alone."""
    seeds, actions = (3, 4, 5), np.random.default_rng(0).integers(0, 8, (5, 3))
    vec = DroneNavVecEnv(3, seed=3, threads=2)
    vec.reset()
    singles = [DroneNavEnv() for _ in seeds]
    for env, s in zip(singles, seeds):
        env.reset(seed=s)
    alive, compared = [True] * len(seeds), 0
    for step in actions:
        obs, rewards, dones, infos = vec.step(step)
        for i, (env, a) in enumerate(zip(singles, step)):
            if not alive[i]:
                continue
            o, r, terminated, truncated, info = env.step(a)
            assert r == pytest.approx(rewards[i], abs=1e-6)
            assert info["outcome"] == infos[i]["outcome"]
            np.testing.assert_allclose(infos[i]["true_position"], env.true_position, atol=1e-6)
            if not dones[i]:
                np.testing.assert_array_equal(obs["image"][i], o["image"])
            alive[i] = not (terminated or truncated)
            compared += 1
    assert compared >= 8
    vec.close()


def test_vec_env_resets_finished_episodes():
    vec = DroneNavVecEnv(2, seed=0, max_steps=1)
    vec.reset()
    obs, _, dones, infos = vec.step(np.array([0, 4]))
    assert dones.all() and all(i["outcome"] is not None for i in infos)
    assert all("terminal_observation" in i for i in infos)
    assert obs["image"].shape == (2, 1, 48, 64)


def test_terrain_pool_draws_shared_maps():
    env = DroneNavEnv(terrain_pool=3)
    maps = {id(env.reset(seed=s) and env.terrain) for s in range(12)}
    assert len(maps) <= 3
    with pytest.raises(ValueError, match="terrain_pool"):
        DroneNavConfig(terrain_pool=0)


def test_calibrated_vo_is_what_the_calibration_chooses():
    from locsafe_core.experiments.ch5.perception import calibrate_thresholds

    assert calibrate_thresholds("ci").config == CALIBRATED_VO
