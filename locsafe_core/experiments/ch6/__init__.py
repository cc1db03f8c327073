"""Chapter 6 (target tracking with a quadrotor): one module per notebook section.

:mod:`.teacher` trains the state-based teacher of Section 6.2.2 on the
sphere-world tracking task (:mod:`locsafe_core.envs.tracking`) and picks the
stages of Table 6.1 from its learning curve.

:mod:`.vision_standard` trains the vision-standard agents of Section 6.3.2
(standard PPO on the depth image with the Fig 6.8 network, visibility weight
``w = 1`` and ``w = 0.1``); :mod:`.student` trains the vision-student of
Section 6.2.1 (teaching-based PPO, Algorithm 3) taught by the teacher of the
same budget. Both are flown on the held-out tasks of :mod:`.evaluation`.
"""
