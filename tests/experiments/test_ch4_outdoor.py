"""Chapter 4a experiment machinery: schedules, training, evaluation, resume."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from locsafe_core.experiments.ch4 import agents, evaluation, tasks, training
from locsafe_core.repro import train_or_load
from locsafe_core.rl import networks
from locsafe_core.rl.episode_schedule import EpisodeSchedule


def test_q_network_is_fig_4_8():
    net = networks.q_layers(74, 5, (512, 512))
    shapes = [tuple(p.shape) for p in net.parameters()]
    assert shapes == [(512, 74), (512,), (512, 512), (512,), (5, 512), (5,)]
    assert isinstance(net[-1], torch.nn.Linear)  # linear output


def test_epsilon_schedule_is_per_episode():
    s = EpisodeSchedule(epsilon_decay=0.998, epsilon_min=0.01)
    s.episodes = 0
    assert s.epsilon == 1.0
    s.episodes = 1000
    assert s.epsilon == pytest.approx(0.998**1000)
    s.episodes = 10_000
    assert s.epsilon == 0.01
    with pytest.raises(ValueError, match="epsilon_decay"):
        EpisodeSchedule(epsilon_decay=1.5)


def test_agent_configs():
    a, c = agents.AGENT_A.config("paper"), agents.AGENT_C.config("paper")
    assert a.env.localisation == "ground_truth" and not a.env.lost_terminates
    assert c.env.localisation == "fastslam" and c.env.lost_terminates and c.env.r_lost == -300
    assert (a.learning_rate, a.gamma, a.epsilon_decay, a.replay_buffer, a.target_update_episodes) == \
        (2.5e-4, 0.99, 0.998, 1_000_000, 10)  # Table 4.1
    assert a.episodes >= 3000 and a.eval_tasks == 100
    assert a.loss == c.loss == "mse"  # Eq 4.4
    b = tasks.env_config("B", "consequences")
    assert b.localisation == "fastslam" and not b.lost_terminates
    with pytest.raises(ValueError, match="protocol"):
        tasks.env_config("C", "lenient")


def test_train_config_refuses_a_bad_loss_by_name():
    with pytest.raises(ValueError, match="loss must be one of .* got 'l1'"):
        training.TrainConfig("C", episodes=4, eval_every=2, eval_tasks=3, loss="l1")


def test_evaluation_is_deterministic_and_counts_outcomes():
    net = networks.q_layers(74, 5, (512, 512))
    torch.manual_seed(0)
    policy = evaluation.greedy(net)
    cfg = tasks.env_config("C", "thesis")
    seeds = tasks.test_seeds(6)
    a = evaluation.evaluate(policy, cfg, seeds)
    b = evaluation.evaluate(policy, cfg, seeds)
    assert np.array_equal(a.outcomes, b.outcomes) and np.array_equal(a.returns, b.returns)
    assert sum(a.rates()[o] for o in ("success", "false_arrival", "collision", "lost", "timeout")) \
        == pytest.approx(1.0)


def test_route_oracle_reaches_every_goal_on_ground_truth():
    # With the true pose the map-knowing route follower must succeed on every
    # task: each world has a safe route (feasibility) and the follower tracks it.
    from locsafe_core.experiments.ch4.route_oracle import RouteFollower

    result = evaluation.evaluate(RouteFollower(), tasks.env_config("A"), tasks.test_seeds(8))
    assert result.success_rate == 1.0 and not result.ever_lost.any()


def test_safe_route_lengths_are_routes_of_the_tasks():
    """Each task's safe route runs from its start to its goal, so it is at
    least the straight line. The first five test tasks all have one (a few
    per cent of worlds have none, and get NaN)."""
    from locsafe_core.envs.outdoor_nav import OutdoorNavEnv

    cfg = tasks.env_config("C", "thesis")
    seeds = tasks.test_seeds(5)
    lengths = tasks.safe_route_lengths(cfg, seeds)
    env = OutdoorNavEnv(cfg)
    straight = []
    for s in seeds:
        env.reset(seed=int(s))
        straight.append(np.linalg.norm(env.world.goal - env.world.start[:2]))
    assert np.all(np.isfinite(lengths)) and np.all(lengths >= np.array(straight) - 1e-9)
    assert np.array_equal(lengths, tasks.safe_route_lengths(cfg, seeds))


def test_smoke_training_trains_loads_and_targets_copy():
    res = train_or_load(agents.AGENT_C, "smoke")
    assert not res.loaded and res.metrics["episodes"] == 4
    assert res.metrics["curve"]["episode"] == [0, 2, 4]
    net = training.load_network(res.state)
    again = train_or_load(agents.AGENT_C, "smoke")
    assert again.loaded
    for p, q in zip(net.state_dict().values(), training.load_network(again.state).state_dict().values()):
        assert torch.equal(p, q)


@pytest.mark.parametrize("options", [{}, {"validation_tasks": 2}, {"loss": "mse"}])
def test_training_resumes_from_checkpoint(monkeypatch, options):
    """A run interrupted after its first checkpoint continues from it (with
    the squared loss, whose model class must survive the checkpoint, and with
    the validation choice, whose kept network must)."""
    from locsafe_core.rl import episode_schedule

    calls = {"n": 0}

    real_end = episode_schedule.EpisodeClock.end_episode

    def interrupting(self, episode_return):
        real_end(self, episode_return)
        if self.episodes == 3 and calls["n"] == 0:  # after the checkpoint at episode 2
            calls["n"] += 1
            raise KeyboardInterrupt

    monkeypatch.setattr(episode_schedule.EpisodeClock, "end_episode", interrupting)
    with pytest.raises(KeyboardInterrupt):
        train_or_load(agents.AGENT_A, "smoke", **options)
    res = train_or_load(agents.AGENT_A, "smoke", **options)
    assert res.provenance["resumed_from_checkpoint"] is True
    assert training.dqn_class(res.config).__name__ == ("VariantDQN" if options.get("loss") == "mse" else "DQN")
    if options.get("validation_tasks"):
        curve = res.metrics["curve"]
        kept = res.metrics["selected_episode"]
        assert kept in curve["episode"] and len(curve["validation_success_rate"]) == len(curve["episode"])
        assert res.metrics["final_success_rate"] == curve["success_rate"][curve["episode"].index(kept)]
        again = evaluation.evaluate(evaluation.greedy(training.load_network(res.state)), res.config.env,
                                 tasks.test_seeds(res.config.eval_tasks))
        assert again.success_rate == res.metrics["final_success_rate"]
    assert res.metrics["episodes"] == 4


def test_train_agents_uses_stored_paper_seeds_only(monkeypatch):
    """Paper without stored agents falls back to the ci seeds, each stamped ci;
    with a stored paper agent only its seed is used."""
    import dataclasses

    from locsafe_core.repro.budgets import Budget, BudgetTable
    from locsafe_core.repro.experiment import Experiment

    tiny = {b: agents.AGENT_A.configs["smoke"] for b in Budget}
    a = Experiment("test.agent_a", tiny, training.train)
    c = Experiment("test.agent_c", {b: dataclasses.replace(cfg, agent="C", env=None)
                                    for b, cfg in tiny.items()}, training.train)
    monkeypatch.setattr(agents, "AGENT_A", a)
    monkeypatch.setattr(agents, "AGENT_C", c)
    monkeypatch.setattr(agents, "SEEDS", BudgetTable(smoke=(0,), ci=(0,), paper=(0, 1, 2)))
    monkeypatch.setenv("LOCSAFE_WORKERS", "1")  # these experiments live in this test only: no worker finds them
    with pytest.warns(UserWarning, match="no committed paper artifact"):
        got = agents.train_agents("paper")
    assert [r.config.seed for r in got["C"]] == [0]
    assert all(r.budget is Budget.CI and r.requested_budget is Budget.PAPER for r in got["A"] + got["C"])
    train_or_load(c, "paper", train_paper=True, seed=2)
    with pytest.warns(UserWarning):
        got = agents.train_agents("paper")
    assert [(r.config.seed, r.budget) for r in got["C"]] == [(2, Budget.PAPER)]


def test_dqn_update_benchmark_runs(monkeypatch, tmp_path):
    from locsafe_core.benchmarks import dqn_update

    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(tmp_path))
    rows = dqn_update.main(updates=3, fill=130)
    assert len(rows) == 6 and all(r["ratio_vs_reference"] > 0 for r in rows)


def test_turning_before_end_measures_spinning():
    from locsafe_core.envs.outdoor_nav import EpisodeRecord
    from locsafe_core.experiments.ch4.outdoor_figures import turning_before_end

    spin = EpisodeRecord(true_path=[np.array([0.0, 0.0, 0.5 * k]) for k in range(20)])
    straight = EpisodeRecord(true_path=[np.array([0.25 * k, 0.0, 0.0]) for k in range(20)])
    assert turning_before_end(spin) == pytest.approx(4.0)
    assert turning_before_end(straight) == 0.0


def test_seam_crossings_count_a_target_behind_jumping_sides():
    from locsafe_core.envs.outdoor_nav import EpisodeRecord
    from locsafe_core.envs.search_waypoint import WaypointRecord
    from locsafe_core.experiments.ch4.outdoor_figures import seam_crossings

    poses = [np.array([0.0, 0.0, 0.0])] * 6
    # behind at +170, -170, +175, -175 deg: three jumps; then ahead, right and left: none
    behind = [np.array([np.cos(np.deg2rad(b)), np.sin(np.deg2rad(b))]) for b in (170, -170, 175, -175, 10, -10)]
    record = WaypointRecord(estimated_path=poses, waypoints=behind)
    assert seam_crossings(record) == 3
    assert seam_crossings(record, steps=1) == 0  # only the last two steps, both ahead
    with pytest.raises(ValueError, match="recorded with its waypoints"):
        seam_crossings(EpisodeRecord(estimated_path=poses))


def test_success_curve_marks_each_seeds_kept_network():
    from locsafe_core.experiments.ch4 import outdoor_figures

    runs = [{"episode": [0, 2, 4], "success_rate": [0.0, 0.6, 0.4]},
            {"episode": [0, 2, 4], "success_rate": [0.1, 0.3, 0.5]}]
    fig = outdoor_figures.success_curve_figure({"C: test": runs}, 0.8, "smoke", kept={"C: test": [2, None]})
    markers = [ln for ln in fig.axes[0].lines if ln.get_marker() == "o" and len(ln.get_xdata())]
    assert len(markers) == 1
    assert list(markers[0].get_xdata()) == [2] and list(markers[0].get_ydata()) == [0.6]
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend.count("kept network of each seed") == 1


def test_training_leaves_no_sb3_log_folders(monkeypatch, tmp_path):
    """SB3 makes an empty ``SB3-<date>`` temp folder per run unless given a logger."""
    import tempfile

    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))
    train_or_load(agents.AGENT_A, "smoke", seed=5)
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith("SB3-")]


def test_stuck_measures_a_wall_on_the_line_to_the_goal_and_circling():
    from locsafe_core.envs.outdoor_nav import EpisodeRecord
    from locsafe_core.experiments.ch4.outdoor_figures import net_motion, stuck_behind_wall
    from locsafe_core.sim.outdoor_world import OutdoorWorld

    world = OutdoorWorld(landmarks=np.array([[5.0, 0.0], [5.0, 3.0]]), start=np.zeros(3), goal=np.array([10.0, 0.0]),
                         layout="test")
    assert world.segment_blocked([0, 0], [10, 0]) and world.segment_blocked([0, 0.9], [10, 0.9])
    assert not world.segment_blocked([0, 1.5], [10, 1.5]) and not world.segment_blocked([0, 0], [4.0, 0])
    circling = EpisodeRecord(true_path=[np.array([2 + np.cos(k / 3), np.sin(k / 3), 0.0]) for k in range(60)])
    assert net_motion(circling) < 2.0
    straight = EpisodeRecord(true_path=[np.array([0.5 * k, 1.5, 0.0]) for k in range(60)])
    assert net_motion(straight) == pytest.approx(20.0) and not stuck_behind_wall(straight, world)
    at_wall = EpisodeRecord(true_path=[np.array([3.0, 0.2, 0.0])])
    assert stuck_behind_wall(at_wall, world)


def test_timeout_picks_put_walled_circling_first():
    from locsafe_core.envs.outdoor_nav import EpisodeRecord
    from locsafe_core.experiments.ch4.outdoor_figures import pick_episodes
    from locsafe_core.sim.outdoor_world import OutdoorWorld

    world = OutdoorWorld(landmarks=np.array([[5.0, 0.0]]), start=np.zeros(3), goal=np.array([10.0, 0.0]),
                         layout="test")
    circle = [np.array([3 + 0.5 * np.cos(k / 2), 0.5 * np.sin(k / 2), 0.0]) for k in range(60)]
    drift = [np.array([0.1 * k, 3.0, 0.0]) for k in range(60)]
    records = [EpisodeRecord(true_path=drift), EpisodeRecord(true_path=circle), EpisodeRecord(true_path=circle)]
    ev = evaluation.Evaluation(np.arange(3), np.array(["timeout", "timeout", "success"]), np.zeros(3, bool),
                            np.full(3, 60), np.zeros(3), records, [world] * 3)
    picks = pick_episodes(ev, "timeout", n=3)
    assert [p.index for p in picks] == [1, 0]
    assert picks[0].reason.startswith("time-out, goal behind a wall") and "behind" not in picks[1].reason


def test_checkpoints_do_not_pickle_the_progress_bar(monkeypatch):
    # Inside a notebook the progress bar is a widget that cannot be pickled;
    # a checkpoint must not drag it in through the epsilon schedule's closure.
    import threading

    from locsafe_core.repro.experiment import TrainContext

    class Bar:
        def __init__(self, **_):
            self.lock = threading.Lock()  # unpicklable, as a widget is

        def update(self, n=1):
            pass

        def set_postfix(self, **_):
            pass

        def close(self):
            pass

    monkeypatch.setattr(TrainContext, "progress", lambda self, **kw: Bar(**kw))
    res = train_or_load(agents.AGENT_A, "smoke", seed=7)  # smoke checkpoints every 2 episodes
    assert res.metrics["episodes"] == 4


def test_further_test_tasks_follow_the_test_tasks_and_miss_validation():
    first = tasks.test_seeds(tasks.EVAL_TASKS.pick("paper"))
    further = tasks.test_seeds(tasks.FURTHER_TEST_TASKS.pick("paper"), start=len(first))
    assert further[0] == first[-1] + 1 and len(further) == 300
    assert not set(further) & set(tasks.validation_seeds(100)) and not set(further) & set(first)


def test_mean_success_by_layout_averages_seeds_on_the_same_tasks():
    def run(outcomes, layouts=("yard", "yard", "clusters")):
        n = len(outcomes)
        return evaluation.Evaluation(np.arange(n), np.array(outcomes), np.zeros(n, bool), np.ones(n, int),
                                  np.zeros(n), layouts=np.array(layouts))

    a, b = run(["success", "collision", "success"]), run(["success", "success", "lost"])
    assert evaluation.mean_success_by_layout([a, b]) == {"clusters": (1, 0.5), "yard": (2, 0.75)}
    with pytest.raises(ValueError, match="same tasks"):
        evaluation.mean_success_by_layout([a, run(["success"] * 3, ("yard", "clusters", "clusters"))])


def test_reconvergence_error_is_the_error_kept_once_landmarks_are_back():
    from types import SimpleNamespace

    from locsafe_core.experiments.ch4 import outdoor_figures

    def record(offsets, seen):
        return SimpleNamespace(true_path=[np.array([i, 0.0, 0.0]) for i in range(len(seen))],
                               estimated_path=[np.array([i + o, 0.0, 0.0]) for i, o in enumerate(offsets)],
                               landmarks_observed=seen)

    seen = [1] * 3 + [0] * 3 + [1] * 10
    wrong = record([0] * 5 + [3.0] * 11, seen)  # the error jumps while blind and stays
    recovered = record([0] * 5 + [3.0] * 3 + [0.1] * 8, seen)  # re-anchored to the right pose
    assert outdoor_figures.reconvergence_error(wrong) == pytest.approx(3.0)
    assert outdoor_figures.reconvergence_error(recovered) == pytest.approx(0.1)
    assert outdoor_figures.reconvergence_error(record([0] * 16, [1] * 16)) == 0.0  # never blind
    short = record([3.0] * 16, [1] * 3 + [0] * 3 + [1] * 4 + [0] * 6)  # back in view too briefly
    assert outdoor_figures.reconvergence_error(short) == 0.0


def test_arrival_distance_figure_draws_one_curve_per_agent():
    from locsafe_core.experiments.ch4 import outdoor_figures

    fig = outdoor_figures.arrival_distance_figure({"C": np.array([0.5, 1.5]), "B": np.array([])}, 1.0, 2.0,
                                                  {"C": 4, "B": 4})
    lines = [line for line in fig.axes[0].get_lines() if line.get_label().endswith("arrivals)")]
    assert [line.get_label() for line in lines] == ["C (2 arrivals)", "B (0 arrivals)"]
    assert lines[0].get_ydata()[-1] == pytest.approx(0.5)  # two arrivals on four tasks
