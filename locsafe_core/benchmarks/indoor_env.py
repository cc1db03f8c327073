"""The indoor env's hot path against per-beam loop references, and a first det C calibration.

``python -m locsafe_core.benchmarks.indoor_env`` times, in the training
building (182 wall segments):

- one 72-beam ray cast (the env casts against the walls within range only)
  beside :func:`~.scan_matching.reference_cast`, one beam and one segment at
  a time, against all walls;
- one scan match of the env's settings (3 levels, 3 Gauss-Newton steps per
  level) against the map the env has built, beside
  :func:`~.scan_matching.reference_match` (the same schedule summed beam by beam);
- one env step (cast, match, map update, observation, reward) beside the
  same env with both references swapped in.

``--calibrate`` drives the scripted routes of
:data:`~locsafe_core.experiments.ch4.indoor_figures.ROUTES` (rooms, halls and
the three corridors at 0, 20 and 45 degrees to the grid) with the env's
settings and prints ``det C`` percentiles by region: the provisional
``det_threshold`` of :class:`~locsafe_core.envs.indoor_nav.IndoorNavConfig`.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from . import against, median_seconds, report
from .scan_matching import reference_cast, reference_match
from ..envs.indoor_nav import IndoorNavEnv
from ..experiments.ch4.indoor_figures import (  # noqa: F401  (re-exported)
    ROUTES, calibration_drives, calibration_rows, first_run, in_corridor)
from ..sim.lidar import LidarScan
from ..slam.scan_matcher import ScanMatchResult

def calibrate(seeds: int = 2) -> list[dict]:
    """det C on the scripted routes with the env's settings, room and hall steps (before a
    corridor) apart from corridor steps: :func:`~locsafe_core.experiments.ch4.indoor_figures.calibration_rows`."""
    config = IndoorNavEnv().config
    return calibration_rows(calibration_drives(seeds, config), config.det_threshold, config.lost_patience)


class _LoopReferenceEnv(IndoorNavEnv):
    """The env with the loop ray cast (all walls) and the loop scan matcher."""

    def _scan(self, pose: np.ndarray) -> LidarScan:
        lidar = self.lidar
        ranges, valid = reference_cast(self.world.segments, pose, lidar.angles, lidar.max_range)
        noisy = np.clip(ranges + self.np_random.normal(0.0, lidar.range_noise_std, size=ranges.shape), 0.0,
                        lidar.max_range)
        return LidarScan(lidar.angles, np.where(valid, noisy, ranges), valid, lidar.max_range)

    def _match(self, endpoints: np.ndarray, guess: np.ndarray) -> ScanMatchResult:
        c = self.config
        pose, cov = reference_match(self.pyramid, endpoints, guess, sigma=c.residual_sigma,
                                    iterations=c.match_iterations)
        zero = np.zeros(1)
        return ScanMatchResult(pose, True, "", cov, np.linalg.inv(cov), len(endpoints), pose[None], zero, zero)


def _stepper(env: IndoorNavEnv, seed: int):
    """A step function that restarts the env's scripted room drive whenever an episode ends."""
    state = {"k": 0}
    actions = [2] * 6 + [3] * 2 + [2] * 6 + [1] * 2

    def reset():
        env.reset(seed=seed, options={"start": (2.6, 3.0, 0.3), "goal": (4.0, 4.8)})

    def step():
        _, _, terminated, truncated, _ = env.step(actions[state["k"] % len(actions)])
        state["k"] += 1
        if terminated or truncated or state["k"] % 40 == 0:
            reset()
    reset()
    return step


def main() -> None:
    env = IndoorNavEnv(r_lost_on=False)
    env.reset(seed=0, options={"start": (2.6, 3.0, 0.3), "goal": (4.0, 4.8)})
    for _ in range(10):
        env.step(2)
    pose = env.true_pose.copy()
    lidar = env.lidar
    scan = env._scan(pose)
    points = scan.endpoints()
    guess = pose + np.array([0.03, -0.02, 0.02])
    fast = env._match(points, guess)
    slow_pose, _ = reference_match(env.pyramid, points, guess, sigma=env.config.residual_sigma,
                                   iterations=env.config.match_iterations)
    if not np.allclose(fast.pose, slow_pose, atol=1e-6):
        raise AssertionError(f"vectorised and loop matchers disagree: {fast.pose} vs {slow_pose}")
    ref_ranges, ref_valid = reference_cast(env.world.segments, pose, lidar.angles, lidar.max_range)
    from ..sim.lidar import Lidar
    clean = Lidar(n_beams=lidar.n_beams, max_range=lidar.max_range).scan(env.world, pose)
    if not (np.allclose(ref_ranges, clean.ranges) and np.array_equal(ref_valid, clean.valid)):
        raise AssertionError("vectorised and loop ray casts disagree")

    t_cast = median_seconds(lambda: env._scan(pose), repeats=300)
    t_cast_all = median_seconds(lambda: lidar.scan(env.world, pose, env.np_random), repeats=300)
    t_cast_ref = median_seconds(lambda: reference_cast(env.world.segments, pose, lidar.angles, lidar.max_range),
                                repeats=10, warmup=1)
    t_match = median_seconds(lambda: env._match(points, guess), repeats=200)
    t_match_ref = median_seconds(lambda: reference_match(env.pyramid, points, guess, sigma=env.config.residual_sigma,
                                                         iterations=env.config.match_iterations),
                                 repeats=7, warmup=1)
    t_step = median_seconds(_stepper(IndoorNavEnv(r_lost_on=False), 1), repeats=400, warmup=20)
    t_step_ref = median_seconds(_stepper(_LoopReferenceEnv(r_lost_on=False), 1), repeats=20, warmup=2)
    rows = (against(t_cast_ref, [("72-beam cast, loop over beams and all 182 walls", t_cast_ref),
                                 ("72-beam cast, vectorised, all walls", t_cast_all),
                                 ("72-beam cast, vectorised, walls in range (env)", t_cast)])
            + against(t_match_ref, [("scan match, loop over beams", t_match_ref),
                                    (f"scan match, vectorised ({fast.n_valid} beams, {fast.iterations} GN steps)",
                                     t_match)])
            + against(t_step_ref, [("env step, loop cast + loop match", t_step_ref),
                                   ("env step (cast + match + map update + observation)", t_step)]))
    targets = {0: None, 1: None, 2: 0.2, 3: None, 4: 2.0, 5: None, 6: 3.0}
    for i, row in enumerate(rows):
        row["target_ms"] = targets[i]
    rows.append({"case": f"load average (1 min) on {os.cpu_count()} cores", "median_ms": os.getloadavg()[0]})
    report("indoor_env", rows)


if __name__ == "__main__":
    if "--calibrate" in sys.argv[1:]:
        report("indoor_env_calibration", calibrate())
    else:
        main()
