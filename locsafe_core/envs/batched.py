"""The plumbing of a stable-baselines3 ``VecEnv`` whose environments live in arrays.

The batched tasks of Chapters 5 and 6 (:class:`~locsafe_core.envs.drone_state.DroneStateVecEnv`,
:class:`~locsafe_core.envs.tracking.TrackingVecEnv`) are not lists of gymnasium envs:
they hold all ``N`` vehicles in one set of arrays and step them with one numpy call.
:class:`ArrayVecEnv` gives them the rest of SB3's ``VecEnv`` interface once: the
attributes named in ``_PER_ENV`` are arrays with one row per environment
(``get_attr``/``set_attr`` index them); any other attribute or method is shared by all.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices


class ArrayVecEnv(VecEnv):
    """A ``VecEnv`` of environments held in arrays (module docstring). Subclasses define
    ``_begin(i, seed, options)`` (start environment ``i``'s episode), ``_observations()``
    (all environments' observations), ``step_wait`` and the tuple ``_PER_ENV``."""

    _PER_ENV: tuple[str, ...] = ()
    _actions: np.ndarray | None = None

    def _begin(self, i: int, seed: int | None, options: dict[str, Any]) -> None:
        raise NotImplementedError

    def _observations(self):
        raise NotImplementedError

    def reset(self):
        """Start every environment's episode, with the seeds of ``seed()`` and the options of
        ``set_options()`` (each used once, as SB3's envs use them)."""
        for i in range(self.num_envs):
            self._begin(i, self._seeds[i], self._options[i])
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds ``seed + i`` for the next ``reset()`` (SB3's convention)."""
        return super().seed(seed)

    def close(self) -> None:
        return None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        idx = list(self._get_indices(indices))
        if attr_name in self._PER_ENV:
            values = getattr(self, attr_name)
            return [values[i].copy() if isinstance(values[i], np.ndarray) else values[i] for i in idx]
        return [getattr(self, attr_name) for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        idx = list(self._get_indices(indices))
        if attr_name in self._PER_ENV:
            getattr(self, attr_name)[idx] = value
            return
        if len(idx) != self.num_envs:
            raise ValueError(f"{attr_name!r} is shared by all {self.num_envs} environments; set it for all")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """The shared method ``method_name`` called once per index (the environments have no
        methods of their own)."""
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
