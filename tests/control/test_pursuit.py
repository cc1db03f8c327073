"""The hand-written pursuit tracker of Chapter 6: it follows where hovering is left behind."""

import numpy as np
import pytest

from locsafe_core.control.pursuit import STATE_COLUMNS, PursuitTracker
from locsafe_core.envs.tracking import TrackingConfig, TrackingVecEnv
from locsafe_core.experiments.ch6 import evaluation


def _state(rel=(2.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), vt=(0.0, 0.0, 0.0)):
    return np.array([[*v, 1.0, 0.0, 0.0, 0.0, *rel, *vt]])


def test_at_the_standoff_point_at_rest_it_hovers():
    tracker = PursuitTracker(TrackingConfig().body_rate_limit)
    a = tracker.act(_state(rel=(tracker.gains.standoff, 0.0, 0.0)))
    np.testing.assert_allclose(a, 0.0, atol=1e-6)


def test_a_target_far_ahead_pitches_the_nose_down_and_a_target_to_the_left_yaws_left():
    tracker = PursuitTracker(TrackingConfig().body_rate_limit)
    ahead = tracker.act(_state(rel=(4.0, 0.0, 0.0)))[0]
    assert ahead[0] > 0 and ahead[2] > 0          # more thrust; positive pitch rate tips x down (z up, y left)
    left = tracker.act(_state(rel=(0.0, 2.5, 0.0)))[0]
    assert left[3] > 0                            # positive yaw rate turns x toward +y


def test_it_reads_both_observations_and_rejects_a_wrong_shape():
    config = TrackingConfig()
    tracker = PursuitTracker(config.body_rate_limit)
    venv = TrackingVecEnv(2, config)
    venv.seed(0)
    obs = venv.reset()
    a, _ = tracker.predict(obs)
    assert a.shape == (2, 4) and np.all(np.abs(a) <= 1)
    np.testing.assert_array_equal(a, tracker.act(obs[:, -STATE_COLUMNS:]))
    with pytest.raises(ValueError, match="shape"):
        tracker.act(np.zeros((2, 12)))


def test_it_keeps_the_target_far_longer_than_hovering():
    config = TrackingConfig(max_time=4.0)
    pursuit = evaluation.fly(PursuitTracker(config.body_rate_limit), config, 4)
    hover = evaluation.fly(evaluation.Hover(), config, 4)
    assert pursuit.lengths.mean() > 2 * hover.lengths.mean()
    assert pursuit.summary()["success_rate"] >= 0.75
