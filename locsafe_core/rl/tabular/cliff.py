"""The cliff-walking gridworld: a short path along a drop, a long safe one.

A ``rows x cols`` grid; the agent starts in the bottom-left cell and the
episode ends in the bottom-right one. The cells between them on the bottom
row are the cliff: stepping into one costs ``fall_reward`` and sends the agent
back to the start. Every other move costs ``step_reward``; moves off the grid
leave the agent where it is. The trade-off it poses (hug the edge, or keep a
margin and take longer) is the one this thesis keeps meeting: the shortest
route is not the safest one.

State ``s = row * cols + col`` with row 0 at the top; actions are
``0 up, 1 right, 2 down, 3 left``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mdp import TabularMDP

ACTIONS = ("up", "right", "down", "left")
#: (d_row, d_col) of each action.
MOVES = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])


@dataclass(frozen=True)
class CliffWalk:
    """The gridworld's MDP and its geometry (for drawing and for tests)."""

    mdp: TabularMDP
    rows: int
    cols: int
    start_state: int
    goal_state: int
    cliff: np.ndarray  # (S,) bool, cells that are the cliff

    def cell(self, state: int) -> tuple[int, int]:
        """``(row, col)`` of a state."""
        return divmod(int(state), self.cols)

    def greedy_path(self, policy: np.ndarray) -> tuple[list[int], bool]:
        """States visited from the start by the most probable action of ``policy (S, A)``.

        Follows the most probable next state too, so on this deterministic
        grid it is the path the greedy policy walks. Returns ``(states, reached)``;
        the walk stops at the goal (``reached`` True), at a fall or when a state
        repeats (``reached`` False); a fall's cliff cell or restart is not listed.
        """
        policy = np.asarray(policy)
        if policy.shape != (self.mdp.n_states, self.mdp.n_actions):
            raise ValueError(f"policy must have shape {(self.mdp.n_states, self.mdp.n_actions)}, "
                             f"got {policy.shape}")
        path = [self.start_state]
        transition = self.mdp.transition
        while True:
            s = path[-1]
            s_next = int(np.argmax(transition[s, int(np.argmax(policy[s]))]))
            if s_next == self.goal_state:
                return path + [s_next], True
            if self.cliff[s_next] or s_next in path:  # a restart lands on the start, in the path
                return path, False
            path.append(s_next)


def cliff_walk(rows: int = 4, cols: int = 12, *, step_reward: float = -1.0,
               fall_reward: float = -100.0, fall_ends_episode: bool = False,
               gamma: float = 1.0) -> CliffWalk:
    """Build the cliff gridworld (default: the 4 x 12 grid of Sutton & Barto, Ex. 6.6).

    With ``fall_ends_episode`` a fall ends the episode in the cliff cell
    (cliff cells are terminal) instead of restarting it. Otherwise the cliff
    cells are never occupied; they are kept as states so that
    ``s = row * cols + col`` holds, and every action from them leads to the
    start.
    """
    if rows < 2 or cols < 3:
        raise ValueError(f"the cliff needs rows >= 2 and cols >= 3, got {rows} x {cols}")
    if step_reward >= 0 or fall_reward > step_reward:
        raise ValueError(f"need fall_reward <= step_reward < 0, got {fall_reward}, {step_reward}")
    n_states = rows * cols
    start_state, goal_state = (rows - 1) * cols, rows * cols - 1
    row, col = np.divmod(np.arange(n_states), cols)
    cliff = (row == rows - 1) & (col > 0) & (col < cols - 1)

    target_row = np.clip(row[:, None] + MOVES[:, 0], 0, rows - 1)
    target_col = np.clip(col[:, None] + MOVES[:, 1], 0, cols - 1)
    target = target_row * cols + target_col  # (S, A)
    falls = cliff[target] | cliff[:, None]
    next_state = target if fall_ends_episode else np.where(falls, start_state, target)
    rewards = np.where(falls, fall_reward, step_reward)
    transition = np.zeros((n_states, len(ACTIONS), n_states))
    np.put_along_axis(transition, next_state[..., None], 1.0, axis=2)
    terminal = np.arange(n_states) == goal_state
    if fall_ends_episode:
        terminal |= cliff
    start = (np.arange(n_states) == start_state).astype(float)
    mdp = TabularMDP.from_arrays(transition, rewards, start, terminal, gamma)
    return CliffWalk(mdp, rows, cols, start_state, goal_state, cliff)
