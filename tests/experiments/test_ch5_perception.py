"""Fast checks of the Chapter 5b perception experiments (locsafe_core.experiments.ch5.perception)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locsafe_core.experiments.ch5 import perception as ex
from locsafe_core.sim.terrain import Terrain, uniform_terrain


def test_a_flight_over_grass_tracks():
    terrain = uniform_terrain(Terrain.GRASS, (20.0, 20.0))
    times, poses = ex.line_poses([(-1.0, 0.0), (1.0, 0.0)], 3.0, 1.0)
    trace = ex.fly_vo(terrain, times, poses)
    assert trace.ok.all(), trace.reason
    assert trace.rmse < 0.15
    assert np.all(trace.n_inliers[1:] >= 50)
    np.testing.assert_allclose(trace.true_position[-1], [1.0, 0.0, 3.0], atol=1e-9)


def test_a_flight_over_water_reports_failure_and_holds_the_pose():
    terrain = uniform_terrain(Terrain.WATER, (20.0, 20.0))
    times, poses = ex.line_poses([(-1.0, 0.0), (1.0, 0.0)], 3.0, 1.0)
    trace = ex.fly_vo(terrain, times, poses)
    assert trace.failure_rate > 0.9
    assert set(trace.reason[~trace.ok]) <= {"few_features", "few_matches", "few_inliers", "implausible_jump"}
    # the estimate is held while lost, so the error grows with the distance flown
    assert trace.error[-1] > 1.5


def test_imu_fallback_drifts_only_while_lost():
    terrain = uniform_terrain(Terrain.WHITE, (10.0, 10.0))
    times, poses = ex.hover_poses((0.0, 0.0), 1.0, 2.0)
    trace = ex.fly_vo(terrain, times, poses)
    assert not trace.ok.any()
    drifted = ex.with_imu_fallback(trace, bias=0.1, noise=0.0)
    # a constant bias integrated twice: about b t^2 / 2
    assert np.linalg.norm(drifted[-1] - trace.true_position[-1]) == pytest.approx(0.5 * 0.1 * 2.0**2, rel=0.1)


def test_calibration_picks_a_threshold_between_the_classes():
    cal = ex.calibrate_thresholds("smoke")
    assert cal.fail_ceiling < cal.threshold < cal.pass_floor
    assert cal.config.min_inliers == cal.threshold <= cal.config.min_matches
    for c in ex.PASS_CLASSES:
        assert cal.failure_rate[c.name.lower()] == 0.0
    for c in ex.FAIL_CLASSES:
        assert cal.failure_rate[c.name.lower()] > 0.9
    assert {row["class"] for row in cal.table()} == {c.name.lower() for c in Terrain}


def test_wobble_peaks_at_the_stated_rate():
    times, poses = ex.wobble_poses((0.0, 0.0), 3.0, 1.0, 2.0, math.radians(90.0), dt=0.01)
    rates = np.array([np.linalg.norm(p.angular_velocity) for p in poses])
    assert rates.max() == pytest.approx(math.radians(90.0), rel=0.02)


def test_square_waypoints_go_round_the_corners():
    one = ex.square_waypoints(1.0)
    direct = ex.square_waypoints(5.0)
    assert one.shape == (20, 3) and direct.shape == (4, 3)
    np.testing.assert_allclose(direct[:, :2], [(5, 0), (5, 5), (0, 5), (0, 0)])
    np.testing.assert_allclose(one[4], direct[0])


def test_square_task_runs_and_the_direct_legs_move_harder():
    runs = ex.square_task("smoke")
    numbers = ex.square_numbers(runs)
    assert set(numbers) == {"legs_1m", "legs_5m"}
    assert numbers["legs_5m"]["peak_rate_deg_s"] > numbers["legs_1m"]["peak_rate_deg_s"]
    assert numbers["legs_5m"]["peak_speed_m_s"] > numbers["legs_1m"]["peak_speed_m_s"]
    for run in runs.values():
        assert np.all(np.isfinite(run.trace.estimated_position))


def test_bad_flights_are_refused():
    with pytest.raises(ValueError, match="height"):
        ex.line_poses([(0, 0), (1, 0)], -1.0, 1.0)
    with pytest.raises(ValueError, match="polyline"):
        ex.line_poses([(0, 0)], 1.0, 1.0)
    with pytest.raises(ValueError, match="peak_rate"):
        ex.wobble_poses((0, 0), 1.0, 1.0, 1.0, -1.0)
