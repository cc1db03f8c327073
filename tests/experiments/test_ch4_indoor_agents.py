"""Chapter 4b's indoor agents P, B and M: configs, smoke training, resume, held-out evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from locsafe_core.envs.indoor_nav import OUTCOMES, IndoorNavEnv
from locsafe_core.experiments.ch4 import indoor_agents as ia
from locsafe_core.experiments.ch4 import indoor_evaluation as ie
from locsafe_core.repro.budgets import Budget, UnknownBudgetError
from locsafe_core.repro.experiment import EXPERIMENTS, SEEDS, TrainContext, train_or_load
from locsafe_core.rl.recurrent_dqn import RecurrentGreedy, RecurrentQNetwork


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    """P, B and M trained at smoke, once, in a cache of their own."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path_factory.mktemp("ch4-indoor-smoke")))
        patch.setenv("LOCSAFE_PROGRESS", "0")
        yield {a: train_or_load(ia.experiment(a), "smoke") for a in ia.AGENTS}


def test_agents_are_registered_under_their_names():
    for agent, name in (("P", "ch4.indoor.agent_p"), ("B", "ch4.indoor.agent_b"), ("M", "ch4.indoor.agent_m")):
        assert EXPERIMENTS[name] is ia.experiment(agent)


def test_an_agent_trains_by_name_from_the_command_line(capsys):
    from locsafe_core.repro.cli import main

    assert main(["train", "ch4.indoor.agent_m", "--budget", "smoke"]) == 0
    assert "trained ch4.indoor.agent_m at smoke" in capsys.readouterr().out


def test_bad_agents_budgets_and_tasks_raise_naming_them():
    with pytest.raises(ValueError, match="agent must be one of .* got 'Q'"):
        ia.experiment("Q")
    with pytest.raises(ValueError, match="got 'Q'"):
        ia.IndoorTrainConfig("Q", episodes=3, eval_tasks=2)
    with pytest.raises(UnknownBudgetError, match="'huge'"):
        ia.AGENT_P.config("huge")
    with pytest.raises(ValueError, match="r_lost_on=False"):
        ia.IndoorTrainConfig("B", episodes=3, eval_tasks=2, env=ia.training_env_config("P"))
    with pytest.raises(ValueError, match="episodes must be an integer >= 1, got 0"):
        ia.IndoorTrainConfig("P", episodes=0, eval_tasks=2)
    with pytest.raises(ValueError, match="loss must be one of"):
        ia.IndoorTrainConfig("M", episodes=3, eval_tasks=2, loss="l1")
    with pytest.raises(ValueError, match="pose must be one of"):
        ie.setting_config(ia.training_env_config("P"), "odometry", "thesis")
    with pytest.raises(ValueError, match="protocol must be one of"):
        ie.setting_config(ia.training_env_config("P"), "estimated", "lenient")
    with pytest.raises(ValueError, match="n must be an integer >= 1, got 0"):
        ie.held_out_tasks(0)


def test_paper_configs_follow_the_thesis():
    p, b, m = (ia.experiment(a).config("paper") for a in ia.AGENTS)
    assert p.episodes == b.episodes == m.episodes == 3300  # Fig 4.16
    assert p.eval_tasks >= 100
    assert (p.learning_rate, p.gamma, p.epsilon_decay, p.target_update_episodes) == (2.5e-4, 0.99, 0.998, 10)
    assert p.env.r_lost_on and m.env.r_lost_on and not b.env.r_lost_on
    assert p.env.localisation == b.env.localisation == m.env.localisation == "hector"
    assert p.recurrent and b.recurrent and not m.recurrent
    assert p.recurrent_config().stored_state
    assert p.env.max_steps == 800


def test_all_three_agents_update_after_every_4th_step_at_every_budget():
    """The update frequency (ours) is one for P, B and M, so they take the same
    number of updates per env step: RecurrentDQN's ``train_freq`` for P and B,
    SB3's for M."""
    for budget in ("smoke", "ci", "paper"):
        for agent in ia.AGENTS:
            cfg = ia.experiment(agent).config(budget)
            assert cfg.train_freq == 4 and cfg.gradient_steps == 1
            assert cfg.recurrent_config().train_freq == 4
    m = ia.make_memoryless_model(ia.AGENT_M.config("smoke"), IndoorNavEnv())
    assert (m.train_freq.frequency, m.train_freq.unit.value, m.gradient_steps) == (4, "step", 1)
    with pytest.raises(ValueError, match="train_freq must be an integer >= 1, got 0"):
        ia.IndoorTrainConfig("P", episodes=3, eval_tasks=2, train_freq=0)


def test_the_recurrent_network_is_fig_4_13_and_m_drops_only_the_lstm():
    cfg = ia.AGENT_P.config("paper")
    net = RecurrentQNetwork(74, cfg.lstm_hidden, cfg.hidden, 5)
    assert isinstance(net.lstm, torch.nn.LSTM) and net.lstm.num_layers == 1
    dense = [m for m in net.head if isinstance(m, torch.nn.Linear)]
    assert len(dense) == 3 and dense[-1].out_features == 5
    memoryless = ia.load_network({k: v for k, v in ia.make_memoryless_model(
        ia.AGENT_M.config("paper"), IndoorNavEnv()).q_net.q_net.state_dict().items()})
    widths = [m.out_features for m in memoryless if isinstance(m, torch.nn.Linear)]
    assert widths == [d.out_features for d in dense]


def test_smoke_training_records_a_curve_and_the_held_out_summary(smoke_runs):
    obs, _ = IndoorNavEnv().reset(seed=3)
    for agent, run in smoke_runs.items():
        m = run.metrics
        curve = m["curve"]
        assert len(curve["outcome"]) == len(curve["return"]) == len(curve["length"]) == m["episodes"] == 3
        assert set(curve["outcome"]) <= set(OUTCOMES)
        assert sum(curve["length"]) == m["steps"] and m["steps_per_second"] > 0
        assert list(m["held_out"]) == [ie.setting_name(*s) for s in ie.SETTINGS[agent]]
        for summary in m["held_out"].values():
            assert summary["tasks"] == 2 and sum(summary["rates"][o] for o in OUTCOMES) == pytest.approx(1.0)
        network = ia.load_agent_network(run)
        assert isinstance(network, RecurrentQNetwork) == (agent != "M")
        from locsafe_core.experiments.ch4.evaluation import greedy

        policy = greedy(network)
        if isinstance(policy, RecurrentGreedy):
            policy.begin(1)
            action = policy.act(obs[None], np.array([0]))
        else:
            action = policy(obs[None])
        assert action.shape == (1,) and 0 <= int(action[0]) < 5
    b = smoke_runs["B"].metrics["curve"]
    assert "lost" not in b["outcome"]  # B's lost rule never ends an episode


def test_curve_rates_are_rolling_means():
    curve = {"outcome": ["collision", "success", "lost", "success"], "ever_lost": [False, False, True, True],
             "return": [0.0] * 4, "length": [1] * 4}
    rates = ia.curve_rates(curve, window=2)
    assert rates["success_rate"].tolist() == [0.0, 0.5, 0.5, 0.5]
    assert rates["lost_rate"].tolist() == [0.0, 0.0, 0.5, 0.5]
    assert rates["ever_lost_rate"].tolist() == [0.0, 0.0, 0.5, 1.0]
    with pytest.raises(ValueError, match="window"):
        ia.curve_rates(curve, window=0)


class _Stop(Exception):
    pass


class _Bar:
    def __init__(self, stop_after=None, initial=0, **_):
        self.n, self.stop_after = initial, stop_after

    def update(self, k):
        self.n += k
        if self.stop_after is not None and self.n > self.stop_after:
            raise _Stop

    def set_postfix(self, **_):
        pass

    def close(self):
        pass


class _Ctx(TrainContext):
    def __init__(self, stop_after=None, experiment=ia.AGENT_P):
        super().__init__(experiment, Budget.SMOKE, experiment.config_hash(experiment.config("smoke")))
        self.stop_after = stop_after

    def progress(self, total=None, desc=None, **kwargs):
        return _Bar(self.stop_after, **kwargs)


def test_a_stopped_recurrent_run_resumes_to_the_same_curve():
    """Agent P stopped after its episode-2 checkpoint and resumed ends as the uninterrupted run."""
    cfg = ia.AGENT_P.config("smoke")
    whole = ia.train(cfg, _Ctx())
    _Ctx().clear_checkpoint()
    with pytest.raises(_Stop):
        ia.train(cfg, _Ctx(stop_after=2))
    ctx = _Ctx()
    assert (ctx.checkpoint_dir / "progress.json").is_file()
    resumed = ia.train(cfg, ctx)
    assert resumed.provenance["resumed_from_checkpoint"]
    assert resumed.metrics["curve"] == whole.metrics["curve"]
    assert resumed.metrics["held_out"] == whole.metrics["held_out"]


def test_a_stopped_memoryless_run_resumes_from_its_checkpoint():
    import json

    cfg = ia.AGENT_M.config("smoke")
    with pytest.raises(_Stop):
        ia.train(cfg, _Ctx(stop_after=2, experiment=ia.AGENT_M))
    ctx = _Ctx(experiment=ia.AGENT_M)
    saved = json.loads((ctx.checkpoint_dir / "progress.json").read_text())["curve"]
    assert (ctx.checkpoint_dir / "model.zip").is_file() and len(saved["outcome"]) == 2
    resumed = ia.train(cfg, ctx)
    curve = resumed.metrics["curve"]
    assert resumed.provenance["resumed_from_checkpoint"] and resumed.metrics["episodes"] == 3
    assert {k: v[:2] for k, v in curve.items()} == saved and len(curve["outcome"]) == 3


def test_held_out_tasks_are_fixed_and_the_same_for_every_agent():
    a, b = ie.held_out_tasks(3), ie.held_out_tasks(5)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a, b))
    assert ie.task_seeds(3).min() >= ie.TEST_SEED_BASE > max(SEEDS["paper"])


def test_evaluation_is_deterministic():
    torch.manual_seed(0)
    policy = RecurrentGreedy(RecurrentQNetwork(74, 8, (32,), 5))
    cfg = ie.setting_config(ia.training_env_config("P", max_steps=30), "estimated", "consequences")
    first, again = ie.evaluate(policy, cfg, 3), ie.evaluate(policy, cfg, 3)
    assert first.outcomes.tolist() == again.outcomes.tolist()
    assert np.array_equal(first.returns, again.returns) and np.array_equal(first.lengths, again.lengths)
    assert first.summary()["outcomes"] == first.outcomes.tolist()


def test_a_recurrent_policy_starts_each_task_from_zero_and_carries_its_memory():
    """Each task's actions are those of the network unrolled over that task
    alone from a zero state, the state carried step to step; with the memory
    wiped every step the actions differ (so the carried state is used)."""
    torch.manual_seed(1)
    net = RecurrentQNetwork(74, 8, (32,), 5)
    with torch.no_grad():
        net.head[0].weight[:, 74:] *= 50.0  # let the memory decide the action
    cfg = ie.setting_config(ia.training_env_config("P", max_steps=25), "estimated", "consequences")
    result = ie.evaluate(RecurrentGreedy(net), cfg, 3, keep_records=True)
    wiped_differs = False
    for i, (start, goal) in enumerate(ie.held_out_tasks(3)):
        env = ie.FixedTask(IndoorNavEnv(cfg), start, goal)
        obs, _ = env.reset(seed=int(result.seeds[i]))
        state, carried, wiped = None, [], []
        for _ in result.records[i].actions:
            with torch.no_grad():
                q, state = net(torch.as_tensor(obs)[None, None], state)
                q0, _ = net(torch.as_tensor(obs)[None, None], None)
            carried.append(int(q[0, 0].argmax()))
            wiped.append(int(q0[0, 0].argmax()))
            obs, *_ = env.step(carried[-1])
        assert carried == result.records[i].actions
        wiped_differs |= carried != wiped
    assert wiped_differs


def test_fixed_task_refuses_other_reset_options():
    start, goal = ie.held_out_tasks(1)[0]
    env = ie.FixedTask(IndoorNavEnv(), start, goal)
    obs, info = env.reset(seed=0)
    assert np.allclose(info["true_pose"], start) and obs.shape == (74,)
    with pytest.raises(ValueError, match="FixedTask"):
        env.reset(seed=0, options={"goal": goal})


def test_rates_table_has_a_row_per_agent_and_setting(smoke_runs):
    rows = ie.rates_table({a: r.metrics["held_out"] for a, r in smoke_runs.items()})
    assert [(r["agent"], r["pose"], r["protocol"]) for r in rows] == \
        [(a, *s) for a in ia.AGENTS for s in ie.SETTINGS[a]]


def test_train_agents_gives_each_agent_its_seeds():
    runs = ia.train_agents("smoke", ("M",))
    assert list(runs) == ["M"] and [r.config.seed for r in runs["M"]] == list(SEEDS["smoke"])
