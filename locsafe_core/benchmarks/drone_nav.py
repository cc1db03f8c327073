"""Speed of one high-level step of the VO-safe drone task (thesis Section 5.3.2, Algorithm 2 line 6).

``python -m locsafe_core.benchmarks.drone_nav``

One :meth:`~locsafe_core.envs.drone_nav.DroneNavEnv.step` is a 1 m move: the
cascaded PID and the 2 ms dynamics flying it (about 1.7 s of flight, some 850
control steps, to within the 0.25 m arrival radius), the camera rendering the frames filmed during it and VO
tracking them, plus the policy image. It is timed beside the reference, the
same 1 m move flown by :func:`~locsafe_core.control.waypoints.fly_waypoints`
alone (no camera, no VO), in the same run; the step at the thesis's 240 x 180
policy image and at 10 frames per second are timed too, and one move's
rendering and VO apart, so the share of each part shows; last, the batched
training env (:class:`~locsafe_core.envs.drone_nav.DroneNavVecEnv`, 32 envs,
one and two threads), per env-step. Moves alternate east
and west over uniform grass, so every step is a full move and none ends the
episode.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from ..control.waypoints import fly_waypoints
from ..envs.drone_nav import DroneNavEnv, DroneNavVecEnv
from ..experiments.ch5.controller import make_controller
from ..experiments.ch5.perception import VO_CAMERA
from ..sim.camera import camera_pose
from ..sim.quadrotor import hover_state
from ..sim.terrain import Terrain, uniform_terrain
from ..slam.visual_odometry import VisualOdometry, pose_matrix
from . import against, median_seconds, report


def _env_step(terrain, **config: Any):
    env = DroneNavEnv(**config)
    env.reset(seed=0, options={"terrain": terrain, "start": (0.0, 0.0), "goal": (15.0, 15.0)})
    actions = itertools.cycle((0, 4))
    return env, lambda: env.step(next(actions))


def rows(repeats: int = 20, vec_envs: int = 32) -> list[dict[str, Any]]:
    terrain = uniform_terrain(Terrain.GRASS, (40.0, 40.0), seed=1)
    altitude = 3.0
    sim, ctl = make_controller()
    start = hover_state(ctl.params, position=(0.0, 0.0, altitude))
    move = np.array([[1.0, 0.0, altitude]])
    reference = median_seconds(lambda: fly_waypoints(sim, ctl, start, move, radius=0.25, timeout=4.0),
                               repeats=repeats, warmup=2)
    flight = fly_waypoints(sim, ctl, start, move, radius=0.25, timeout=4.0)
    index = np.arange(100, len(flight.time), 100)               # 5 frames per second
    poses = [camera_pose(s) for s in flight.states[index]]
    render = median_seconds(lambda: [VO_CAMERA.render(terrain, p, 0.2 * k) for k, p in enumerate(poses)],
                            repeats=repeats, warmup=2)
    frames = [VO_CAMERA.render(terrain, p, 0.2 * k) for k, p in enumerate(poses)]

    def track() -> None:
        vo = VisualOdometry(VO_CAMERA.intrinsics)
        vo.reset(pose_matrix(poses[0].rotation, poses[0].position))
        for f in frames:
            vo.step(f.rgb, f.depth)

    vo = median_seconds(track, repeats=repeats, warmup=2)
    cases = [("reference: fly_waypoints, one 1 m move, no camera or VO", reference),
             (f"camera render of that move's {len(frames)} frames (5 fps, 240x180)", render),
             (f"VO over those {len(frames)} frames", vo)]
    for label, config in (("DroneNavEnv.step, 5 fps, image 64x48 (the default)", {}),
                          ("DroneNavEnv.step, 10 fps, image 64x48", {"vo_rate": 10.0}),
                          ("DroneNavEnv.step, 5 fps, image 240x180 (the thesis's)", {"image_size": (240, 180)})):
        _, step = _env_step(terrain, **config)
        cases.append((label, median_seconds(step, repeats=repeats, warmup=2)))
    for n, threads in ((vec_envs, 1), (vec_envs, 2)):
        cases.append((f"DroneNavVecEnv, {n} envs, {threads} thread(s): per env-step",
                      _vec_step_seconds(terrain, n, threads, repeats=max(2, repeats // 5))))
    out = against(reference, cases)
    for row in out:
        if row["case"].startswith("DroneNav"):
            row["steps_per_s"] = 1e3 / row["median_ms"]
    return out


def _vec_step_seconds(terrain, n: int, threads: int, repeats: int) -> float:
    """Median seconds per env-step of the batched training env, every env on its own
    start over the uniform grass, moving east and west in turn (no episode ends)."""
    vec = DroneNavVecEnv(n, threads=threads, max_steps=10_000)
    x0, _, y0, _ = terrain.extent
    vec.set_options([{"terrain": terrain, "start": (x0 + 4.0 + 1.1 * (i % 28), y0 + 4.0 + 1.1 * (i // 28)),
                      "goal": (x0 + 2.0, y0 + 2.0)} for i in range(n)])
    vec.reset()
    actions = itertools.cycle((np.zeros(n, dtype=int), np.full(n, 4)))
    seconds = median_seconds(lambda: vec.step(next(actions)), repeats=repeats, warmup=1)
    vec.close()
    return seconds / n


def main(repeats: int = 20) -> list[dict[str, Any]]:
    result = rows(repeats)
    report("drone_nav", result)
    return result


if __name__ == "__main__":
    main()
