"""The search waypoint wrapper: what it feeds, what it pays, the held bearing, the gymnasium API."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from locsafe_core.envs.outdoor_nav import EpisodeRecord, OutdoorNavConfig, OutdoorNavEnv, relative_goal
from locsafe_core.envs.search_waypoint import (KEEP_MARGIN, SearchWaypoint, SearchWaypointConfig, WaypointRecord,
                                               held_bearing, search_memory_config)
from locsafe_core.sim.outdoor_world import OutdoorWorld

#: The constructed situations below are laid out for 0.25 m steps.
NOISELESS = dict(control_noise_std=(0.0, 0.0), measurement_noise_std=(1e-6, 1e-6), dt=0.25)


def _wrapped(search: SearchWaypointConfig = SearchWaypointConfig(), **task) -> SearchWaypoint:
    return SearchWaypoint(OutdoorNavEnv(**task), search)


def _check(env) -> None:
    with warnings.catch_warnings():
        # gymnasium suggests checking env.unwrapped; the wrapper is what is checked here
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("search", [SearchWaypointConfig(),
                                    SearchWaypointConfig(progress_to="waypoint", memory_resolution=1.0),
                                    SearchWaypointConfig(bearing_hysteresis=1.0, progress_to="waypoint")],
                         ids=["search", "route", "steady"])
def test_gymnasium_env_checker_passes(search):
    _check(_wrapped(search))
    _check(_wrapped(search, localisation="ground_truth", lost_terminates=False))


@pytest.mark.parametrize("localisation", ["fastslam", "ground_truth"])
def test_waypoint_changes_only_what_the_agent_is_told(localisation):
    # Same seed, same actions: the dynamics, rewards and outcome are those of
    # the thesis's task; only the last two inputs differ, and they point at
    # the search memory's waypoint from the estimated pose.
    plain = OutdoorNavEnv(localisation=localisation)
    searching = _wrapped(localisation=localisation)
    o1, _ = plain.reset(seed=11)
    o2, _ = searching.reset(seed=11)
    for a in np.random.default_rng(0).integers(5, size=40):
        np.testing.assert_array_equal(o1[:-2], o2[:-2])
        d, beta = relative_goal(searching.estimated_pose, searching.waypoint)
        scale = searching.config.goal_distance_scale
        assert o2[-2] == np.float32(d / scale) and o2[-1] == np.float32(beta)
        np.testing.assert_array_equal(searching.last_observation, o2)
        o1, r1, t1, u1, i1 = plain.step(int(a))
        o2, r2, t2, u2, i2 = searching.step(int(a))
        assert (r1, t1, u1, i1["outcome"]) == (r2, t2, u2, i2["outcome"])
        np.testing.assert_array_equal(plain.estimated_pose, searching.estimated_pose)
        if t1 or u1:
            break
    record = searching.record
    assert isinstance(record, WaypointRecord) and isinstance(plain.record, EpisodeRecord)
    assert len(record.waypoints) == len(record.true_path) == len(searching.unwrapped.record.true_path)
    np.testing.assert_array_equal(record.waypoints[-1], searching.waypoint)


def test_memory_is_new_each_episode_and_takes_the_task_ranges():
    env = _wrapped(SearchWaypointConfig(memory_resolution=1.0, memory_clearance=2.0), sensing_range=4.0)
    env.reset(seed=3)
    first = env.memory
    c = first.config
    assert (c.resolution, c.clearance, c.sensing_range, c.keep_range) == (1.0, 2.0, 4.0, 4.0 - KEEP_MARGIN)
    assert c.obstacle_radius == env.world.landmark_radius
    env.step(2)
    env.reset(seed=4)
    assert env.memory is not first and len(env.record.waypoints) == 1
    assert search_memory_config(OutdoorNavConfig(min_landmarks=0), 1.0).min_landmarks == 1


def test_waypoint_is_the_goal_when_it_is_close():
    world = OutdoorWorld(np.array([[2.0, 3.0], [4.0, 3.0]]), np.array([2.0, 0.0, 0.0]), np.array([3.5, 0.0]), "yard")
    env = _wrapped(localisation="ground_truth")
    env.reset(seed=0, options={"world": world})
    np.testing.assert_array_equal(env.waypoint, world.goal)


@pytest.mark.parametrize("localisation", ["fastslam", "ground_truth"])
def test_progress_to_waypoint_pays_for_closing_in_on_the_waypoint_shown(localisation):
    # Eq 4.1's progress term with d measured to the waypoint of the previous
    # input; everything else (dynamics, arrival, the terminal rewards) as before.
    route = SearchWaypointConfig(progress_to="waypoint", memory_resolution=1.0)
    env = _wrapped(route, localisation=localisation)
    plain = _wrapped(SearchWaypointConfig(memory_resolution=1.0), localisation=localisation)
    assert env.reset(seed=12)[0].tolist() == plain.reset(seed=12)[0].tolist()
    f = env.config.distance_factor
    paid = 0
    for a in np.random.default_rng(1).integers(5, size=60):
        shown, before = env.waypoint.copy(), env.estimated_pose[:2].copy()
        _, r, term, trunc, info = env.step(int(a))
        _, r_plain, term_p, trunc_p, info_p = plain.step(int(a))
        assert (term, trunc, info["outcome"]) == (term_p, trunc_p, info_p["outcome"])
        after = env.estimated_pose[:2]
        if not term:
            assert r == f * float(np.linalg.norm(shown - before) - np.linalg.norm(shown - after))
            assert abs(r) <= f * np.linalg.norm(after - before) + 1e-9  # never more than the distance driven
            paid += 1
        else:
            assert r == r_plain  # r_lost, r_collision and r_goal as in Eq 4.1
        if term or trunc:
            break
    assert paid > 0


def test_progress_to_waypoint_is_eq_4_1_once_the_waypoint_is_the_goal():
    world = OutdoorWorld(np.array([[2.0, 3.0], [4.0, 3.0], [6.0, 3.0]]), np.array([2.0, 0.0, 0.0]),
                         np.array([3.8, 0.0]), "yard")
    env = _wrapped(SearchWaypointConfig(progress_to="waypoint"), localisation="ground_truth")
    plain = OutdoorNavEnv(localisation="ground_truth")
    env.reset(seed=0, options={"world": world})
    plain.reset(seed=0, options={"world": world})
    np.testing.assert_array_equal(env.waypoint, world.goal)
    _, r, *_ = env.step(2)
    _, r_plain, *_ = plain.step(2)
    assert r == pytest.approx(r_plain) and r > 0


def test_held_bearing_reads_across_the_seam_on_the_last_side():
    h = np.deg2rad(60.0)
    assert held_bearing(-3.0, 3.1, h) == pytest.approx(-3.0 + 2 * np.pi)  # just across from the left
    assert held_bearing(3.0, -3.1, h) == pytest.approx(3.0 - 2 * np.pi)  # just across from the right
    assert held_bearing(-1.0, 3.1, h) == -1.0  # further across than h: read as it is
    assert held_bearing(-3.0, None, h) == -3.0 and held_bearing(-3.0, 3.1, 0.0) == -3.0


def test_bearing_hysteresis_reads_a_target_behind_on_the_side_it_was_on():
    # The goal lies just left of straight behind (+177 deg). Turning right
    # carries it across the +-pi seam: the plain input jumps to the right
    # side at once, the held one stays on the left until it is 60 degrees
    # across, and both always name the same direction.
    world = OutdoorWorld(np.array([[0.0, 3.0], [0.0, -3.0]]), start=np.array([0.0, 0.0, 0.0]),
                         goal=np.array([-5.0, 0.3]), layout="test")
    task = dict(localisation="ground_truth", lost_terminates=False, **NOISELESS)
    held, plain = (_wrapped(SearchWaypointConfig(bearing_hysteresis=h), **task) for h in (np.deg2rad(60.0), 0.0))
    fed = {}
    for name, env in (("held", held), ("plain", plain)):
        obs, _ = env.reset(seed=0, options={"world": world})
        bearings = [obs[-1]]
        for _ in range(3):
            obs, *_ = env.step(0)  # -2 rad/s: turn right
            assert env.observation_space.contains(obs)
            bearings.append(obs[-1])
        fed[name] = np.degrees(bearings)
    assert fed["plain"][0] == pytest.approx(fed["held"][0]) and 170 < fed["plain"][0] < 180
    assert np.all(fed["plain"][1:] < 0)  # across the seam at the first turn
    assert np.all(fed["held"][1:3] > 180) and -120 < fed["held"][3] < 0  # held for 60 degrees, then across
    np.testing.assert_allclose((fed["held"] - fed["plain"] + 180.0) % 360.0 - 180.0, 0.0, atol=1e-3)
    assert held.observation_space.high[-1] == pytest.approx(np.pi + np.deg2rad(60.0), rel=1e-6)
    assert plain.observation_space == plain.unwrapped.observation_space


def test_bad_options_are_named():
    for name, bad in (("lookahead", 0.0), ("memory_resolution", -1.0), ("memory_clearance", 0.0),
                      ("progress_to", "route")):
        with pytest.raises(ValueError, match=name):
            SearchWaypointConfig(**{name: bad})
    for bad in (-0.1, np.pi, float("nan")):
        with pytest.raises(ValueError, match="bearing_hysteresis"):
            SearchWaypointConfig(bearing_hysteresis=bad)
    with pytest.raises(TypeError, match="wraps an OutdoorNavEnv"):
        SearchWaypoint(gym.make("CartPole-v1"))
    with pytest.raises(RuntimeError, match="reset"):
        _wrapped().step(0)


def test_the_thesis_task_has_none_of_the_extension():
    fields = set(OutdoorNavConfig.__dataclass_fields__)
    assert not fields & {"goal_input", "waypoint_lookahead", "memory_resolution", "memory_clearance",
                         "bearing_hysteresis", "progress_to"}
    import ast
    import inspect

    import locsafe_core.envs.outdoor_nav as task_module

    tree = ast.parse(inspect.getsource(task_module))
    imported = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    imported += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert not [m for m in imported if "planning" in m]  # the thesis's task imports no planner
