"""A small random MDP with a discount below one, shared by the tabular tests."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.rl.tabular.mdp import TabularMDP


def make_random_mdp(seed: int = 0, n_states: int = 4, n_actions: int = 2, gamma: float = 0.9
                    ) -> TabularMDP:
    """States 0..S-2 are live, S-1 is terminal; every step ends with probability >= 0.2."""
    rng = np.random.default_rng(seed)
    transition = rng.dirichlet(np.ones(n_states), size=(n_states, n_actions))
    transition = 0.8 * transition
    transition[..., -1] += 0.2
    rewards = rng.integers(-3, 3, size=(n_states, n_actions, n_states)).astype(float)
    start = np.r_[np.ones(n_states - 1) / (n_states - 1), 0.0]
    terminal = np.arange(n_states) == n_states - 1
    return TabularMDP.from_arrays(transition, rewards, start, terminal, gamma)


@pytest.fixture
def random_mdp() -> TabularMDP:
    return make_random_mdp()
