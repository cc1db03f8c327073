"""Tabular reinforcement learning (thesis Sections 3.1.1-3.1.3, Eq 3.1-3.23).

Everything here works on a finite MDP held as arrays, so every learned
quantity can be checked against its exact value.

- :mod:`.mdp`: the MDP as its joint dynamics P(s', r | s, a) (Eq 3.2-3.4),
  sampled for a batch of independent runs at once.
- :mod:`.cliff`: the cliff-walking gridworld used throughout Chapter 3.
- :mod:`.policies`: epsilon-greedy, greedy and softmax policies.
- :mod:`.episodes`: batched roll-outs of a fixed policy and their returns (Eq 3.5).
- :mod:`.runs`: what a batch of independent learning runs records.
- :mod:`.values`: exact V, Q, advantage and visitation (Eq 3.6-3.11, 3.17).
- :mod:`.montecarlo`: every-visit Monte-Carlo evaluation and control (Eq 3.12-3.13).
- :mod:`.td`: TD(0), Sarsa and Q-learning (Eq 3.14-3.16).
- :mod:`.policy_gradient`: exact gradient, REINFORCE and actor-critic (Eq 3.17-3.23).
"""
