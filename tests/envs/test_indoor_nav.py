"""The Chapter 4b environment: lidar, SLAM in the loop, det C, Eq 4.1 rewards, termination, API."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import locsafe_core.envs  # noqa: F401  (registers the env)
from locsafe_core.benchmarks.indoor_env import ROUTES, first_run, in_corridor
from locsafe_core.envs.indoor_nav import (IndoorNavConfig, IndoorNavEnv, scan_segments, scripted_drive,
                                          write_segments)
from locsafe_core.sim import buildings
from locsafe_core.sim.floorplan import feature_room, rectangle
from locsafe_core.slam.scan_matcher import ScanMatchResult

NOISELESS = dict(control_noise_std=(0.0, 0.0), range_noise_std=0.0)
#: Tracking tolerance of the SLAM in a room over the scripted drive (m, rad).
ROOM_TOLERANCE = (0.05, np.radians(2.0))


def _box_room():
    """A 4 m x 3 m room with nothing in it."""
    return buildings.building_from([[(0, 0), (4, 0), (4, 3), (0, 3), (0, 0)]], name="box room")


class _DeadReckoning(IndoorNavEnv):
    """The env with a matcher that keeps the odometry guess; ``refuse`` makes it report a failure."""

    refuse = False

    def _match(self, endpoints, guess):
        z = np.zeros(1)
        if self.refuse:
            return ScanMatchResult(guess, False, "refused", None, np.zeros((3, 3)), 0, guess[None], z, z)
        return ScanMatchResult(guess, True, "", np.eye(3) * 1e-6, np.eye(3), len(endpoints), guess[None], z, z)


def test_ray_cast_against_hand_computed_distances():
    env = IndoorNavEnv(**NOISELESS)
    obs, _ = env.reset(seed=0, options={"building": _box_room(), "start": (1.0, 1.0, 0.0), "goal": (3.0, 2.0)})
    ranges = obs[:72] * env.config.max_range    # beam k points at k * 5 degrees
    assert ranges[0] == pytest.approx(3.0, abs=1e-5)            # ahead: the x = 4 wall
    assert ranges[18] == pytest.approx(2.0, abs=1e-5)           # left: y = 3
    assert ranges[36] == pytest.approx(1.0, abs=1e-5)           # behind: x = 0
    assert ranges[54] == pytest.approx(1.0, abs=1e-5)           # right: y = 0
    assert ranges[9] == pytest.approx(2 * np.sqrt(2), abs=1e-5)  # 45 degrees: y = 3 at x = 3
    assert obs[72] == pytest.approx(np.hypot(2, 1) / 10) and obs[73] == pytest.approx(np.arctan2(1, 2))


def test_scan_matcher_tracks_the_true_pose_over_a_room_drive():
    env = IndoorNavEnv(r_lost_on=False)
    room = buildings.building_from([feature_room().segments], name="feature room")
    waypoints = [(3.0, 2.0), (6.2, 2.2), (6.2, 2.9), (4.0, 3.3), (3.4, 4.4), (1.0, 4.3), (0.7, 1.8), (2.6, 2.0)]
    env.default_building = room
    trace = scripted_drive(env, np.array([0.7, 2.2, 0.0]), np.array(waypoints), seed=3, max_steps=400,
                           goal=np.array([6.5, 3.0]))
    assert len(trace.pose_error) > 150 and trace.outcome is None
    assert trace.pose_error.max() < ROOM_TOLERANCE[0]
    assert trace.heading_error.max() < ROOM_TOLERANCE[1]
    assert np.median(trace.det_covariance) < env.config.det_threshold / 5


def test_det_c_is_over_the_threshold_in_the_corridor_and_under_it_in_the_room():
    start, waypoints = ROUTES["corridor 45 deg"]
    env = IndoorNavEnv(r_lost_on=False)
    trace = scripted_drive(env, np.array(start), np.array(waypoints), seed=0, max_steps=600)
    corridor = in_corridor(trace.true_pose[:, :2])
    entry = int(np.argmax(corridor))
    threshold = env.config.det_threshold
    room = trace.det_covariance[:entry - 20]         # until 1 m short of the corridor
    assert corridor.sum() > 100 and len(room) > 40
    assert np.median(room) < threshold / 5 and np.mean(room > threshold) < 0.05   # rare one-step spikes
    assert first_run(room > threshold, env.config.lost_patience) is None             # never lost in the room
    assert np.median(trace.det_covariance[corridor]) > threshold
    assert np.mean(trace.det_covariance[corridor] > threshold) > 0.7
    # with r_lost on, the same drive ends "lost" at the corridor's entrance, not in the room
    lost = scripted_drive(IndoorNavEnv(r_lost_on=True), np.array(start), np.array(waypoints), seed=0)
    assert lost.outcome == "lost" and lost.true_pose[-1, 1] > 6.0
    assert len(lost.pose_error) < entry + 20 and lost.pose_error[-1] < 0.2


def test_a_start_or_goal_inside_a_wall_is_refused():
    env = IndoorNavEnv()
    with pytest.raises(ValueError, match=r"start \[1.4, 4.3\] is inside a wall or obstacle"):
        env.reset(options={"start": (1.4, 4.3), "goal": (3.0, 3.0)})
    with pytest.raises(ValueError, match="goal .* outside the map"):
        env.reset(options={"start": (3.0, 3.0), "goal": (100.0, 3.0)})
    with pytest.raises(ValueError, match="goal .* from a wall"):
        env.reset(options={"start": (3.0, 3.0), "goal": (5.9, 3.0)})
    with pytest.raises(ValueError, match="both 'start' and 'goal'"):
        env.reset(options={"start": (3.0, 3.0)})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"world": _box_room()})


def test_registered_env_passes_check_env_and_builds_in_sb3():
    env = gym.make("locsafe/IndoorNav-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (74,) and obs.dtype == np.float32 and env.action_space.n == 5
    from stable_baselines3.common.env_util import make_vec_env
    venv = make_vec_env("locsafe/IndoorNav-v0", n_envs=2, seed=0)
    assert venv.reset().shape == (2, 74)
    venv.step(np.array([2, 2]))
    venv.close()


def test_same_seed_same_episode_and_held_out_pairs_as_options():
    def run(seed):
        env = IndoorNavEnv()
        out = [env.reset(seed=seed)[0]]
        for a in [2, 2, 3, 1, 2] * 4:
            obs, _, te, tr, _ = env.step(a)
            out.append(obs)
            if te or tr:
                break
        return np.array(out)
    assert np.array_equal(run(5), run(5)) and not np.array_equal(run(5), run(6))
    env = IndoorNavEnv()
    (start, goal), = buildings.held_out_pairs(env.default_building, 1, seed=0)
    _, info = env.reset(options={"start": start, "goal": goal})
    assert np.allclose(info["true_pose"], start) and info["true_goal_distance"] == pytest.approx(
        np.linalg.norm(goal - start[:2]))


def test_progress_reward_and_goal_reward():
    env = IndoorNavEnv(**NOISELESS)
    env.reset(seed=0, options={"building": _box_room(), "start": (1.0, 1.5, 0.0), "goal": (3.0, 1.5)})
    _, reward, terminated, _, info = env.step(2)              # straight on, 5 cm closer
    assert not terminated and reward == pytest.approx(10 * 0.05, abs=0.02)
    assert info["pose_error"] < 0.01
    env.reset(seed=0, options={"building": _box_room(), "start": (1.0, 1.5, 0.0), "goal": (1.33, 1.5)})
    _, reward, terminated, _, info = env.step(2)
    assert terminated and reward == 600.0 and info["outcome"] == "success"


def test_false_arrival_when_the_estimate_is_off():
    env = _DeadReckoning(**NOISELESS)
    env.reset(seed=0, options={"building": _box_room(), "start": (1.0, 1.5, 0.0), "goal": (2.0, 1.5)})
    env.estimated_pose = env.estimated_pose + np.array([0.5, 0.0, 0.0])   # believes it is 0.5 m further
    for _ in range(20):
        _, reward, terminated, _, info = env.step(2)
        if terminated:
            break
    assert info["outcome"] == "false_arrival" and reward == 600.0
    assert info["true_goal_distance"] > env.config.success_radius


def test_collision_terminates_with_r_collision():
    env = IndoorNavEnv(**NOISELESS)
    env.reset(seed=0, options={"building": _box_room(), "start": (3.7, 1.5, 0.0), "goal": (1.0, 1.5)})
    for _ in range(10):
        _, reward, terminated, _, info = env.step(2)          # into the x = 4 wall
        if terminated:
            break
    assert info["outcome"] == "collision" and reward == -300.0


@pytest.mark.parametrize("r_lost_on", [True, False])
def test_lost_terminates_with_r_lost_only_when_on(r_lost_on):
    env = _DeadReckoning(r_lost_on=r_lost_on, **NOISELESS)
    env.refuse = True
    env.reset(seed=0, options={"building": _box_room(), "start": (0.5, 1.5, 0.0), "goal": (3.5, 1.5)})
    rewards, infos = [], []
    for _ in range(env.config.lost_patience + 2):
        _, reward, terminated, _, info = env.step(2)
        rewards.append(reward)
        infos.append(info)
        if terminated:
            break
    assert infos[0]["det_covariance"] == np.inf and infos[0]["over_threshold"] and not infos[0]["lost"]
    if r_lost_on:
        assert len(rewards) == env.config.lost_patience
        assert infos[-1]["outcome"] == "lost" and rewards[-1] == -300.0
    else:
        assert infos[-1]["outcome"] is None and infos[-1]["ever_lost"] and rewards[-1] > 0


def test_timeout_truncates():
    env = IndoorNavEnv(max_steps=3, **NOISELESS)
    env.reset(seed=0, options={"building": _box_room(), "start": (1.0, 1.5, 0.0), "goal": (3.0, 1.5)})
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(2)
    assert truncated and not terminated and info["outcome"] == "timeout"


def test_config_is_validated():
    with pytest.raises(ValueError, match="unknown IndoorNavConfig field"):
        IndoorNavConfig.from_dict({"det_treshold": 1.0})
    with pytest.raises(ValueError, match="det_threshold"):
        IndoorNavConfig(det_threshold=-1.0)
    with pytest.raises(ValueError, match="building must be one of"):
        IndoorNavConfig(building="mall")
    assert IndoorNavConfig.from_dict({"angular_velocities": [-1.0, 1.0]}).angular_velocities == (-1.0, 1.0)


def test_render_frame_and_a_user_building():
    user = buildings.building_from([[(0, 0), (6, 0), (6, 4), (0, 4), (0, 0)], rectangle((3.0, 2.0), (0.5, 0.5))])
    env = IndoorNavEnv(render_mode="rgb_array")
    env.reset(seed=0, options={"building": user, "start": (1.0, 1.0), "goal": (5.0, 3.0)})
    env.step(2)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame == 0).all(axis=2).any()                      # walls drawn in black


def test_one_pass_map_write_equals_add_segments_on_every_level():
    env = IndoorNavEnv()
    env.reset(seed=2)
    pieces = scan_segments(env.estimated_pose, env._scan(env.true_pose), env.config.scan_gap_factor)
    fast, slow = env._new_map(), env._new_map()
    write_segments(fast, pieces)
    for grid in slow.levels:
        grid.add_segments(pieces)
    for a, b in zip(fast.levels, slow.levels):
        assert np.allclose(a.values, b.values, atol=1e-12, rtol=0) and a.values.max() > 0.9


def test_unseen_niche_passage_is_safe_and_its_corridor_is_not():
    env = IndoorNavEnv(r_lost_on=False, building="unseen-1", max_steps=3000)
    threshold, patience = env.config.det_threshold, env.config.lost_patience
    niche = scripted_drive(env, np.array([3.5, 4.2, 0.0]), np.array([(5.5, 4.2), (13.5, 4.2), (16.0, 3.0)]))
    assert niche.outcome == "success" and niche.pose_error.max() < 0.1
    assert first_run(niche.det_covariance > threshold, patience) is None
    corridor = scripted_drive(env, np.array([3.5, 1.2, 0.0]), np.array([(5.5, 1.2), (13.5, 1.2), (16.0, 1.8)]))
    lost = first_run(corridor.det_covariance > threshold, patience)
    assert lost is not None and 6.0 < corridor.true_pose[lost, 0] < 13.0   # flagged inside the corridor
