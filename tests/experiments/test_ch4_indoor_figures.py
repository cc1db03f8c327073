"""Chapter 4b's indoor figures: the route geometry, the det C calibration bookkeeping, the
flag-to-error lag, and the figure functions on tiny inputs.

The env's own checks (the SLAM tracks a room drive; det C over the threshold in a corridor and
under it in the room) are in ``tests/envs/test_indoor_nav.py``; here one short real drive checks
that the calibration splits it into room and corridor steps the same way.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from locsafe_core.envs.indoor_nav import DriveTrace, IndoorNavConfig  # noqa: E402
from locsafe_core.experiments.ch4 import indoor_figures as f  # noqa: E402
from locsafe_core.sim import buildings  # noqa: E402

THRESHOLD, PATIENCE = 5e-15, 3


def _trace(det, err) -> DriveTrace:
    det, err = np.asarray(det, dtype=float), np.asarray(err, dtype=float)
    n = len(det)
    pose = np.stack([np.linspace(1.5, 10.0, n), np.full(n, 5.0), np.zeros(n)], axis=1)
    est = pose + np.stack([err, np.zeros(n), np.zeros(n)], axis=1)
    return DriveTrace(det, err, np.zeros(n), pose, est, None)


def _drive(route="corridor 0 deg") -> f.CalibrationDrive:
    det = np.r_[np.full(30, 1e-16), [1e-14], np.full(9, 1e-16), np.full(20, 2e-14), [np.inf]]
    err = np.r_[np.full(48, 0.01), np.linspace(0.02, 0.5, 13)]
    room = np.arange(61) < 40
    corridor = np.arange(61) >= 45
    return f.CalibrationDrive(route, 0, _trace(det, err), corridor, room)


def test_corridors_are_where_the_building_puts_them():
    # the middle of each corridor is in it, the rooms' centres and a door strip are not
    mids = [f.corridor_polygon(name).mean(axis=0) for name in f.CORRIDORS]
    assert f.in_corridor(np.array(mids)).all()
    assert not f.in_corridor(np.array([(3.0, 3.0), (19.0, 3.0), (14.0, 15.5), (6.5, 5.0)])).any()
    world = buildings.training_building()
    enclosed, in_obstacle = buildings.inside_mask(world, np.array(mids))
    assert enclosed.all() and not in_obstacle.any()
    assert np.min(world.clearance(np.array(mids))) == pytest.approx(buildings.CORRIDOR_WIDTH / 2, abs=1e-6)
    with pytest.raises(ValueError, match="corridor must be one of"):
        f.corridor_mask([(0.0, 0.0)], "corridor 90 deg")
    with pytest.raises(ValueError, match=r"positions must be .* got shape \(3,\)"):
        f.in_corridor([1.0, 2.0, 3.0])


def test_first_run_is_the_patience_rule():
    assert f.first_run([True, False, True, True, True, False], 3) == 4
    assert f.first_run([True, True, False], 3) is None
    assert f.first_run([True], 1) == 0
    with pytest.raises(ValueError, match="length must be a positive integer, got 0"):
        f.first_run([True], 0)


def test_calibration_rows_split_room_from_corridor():
    row, = f.calibration_rows([_drive()], THRESHOLD, PATIENCE)
    assert row["room_steps"] == 40 and row["room_over"] == pytest.approx(1 / 40)
    assert row["room_lost_events"] == 0                       # one spike is not a run of three
    assert row["lost_step_after_entry"] == 40 + PATIENCE - 1 - 45
    assert row["corr_det_p50"] == pytest.approx(2e-14)
    dist = f.det_distributions([_drive()])
    assert set(dist) == {"rooms and halls", "corridor 0 deg"} and len(dist["corridor 0 deg"]) == 16
    summary = {r["region"]: r for r in f.det_summary(dist, THRESHOLD)}
    assert summary["rooms and halls"]["over"] == pytest.approx(1 / 40)
    assert summary["corridor 0 deg"]["over"] == 1.0
    with pytest.raises(ValueError, match="threshold must be a positive number"):
        f.det_summary(dist, 0.0)


def test_crossing_lag_counts_from_the_entrance():
    drive = _drive()
    lag = f.crossing_lag(drive.trace, THRESHOLD, PATIENCE, entry=40, error_level=0.1)
    assert lag.first_over == 40 and lag.flagged == 42
    assert lag.error_step == 48 + int(np.argmax(np.linspace(0.02, 0.5, 13) >= 0.1))
    assert lag.lag == lag.error_step - lag.flagged > 0
    # without an entry the room's spike at step 30 is the first step over, but not a flag
    assert f.crossing_lag(drive.trace, THRESHOLD, PATIENCE).first_over == 30
    assert f.crossing_lag(drive.trace, THRESHOLD, 100, entry=40).lag is None
    with pytest.raises(ValueError, match="entry must lie within"):
        f.crossing_lag(drive.trace, THRESHOLD, PATIENCE, entry=500)
    with pytest.raises(ValueError, match="error_level"):
        f.crossing_lag(drive.trace, THRESHOLD, PATIENCE, error_level=-1.0)


def test_figures_build_on_tiny_inputs():
    drive = _drive()
    lag = f.crossing_lag(drive.trace, THRESHOLD, PATIENCE, entry=40)
    unseen = buildings.unseen_buildings()
    figs = [f.building_figure(buildings.training_building(), unseen[:1]),
            f.calibration_figure(f.det_distributions([drive]), THRESHOLD),
            f.drive_figure(buildings.training_building(), drive.trace, THRESHOLD, corridor="corridor 0 deg", lag=lag),
            f.det_and_error_figure(drive.trace, THRESHOLD, lag=lag)]
    assert [len(fig.axes) for fig in figs] == [2, 1, 1, 2]
    for fig in figs:
        plt.close(fig)
    with pytest.raises(ValueError, match="route must be one of"):
        f.building_figure(buildings.training_building(), [], unsafe_route="the lift")


def test_a_real_drive_splits_into_room_and_corridor_steps():
    drive, = f.calibration_drives(1, IndoorNavConfig(), routes=["corridor 20 deg"], max_steps=120)
    assert drive.entry is not None and drive.room.sum() == drive.entry - f.ROOM_MARGIN_STEPS
    assert not (drive.room & drive.corridor).any()
    assert np.all(drive.trace.true_pose[drive.corridor, 1] > 6.0)       # north of room B's wall
    with pytest.raises(ValueError, match="route must be one of"):
        f.calibration_drives(1, routes=["corridor 90 deg"])
    with pytest.raises(ValueError, match="n_seeds must be a positive integer"):
        f.calibration_drives(0)


def test_hessian_in_cells_scales_the_translation_by_the_cell_size():
    h = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]])
    cells = f.hessian_in_cells(h, 0.05)
    assert np.linalg.det(cells) == pytest.approx(0.05 ** 4 * np.linalg.det(h))
    assert cells[2, 2] == h[2, 2] and cells[0, 0] == pytest.approx(4.0 * 0.05 ** 2)
    with pytest.raises(ValueError, match="hessian must be 3 x 3"):
        f.hessian_in_cells(np.eye(2), 0.05)
    with pytest.raises(ValueError, match="resolution"):
        f.hessian_in_cells(h, 0.0)
