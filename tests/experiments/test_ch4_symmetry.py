"""The outdoor task's mirror symmetry holds for its dynamics; turns map observations only."""

import numpy as np
import pytest

from locsafe_core.envs.outdoor_nav import OutdoorNavEnv
from locsafe_core.experiments.ch4.symmetry import mirror_actions, mirror_observations
from locsafe_core.sim.outdoor_world import OutdoorWorld


def _observe(landmarks, goal, pose=(10.0, 10.0, 0.4)):
    env = OutdoorNavEnv(localisation="ground_truth", measurement_noise_std=(1e-9, 1e-9), lost_terminates=False)
    world = OutdoorWorld(np.asarray(landmarks), start=np.asarray(pose), goal=np.asarray(goal), layout="test")
    return env.reset(seed=0, options={"world": world})[0]


def _turn_observations(obs, shift, n=36):
    """The observation of the world turned by ``shift`` sectors about the robot
    (a map of observations only; see test_turned_world_is_not_a_symmetry...)."""
    obs = np.asarray(obs)
    out = obs.copy()
    out[:, :n] = np.roll(obs[:, :n], shift, axis=1)
    out[:, n:2 * n] = np.roll(obs[:, n:2 * n], shift, axis=1)
    out[:, 2 * n + 1] = (obs[:, 2 * n + 1] + shift * 2 * np.pi / n + np.pi) % (2 * np.pi) - np.pi
    return out


def _turned(points, centre, angle, mirror_axis=None):
    p = np.asarray(points, dtype=float) - centre[:2]
    if mirror_axis is not None:  # reflect across the line through the robot along its heading
        u = np.array([np.cos(mirror_axis), np.sin(mirror_axis)])
        p = 2 * (p @ u)[:, None] * u - p
    c, s = np.cos(angle), np.sin(angle)
    return p @ np.array([[c, s], [-s, c]]) + centre[:2]


@pytest.mark.parametrize("shift, mirror", [(0, True), (1, False), (7, False), (20, True), (35, True)])
def test_turned_world_gives_transformed_observation(shift, mirror):
    rng = np.random.default_rng(shift)
    pose = np.array([10.0, 10.0, 0.4])
    landmarks = pose[:2] + rng.uniform(-4.5, 4.5, size=(9, 2))
    landmarks = landmarks[np.linalg.norm(landmarks - pose[:2], axis=1) > 1.5]
    goal = np.array([22.0, 3.0])
    angle = shift * 2 * np.pi / 36
    axis = pose[2] if mirror else None
    expected = _observe(_turned(landmarks, pose, angle, axis), _turned(goal[None], pose, angle, axis)[0], pose)
    got = _turn_observations(mirror_observations(_observe(landmarks, goal, pose)[None], np.array([mirror])), shift)[0]
    np.testing.assert_allclose(got, expected, atol=1e-5)


def test_mirror_actions_reverse_the_turn_rates():
    rates = np.array(OutdoorNavEnv().config.angular_velocities)
    a = np.arange(5)
    assert np.allclose(rates[mirror_actions(a, np.ones(5, bool))], -rates[a])
    assert np.array_equal(mirror_actions(a, np.zeros(5, bool)), a)


def test_bad_observation_shape():
    with pytest.raises(ValueError, match=r"shape \(B, 74\)"):
        mirror_observations(np.zeros((2, 70)), np.zeros(2))


def _rollout(landmarks, goal, pose, actions):
    env = OutdoorNavEnv(localisation="ground_truth", measurement_noise_std=(1e-9, 1e-9),
                        control_noise_std=(0.0, 0.0), lost_terminates=False)
    world = OutdoorWorld(np.asarray(landmarks), start=np.asarray(pose), goal=np.asarray(goal), layout="test")
    out = [env.reset(seed=0, options={"world": world})[0]]
    for a in actions:
        out.append(env.step(int(a))[0])
    return np.array(out)


def _scene(seed):
    rng = np.random.default_rng(seed)
    pose = np.array([10.0, 10.0, 0.4])
    landmarks = pose[:2] + rng.uniform(-4.5, 4.5, size=(12, 2))
    return pose, landmarks[np.linalg.norm(landmarks - pose[:2], axis=1) > 2.5], np.array([22.0, 3.0])


def test_mirrored_world_mirrors_the_whole_transition():
    pose, landmarks, goal = _scene(1)
    actions = np.array([4, 4, 3, 2, 0, 1, 2, 2])
    original = _rollout(landmarks, goal, pose, actions)
    mirrored = _rollout(_turned(landmarks, pose, 0.0, pose[2]), _turned(goal[None], pose, 0.0, pose[2])[0], pose,
                        mirror_actions(actions, np.ones(len(actions), bool)))
    n = len(original)
    np.testing.assert_allclose(mirror_observations(original, np.ones(n, bool)), mirrored, atol=1e-5)


def test_turned_world_is_not_a_symmetry_of_the_dynamics():
    """A turn maps the first observation exactly but not the next ones: the
    robot drives along its own heading, so what was ahead now slides past."""
    pose, landmarks, goal = _scene(2)
    actions = np.full(6, 2)  # straight ahead
    shift = 9  # 90 degrees
    original = _rollout(landmarks, goal, pose, actions)
    turned = _rollout(_turned(landmarks, pose, shift * np.pi / 18), _turned(goal[None], pose, shift * np.pi / 18)[0],
                      pose, actions)
    mapped = _turn_observations(original, shift)
    np.testing.assert_allclose(mapped[0], turned[0], atol=1e-5)
    assert not np.allclose(mapped[-1], turned[-1], atol=1e-3)
