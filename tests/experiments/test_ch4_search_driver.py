"""The mapless, searching reference driver and agent C with a search memory (Chapter 4 page 3)."""

from __future__ import annotations

import dataclasses

import hashlib

import numpy as np
import pytest

from locsafe_core import paths
from locsafe_core.envs.outdoor_nav import OutdoorNavEnv
from locsafe_core.envs.search_waypoint import SearchWaypoint, SearchWaypointConfig
from locsafe_core.experiments.ch4 import agents, evaluation, tasks, training
from locsafe_core.experiments.ch4.search_driver import SearchDriver
from locsafe_core.repro import train_or_load
from locsafe_core.repro.artifacts import Artifact
from locsafe_core.repro.provenance import machine_fingerprint
from locsafe_core.repro.reevaluation import assert_matches_recorded
from locsafe_core.rl import networks
from locsafe_core.sim.outdoor_world import OutdoorWorld


def test_driver_keeps_its_landmarks_and_mostly_arrives_on_fastslam():
    result = evaluation.evaluate(SearchDriver(), tasks.env_config("C", "thesis"), tasks.test_seeds(10))
    assert result.rate("lost") == 0.0 and result.rate("collision") <= 0.1
    assert result.success_rate >= 0.6


def test_driver_does_not_read_the_map():
    # Two worlds that agree within sensing range of the robot's path and differ
    # beyond it: a searcher that uses only what it has sensed drives both alike.
    wall = np.stack([np.arange(2.0, 20.0, 1.8), np.full(10, 8.0)], axis=1)
    far = np.stack([np.full(8, 27.0), np.arange(10.0, 24.0, 1.8)], axis=1)  # > 5 m from the path below
    start, goal = np.array([4.0, 5.5, 0.0]), np.array([16.0, 5.5])
    actions = []
    for landmarks in (wall, np.vstack([wall, far])):
        env = OutdoorNavEnv(tasks.env_config("A"), control_noise_std=(0.0, 0.0))
        env.reset(seed=0, options={"world": OutdoorWorld(landmarks, start, goal, "yard")})
        driver, taken = SearchDriver(), []
        for _ in range(12):
            taken.append(int(driver.act([env])[0]))
            if env.step(taken[-1])[2]:
                break
        path = np.array(env.record.true_path)[:, :2]
        assert np.linalg.norm(path[:, None] - far, axis=-1).min() > env.config.sensing_range  # never sensed
        actions.append(taken)
    assert actions[0] == actions[1]


def test_search_agent_is_agent_c_with_the_waypoint_input():
    for budget in ("smoke", "ci", "paper"):
        c, searching = agents.AGENT_C.config(budget), agents.AGENT_C_SEARCH.config(budget)
        assert c.search is None and searching.search == SearchWaypointConfig()
        assert searching.env == c.env == tasks.env_config("C", "thesis")  # the thesis's task, wrapped
        shorter = dict(episodes=c.episodes, eval_every=c.eval_every) if budget == "ci" else {}
        assert dataclasses.replace(searching, search=None, **shorter) == c


def test_route_agent_is_the_search_agent_rewarded_for_its_waypoint_on_a_1m_grid():
    for budget in ("smoke", "ci", "paper"):
        searching, route = agents.AGENT_C_SEARCH.config(budget), agents.AGENT_C_ROUTE.config(budget)
        assert route.search == dataclasses.replace(searching.search, progress_to="waypoint", memory_resolution=1.0)
        assert dataclasses.replace(route, search=searching.search) == searching


def test_steady_agent_is_the_route_agent_with_its_bearing_held_for_60_degrees():
    for budget in ("smoke", "ci", "paper"):
        route, steady = agents.AGENT_C_ROUTE.config(budget), agents.AGENT_C_STEADY.config(budget)
        assert steady.search == dataclasses.replace(route.search, bearing_hysteresis=np.deg2rad(60.0))
        assert dataclasses.replace(steady, search=route.search) == route


def test_make_env_wraps_only_when_asked():
    config = tasks.env_config("C", "thesis")
    assert type(tasks.make_env(config)) is OutdoorNavEnv
    env = tasks.make_env(config, SearchWaypointConfig(progress_to="waypoint"))
    assert isinstance(env, SearchWaypoint) and env.unwrapped.config == config
    assert env.search.progress_to == "waypoint"
    with pytest.raises(TypeError, match="search must be a SearchWaypointConfig"):
        dataclasses.replace(agents.AGENT_C.config("smoke"), search={"lookahead": 2.0})


def test_search_agent_smoke_trains_and_is_scored_with_its_waypoints():
    res = train_or_load(agents.AGENT_C_SEARCH, "smoke")
    assert res.metrics["curve"]["episode"] == [0, 2, 4]
    assert res.config.search == SearchWaypointConfig()

#: The committed paper artifacts (tests point ``paths.paper_dir()`` elsewhere).
PAPER = paths.RESULTS_DIR / "paper"


#: What the committed seed-0 search agents did on the first five test tasks
#: through the task that fed the waypoint before it became a wrapper
#: (``OutdoorNavConfig(goal_input="waypoint", ...)``, at commit e256ba0, on
#: the machine of :data:`REFERENCE_MACHINE`): SHA-256 of every observation,
#: reward and waypoint, and each episode's return. The wrapper must repeat
#: them bit for bit there, and within sampling error elsewhere.
REFERENCE = {
    "ch4.outdoor.agent_c_search": ("e42fd5f28b3bd155a8340c633cbeb4f1a7617edb9820a5f5387ecd09a2679cde",
                                   [713.1792058218952, 760.9719033069551, 713.5882774897751, 699.6861114642495,
                                    -70.74934844888553]),
    "ch4.outdoor.agent_c_route": ("c79bc5f524632b9ea1c937bf326cb1105561123810fc99451f2f590d4f21f9b3",
                                  [768.8512816642884, 772.0469492121695, 713.547516755932, 712.1082163458947,
                                   537.6254616597555]),
    "ch4.outdoor.agent_c_steady": ("4a0a0c7936cbbf5d0831ad9232c251a450937c9b9984061a41f1361c203e52f0",
                                   [789.8813030496732, 775.4718168889798, 715.4237091782318, 713.5959274188032,
                                    555.2999382068923]),
}
REFERENCE_MACHINE = "7d6f8487cd42dbc1"


@pytest.mark.parametrize("experiment", [agents.AGENT_C_SEARCH, agents.AGENT_C_ROUTE, agents.AGENT_C_STEADY],
                         ids=lambda e: e.name)
def test_wrapper_repeats_the_episodes_of_the_task_it_replaced(experiment):
    cfg = experiment.config("paper", seed=0)
    digest = experiment.config_hash(cfg)
    art = Artifact.load(PAPER / experiment.name / digest[:12], expected_hash=digest)
    act = evaluation.greedy(training.load_network(art.state, cfg.hidden))
    h, returns = hashlib.sha256(), []
    for task in tasks.test_seeds(5):
        env = tasks.make_env(cfg.env, cfg.search)
        obs, _ = env.reset(seed=int(task))
        h.update(obs.tobytes())
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(int(act(obs[None])[0]))
            h.update(obs.tobytes())
            h.update(np.float64(reward).tobytes())
            total += reward
            done = terminated or truncated
        h.update(np.asarray(env.record.waypoints).tobytes())
        returns.append(total)
    recorded_digest, recorded = REFERENCE[experiment.name]
    if machine_fingerprint()["digest"] == REFERENCE_MACHINE:
        assert h.hexdigest() == recorded_digest and returns == recorded
    assert_matches_recorded(returns, float(np.mean(recorded)), {"fingerprint": {"digest": REFERENCE_MACHINE}},
                            recorded_values=recorded, what=experiment.name)


def test_migrated_artifacts_record_their_move():
    for experiment in (agents.AGENT_C_SEARCH, agents.AGENT_C_ROUTE, agents.AGENT_C_STEADY):
        for seed in agents.SEEDS["paper"]:
            cfg = experiment.config("paper", seed=seed)
            digest = experiment.config_hash(cfg)
            art = Artifact.load(PAPER / experiment.name / digest[:12], expected_hash=digest)
            prov = art.provenance
            assert prov["config_hash"] == digest and prov["seed"] == seed
            assert prov["config"]["search"] == dataclasses.asdict(cfg.search)
            assert "goal_input" not in prov["config"]["env"]
            assert prov["migrated"][-1]["from_config_hash"] != digest


def test_search_memory_figure_draws_three_moments_and_needs_the_waypoint_task():
    import matplotlib

    matplotlib.use("Agg")

    from locsafe_core.experiments.ch4 import outdoor_figures

    network = networks.q_layers(74, 5, (512, 512))
    config = tasks.env_config("C", "thesis", max_steps=12)
    fig = outdoor_figures.search_memory_figure(network, config, int(tasks.test_seeds(1)[0]),
                                               search=SearchWaypointConfig())
    assert len(fig.axes) == 3 and fig.axes[-1].get_title().startswith("step ")
    with pytest.raises(TypeError, match="SearchWaypointConfig"):
        outdoor_figures.search_memory_figure(network, tasks.env_config("C"), 0, search=None)
