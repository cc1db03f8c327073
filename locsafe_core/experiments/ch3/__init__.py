"""Chapter 3 (Preliminaries): one module per notebook section.

- :mod:`.loop`: the agent-environment loop (Fig 3.1).
- :mod:`.tabular`: MDPs, exact values, Monte-Carlo, Sarsa, Q-learning,
  REINFORCE and actor-critic on a cliff walk (``ch3.tabular``).
- :mod:`.learning_curves`: shared multi-seed training, checkpointing and
  re-evaluation for the deep-RL comparisons.
- :mod:`.dqn`: from-scratch DQN beside SB3, and its ablations (``ch3.dqn``).
- :mod:`.ppo`: the clipped surrogate and from-scratch PPO beside SB3 (``ch3.ppo``).
- :mod:`.fastslam`: FastSLAM 1.0 on a simulated run (``ch3.fastslam``).
- :mod:`.hector`: scan matching and its covariance (``ch3.hector``).
"""
