"""Unicycle kinematics with odometry noise (the ground robot of Chapter 4).

A pose is ``(px, py, theta)`` in metres and radians, heading wrapped to
``[-pi, pi)``; a control is ``(v, omega)`` in m/s and rad/s, held constant
over one control period ``dt`` (seconds). Every function accepts any leading
batch shape, so one call moves one robot or the ``(N, 3)`` particles of a
particle filter.

Odometry error is modelled as Gaussian noise on the *executed* controls: the
robot is commanded ``(v, omega)`` but drives ``(v + e_v, omega + e_omega)``.
The same model, sampled once per particle, is the FastSLAM proposal
``p(x_t | x_{t-1}, u_{t-1})`` (thesis Section 3.3.1, step 1).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

Method = Literal["exact", "euler"]


TWO_PI = 2.0 * np.pi


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles (radians) wrapped to ``[-pi, pi)`` (up to rounding at the edge).

    Written with ``floor`` rather than ``%``: numpy's float remainder is about
    four times slower, and this sits in every particle filter step.
    """
    angle = np.asarray(angle, dtype=float)
    return angle - TWO_PI * np.floor((angle + np.pi) * (1.0 / TWO_PI))


def _check_finite(name: str, value: np.ndarray) -> None:
    if not np.all(np.isfinite(value)):
        raise ValueError(f"{name} must be finite, got {value!r}")


def integrate(poses: np.ndarray, controls: np.ndarray, dt: float,
              method: Method = "exact") -> np.ndarray:
    """Poses after driving ``controls`` for ``dt`` seconds.

    ``poses``: ``(..., 3)``; ``controls``: ``(..., 2)``, broadcast against the
    poses' batch shape. ``method="exact"`` follows the circular arc of radius
    ``v / omega`` (a straight line when ``omega`` is 0) exactly; ``"euler"`` takes one
    forward-Euler step with the heading at the start of the period.
    """
    poses = np.asarray(poses, dtype=float)
    controls = np.asarray(controls, dtype=float)
    if poses.shape[-1:] != (3,):
        raise ValueError(f"poses must have shape (..., 3), got {poses.shape}")
    if controls.shape[-1:] != (2,):
        raise ValueError(f"controls must have shape (..., 2), got {controls.shape}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    _check_finite("controls", controls)
    theta, v, omega = poses[..., 2], controls[..., 0], controls[..., 1]
    if method == "exact":
        # sin(t + w dt) - sin t = 2 cos(t + w dt/2) sin(w dt/2), and likewise for cos:
        # the arc as a chord of length v dt sinc(w dt/2) at the mid-heading, exact and
        # free of the 0/0 at omega = 0 (np.sinc(x) = sin(pi x) / (pi x)).
        half_turn = 0.5 * dt * omega
        heading = theta + half_turn
        chord = v * dt * np.sinc(half_turn * (1.0 / np.pi))
    elif method == "euler":
        heading, chord = theta, v * dt
    else:
        raise ValueError(f"method must be 'exact' or 'euler', got {method!r}")
    return np.stack([poses[..., 0] + chord * np.cos(heading), poses[..., 1] + chord * np.sin(heading),
                     wrap_angle(theta + omega * dt)], axis=-1)


def noisy_controls(controls: np.ndarray, control_std: np.ndarray, rng: np.random.Generator,
                   batch_shape: tuple[int, ...] = ()) -> np.ndarray:
    """Executed controls: ``controls`` plus Gaussian odometry error.

    ``control_std``: ``(sigma_v, sigma_omega)`` in m/s and rad/s. The noise
    has shape ``batch_shape + (2,)`` (broadcast with ``controls``), so
    ``batch_shape=(N,)`` draws an independent error per particle.
    """
    controls = np.asarray(controls, dtype=float)
    control_std = np.asarray(control_std, dtype=float)
    if controls.shape[-1:] != (2,):
        raise ValueError(f"controls must have shape (..., 2), got {controls.shape}")
    _check_finite("controls", controls)
    if control_std.shape != (2,) or np.any(control_std < 0) or not np.all(np.isfinite(control_std)):
        raise ValueError(f"control_std must be two non-negative numbers, got {control_std!r}")
    shape = np.broadcast_shapes(controls.shape, tuple(batch_shape) + (2,))
    return controls + control_std * rng.standard_normal(shape)


def step(poses: np.ndarray, controls: np.ndarray, dt: float, control_std: np.ndarray,
         rng: np.random.Generator, method: Method = "exact") -> np.ndarray:
    """One noisy control period: sample the executed controls, then integrate.

    Noise is drawn per pose in the batch ``poses.shape[:-1]``.
    """
    poses = np.asarray(poses, dtype=float)
    executed = noisy_controls(controls, control_std, rng, batch_shape=poses.shape[:-1])
    return integrate(poses, executed, dt, method)
