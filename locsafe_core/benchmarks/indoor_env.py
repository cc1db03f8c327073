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

``--calibrate`` drives the scripted routes of :data:`ROUTES` (rooms, halls and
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
from ..envs.indoor_nav import IndoorNavEnv, scripted_drive
from ..sim.lidar import LidarScan
from ..slam.scan_matcher import ScanMatchResult

#: Scripted routes through the training building: ``(start pose, waypoints)``; a step counts
#: as a corridor step when :func:`in_corridor` says so.
ROUTES = {
    "corridor 0 deg": ((1.5, 5.0, 0.0), [(5.5, 5.0), (16.5, 5.0), (19.0, 3.0)]),
    "corridor 45 deg": ((1.5, 3.5, 0.8), [(2.8, 5.8), (10.2, 13.2), (11.0, 15.5)]),
    "corridor 20 deg": ((18.0, 3.0, 1.6), [(18.2, 6.0), (15.6, 13.0), (15.0, 15.5)]),
    "rooms and halls": ((2.6, 2.5, -1.2), [(2.7, 1.0), (1.6, 0.3), (1.6, -2.2), (3.5, -2.3), (6.5, -3.6),
                                           (9.5, -2.7), (12.5, -3.6), (15.5, -2.5), (18.5, -3.8), (20.4, -2.5),
                                           (20.4, 0.5), (21.0, 2.2), (23.2, 3.0), (24.8, 5.0), (24.0, 7.8),
                                           (24.6, 10.4), (23.8, 13.0), (23.6, 15.5), (21.0, 15.5), (18.5, 15.5)]),
}


def in_corridor(xy: np.ndarray) -> np.ndarray:
    """Whether positions ``(T, 2)`` lie inside one of the training building's three corridors,
    more than 1 m from its ends (a 1 m strip inside each door is the entrance)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.zeros(len(xy), dtype=bool)
    for start, heading, length in (((6.0, 5.0), 0.0, 10.0), ((3.0, 6.0), 45.0, 7.0 * np.sqrt(2)),
                                   ((18.2, 6.0), 110.0, 7.0 / np.sin(np.radians(70.0)))):
        d = np.array([np.cos(np.radians(heading)), np.sin(np.radians(heading))])
        rel = xy - start
        along, across = rel @ d, rel @ np.array([-d[1], d[0]])
        out |= (along > 1.0) & (along < length - 1.0) & (np.abs(across) < 0.6)
    return out


def first_run(over: np.ndarray, length: int) -> int | None:
    """Index of the step that completes the first run of ``length`` consecutive ``True``."""
    run = 0
    for i, flag in enumerate(over):
        run = run + 1 if flag else 0
        if run >= length:
            return i
    return None


def calibrate(seeds: int = 2) -> list[dict]:
    """det C on the scripted routes, room and hall steps (before a corridor) apart from corridor steps.

    Per route and seed: the median and 95th percentile of ``det C`` in each
    part, the fraction of room steps over the threshold, how many times the
    patience rule would call a room "lost", and for the corridor part the
    step (counted from entering the corridor) and the pose error at which
    it first would.
    """
    env = IndoorNavEnv(r_lost_on=False, max_steps=5000)
    c = env.config
    rows = []
    for name, (start, waypoints) in ROUTES.items():
        for seed in range(seeds):
            trace = scripted_drive(env, np.array(start), np.array(waypoints), seed=seed, max_steps=1500)
            det = trace.det_covariance
            over = det > c.det_threshold
            corridor = in_corridor(trace.true_pose[:, :2])
            entry = int(np.argmax(corridor)) if corridor.any() else len(det)
            room = slice(0, max(entry - 20, 0))     # 1 m short of the corridor entrance
            room_lost, run = 0, 0
            for flag in over[room]:
                run = run + 1 if flag else 0
                room_lost += run == c.lost_patience
            row = {"route": name, "seed": seed, "room_steps": len(det[room]),
                   "room_det_p50": float(np.median(det[room])), "room_det_p95": float(np.percentile(det[room], 95)),
                   "room_over": float(over[room].mean()), "room_lost_events": room_lost}
            if corridor.any():
                lost = first_run(over[room.stop:], c.lost_patience)
                row |= {"corr_det_p50": float(np.median(det[corridor])),
                        "corr_det_p95": float(np.percentile(det[corridor], 95)),
                        "lost_step_after_entry": None if lost is None else lost + room.stop - entry,
                        "pose_error_at_lost": None if lost is None else float(trace.pose_error[lost + room.stop]),
                        "max_pose_error": float(trace.pose_error.max())}
            rows.append(row)
    return rows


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
