"""Teaching-based PPO (thesis Section 6.2.1, Eq 6.2-6.7, Algorithm 3, Fig 6.4).

A state-based teacher ``pi_xi`` (a trained stable-baselines3 ``ActorCriticPolicy``
on the teacher's observation) guides the training of a vision-based student
``pi_theta`` (SB3's PPO policy on the student's depth image and state).

**Algorithm 3, as built here** (:class:`TeacherStudentPPO`):

- line 5, the *selective module* of Fig 6.4: at every step and in every
  environment, independently, the teacher's sampled action is executed with
  probability ``epsilon``, otherwise the student's (:func:`select_teacher`);
- lines 6-7: the transition is stored with the log-probability of the executed
  action under *both* policies, ``log pi_theta_k(a|s)`` (the student at
  collection, ``theta_k``) and ``log pi_xi(a|s)``, the teacher's value ``V_xi(s)``,
  the student's ``V_phi(s)`` and which policy acted (:class:`TeacherStudentRolloutBuffer`);
- lines 9-10: GAE(lambda) advantages and lambda-returns (SB3's estimator), from
  the teacher's value function ``V_xi`` (``advantage_values="teacher"``, Algorithm 3
  line 10) or from the student's critic (``"student"``, standard PPO);
- line 11, Eq 6.6: every sample's PPO-clip objective ``L`` (Eq 6.3, ratio
  ``pi_theta / pi_theta_k`` clipped at ``1 +- clip_range``) is multiplied by the
  constant importance weight ``w = pi_theta_k(a|s) / pi_xi(a|s)``
  (Eq 6.4-6.5), ``exp`` of the two stored log-probabilities
  (:func:`importance_weights`), and the mean of ``w L`` is maximised with Adam;
- line 12, Eq 6.7: the student's critic is regressed (unweighted mean square)
  on the lambda-returns ``R(t)`` of line 9 (with ``advantage_values="teacher"``
  these bootstrap from ``V_xi``), SB3's entropy bonus and value weight as in PPO.

**What the thesis's estimator ignores.** Eq 6.4 is an exact change of measure
for *actions* at states drawn from the student's own state distribution
``rho^{pi_theta_k}``; Eq 6.5 then drops the state-density ratio
``rho^{pi_theta_k}(s) / rho^{behaviour}(s)`` ("as if the states come from the
behaviour policy"), so states visited because the teacher acted are weighted as
if the student had reached them. And it weights *every* sample by
``pi_theta_k / pi_xi``, as if every action had been drawn from the teacher
("all training samples are treated as if they originate from the teacher's
policy"), though with probability ``1 - epsilon`` it was drawn from the student:
such a sample is then weighted by a ratio that is not its own (at ``epsilon = 0``
the weights are still ``pi_theta_k / pi_xi``, not 1). The weights are not
clipped or normalised in the thesis; ``max_weight`` (ours, default ``None``)
caps them (a student action far in the teacher's tail has a weight that can
overflow float32, which a long run should guard against with a cap). Also, ``V_xi`` is the value of the *teacher's* policy, not of the
mixture that collected the data nor of the student.

**Ours: the mixture behaviour policy** (``behaviour="mixture"``). Because the
selector picks the teacher with probability ``epsilon`` independently of the
state, the executed action is exactly a draw from
``mu = epsilon pi_xi + (1 - epsilon) pi_theta_k``, and the correct per-action
weight is ``w = pi_theta_k / mu`` (bounded by ``1 / (1 - epsilon)``; it is 1 at
``epsilon = 0``), clipped at ``max_weight`` (truncated importance sampling;
default 10, ours). It still ignores the state-density ratio.

**epsilon and its schedule.** The thesis gives neither a value nor a schedule
(Algorithm 3 writes a constant ``epsilon``). ``epsilon`` is a number (constant,
the literal reading) or a function of SB3's ``progress_remaining`` (1 at the
start of training, 0 at the end), evaluated once per rollout. The default is
ours: :class:`LinearEpsilon` from 0.5 down to 0 over the first half of training
(:data:`DEFAULT_EPSILON`), so that the second half collects with the student
alone and the learning curve's end is the student's own.

**How the rollout sees both observations.** The student and the teacher observe
the same state differently. The learner's env is the student's (its
observation space is the student policy's) and must also offer
``teacher_observations()``, the teacher's observations ``(n_envs, ...)`` of the
current states, and put the teacher's observation of a finished episode's last
state into ``info["terminal_teacher_observation"]`` (for the time-limit
bootstrap through ``V_xi``). For the tracking task that is
:class:`~locsafe_core.envs.teacher_student.TeacherStudentVecEnv`; SB3's
``VecEnv`` wrappers forward the method. The teacher's observation is read
before each step from the env's current states, so nothing has to be cached
between rollouts.

**How it subclasses SB3's PPO.** SB3 has no hook for a behaviour policy, so
:class:`TeacherStudentPPO` overrides

- ``_setup_model``: chooses the rollout buffer (:class:`TeacherStudentRolloutBuffer`
  or its ``Dict`` twin), then freezes the teacher (or rebuilds it on load);
- ``collect_rollouts``: SB3's loop with the selector, the teacher's forward
  pass and the extra stored columns; the student's sample is drawn first, as in
  SB3, and the teacher's only for the selected environments; the selector
  draws from its own numpy generator (``selector_seed``), so at
  ``epsilon = 0`` the random streams are SB3's; time-limit truncations
  bootstrap with the value function that gives the advantages;
- ``train``: SB3's PPO update with the importance weights in the policy loss
  (value clipping, if configured, is relative to the student's stored values);
- ``_get_torch_save_params`` / ``_excluded_save_params``: the teacher's weights
  are saved beside the student's and its constructor arguments with the
  model, so ``TeacherStudentPPO.load`` restores it.

With ``epsilon = 0``, either ``behaviour``, and a teacher identical to the
student, one rollout and update equal SB3's PPO's exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Literal, NamedTuple

import gymnasium as gym
import numpy as np
import torch as th
import torch.nn.functional as F
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from ..runtime import configure_torch

configure_torch()

Behaviour = Literal["thesis", "mixture"]
AdvantageValues = Literal["teacher", "student"]
BEHAVIOURS = ("thesis", "mixture")
ADVANTAGE_VALUES = ("teacher", "student")
#: ``max_weight`` of the mixture behaviour when none is given (ours; ACER's truncation level).
MIXTURE_MAX_WEIGHT = 10.0


# --------------------------------------------------------------------------- epsilon

@dataclass(frozen=True)
class LinearEpsilon:
    """epsilon as a function of SB3's ``progress_remaining`` (1 -> 0): ``start`` at the
    beginning, linearly to ``end`` once ``end_fraction`` of training is done, then ``end``
    (the shape ours; the thesis gives no schedule)."""

    start: float = 0.5
    end: float = 0.0
    end_fraction: float = 0.5

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"LinearEpsilon.{name} must be in [0, 1], got {v!r}")
        if not (isinstance(self.end_fraction, (int, float)) and 0.0 < self.end_fraction <= 1.0):
            raise ValueError(f"LinearEpsilon.end_fraction must be in (0, 1], got {self.end_fraction!r}")

    def __call__(self, progress_remaining: float) -> float:
        done = min(1.0, max(0.0, 1.0 - float(progress_remaining)) / self.end_fraction)
        return float(self.start + (self.end - self.start) * done)


#: The default schedule (ours): 0.5 down to 0 over the first half of training.
DEFAULT_EPSILON = LinearEpsilon(0.5, 0.0, 0.5)


def _check_epsilon(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not 0.0 <= value <= 1.0:
        raise ValueError(f"epsilon must be a probability in [0, 1], got {value!r}")
    return float(value)


def select_teacher(rng: np.random.Generator, n_envs: int, epsilon: float) -> np.ndarray:
    """Fig 6.4's selective module for one step of ``n_envs`` environments: ``True`` where the
    teacher's action is executed, each independently with probability ``epsilon`` (Algorithm 3
    line 5)."""
    epsilon = _check_epsilon(epsilon)
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    return rng.random(int(n_envs)) < epsilon


# --------------------------------------------------------------------------- weights

def importance_weights(student_log_prob: np.ndarray, teacher_log_prob: np.ndarray, *,
                       behaviour: Behaviour = "thesis", epsilon: float = 0.0,
                       max_weight: float | None = None) -> np.ndarray:
    """Per-sample importance weights (float32, the shape of the inputs) from the stored
    log-probabilities of the executed actions under the student at collection,
    ``log pi_theta_k(a|s)``, and the teacher, ``log pi_xi(a|s)``.

    - ``"thesis"`` (Eq 6.4-6.6): ``w = pi_theta_k / pi_xi = exp(log pi_theta_k - log pi_xi)``
      for every sample, whichever policy acted;
    - ``"mixture"`` (ours): ``w = pi_theta_k / (epsilon pi_xi + (1 - epsilon) pi_theta_k)``,
      the ratio to the selector's actual behaviour policy at ``epsilon``.

    ``max_weight`` (ours) caps the weights; ``None`` leaves them as they are."""
    s = np.asarray(student_log_prob, dtype=np.float64)
    t = np.asarray(teacher_log_prob, dtype=np.float64)
    if s.shape != t.shape:
        raise ValueError(f"student_log_prob and teacher_log_prob must share one shape, got {s.shape} and {t.shape}")
    if np.isnan(s).any() or np.isnan(t).any():
        raise ValueError("the log-probabilities hold NaN")
    if max_weight is not None and not (isinstance(max_weight, (int, float)) and max_weight > 0):
        raise ValueError(f"max_weight must be a positive number or None, got {max_weight!r}")
    if behaviour == "thesis":
        log_w = s - t
    elif behaviour == "mixture":
        eps = _check_epsilon(epsilon)
        with np.errstate(divide="ignore"):
            log_mu = np.logaddexp(math.log(eps) + t if eps > 0 else np.full_like(t, -np.inf),
                                  math.log1p(-eps) + s if eps < 1 else np.full_like(s, -np.inf))
        log_w = s - log_mu
    else:
        raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {behaviour!r}")
    with np.errstate(over="ignore"):
        w = np.exp(log_w)
    if max_weight is not None:
        w = np.minimum(w, float(max_weight))
    return w.astype(np.float32)


# --------------------------------------------------------------------------- the rollout buffer

class TeacherStudentSamples(NamedTuple):
    """A minibatch: SB3's rollout samples plus the teacher's columns."""

    observations: Any
    actions: th.Tensor
    old_values: th.Tensor          # the values the advantages used (V_xi or V_phi)
    old_log_prob: th.Tensor        # log pi_theta_k(a|s)
    advantages: th.Tensor
    returns: th.Tensor
    weights: th.Tensor             # importance weights (importance_weights)
    teacher_log_prob: th.Tensor    # log pi_xi(a|s)
    student_values: th.Tensor      # V_phi(s) at collection
    from_teacher: th.Tensor        # 1.0 where the teacher acted


_COLUMNS = ("weights", "teacher_log_probs", "student_values", "from_teacher")


class _TeacherColumns:
    """The teacher's columns of a rollout buffer, ``(n_steps, n_envs)`` float32 each, and the
    epsilon the rollout was collected with."""

    buffer_size: int
    n_envs: int
    generator_ready: bool
    log_probs: np.ndarray
    epsilon: float = 0.0

    def reset(self) -> None:
        for name in _COLUMNS:
            setattr(self, name, np.zeros((self.buffer_size, self.n_envs), dtype=np.float32))
        super().reset()  # type: ignore[misc]

    def add_teacher(self, teacher_log_prob: th.Tensor, student_value: th.Tensor, from_teacher: np.ndarray) -> None:
        """The teacher's columns of the step about to be ``add``-ed (at the current position)."""
        pos = self.pos  # type: ignore[attr-defined]
        self.teacher_log_probs[pos] = teacher_log_prob.detach().cpu().numpy().reshape(-1)
        self.student_values[pos] = student_value.detach().cpu().numpy().reshape(-1)
        self.from_teacher[pos] = np.asarray(from_teacher, dtype=np.float32)

    def compute_weights(self, behaviour: Behaviour, epsilon: float, max_weight: float | None) -> None:
        """The importance weights of the whole rollout (:func:`importance_weights`)."""
        if self.generator_ready:
            raise RuntimeError("compute the weights before the buffer is read")
        self.epsilon = float(epsilon)
        self.weights = importance_weights(self.log_probs, self.teacher_log_probs, behaviour=behaviour,
                                          epsilon=epsilon, max_weight=max_weight)

    def get(self, batch_size: int | None = None):
        if not self.generator_ready:
            for name in _COLUMNS:
                setattr(self, name, self.swap_and_flatten(getattr(self, name)))  # type: ignore[attr-defined]
        yield from super().get(batch_size)  # type: ignore[misc]

    def _get_samples(self, batch_inds: np.ndarray, env=None) -> TeacherStudentSamples:
        base = super()._get_samples(batch_inds, env)  # type: ignore[misc]
        extra = [self.to_torch(getattr(self, name)[batch_inds].flatten())  # type: ignore[attr-defined]
                 for name in _COLUMNS]
        return TeacherStudentSamples(*base, *extra)


class TeacherStudentRolloutBuffer(_TeacherColumns, RolloutBuffer):
    """SB3's ``RolloutBuffer`` with the teacher's columns (Algorithm 3 line 7): the teacher's
    log-probability of the executed action, the student's value, which policy acted, and the
    importance weights."""


class TeacherStudentDictRolloutBuffer(_TeacherColumns, DictRolloutBuffer):
    """:class:`TeacherStudentRolloutBuffer` for a ``Dict`` (the student's) observation."""


# --------------------------------------------------------------------------- the learner

def _rows(obs: Any, idx: th.Tensor) -> Any:
    return {k: v[idx] for k, v in obs.items()} if isinstance(obs, dict) else obs[idx]


class TeacherStudentPPO(PPO):
    """Algorithm 3: SB3's PPO whose rollouts are collected by the selector of Fig 6.4 and whose
    policy loss is importance-weighted (module docstring).

    ``policy`` and ``env`` (the student's, a ``VecEnv`` with ``teacher_observations()`` and
    ``info["terminal_teacher_observation"]``, e.g.
    :class:`~locsafe_core.envs.teacher_student.TeacherStudentVecEnv`) and the other
    keyword arguments are SB3 PPO's. ``teacher`` is the trained teacher ``pi_xi`` (an
    ``ActorCriticPolicy`` on the teacher's observation and the same action space; frozen and
    never updated). ``epsilon`` is a probability or a schedule of ``progress_remaining``;
    ``behaviour`` is ``"thesis"`` (Eq 6.6) or ``"mixture"`` (ours); ``max_weight`` caps the
    weights (``None``: none for ``"thesis"``, :data:`MIXTURE_MAX_WEIGHT` for ``"mixture"``);
    ``advantage_values`` picks ``V_xi`` (``"teacher"``, Algorithm 3 line 10) or the student's
    critic for the advantages; ``selector_seed`` seeds the selector (default: ``seed``)."""

    rollout_buffer: TeacherStudentRolloutBuffer | TeacherStudentDictRolloutBuffer

    def __init__(self, policy: str | type[ActorCriticPolicy], env: VecEnv | None,
                 teacher: ActorCriticPolicy | None = None, *,
                 epsilon: float | Callable[[float], float] = DEFAULT_EPSILON, behaviour: Behaviour = "thesis",
                 max_weight: float | None = None, advantage_values: AdvantageValues = "teacher",
                 selector_seed: int | None = None, _init_setup_model: bool = True, **kwargs: Any):
        if behaviour not in BEHAVIOURS:
            raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {behaviour!r}")
        if advantage_values not in ADVANTAGE_VALUES:
            raise ValueError(f"advantage_values must be one of {ADVANTAGE_VALUES}, got {advantage_values!r}")
        if not callable(epsilon):
            _check_epsilon(epsilon)
        if max_weight is not None and not (isinstance(max_weight, (int, float)) and max_weight > 0):
            raise ValueError(f"max_weight must be a positive number or None, got {max_weight!r}")
        if _init_setup_model and teacher is None:
            raise ValueError("TeacherStudentPPO needs a teacher policy (an SB3 ActorCriticPolicy)")
        if teacher is not None and not isinstance(teacher, ActorCriticPolicy):
            raise ValueError(f"teacher must be an SB3 ActorCriticPolicy, got {type(teacher).__name__}")
        self.teacher = teacher
        self.teacher_constructor: dict[str, Any] | None = None
        self.epsilon = epsilon
        self.behaviour = behaviour
        self.max_weight = (MIXTURE_MAX_WEIGHT if behaviour == "mixture" else None) if max_weight is None \
            else float(max_weight)
        self.advantage_values = advantage_values
        self.selector_seed = selector_seed
        self.selector: np.random.Generator | None = None
        if kwargs.get("use_sde"):
            raise ValueError("TeacherStudentPPO does not support use_sde")
        super().__init__(policy, env, _init_setup_model=_init_setup_model, **kwargs)

    # ----------------------------------------------------------------- setup, save, load

    def _setup_model(self) -> None:
        if not isinstance(self.action_space, gym.spaces.Box):
            raise ValueError(f"TeacherStudentPPO needs a Box action space, got {self.action_space}")
        if self.rollout_buffer_class is None:
            self.rollout_buffer_class = (TeacherStudentDictRolloutBuffer
                                         if isinstance(self.observation_space, gym.spaces.Dict)
                                         else TeacherStudentRolloutBuffer)
        if not issubclass(self.rollout_buffer_class, _TeacherColumns):
            raise ValueError(f"rollout_buffer_class must be a TeacherStudentRolloutBuffer, "
                             f"got {self.rollout_buffer_class.__name__}")
        super()._setup_model()
        if self.teacher is None:
            if self.teacher_constructor is None:
                raise ValueError("no teacher: give one, or load a saved TeacherStudentPPO")
            self.teacher = self.teacher_constructor["policy_class"](**self.teacher_constructor["kwargs"])
        if self.teacher.action_space != self.action_space:
            raise ValueError(f"the teacher's action space {self.teacher.action_space} is not the student's "
                             f"{self.action_space}")
        self.teacher_constructor = {"policy_class": type(self.teacher),
                                    "kwargs": self.teacher._get_constructor_parameters()}
        self.teacher = self.teacher.to(self.device)
        self.teacher.set_training_mode(False)
        self.teacher.requires_grad_(False)
        if self.selector is None:
            seed = self.selector_seed if self.selector_seed is not None else self.seed
            self.selector = np.random.default_rng(seed)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "teacher"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        return [*state_dicts, "teacher"], variables

    # ----------------------------------------------------------------- Algorithm 3

    def current_epsilon(self) -> float:
        """epsilon at the current ``progress_remaining``."""
        eps = self.epsilon(self._current_progress_remaining) if callable(self.epsilon) else self.epsilon
        return _check_epsilon(eps)

    def _teacher_obs(self, obs: np.ndarray) -> th.Tensor:
        return self.teacher.obs_to_tensor(obs)[0]

    def _teacher_values(self, teacher_obs: np.ndarray) -> th.Tensor:
        return self.teacher.predict_values(self._teacher_obs(teacher_obs))

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        """Algorithm 3 lines 3-10: ``n_rollout_steps`` steps of every environment, each acted by
        the teacher with probability epsilon, else by the student; GAE from ``V_xi`` or the
        student's critic; the importance weights (module docstring)."""
        assert self._last_obs is not None, "No previous observation was provided"
        assert isinstance(rollout_buffer, _TeacherColumns)
        if not callable(getattr(env, "teacher_observations", None)):
            raise ValueError("the env must offer teacher_observations() (e.g. TeacherStudentVecEnv)")
        shape = np.shape(env.teacher_observations())[1:]
        if shape != self.teacher.observation_space.shape:
            raise ValueError(f"the env's teacher observations have shape {shape}, the teacher takes "
                             f"{self.teacher.observation_space.shape}")
        teacher_values_used = self.advantage_values == "teacher"
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        epsilon = self.current_epsilon()
        chosen_total = 0
        callback.on_rollout_start()
        low, high = self.action_space.low, self.action_space.high
        while n_steps < n_rollout_steps:
            with th.no_grad():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)
                actions, values, log_probs = self.policy(obs_tensor)
                teacher_obs = self._teacher_obs(env.teacher_observations())
                from_teacher = select_teacher(self.selector, env.num_envs, epsilon)
                chosen = np.flatnonzero(from_teacher)
                if chosen.size:
                    idx = th.as_tensor(chosen, device=self.device)
                    taught = self.teacher.get_distribution(teacher_obs[idx]).get_actions(deterministic=False)
                    actions, log_probs = actions.clone(), log_probs.clone()
                    actions[idx] = taught
                    log_probs[idx] = self.policy.evaluate_actions(_rows(obs_tensor, idx), taught)[1]
                teacher_values, teacher_log_probs, _ = self.teacher.evaluate_actions(teacher_obs, actions)
            chosen_total += chosen.size
            actions = actions.cpu().numpy()
            clipped_actions = np.clip(actions, low, high)
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            for i in np.flatnonzero(dones):   # a time-limit truncation bootstraps (as SB3)
                info = infos[i]
                if info.get("terminal_observation") is None or not info.get("TimeLimit.truncated", False):
                    continue
                with th.no_grad():
                    if teacher_values_used:
                        if info.get("terminal_teacher_observation") is None:
                            raise ValueError("a truncated episode's info lacks 'terminal_teacher_observation'; "
                                             "the env must give it for the bootstrap through V_xi")
                        last = self._teacher_values(np.asarray(info["terminal_teacher_observation"])[None])[0]
                    else:
                        last = self.policy.predict_values(self.policy.obs_to_tensor(info["terminal_observation"])[0])[0]
                rewards[i] += self.gamma * last
            rollout_buffer.add_teacher(teacher_log_probs, values, from_teacher)
            rollout_buffer.add(self._last_obs, actions, rewards, self._last_episode_starts,  # type: ignore[arg-type]
                               teacher_values if teacher_values_used else values, log_probs)
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones
        with th.no_grad():
            if teacher_values_used:
                values = self._teacher_values(env.teacher_observations())
            else:
                values = self.policy.predict_values(obs_as_tensor(new_obs, self.device))  # type: ignore[arg-type]
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        rollout_buffer.compute_weights(self.behaviour, epsilon, self.max_weight)
        self.logger.record("rollout/epsilon", epsilon)
        self.logger.record("rollout/teacher_fraction", chosen_total / (n_rollout_steps * env.num_envs))
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def train(self) -> None:
        """Algorithm 3 lines 11-12: ``n_epochs`` passes of shuffled minibatches maximising the
        mean of ``w L`` (Eq 6.6, ``L`` of Eq 6.3) and regressing the critic on ``R(t)`` (Eq 6.7),
        with SB3's advantage normalisation, entropy bonus, gradient clipping and Adam."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = (self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
                         if self.clip_range_vf is not None else None)
        pg_losses, value_losses, entropy_losses, clip_fractions, approx_kls = [], [], [], [], []
        keep_going = True
        loss = th.zeros(())
        for epoch in range(self.n_epochs):
            for batch in self.rollout_buffer.get(self.batch_size):
                values, log_prob, entropy = self.policy.evaluate_actions(batch.observations, batch.actions)
                values = values.flatten()
                advantages = batch.advantages
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                ratio = th.exp(log_prob - batch.old_log_prob)                       # pi_theta / pi_theta_k
                surrogate = th.min(advantages * ratio,
                                   advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range))  # Eq 6.3
                policy_loss = -(batch.weights * surrogate).mean()                   # Eq 6.6
                if clip_range_vf is None:
                    values_pred = values
                else:
                    values_pred = batch.student_values + th.clamp(values - batch.student_values,
                                                                  -clip_range_vf, clip_range_vf)
                value_loss = F.mse_loss(batch.returns, values_pred)                 # Eq 6.7
                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                with th.no_grad():
                    log_ratio = log_prob - batch.old_log_prob
                    approx_kl = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                pg_losses.append(policy_loss.item())
                value_losses.append(value_loss.item())
                entropy_losses.append(entropy_loss.item())
                clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())
                approx_kls.append(approx_kl)
                if self.target_kl is not None and approx_kl > 1.5 * self.target_kl:
                    keep_going = False
                    break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += 1
            if not keep_going:
                break
        buf = self.rollout_buffer
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kls))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance",
                           explained_variance(buf.values.flatten(), buf.returns.flatten()))
        self.logger.record("train/mean_weight", float(np.mean(buf.weights)))
        self.logger.record("train/max_weight", float(np.max(buf.weights)))
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
