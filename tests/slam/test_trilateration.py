import numpy as np
import pytest

from locsafe_core.slam.trilateration import likelihood_modes, range_log_likelihood


def _grid(lo=-6.0, hi=6.0, n=241):
    xs = np.linspace(lo, hi, n)
    return np.stack(np.meshgrid(xs, xs), axis=-1)


@pytest.mark.parametrize("k, n_modes", [(2, 2), (3, 1)])
def test_two_landmarks_two_points_three_landmarks_one(k, n_modes):
    truth = np.array([1.0, 1.5])
    landmarks = np.array([[-3.0, 0.0], [3.0, 0.0], [0.0, 4.0]])[:k]
    ranges = np.linalg.norm(landmarks - truth, axis=1)
    grid = _grid()
    modes = likelihood_modes(grid, range_log_likelihood(grid, landmarks, ranges, 0.1), min_separation=1.0)
    assert len(modes) == n_modes
    assert np.min(np.linalg.norm(modes - truth, axis=1)) < 0.1
    if k == 2:  # the mirror image through the line joining the landmarks
        assert np.min(np.linalg.norm(modes - truth * [1, -1], axis=1)) < 0.1


def test_one_landmark_is_a_ring():
    grid = _grid()
    ll = range_log_likelihood(grid, [[0.0, 0.0]], [3.0], 0.1)
    best = grid[ll > -0.5]
    assert np.allclose(np.linalg.norm(best, axis=1), 3.0, atol=0.1)  # ll > -0.5: within sigma
    angles = np.arctan2(best[:, 1], best[:, 0])
    assert np.ptp(angles) > 6.0  # all the way round


def test_bad_input():
    with pytest.raises(ValueError, match="one range per landmark"):
        range_log_likelihood(np.zeros(2), [[0, 0], [1, 1]], [1.0], 0.1)
    with pytest.raises(ValueError, match="sigma"):
        range_log_likelihood(np.zeros(2), [[0, 0]], [1.0], 0.0)
