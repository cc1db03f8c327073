"""Env-steps per second of the GT-state-based drone task (thesis Section 5.4.1), single and batched.

``python -m locsafe_core.benchmarks.drone_state``

One env step is one 50 Hz policy step: the action mapped to rotor speeds and
held over 10 steps of the 2 ms dynamics, the reward, the crash rules and the
observation. The reference is :class:`~locsafe_core.envs.drone_state.DroneStateEnv`
(one vehicle, ``state_source="true"``) timed in the same run;
:class:`~locsafe_core.envs.drone_state.DroneStateVecEnv` at N = 16 and 64 is
timed beside it, each timing a block of ``steps`` calls and counting N env
steps per call. The VO-fed variant (a camera frame and a VO step every 5th
policy step) is timed too. Actions are small random thrust changes round
hover; finished episodes are reset inside the timing, as in training.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..envs.drone_state import DroneStateEnv, DroneStateVecEnv
from ..sim.terrain import Terrain, uniform_terrain
from . import against, median_seconds, report


def _single(steps: int, actions: np.ndarray, **config: Any) -> Callable[[], None]:
    env = DroneStateEnv(**config)
    options = {"terrain": uniform_terrain(Terrain.GRASS, (40.0, 40.0), seed=1)} if config else None
    env.reset(seed=0, options=options)

    def block() -> None:
        for t in range(steps):
            _, _, terminated, truncated, _ = env.step(actions[t % len(actions), 0])
            if terminated or truncated:
                env.reset(options=options)

    return block


def _batched(steps: int, actions: np.ndarray, n: int) -> Callable[[], None]:
    venv = DroneStateVecEnv(n)
    venv.seed(0)
    venv.reset()

    def block() -> None:
        for t in range(steps):
            venv.step(actions[t % len(actions), :n])

    return block


def rows(repeats: int = 7, steps: int = 200) -> list[dict[str, Any]]:
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (64, 64, 4))
    reference = median_seconds(_single(steps, actions), repeats=repeats, warmup=1) / steps
    cases = [("reference: DroneStateEnv.step, one vehicle", reference, 1)]
    for n in (16, 64):
        seconds = median_seconds(_batched(steps, actions, n), repeats=repeats, warmup=1) / (steps * n)
        cases.append((f"DroneStateVecEnv.step, N = {n} (per env step)", seconds, n))
    vo = median_seconds(_single(steps, actions, state_source="vo"), repeats=max(1, repeats // 3), warmup=1) / steps
    cases.append(("DroneStateEnv.step, state_source 'vo' (VO at 10 fps, grass)", vo, 1))
    out = against(reference, [(label, s) for label, s, _ in cases])
    for row, (_, seconds, n) in zip(out, cases):
        row["median_ms"] = seconds * 1e3
        row["env_steps_per_s"] = 1.0 / seconds
        row["n_envs"] = n
    return out


def main(repeats: int = 7) -> list[dict[str, Any]]:
    result = rows(repeats)
    report("drone_state", result)
    return result


if __name__ == "__main__":
    main()
