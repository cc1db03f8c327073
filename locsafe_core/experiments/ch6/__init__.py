"""Chapter 6 (target tracking with a quadrotor): one module per notebook section.

:mod:`.teacher` trains the state-based teacher of Section 6.2.2 on the
sphere-world tracking task (:mod:`locsafe_core.envs.tracking`) and picks the
stages of Table 6.1 from its learning curve.
"""
