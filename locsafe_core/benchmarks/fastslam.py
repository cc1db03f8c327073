"""FastSLAM step: the vectorised filter against a per-particle loop reference.

``python -m locsafe_core.benchmarks.fastslam`` times one FastSLAM 1.0 step
with 100 particles and 10 observed (already mapped) landmarks, the size of
Chapter 4's filter, and the same step written the textbook way: a Python loop
over particles and landmarks with ``np.linalg`` on each 2x2 matrix.

:func:`reference_step` is also the independent reference the unit tests
compare the vectorised filter against, on the same random numbers.
"""

from __future__ import annotations

import math

import numpy as np

from . import median_seconds, report
from ..slam.fastslam import FastSlam, FastSlamConfig, FastSlamState, systematic_resample


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _drive(pose: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    x, y, theta = pose
    if abs(omega) > 1e-9:
        x += v / omega * (math.sin(theta + omega * dt) - math.sin(theta))
        y += v / omega * (math.cos(theta) - math.cos(theta + omega * dt))
    else:
        x += v * dt * math.cos(theta)
        y += v * dt * math.sin(theta)
    return np.array([x, y, _wrap(theta + omega * dt)])


def reference_step(state: FastSlamState, control: np.ndarray, indices: np.ndarray,
                   measurements: np.ndarray, config: FastSlamConfig,
                   rng: np.random.Generator) -> tuple[FastSlamState, float, bool]:
    """One FastSLAM 1.0 step, one particle and one landmark at a time.

    Consumes ``rng`` exactly as :meth:`FastSlam.step` does (one ``(N, 2)``
    standard-normal draw for the motion model, one resampling seed), so both
    give the same numbers from the same generator. Returns the new state,
    ``N_eff`` before resampling and whether it resampled.
    """
    s = state.copy()
    n = s.poses.shape[0]
    R = config.measurement_cov
    std = np.asarray(config.control_std, dtype=float)
    noise = rng.standard_normal((n, 2))
    log_weights = s.log_weights.copy()
    new_seen = s.landmark_seen.copy()
    for k in range(n):
        v, omega = np.asarray(control, dtype=float) + std * noise[k]
        s.poses[k] = _drive(s.poses[k], v, omega, config.dt)
        px, py, theta = s.poses[k]
        for j, (r_meas, b_meas) in zip(indices, measurements):
            if not s.landmark_seen[j]:
                angle = theta + b_meas
                s.landmark_mean[k, j] = [px + r_meas * math.cos(angle), py + r_meas * math.sin(angle)]
                G = np.array([[math.cos(angle), -r_meas * math.sin(angle)],
                              [math.sin(angle), r_meas * math.cos(angle)]])
                s.landmark_cov[k, j] = G @ R @ G.T
                new_seen[j] = True
                continue
            mu, sigma = s.landmark_mean[k, j], s.landmark_cov[k, j]
            dx, dy = mu[0] - px, mu[1] - py
            q = dx * dx + dy * dy
            z_hat = np.array([math.sqrt(q), _wrap(math.atan2(dy, dx) - theta)])
            H = np.array([[dx / math.sqrt(q), dy / math.sqrt(q)], [-dy / q, dx / q]])
            Q = H @ sigma @ H.T + R
            Q_inv = np.linalg.inv(Q)
            K = sigma @ H.T @ Q_inv
            nu = np.array([r_meas - z_hat[0], _wrap(b_meas - z_hat[1])])
            s.landmark_mean[k, j] = mu + K @ nu
            s.landmark_cov[k, j] = (np.eye(2) - K @ H) @ sigma
            log_weights[k] += -0.5 * nu @ Q_inv @ nu - 0.5 * math.log(np.linalg.det(2 * math.pi * Q))
    s.landmark_seen = new_seen
    weights = np.exp(log_weights - log_weights.max())
    weights /= weights.sum()
    n_eff = 1.0 / float(np.sum(weights**2))
    resampled = n_eff < config.resample_fraction * n
    if resampled:
        idx = systematic_resample(weights, rng)
        s.poses, s.landmark_mean, s.landmark_cov = s.poses[idx], s.landmark_mean[idx], s.landmark_cov[idx]
        weights = np.full(n, 1.0 / n)
    s.log_weights = np.log(weights)
    return s, n_eff, resampled


REPEATS, WARMUP = 2000, 50


def _mapped_filter(config: FastSlamConfig, n_landmarks: int,
                   seed: int) -> tuple[FastSlam, np.ndarray, np.ndarray]:
    """A filter that has mapped ``n_landmarks`` landmarks on a 3 m circle around the
    origin, and the noise-free observation of all of them from the origin."""
    rng = np.random.default_rng(seed)
    angles = np.linspace(-np.pi, np.pi, n_landmarks, endpoint=False)
    indices = np.arange(n_landmarks)
    z = np.stack([np.full(n_landmarks, 3.0), angles], axis=1)
    slam = FastSlam(n_landmarks, config, rng=rng)
    slam.step(np.zeros(2), indices, z + [0.05, 0.01] * rng.standard_normal(z.shape))
    return slam, indices, z


def _case(name: str, config: FastSlamConfig, n_landmarks: int, observed: bool) -> dict:
    """Median time of one step of the filter and of the loop reference, same inputs."""
    control = np.array([0.0, 0.0])
    slam, indices, z = _mapped_filter(config, n_landmarks, seed=0)
    if not observed:
        indices, z = indices[:0], z[:0]
    noise_rng = np.random.default_rng(1)

    def vectorised() -> None:
        slam.step(control, indices, z + [0.05, 0.01] * noise_rng.standard_normal(z.shape))

    vec_s = median_seconds(vectorised, repeats=REPEATS, warmup=WARMUP)
    ref_state, ref_rng = slam.state.copy(), np.random.default_rng(2)

    def loop() -> None:
        nonlocal ref_state
        ref_state, _, _ = reference_step(ref_state, control, indices,
                                         z + [0.05, 0.01] * noise_rng.standard_normal(z.shape),
                                         config, ref_rng)

    loop_s = median_seconds(loop, repeats=50, warmup=3)
    return {"case": name, "vectorised_ms": vec_s * 1e3, "loop_ms": loop_s * 1e3,
            "speedup": loop_s / vec_s, "resampled_steps": f"{slam.resample_count}/{REPEATS + WARMUP}"}


def main() -> None:
    n_particles, n_landmarks = 100, 10
    config = FastSlamConfig(n_particles=n_particles)
    rows = [
        _case(f"step, N={n_particles}, {n_landmarks} mapped landmarks observed", config, n_landmarks, True),
        _case("same, resampling every step (threshold N)",
              FastSlamConfig(n_particles=n_particles, resample_fraction=1.0), n_landmarks, True),
        _case(f"step, N={n_particles}, nothing in range", config, n_landmarks, False),
    ]
    report("fastslam", rows)
    print("targets (first row): speedup >= 20 and vectorised < 2 ms per step")


if __name__ == "__main__":
    main()
