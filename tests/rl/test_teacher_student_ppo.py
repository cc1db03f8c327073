"""Teaching-based PPO (Section 6.2.1, Algorithm 3): the selector, the stored log-probabilities
and the importance weights of Eq 6.4-6.6, advantages from V_xi, equality with SB3's PPO where
the algorithm reduces to it, learning on the student's depth batch, save and load."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.utils import obs_as_tensor

from locsafe_core.envs.teacher_student import TeacherStudentVecEnv
from locsafe_core.envs.tracking import TrackingVecEnv
from locsafe_core.rl.teacher_student_ppo import (DEFAULT_EPSILON, LinearEpsilon, TeacherStudentPPO,
                                                 importance_weights, select_teacher)

# small and fast: 4 envs, 16 steps a rollout, episodes of 10 steps so that time limits truncate
SMALL = dict(n_steps=16, batch_size=32, n_epochs=2, device="cpu", policy_kwargs=dict(net_arch=[32, 32]))


def _state_env(n: int = 4) -> TeacherStudentVecEnv:
    """The teacher-observation task: the student sees what the teacher sees (for checks)."""
    return TeacherStudentVecEnv(n, observation="teacher", max_time=0.2)


def _other_teacher(seed: int = 11):
    return PPO("MlpPolicy", _state_env(), seed=seed, **SMALL).policy


def _one_rollout(model: TeacherStudentPPO) -> None:
    _, callback = model._setup_learn(model.n_steps * model.n_envs, None)
    callback.on_training_start(locals(), globals())
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)


# --------------------------------------------------------------------------- pure functions

def test_importance_weights_thesis_and_mixture():
    rng = np.random.default_rng(0)
    s, t = rng.normal(-3, 1, (5, 3)).astype(np.float32), rng.normal(-3, 1, (5, 3)).astype(np.float32)
    thesis = importance_weights(s, t)
    assert thesis.dtype == np.float32 and thesis.shape == (5, 3)
    np.testing.assert_allclose(thesis, np.exp(s.astype(float) - t), rtol=1e-6)
    eps = 0.3
    mixture = importance_weights(s, t, behaviour="mixture", epsilon=eps, max_weight=None)
    np.testing.assert_allclose(mixture, np.exp(s) / (eps * np.exp(t) + (1 - eps) * np.exp(s)), rtol=1e-5)
    assert mixture.max() <= 1 / (1 - eps) + 1e-6
    np.testing.assert_array_equal(importance_weights(s, t, behaviour="mixture", epsilon=0.0), 1.0)
    np.testing.assert_allclose(importance_weights(s, t, behaviour="mixture", epsilon=1.0), thesis, rtol=1e-6)
    assert importance_weights(s, t, max_weight=0.5).max() <= 0.5
    with pytest.raises(ValueError, match="behaviour"):
        importance_weights(s, t, behaviour="greedy")
    with pytest.raises(ValueError, match="epsilon"):
        importance_weights(s, t, behaviour="mixture", epsilon=1.5)
    with pytest.raises(ValueError, match="shape"):
        importance_weights(s, t[:2])
    with pytest.raises(ValueError, match="max_weight"):
        importance_weights(s, t, max_weight=-1.0)


def test_epsilon_schedule_and_selector_fraction():
    assert DEFAULT_EPSILON(1.0) == 0.5 and DEFAULT_EPSILON(0.75) == pytest.approx(0.25)
    assert DEFAULT_EPSILON(0.5) == 0.0 and DEFAULT_EPSILON(0.0) == 0.0
    assert LinearEpsilon(0.2, 0.2)(0.3) == pytest.approx(0.2)
    with pytest.raises(ValueError, match="start"):
        LinearEpsilon(1.5)
    rng = np.random.default_rng(1)
    for eps in (0.0, 0.1, 0.5, 1.0):
        n = 200 * 64
        share = np.mean([select_teacher(rng, 64, eps) for _ in range(200)])
        assert abs(share - eps) <= 4 * math.sqrt(eps * (1 - eps) / n) + 1e-12
    with pytest.raises(ValueError, match="epsilon"):
        select_teacher(rng, 4, -0.1)


def test_learner_teacher_fraction_matches_epsilon():
    eps = 0.3
    model = TeacherStudentPPO("MlpPolicy", _state_env(), _other_teacher(), epsilon=eps, seed=2, **SMALL)
    shares = []
    _, callback = model._setup_learn(10_000, None)
    callback.on_training_start(locals(), globals())
    for _ in range(6):
        model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
        assert model.rollout_buffer.epsilon == eps
        shares.append(model.rollout_buffer.from_teacher.mean())
    n = 6 * model.n_steps * model.n_envs
    assert abs(np.mean(shares) - eps) <= 4 * math.sqrt(eps * (1 - eps) / n)


# --------------------------------------------------------------------------- the environment

def test_env_gives_the_teacher_observation_of_the_same_states():
    both, plain = TeacherStudentVecEnv(3, max_time=0.2), TrackingVecEnv(3, observation="teacher", max_time=0.2)
    both.seed(5), plain.seed(5)
    obs, ref = both.reset(), plain.reset()
    assert set(obs) == {"depth", "state"} and obs["depth"].shape == (3, 1, 48, 64)
    assert both.teacher_observation_space == plain.observation_space
    rng, ended = np.random.default_rng(0), 0
    for _ in range(14):
        np.testing.assert_array_equal(both.teacher_observations(), ref)
        a = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        _, r1, d1, i1 = both.step(a)
        ref, r2, d2, i2 = plain.step(a)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for i in np.flatnonzero(d1):
            ended += 1
            np.testing.assert_array_equal(i1[i]["terminal_teacher_observation"], i2[i]["terminal_observation"])
    assert ended >= 3


# --------------------------------------------------------------------------- the rollout

def test_stored_log_probs_weights_and_teacher_values():
    teacher = _other_teacher()
    model = TeacherStudentPPO("MlpPolicy", _state_env(), teacher, epsilon=0.5, seed=4, **SMALL)
    _one_rollout(model)
    buf = model.rollout_buffer
    assert 0 < buf.from_teacher.mean() < 1
    obs = obs_as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]), "cpu")
    acts = th.as_tensor(buf.actions.reshape(-1, 4))
    with th.no_grad():
        v_xi, lp_xi, _ = teacher.evaluate_actions(obs, acts)
        v_phi, lp_theta, _ = model.policy.evaluate_actions(obs, acts)
    # both log-probabilities are of the executed action, whichever policy acted
    np.testing.assert_allclose(buf.teacher_log_probs.reshape(-1), lp_xi.numpy(), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(buf.log_probs.reshape(-1), lp_theta.numpy(), rtol=1e-5, atol=1e-5)
    # Eq 6.4-6.6: w = pi_theta_k / pi_xi from the stored log-probabilities
    expected = np.exp(buf.log_probs.astype(np.float64) - buf.teacher_log_probs).astype(np.float32)
    np.testing.assert_allclose(buf.weights, expected, rtol=1e-6)
    assert not np.allclose(buf.weights, 1.0)
    # Algorithm 3 line 10: the advantages' values are V_xi; the returns are A + V_xi
    np.testing.assert_allclose(buf.values.reshape(-1), v_xi.numpy().ravel(), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(buf.returns - buf.advantages, buf.values, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(buf.student_values.reshape(-1), v_phi.numpy().ravel(), rtol=1e-5, atol=1e-5)
    assert not np.allclose(buf.values, buf.student_values)
    model.train()  # the weighted update runs on this rollout


def test_advantages_from_the_student_critic_when_configured():
    model = TeacherStudentPPO("MlpPolicy", _state_env(), _other_teacher(), epsilon=0.5, seed=4,
                              advantage_values="student", behaviour="mixture", **SMALL)
    _one_rollout(model)
    buf = model.rollout_buffer
    np.testing.assert_array_equal(buf.values, buf.student_values)
    assert buf.weights.max() <= 1 / (1 - 0.5) + 1e-6


def test_the_weights_enter_the_policy_loss_only():
    """With every weight 0 (and no entropy bonus) the actor does not move; the critic still
    regresses on R(t) (Eq 6.7, unweighted)."""
    model = TeacherStudentPPO("MlpPolicy", _state_env(), _other_teacher(), epsilon=0.5, seed=8,
                              ent_coef=0.0, **SMALL)
    _one_rollout(model)
    model.rollout_buffer.weights[:] = 0.0
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.train()
    after = model.policy.state_dict()
    for k in before:
        moved = not th.equal(before[k], after[k])
        assert moved == (k.startswith("mlp_extractor.value_net") or k.startswith("value_net")), k


@pytest.mark.parametrize("behaviour", ["thesis", "mixture"])
def test_epsilon_zero_and_identical_teacher_is_sb3_ppo(behaviour):
    """Same seed, same data: one rollout and one train() give bit-identical parameters."""
    reference = PPO("MlpPolicy", _state_env(), seed=3, **SMALL)
    teacher = copy.deepcopy(reference.policy)
    reference.learn(SMALL["n_steps"] * 4)
    model = TeacherStudentPPO("MlpPolicy", _state_env(), teacher, epsilon=0.0, behaviour=behaviour, seed=3, **SMALL)
    model.learn(SMALL["n_steps"] * 4)
    assert model.rollout_buffer.from_teacher.sum() == 0
    np.testing.assert_array_equal(model.rollout_buffer.weights, 1.0)
    np.testing.assert_array_equal(model.rollout_buffer.advantages, reference.rollout_buffer.advantages)
    ours, theirs = model.policy.state_dict(), reference.policy.state_dict()
    assert ours.keys() == theirs.keys()
    for k in ours:
        assert th.equal(ours[k], theirs[k]), k
    assert not th.equal(ours["action_net.weight"], teacher.state_dict()["action_net.weight"])


def test_bad_arguments_raise():
    env, teacher = _state_env(), _other_teacher()
    with pytest.raises(ValueError, match="teacher"):
        TeacherStudentPPO("MlpPolicy", env, None, **SMALL)
    with pytest.raises(ValueError, match="behaviour"):
        TeacherStudentPPO("MlpPolicy", env, teacher, behaviour="expert", **SMALL)
    with pytest.raises(ValueError, match="epsilon"):
        TeacherStudentPPO("MlpPolicy", env, teacher, epsilon=2.0, **SMALL)
    with pytest.raises(ValueError, match="advantage_values"):
        TeacherStudentPPO("MlpPolicy", env, teacher, advantage_values="critic", **SMALL)
    plain = TeacherStudentPPO("MlpPolicy", TrackingVecEnv(4, observation="teacher"), teacher, **SMALL)
    with pytest.raises(ValueError, match="teacher_observations"):
        plain.learn(64)


# --------------------------------------------------------------------------- learning and save/load

def test_learn_on_the_student_depth_batch_with_the_smoke_teacher():
    from locsafe_core.experiments.ch6 import teacher as ch6_teacher
    from locsafe_core.experiments.sb3_ppo import run_ppo
    from locsafe_core.repro.experiment import train_or_load
    from locsafe_core.rl.features import ImageVectorExtractor

    res = train_or_load(ch6_teacher.TEACHER, "smoke")
    teacher = ch6_teacher.load_policy(res.state, res.config)
    before = {k: v.clone() for k, v in teacher.state_dict().items()}
    kwargs = dict(features_extractor_class=ImageVectorExtractor,
                  features_extractor_kwargs=dict(image_key="depth", vector_key="state", fc_size=64,
                                                 vector_through_fc=False),
                  net_arch=dict(pi=[64], vf=[64]), log_std_init=-1.0)
    venv = TeacherStudentVecEnv(4, max_time=0.5)
    venv.seed(0)

    def make(v):
        return TeacherStudentPPO("MultiInputPolicy", v, teacher, epsilon=LinearEpsilon(0.6, 0.2, 1.0), seed=0,
                                 n_steps=16, batch_size=32, n_epochs=2, device="cpu", policy_kwargs=kwargs)

    model, curve, resumed = run_ppo(make, venv, 3 * 16 * 4)
    assert not resumed and model.num_timesteps == 192 and len(curve.steps) == 3
    assert model.rollout_buffer.epsilon < 0.6
    assert all(th.isfinite(p).all() for p in model.policy.parameters())
    for k, v in model.teacher.state_dict().items():   # the teacher is never updated
        assert th.equal(v, before[k]), k


def test_save_and_load_round_trip(tmp_path):
    model = TeacherStudentPPO("MlpPolicy", _state_env(), _other_teacher(), epsilon=LinearEpsilon(0.4, 0.1, 0.5),
                              behaviour="mixture", max_weight=3.0, seed=6, **SMALL)
    model.learn(64)
    model.save(tmp_path / "model.zip")
    loaded = TeacherStudentPPO.load(tmp_path / "model.zip", env=_state_env(), device="cpu")
    for name in ("policy", "teacher"):
        a, b = getattr(model, name).state_dict(), getattr(loaded, name).state_dict()
        assert a.keys() == b.keys() and all(th.equal(a[k], b[k]) for k in a), name
    assert (loaded.epsilon, loaded.behaviour, loaded.max_weight, loaded.advantage_values) == \
        (LinearEpsilon(0.4, 0.1, 0.5), "mixture", 3.0, "teacher")
    assert not any(p.requires_grad for p in loaded.teacher.parameters())
    obs = _state_env().reset()
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    loaded.learn(64, reset_num_timesteps=False)
    assert loaded.num_timesteps == 128
