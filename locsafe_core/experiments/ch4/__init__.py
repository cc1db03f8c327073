"""Chapter 4 (localisation-safe navigation of a ground robot).

The outdoor landmark task (Sections 4.2, 4.3.1):

- :mod:`.tasks`: the task as agents A, B and C see it, the two protocols,
  the test and validation seed sets;
- :mod:`.evaluation`: live evaluation, the agent comparison, rate tables;
- :mod:`.training`: the DQN training run (Algorithm 1, Table 4.1, Fig 4.8);
- :mod:`.agents`: agents A and C and our extensions, as registered experiments;
- :mod:`.route_oracle`, :mod:`.search_driver`, :mod:`.imitation`: reference
  drivers and the oracle's students;
- :mod:`.outdoor_figures`: the chapter's figures and tables.

The indoor Lidar task (Sections 4.2.2, 4.3.2):

- :mod:`.indoor_agents`: agents P, B and M (Fig 4.13's LSTM DQN with and
  without ``r_lost``, and P without its LSTM), as registered experiments;
- :mod:`.indoor_evaluation`: the held-out tasks, the pose and protocol
  settings they are scored in, rate tables;
- :mod:`.indoor_figures`: the buildings, the scripted drives that calibrate
  the ``det C`` threshold, and the task page's figures.
"""
