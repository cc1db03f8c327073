"""The mirror symmetry of the outdoor task, as replay augmentation.

The agent's observation (Section 4.3.1) is in the robot's frame: 36 sectors
of 10 degrees, sector ``n/2`` straight ahead, plus the goal's distance and
bearing. Mirror the world across the robot's heading line and the robot
still drives straight ahead; the sector lists reverse (sector ``k`` becomes
``n - k``), the goal bearing changes sign, and so does every turn rate:
action ``i`` of the symmetric set ``(-2, -1, 0, 1, 2)`` becomes ``4 - i``.
The dynamics, the noise and the rewards are the same on both sides, so a
stored transition ``(o, a, r, o')`` and its mirror image are equally valid,
and :class:`SymmetricReplayBuffer` hands out one or the other at random.

Rotations are *not* a symmetry, although they map observations onto
observations exactly: the robot always moves along its own heading, so a
landmark dead ahead approaches while the same landmark turned to the side
slides past. (We learned this the hard way: training on rotated replay
collapsed; issue 4's notes.) The tests check the mirror on the dynamics,
not only on the observation. This is our addition to Algorithm 1 (its line
13 samples the minibatch); ``TrainConfig.symmetry_augmentation`` switches it
on.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples


def mirror_observations(obs: np.ndarray, mirror: np.ndarray, n_sectors: int = 36) -> np.ndarray:
    """Observations ``(B, 2 n + 2)`` of the world mirrored across the robot's
    heading where ``mirror`` (``(B,)`` bools) is set.

    Layout as :func:`~locsafe_core.envs.outdoor_nav.sector_observation` plus
    the goal: counts ``[0, n)``, nearest distances ``[n, 2n)``, goal distance,
    goal bearing (radians). Sector ``k`` becomes ``(n - k) % n`` and the
    bearing changes sign.
    """
    obs = np.asarray(obs)
    n = n_sectors
    if obs.ndim != 2 or obs.shape[1] != 2 * n + 2:
        raise ValueError(f"expected observations of shape (B, {2 * n + 2}), got {obs.shape}")
    mirror = np.asarray(mirror, dtype=bool)
    reflected = (n - np.arange(n)) % n
    out = obs.copy()
    out[mirror, :n] = obs[mirror][:, reflected]
    out[mirror, n:2 * n] = obs[mirror][:, n + reflected]
    out[mirror, 2 * n + 1] = -obs[mirror, 2 * n + 1]
    return out


def mirror_actions(actions: np.ndarray, mirror: np.ndarray, n_actions: int = 5) -> np.ndarray:
    """Action indices of a symmetric turn-rate set, mirrored where ``mirror`` is set."""
    actions = np.asarray(actions)
    return np.where(np.asarray(mirror, dtype=bool).reshape(actions.shape), n_actions - 1 - actions, actions)


class SymmetricReplayBuffer(NStepReplayBuffer):
    """SB3's n-step replay buffer whose samples come out mirrored at random
    (one coin per transition, the same for ``o``, ``a`` and ``o'``). Draws use
    numpy's global generator, as SB3's own sampling does, so a seeded run
    repeats."""

    def __init__(self, *args, n_sectors: int = 36, **kwargs):
        super().__init__(*args, **kwargs)
        self.n_sectors = n_sectors

    def _get_samples(self, batch_inds: np.ndarray, env=None) -> ReplayBufferSamples:
        s = super()._get_samples(batch_inds, env)
        mirror = np.random.random(len(batch_inds)) < 0.5
        n_actions = int(self.action_space.n)  # type: ignore[attr-defined]

        def mirrored(x: torch.Tensor) -> torch.Tensor:
            return self.to_torch(mirror_observations(x.cpu().numpy(), mirror, self.n_sectors))

        actions = self.to_torch(mirror_actions(s.actions.cpu().numpy(), mirror[:, None], n_actions))
        return s._replace(observations=mirrored(s.observations), next_observations=mirrored(s.next_observations),
                          actions=actions.to(s.actions.dtype))
