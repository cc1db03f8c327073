"""FastSLAM 1.0 (Eq 3.30-3.33): accuracy, weights, resampling rule, and the
vectorised filter against the per-particle loop reference."""

from __future__ import annotations

import numpy as np
import pytest
import filterpy.monte_carlo.resampling as filterpy_resampling
from scipy.stats import multivariate_normal

from locsafe_core.benchmarks.fastslam import reference_step
from locsafe_core.sim import landmarks as lm
from locsafe_core.sim import unicycle
from locsafe_core.slam import fastslam as fs
from locsafe_core.slam.fastslam import FastSlam, FastSlamConfig

CONFIG = FastSlamConfig(n_particles=50, dt=0.1, control_std=(0.1, 0.1),
                        measurement_std=(0.1, float(np.deg2rad(2.0))))
FIELD = lm.landmark_field(np.random.default_rng(100), 30, xlim=(-8, 8), ylim=(-8, 8), min_separation=1.5)
START = np.array([5.0, 0.0, np.pi / 2])

#: Position RMSE bound (m) of a 30 s circle through the landmark field.
RMSE_BOUND = 0.2


def drive_circle(seed: int, steps: int = 300, *, sensing: bool = True, config=CONFIG):
    """Truth and filter driving a 5 m circle; yields (truth, StepInfo, filter) each step."""
    world_rng = np.random.default_rng(seed)
    slam = FastSlam(len(FIELD), config, rng=np.random.default_rng(seed + 1000), initial_pose=START)
    truth, control = START.copy(), np.array([1.0, 0.2])
    for _ in range(steps):
        truth = unicycle.step(truth, control, config.dt, config.control_std, world_rng)
        obs = lm.observe(truth, FIELD, max_range=5.0, noise_std=config.measurement_std, rng=world_rng)
        if not sensing:
            obs = lm.Observation(obs.indices[:0], obs.measurements[:0])
        yield truth, slam.step(control, obs.indices, obs.measurements), slam


def position_rmse(seed: int, *, sensing: bool = True) -> float:
    errors = [np.hypot(*(info.pose_estimate[:2] - truth[:2])) for truth, info, _ in
              drive_circle(seed, sensing=sensing)]
    return float(np.sqrt(np.mean(np.square(errors))))


def test_pose_rmse_with_landmarks_in_range_is_below_the_bound():
    rmse = np.mean([position_rmse(seed) for seed in range(3)])
    assert rmse < RMSE_BOUND, rmse
    # The same run on odometry alone misses the bound: the bound is not vacuous.
    odometry = np.mean([position_rmse(seed, sensing=False) for seed in range(3)])
    assert odometry > 2 * RMSE_BOUND, odometry


def test_weights_stay_normalised_and_landmarks_are_mapped():
    for truth, info, slam in drive_circle(0, steps=120):
        assert np.exp(slam.state.log_weights).sum() == pytest.approx(1.0, abs=1e-12)
        assert 1.0 <= info.n_eff <= CONFIG.n_particles + 1e-9
    seen = slam.state.landmark_seen
    estimate = slam.landmark_estimate()
    assert seen.sum() >= 10
    assert np.all(np.isnan(estimate[~seen]))
    assert np.hypot(*(estimate[seen] - FIELD[seen]).T).max() < 0.5
    cov = slam.state.landmark_cov[:, seen]
    np.testing.assert_array_equal(cov[..., 0, 1], cov[..., 1, 0])
    assert np.all(cov[..., 0, 0] > 0) and np.all(cov[..., 0, 0] * cov[..., 1, 1] - cov[..., 0, 1] ** 2 > 0)


def test_resampling_happens_exactly_when_n_eff_is_below_half(monkeypatch):
    calls = []
    original = fs.systematic_resample

    def recording(weights, rng):
        calls.append(1.0 / np.sum(weights**2))
        return original(weights, rng)

    monkeypatch.setattr(fs, "systematic_resample", recording)
    half = CONFIG.n_particles / 2
    kept = 0
    for _, info, slam in drive_circle(1, steps=150):
        expected = info.n_eff < half
        assert info.resampled == expected, info
        if info.resampled:
            assert calls[-1] == pytest.approx(info.n_eff) and calls[-1] < half
            np.testing.assert_array_equal(slam.state.log_weights, -np.log(CONFIG.n_particles))
        elif info.landmarks_in_range > info.new_landmarks:
            kept += 1
    assert len(calls) == slam.resample_count > 0
    assert kept > 0  # some weighted steps did not resample


def test_without_landmarks_weights_do_not_change_and_estimate_is_the_odometry_mean():
    slam = FastSlam(len(FIELD), CONFIG, rng=np.random.default_rng(9), initial_pose=START)
    # Give the particles unequal weights first, so "unchanged" is not trivially uniform.
    uneven = np.random.default_rng(2).normal(size=CONFIG.n_particles)
    slam.state.log_weights = fs.normalise_log_weights(uneven)
    before = slam.state.log_weights.copy()
    particles, twin = slam.state.poses.copy(), np.random.default_rng(9)
    empty = (np.empty(0, dtype=int), np.empty((0, 2)))
    for t in range(80):
        control = np.array([1.0, 0.5 * np.sin(0.1 * t)])
        info = slam.step(control, *empty)
        particles = unicycle.step(particles, control, CONFIG.dt, CONFIG.control_std, twin)
        assert not info.resampled and info.landmarks_in_range == 0
        np.testing.assert_array_equal(slam.state.log_weights, before)
    np.testing.assert_allclose(slam.state.poses, particles, atol=1e-12)
    w = np.exp(before)
    heading = np.arctan2(w @ np.sin(particles[:, 2]), w @ np.cos(particles[:, 2]))
    np.testing.assert_allclose(info.pose_estimate, [*(w @ particles[:, :2]), heading], atol=1e-12)


def test_vectorised_step_equals_per_particle_loop_reference():
    config = FastSlamConfig(n_particles=40, dt=0.1, control_std=(0.15, 0.2),
                            measurement_std=(0.2, float(np.deg2rad(5.0))))
    slam = FastSlam(len(FIELD), config, rng=np.random.default_rng(4), initial_pose=START)
    ref_state, ref_rng = slam.state.copy(), np.random.default_rng(4)
    world_rng, truth, control = np.random.default_rng(5), START.copy(), np.array([1.0, 0.25])
    resampled = new = 0
    for _ in range(60):
        truth = unicycle.step(truth, control, config.dt, config.control_std, world_rng)
        obs = lm.observe(truth, FIELD, max_range=5.0, noise_std=config.measurement_std, rng=world_rng)
        info = slam.step(control, obs.indices, obs.measurements)
        ref_state, ref_n_eff, ref_resampled = reference_step(ref_state, control, obs.indices,
                                                             obs.measurements, config, ref_rng)
        assert info.resampled == ref_resampled
        assert info.n_eff == pytest.approx(ref_n_eff, rel=1e-9)
        resampled += info.resampled
        new += info.new_landmarks
        s = slam.state
        np.testing.assert_allclose(s.poses, ref_state.poses, atol=1e-10)
        np.testing.assert_allclose(s.log_weights, ref_state.log_weights, atol=1e-8)
        np.testing.assert_array_equal(s.landmark_seen, ref_state.landmark_seen)
        np.testing.assert_allclose(s.landmark_mean, ref_state.landmark_mean, atol=1e-10)
        np.testing.assert_allclose(s.landmark_cov, ref_state.landmark_cov, atol=1e-12)
    assert resampled > 0 and new > 0  # both paths were exercised


def test_importance_weight_is_the_innovation_likelihood_of_eq_3_31():
    rng = np.random.default_rng(0)
    poses = rng.normal(size=(6, 3))
    mean = rng.normal(size=(6, 2, 2)) + 4.0
    a = rng.normal(size=(6, 2, 2, 2))
    cov = a @ np.swapaxes(a, -1, -2) * 0.1 + 0.01 * np.eye(2)
    z = np.array([[4.5, 0.3], [6.0, -2.0]])
    R = np.array([[0.04, 0.01], [0.01, 0.02]])
    _, _, log_likelihood = fs.ekf_update(poses, mean, cov, z, R)
    for k in range(6):
        expected = 0.0
        for j in range(2):
            z_hat = lm.range_bearing(poses[k], mean[k, j])
            d = mean[k, j] - poses[k, :2]
            q = d @ d
            H = np.array([[d[0], d[1]] / np.sqrt(q), [-d[1] / q, d[0] / q]])
            Q = H @ cov[k, j] @ H.T + R
            nu = np.array([z[j, 0] - z_hat[0], unicycle.wrap_angle(z[j, 1] - z_hat[1])])
            expected += multivariate_normal(mean=np.zeros(2), cov=Q).logpdf(nu)
        assert log_likelihood[k] == pytest.approx(expected, rel=1e-10)


def test_landmark_covariance_shrinks_with_repeated_observations():
    config = FastSlamConfig(n_particles=5, control_std=(0.0, 0.0), measurement_std=(0.1, 0.05))
    slam = FastSlam(1, config, rng=np.random.default_rng(0))
    rng, landmark = np.random.default_rng(1), np.array([[3.0, 1.0]])
    dets = []
    for _ in range(30):
        obs = lm.observe([0.0, 0.0, 0.0], landmark, noise_std=config.measurement_std, rng=rng)
        slam.step([0.0, 0.0], obs.indices, obs.measurements)
        cov = slam.state.landmark_cov[0, 0]
        dets.append(np.linalg.det(cov))
    dets = np.array(dets)
    assert np.all(np.diff(dets) < 0)
    # A static landmark seen k times from a fixed pose: information adds up, det ~ 1/k^2.
    assert dets[-1] == pytest.approx(dets[0] / 30**2, rel=0.05)
    assert np.hypot(*(slam.landmark_estimate()[0] - landmark[0])) < 0.05


def test_new_landmark_is_placed_by_the_inverse_measurement_model():
    slam = FastSlam(len(FIELD), FastSlamConfig(n_particles=3), rng=np.random.default_rng(0),
                    initial_pose=START)
    obs = lm.observe(START, FIELD)
    slam.update(obs.indices, obs.measurements)
    np.testing.assert_allclose(slam.state.landmark_mean[:, obs.indices], np.broadcast_to(
        FIELD[obs.indices], (3, obs.indices.size, 2)), atol=1e-12)
    np.testing.assert_array_equal(slam.state.log_weights, -np.log(3))  # first sightings carry no weight


def test_resampler_equals_filterpy_index_for_index(monkeypatch):
    # filterpy draws its single offset from numpy's global generator; hand it ours.
    for seed in range(20):
        weights = np.random.default_rng(seed).dirichlet(np.full(100, 0.3))
        ours = fs.systematic_resample(weights, np.random.default_rng(seed))
        offset = np.random.default_rng(seed).random()
        monkeypatch.setattr(filterpy_resampling, "random", lambda: offset)
        np.testing.assert_array_equal(ours, filterpy_resampling.systematic_resample(weights))


def test_same_seed_same_numbers():
    a = [info.pose_estimate for _, info, _ in drive_circle(3, steps=40)]
    b = [info.pose_estimate for _, info, _ in drive_circle(3, steps=40)]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("control, indices, measurements, match", [
    ([np.nan, 0.0], [0], [[1.0, 0.0]], "control must be finite"),
    ([1.0, 0.0, 0.0], [0], [[1.0, 0.0]], "control must have shape"),
    ([1.0, 0.0], [0], [[np.nan, 0.0]], "measurements must be finite"),
    ([1.0, 0.0], [0, 1], [[1.0, 0.0]], "measurements must have shape"),
    ([1.0, 0.0], [99], [[1.0, 0.0]], "landmark indices must lie in"),
    ([1.0, 0.0], [2, 2], [[1.0, 0.0], [1.0, 0.1]], "unique"),
    ([1.0, 0.0], [0.5], [[1.0, 0.0]], "integer"),
    ([1.0, 0.0], [0], [[-1.0, 0.0]], "ranges must be positive"),
])
def test_bad_inputs_raise_and_leave_the_filter_untouched(control, indices, measurements, match):
    slam = FastSlam(len(FIELD), CONFIG, rng=np.random.default_rng(0), initial_pose=START)
    before = slam.state.copy()
    with pytest.raises(ValueError, match=match):
        slam.step(np.array(control), np.array(indices), np.array(measurements))
    np.testing.assert_array_equal(slam.state.poses, before.poses)
    assert not slam.state.landmark_seen.any()


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="n_particles"):
        FastSlamConfig(n_particles=0)
    with pytest.raises(ValueError, match="measurement_std"):
        FastSlamConfig(measurement_std=(0.0, 0.1))
    with pytest.raises(ValueError, match="resample_fraction"):
        FastSlamConfig(resample_fraction=1.5)
