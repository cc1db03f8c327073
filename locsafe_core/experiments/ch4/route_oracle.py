"""A privileged reference driver for the outdoor task: it knows the map.

:class:`RouteFollower` plans the shortest localisation-safe, collision-free
route on the *true* map (:func:`~locsafe_core.sim.outdoor_world.safe_route`,
with a margin inside the sensing range) and follows it with a pure-pursuit
law on the pose the robot *believes* (FastSLAM's estimate), choosing the
nearest of the five turn rates. No agent could do this (agents never see the
map), so it is not a competitor but a yardstick: what the task allows once
the route is known, given the odometry and sensor noise. It is how the book
checks that every task is feasible and how it measures the success rule
(``OutdoorNavConfig.success_radius``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ...sim.outdoor_world import safe_route


class PrivilegedPolicy:
    """A policy that reads the environments themselves rather than the
    observations; :func:`~locsafe_core.experiments.ch4.outdoor.evaluate` hands
    it the live environments."""

    def act(self, envs: Sequence) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


class RouteFollower(PrivilegedPolicy):
    """Pure pursuit along the safe route of each environment's world.

    ``range_margin``: the route keeps ``min_landmarks`` landmarks within
    ``sensing_range - range_margin`` and ``clearance`` landmark radii from
    every landmark centre (slack for the estimation error);
    ``lookahead``: the pursuit point is the first route point at least this
    far from the believed position; ``gain``: turn rate per radian of heading
    error before snapping to the nearest allowed rate.
    """

    def __init__(self, range_margin: float = 0.7, clearance: float = 1.3, lookahead: float = 1.0,
                 gain: float = 4.0):
        self.range_margin = range_margin
        self.clearance = clearance
        self.lookahead = lookahead
        self.gain = gain
        self._routes: dict[int, tuple[object, np.ndarray, int]] = {}

    def _route(self, env) -> tuple[np.ndarray, int]:
        key = id(env)
        if key not in self._routes or self._routes[key][0] is not env.world:
            c = env.config
            route = safe_route(env.world, c.sensing_range - self.range_margin, c.min_landmarks,
                               clearance=self.clearance)
            if route is None:  # the margins closed every route: fall back to none
                route = safe_route(env.world, c.sensing_range, c.min_landmarks)
            if route is None:
                raise ValueError(f"world {env.world.layout!r} has no safe route to follow")
            self._routes[key] = (env.world, route, 0)
        _, route, k = self._routes[key]
        return route, k

    def act(self, envs: Sequence) -> np.ndarray:
        actions = np.empty(len(envs), dtype=int)
        for n, env in enumerate(envs):
            route, k = self._route(env)
            pose = env.estimated_pose
            ahead = np.linalg.norm(route[k:k + 20] - pose[:2], axis=1)
            k += int(np.argmin(ahead))  # progress along the route only moves forward
            far = np.flatnonzero(np.linalg.norm(route[k:] - pose[:2], axis=1) >= self.lookahead)
            target = route[k + far[0]] if len(far) else route[-1]
            self._routes[id(env)] = (env.world, route, k)
            error = np.arctan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]
            error = (error + np.pi) % (2 * np.pi) - np.pi
            rates = np.asarray(env.config.angular_velocities)
            actions[n] = int(np.argmin(np.abs(rates - np.clip(self.gain * error, rates.min(), rates.max()))))
        return actions
