"""Chapter 5 (visual-odometry-safe navigation of a drone): one module per notebook section.

The drone is the quadrotor of Section 5.2.1 (:mod:`locsafe_core.sim.quadrotor`);
:mod:`.quadrotor` holds that section's parameter table (the simulated analogue
of Fig 5.12), the integrator comparison and the hover and free-fall checks.
The low-level controllers of Section 5.3.3 and the VO-safe task follow in
their own modules beside it; :mod:`.perception` holds Section 5.2.2's camera
flights, visual odometry along them and the calibration of its failure signal.
"""
