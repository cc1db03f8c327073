"""The tracking batch of Chapter 6 seen by both the teacher and the student (Fig 6.4).

During the student's training (Section 6.2.1, "both the teacher and student
policies receive current observations from the environment"), every state is
observed twice: as the student's depth image and state (what the policy being
trained acts on) and as the teacher's vector of obstacle positions and radii,
tracker and target states (what the state-based teacher acts on and what its
value function ``V_xi`` reads).

:class:`TeacherStudentVecEnv` is a
:class:`~locsafe_core.envs.tracking.TrackingVecEnv` (same tasks, same steps,
same rewards) that adds the teacher's view of the same states:

- :meth:`~TeacherStudentVecEnv.teacher_observations`: the teacher's vectors of
  the current states ``(N, 4 n + 13)``, computed from the batch's arrays
  ``state, target, centres, radii`` with
  :func:`~locsafe_core.envs.tracking.teacher_observation`;
- ``info["terminal_teacher_observation"]`` of a finished episode: the teacher's
  vector of its last state, taken when the episode restarts (in ``_begin``,
  before its arrays are overwritten), beside SB3's ``terminal_observation``.

Its own observation is the config's: the student's ``Dict`` when no config is
given; with ``observation="teacher"`` both views are the same vector (a check
that the teacher-student learner reduces to standard PPO).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from .tracking import TrackingConfig, TrackingVecEnv, observation_space, teacher_observation


class TeacherStudentVecEnv(TrackingVecEnv):
    """:class:`~locsafe_core.envs.tracking.TrackingVecEnv` that also gives the teacher's
    observation of the same states (module docstring). ``teacher_observation_space`` is the
    teacher's ``Box``."""

    def __init__(self, n_envs: int, config: TrackingConfig | None = None, **overrides: Any):
        if config is None:
            overrides.setdefault("observation", "student")
        super().__init__(n_envs, config, **overrides)
        self.teacher_observation_space = observation_space(replace(self.config, observation="teacher"))
        self._final_teacher = np.zeros((self.num_envs, *self.teacher_observation_space.shape), dtype=np.float32)

    def teacher_observations(self) -> np.ndarray:
        """The teacher's observations ``(N, 4 n + 13)`` float32 of the current states (Section 6.2.2)."""
        return teacher_observation(self.state, self.target, self.centres, self.radii, self.config.n_obstacles)

    def _begin(self, i: int, seed: int | None, options: dict[str, Any]) -> None:
        rows = slice(i, i + 1)
        self._final_teacher[i] = teacher_observation(self.state[rows], self.target[rows], self.centres[rows],
                                                     self.radii[rows], self.config.n_obstacles)[0]
        super()._begin(i, seed, options)

    def step_wait(self):
        obs, rewards, dones, infos = super().step_wait()
        for i in np.flatnonzero(dones):
            infos[i]["terminal_teacher_observation"] = self._final_teacher[i].copy()
        return obs, rewards, dones, infos
