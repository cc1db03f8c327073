"""Chapter 3, Section 3.1: the agent-environment loop of Fig 3.1."""

from __future__ import annotations

import inspect

import gymnasium as gym
import matplotlib.pyplot as plt

from ...plotting.diagrams import Arrow, Box, draw_block_diagram
from ...repro.budgets import BudgetTable
from ...rl.replay import ReplayBuffer

#: Section 3.1: episodes of the random agent that fill the replay buffer.
LOOP_EPISODES = BudgetTable(smoke=2, ci=20, paper=200)


def _space(space: gym.spaces.Space) -> str:
    if isinstance(space, gym.spaces.Discrete):
        return f"Discrete({space.n})"
    if isinstance(space, gym.spaces.Box):
        return f"Box{space.shape}"
    return type(space).__name__


def agent_environment_loop_figure(env: gym.Env, policy: object, buffer: ReplayBuffer) -> plt.Figure:
    """Fig 3.1 drawn from the objects a reader just ran.

    Every label is read off the live objects: the environment's class and
    spaces, the policy's class and ``act`` signature, the buffer's class,
    fields, capacity and fill level. Rename a class and the figure follows.
    """
    base = env.unwrapped
    env_body = (f"{type(base).__name__}\nobs  {_space(env.observation_space)}\n"
                f"act  {_space(env.action_space)}")
    act_sig = f"act{inspect.signature(type(policy).act)}".replace("(self, ", "(").replace("'", "")
    agent_body = f"{type(policy).__name__}\n{act_sig}"
    buffer_body = (f"{type(buffer).__name__}\n" + ", ".join(buffer.fields[:3]) + ",\n"
                   + ", ".join(buffer.fields[3:]) + f"\n{len(buffer)} / {buffer.capacity} stored")
    boxes = [
        Box("agent", r"Agent  $\pi(a \mid s)$", agent_body, (0.0, 3.2), (5.0, 1.6)),
        Box("env", r"Environment  $P(s', r \mid s, a)$", env_body, (0.0, -0.6), (5.0, 1.8), "#e3f1df"),
        Box("buffer", "Replay buffer", buffer_body, (7.0, 1.3), (4.4, 2.0), "#f6ead4"),
    ]
    arrows = [
        Arrow("agent", "env", r"action $a_t$", (-0.3, -0.5), (-0.3, 0.5), label_offset=(-0.9, 0)),
        Arrow("env", "agent", r"$s_{t+1},\ r_{t+1}$", (0.2, 0.5), (0.2, -0.5), label_offset=(0.8, 0)),
        Arrow("env", "buffer", r"store $(s_t, a_t, r_{t+1}, s_{t+1})$", (0.5, 0.0), (0.0, -0.5),
              rad=0.3, label_offset=(0.9, -0.6)),
        Arrow("buffer", "agent", r"sample minibatch, update $\pi$", (0.0, 0.5), (0.5, 0.0),
              rad=0.3, label_offset=(1.1, 0.6)),
    ]
    return draw_block_diagram(boxes, arrows, figsize=(10, 5.0))
