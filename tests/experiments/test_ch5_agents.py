"""Chapter 5c: the VO-safe and GT-state-based PPO agents, their runs, and the Table 5.1 evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from locsafe_core.envs.drone_nav import DroneNavEnv, DroneNavVecEnv
from locsafe_core.experiments import sb3_ppo
from locsafe_core.experiments.ch5 import evaluation as ev
from locsafe_core.experiments.ch5 import gt_state, vo_safe
from locsafe_core.repro import registry
from locsafe_core.repro.experiment import train_or_load


@pytest.fixture(scope="module")
def trained(ch5_smoke_runs):
    """The smoke-budget VO-safe and GT-state runs (trained once per session)."""
    return ch5_smoke_runs


def _linears(module: torch.nn.Module) -> int:
    return sum(isinstance(m, torch.nn.Linear) for m in module.modules())


def test_vo_safe_network_is_fig_5_4():
    """3 conv + 1 FC shared by actor and critic; the critic 2 FC, the actor 3 FC, onto 8 moves."""
    cfg = vo_safe.VO_SAFE_BUDGETS["smoke"]
    policy = vo_safe.load_policy(_untrained_state(cfg), cfg)
    trunk = policy.features_extractor
    assert sum(isinstance(m, torch.nn.Conv2d) for m in trunk.modules()) == 3
    assert _linears(trunk) == 1
    assert policy.share_features_extractor
    assert _linears(policy.mlp_extractor.policy_net) + _linears(policy.action_net) == 3
    assert _linears(policy.mlp_extractor.value_net) + _linears(policy.value_net) == 2
    assert policy.action_net.out_features == 8


def _untrained_state(cfg):
    venv = DroneNavVecEnv(1, cfg.env)
    model = vo_safe.make_model(cfg, venv)
    venv.close()
    return {"policy": model.policy.state_dict()}


def test_smoke_training_gives_a_curve_and_a_policy(trained):
    res = trained[0]
    curve = res.metrics["curve"]
    assert curve["steps"][-1] == res.metrics["steps"] >= 64
    policy = vo_safe.load_policy(res.state, res.config)
    obs, _ = DroneNavEnv(res.config.env).reset(seed=1)
    assert 0 <= vo_safe.greedy(policy)(obs) < 8


class _Stop(Exception):
    pass


def test_an_interrupted_run_resumes_from_its_checkpoint(tmp_path):
    """A run stopped after its first checkpoint continues from it to the full length."""
    from stable_baselines3 import PPO

    from locsafe_core.envs.drone_state import DroneStateVecEnv

    settings = sb3_ppo.PPOSettings(n_steps=16, batch_size=32, n_epochs=1)

    def make(venv):
        return PPO("MlpPolicy", venv, seed=0, device="cpu", **settings.kwargs())

    class Bar:
        def __init__(self, stop_at=None, **kw):
            self.n, self.stop_at = kw.get("initial", 0), stop_at

        def update(self, k):
            self.n += k
            if self.stop_at is not None and self.n > self.stop_at:
                raise _Stop

        def set_postfix(self, **_):
            pass

        def close(self):
            pass

    venv = DroneStateVecEnv(2)
    venv.seed(0)
    with pytest.raises(_Stop):
        sb3_ppo.run_ppo(make, venv, 96, checkpoint_dir=tmp_path / "ck", checkpoint_every=1,
                        progress=lambda **kw: Bar(stop_at=40, **kw))
    assert (tmp_path / "ck" / "model.zip").is_file()
    model, curve, resumed = sb3_ppo.run_ppo(make, venv, 96, checkpoint_dir=tmp_path / "ck", checkpoint_every=1,
                                            progress=lambda **kw: Bar(**kw))
    assert resumed and model.num_timesteps == 96
    assert curve.steps == [32, 64, 96]


def test_held_out_tasks_are_fixed_and_off_the_training_terrains():
    a, b = ev.held_out_tasks(4), ev.held_out_tasks(4)
    assert a == b
    pool = vo_safe.TRAINING_ENV.terrain_pool
    assert all(t.terrain_seed >= ev.TERRAIN_SEED_BASE > pool for t in a)
    for t in a:
        d = np.hypot(*(np.subtract(t.goal, t.start)))
        assert vo_safe.TRAINING_ENV.goal_distance[0] <= d <= vo_safe.TRAINING_ENV.goal_distance[1]


def test_every_agent_flies_the_held_out_tasks_and_fills_table_5_1(trained):
    vo, gt = trained
    jobs = [ev.EvalJob("vo_safe", 0, vo.state, vo.config, 2),
            ev.EvalJob("gt_state_based", 0, gt.state, gt.config, 2),
            ev.EvalJob("vo_state_based", 0, gt.state, gt.config, 2)]
    results = [ev.evaluate(j) for j in jobs]
    assert [len(r.episodes) for r in results] == [2, 2, 2]
    assert all(e.outcome in ("success", "false_arrival", "vo_failure", "crash", "timeout")
               for r in results for e in r.episodes)
    assert all(e.rmse is None for e in results[1].episodes)          # GT-state flies without VO
    assert all(e.rmse is not None for e in results[2].episodes)
    again = ev.evaluate(jobs[0])                                     # from the cache
    assert [e.outcome for e in again.episodes] == [e.outcome for e in results[0].episodes]
    rows, numbers = ev.table_5_1(results)
    assert [r["agent"] for r in rows] == ["vo_safe", "gt_state_based", "vo_state_based"]
    assert set(numbers) == set(registry().get("table5.1").thesis)
    assert numbers["gt_state_based"]["rmse_m"] is None
    for r in rows:
        assert sum(r[o] for o in ("success", "false_arrival", "vo_failure", "crash", "timeout")) == pytest.approx(1.0)


def test_vo_rate_variant_flies_the_same_policy_with_faster_vo(trained):
    vo, gt = trained
    agents = ev.TrainedAgents([vo], [gt])
    (job,) = agents.vo_rate_jobs(25, 1)
    assert job.agent == "vo_state_based" and job.config.env.vo_rate == 25.0 and job.state is gt.state
    assert job.config.env.vo_stride == 2 and gt.config.env.vo_rate == 10.0
    result = ev.evaluate(job)
    assert len(result.episodes) == 1 and result.episodes[0].rmse is not None
    with pytest.raises(ValueError, match="vo_rate"):
        agents.vo_rate_jobs(0, 1)


def test_open_loop_diagnostic_feeds_the_policy_the_true_state_and_keeps_vo(trained):
    vo, gt = trained
    (job,) = ev.TrainedAgents([vo], [gt]).open_loop_jobs(1)
    assert job.agent == "vo_state_based" and job.config.env.policy_sees == "true" and job.state is gt.state
    result = ev.evaluate(job)
    assert len(result.episodes) == 1 and result.episodes[0].rmse is not None


class _Hover:
    def predict(self, obs, deterministic=True):
        return np.zeros(4, dtype=np.float32), None


def test_camera_motion_of_a_hovering_vehicle_is_nil(trained):
    _, gt = trained
    from dataclasses import replace

    config = replace(gt.config.env, max_time=0.5)
    motion = ev.camera_motion(_Hover(), ev.held_out_tasks(1), config)
    assert set(motion) == {"yaw rate (rad/s)", "tilt (deg)", "speed (m/s)", "turn per VO frame (deg)",
                           "travel per VO frame (m)"}
    for median, p90 in motion.values():
        assert 0.0 <= median <= p90 < 1e-6


def test_unknown_agent_is_refused():
    with pytest.raises(ValueError, match="unknown agent 'vo-safe'"):
        ev.evaluate(ev.EvalJob("vo-safe", 0, {"policy": {}}, None, 1))


def test_failure_causes_read_the_ground_where_vo_was_lost():
    from locsafe_core.sim.terrain import Terrain, uniform_terrain

    water, grass = uniform_terrain(Terrain.WATER, (20.0, 20.0), seed=1), uniform_terrain(Terrain.GRASS, (20.0, 20.0), seed=1)
    tasks = [ev.CustomTask(0, water, (0.0, 0.0), (5.0, 0.0)), ev.CustomTask(1, grass, (0.0, 0.0), (5.0, 0.0))]
    path = np.array([[0.0, 0.0, 3.0], [1.0, 0.0, 3.0]])
    episodes = [ev.Episode(i, "vo_failure", 1, 1.0, 4.0, path, path) for i in (0, 1)]
    episodes.append(ev.Episode(1, "success", 5, 9.0, 0.5, path, path))
    causes = ev.failure_causes(ev.AgentResult("vo_state_based", 0, episodes), tasks, (3.0, 2.0))
    assert causes == {"unfavoured ground": 1, "over textured ground": 1}
    assert ev.untextured_share(water, (0.0, 0.0), (3.0, 2.0)) == 1.0


def test_crash_causes_read_the_rule_off_the_last_position():
    from locsafe_core.envs.drone_state import DroneStateConfig
    from locsafe_core.sim.terrain import Terrain, uniform_terrain

    c = DroneStateConfig()
    grass = uniform_terrain(Terrain.GRASS, (20.0, 20.0), seed=1)
    x0, x1, y0, y1 = grass.extent
    mid = (0.5 * (x0 + x1), 0.5 * (y0 + y1))
    ends = [(*mid, 0.2), (*mid, 2.5 * c.altitude), (x1 + 1.0, mid[1], c.altitude), (*mid, c.altitude)]
    episodes = [ev.Episode(0, "crash", 3, 0.1, 5.0, np.array([[*mid, c.altitude], end]), None) for end in ends]
    episodes.append(ev.Episode(0, "success", 3, 0.1, 0.1, np.array([[*mid, c.altitude]] * 2), None))
    tasks = [ev.CustomTask(0, grass, mid, (mid[0] + 5.0, mid[1]))]
    causes = ev.crash_causes(ev.AgentResult("gt_state_based", 0, episodes), tasks, c)
    assert causes == {"too low": 1, "too high": 1, "off the terrain": 1, "tilted over": 1}
