"""Chapter 4 (localisation-safe navigation of a ground robot).

- :mod:`.outdoor`: the outdoor landmark task (Section 4.3.1): agents A, B, C,
  their training (SB3 DQN with the per-episode schedules of Table 4.1) and
  the two evaluation protocols.
"""
