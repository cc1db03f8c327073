"""Env-steps per second of the Chapter 6 tracking task (Sections 6.2.2, 6.3.1), batched and single.

``python -m locsafe_core.benchmarks.tracking``

One env step is one 50 Hz policy step of :mod:`locsafe_core.envs.tracking`:
the action mapped to thrust and body rates, the rate loop and the dynamics
held over 10 steps of 2 ms, one Eq 6.8 step of the target, the reward terms of
Eq 6.9-6.15 and the observation. The reference is 64
:class:`~locsafe_core.envs.tracking.TrackingEnv` (teacher observation) stepped
one after another in a Python loop, timed in the same run;
:class:`~locsafe_core.envs.tracking.TrackingVecEnv` with N = 64 is timed beside
it, counting N env steps per call, with the teacher observation and with the
student's (a 64 x 48 depth image per env). A row with ``control_dt = 0.01`` s
(2 substeps) shows how much of a step the 2 ms dynamics take, and one with
N = 256 how the per-step cost falls with the batch. Actions are
small random commands round hover; finished episodes are reset inside the
timing, as in training.

Two more rows time the flight alone (N = 64, the same actions through
:func:`~locsafe_core.envs.tracking.rate_command`): the env's
:meth:`~locsafe_core.control.body_rate.BodyRateController.fly`, which keeps
the state in component form over the 10 substeps, against the plain loop of
10 ``Quadrotor.step(state, controller(state, thrust, rates))``, which converts
and checks it at every substep; ``ratio_vs_unfused_flight`` compares the two
(the same numbers, bit for bit).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..control.body_rate import BodyRateController
from ..envs.tracking import TrackingConfig, TrackingEnv, TrackingVecEnv, rate_command
from ..sim.quadrotor import FLIGHTMARE_QUADROTOR, Quadrotor
from . import against, median_seconds, report

N = 64


def _singles(steps: int, actions: np.ndarray) -> Callable[[], None]:
    envs = [TrackingEnv() for _ in range(N)]
    for i, env in enumerate(envs):
        env.reset(seed=i)

    def block() -> None:
        for t in range(steps):
            for i, env in enumerate(envs):
                _, _, terminated, truncated, _ = env.step(actions[t % len(actions), i])
                if terminated or truncated:
                    env.reset()

    return block


def _batched(steps: int, actions: np.ndarray, n: int = N, **config: Any) -> Callable[[], None]:
    venv = TrackingVecEnv(n, **config)
    venv.seed(0)
    venv.reset()
    actions = np.tile(actions, (1, n // N + 1, 1))[:, :n]

    def block() -> None:
        for t in range(steps):
            venv.step(actions[t % len(actions)])

    return block


def _flight(steps: int, actions: np.ndarray, fused: bool) -> Callable[[], None]:
    config = TrackingConfig()
    sim = Quadrotor(FLIGHTMARE_QUADROTOR, dt=config.control_dt)
    controller = BodyRateController(FLIGHTMARE_QUADROTOR, dt=config.control_dt)
    venv = TrackingVecEnv(N)
    venv.seed(0)
    venv.reset()
    start, commands = venv.state.copy(), [rate_command(a, config) for a in actions]

    def block() -> None:
        state = start
        controller.reset(N)
        for t in range(steps):
            thrust, rates = commands[t % len(commands)]
            if fused:
                state = controller.fly(sim, state, thrust, rates, config.substeps)
            else:
                for _ in range(config.substeps):
                    state = sim.step(state, controller(state, thrust, rates))

    return block


def rows(repeats: int = 5, steps: int = 50) -> list[dict[str, Any]]:
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, (32, N, 4)).astype(np.float32)
    reference = median_seconds(_singles(max(2, steps // 10), actions), repeats=max(1, repeats // 2),
                               warmup=1) / (max(2, steps // 10) * N)
    cases = [(f"reference: {N} TrackingEnv.step in a loop, teacher (per env step)", reference)]
    for label, config in ((f"TrackingVecEnv.step, N = {N}, teacher", {}),
                          (f"TrackingVecEnv.step, N = {N}, student (64 x 48 depth)", {"observation": "student"}),
                          (f"TrackingVecEnv.step, N = {N}, teacher, control_dt = 0.01 s", {"control_dt": 0.01}),
                          ("TrackingVecEnv.step, N = 256, teacher", {"n": 256})):
        n = config.get("n", N)
        seconds = median_seconds(_batched(steps, actions, **config), repeats=repeats, warmup=1) / (steps * n)
        cases.append((f"{label} (per env step)", seconds))
    out = against(reference, cases)
    for row, (_, seconds) in zip(out, cases):
        row["env_steps_per_s"] = 1.0 / seconds
    unfused, fused = (median_seconds(_flight(steps, actions, f), repeats=repeats, warmup=1) / (steps * N)
                      for f in (False, True))
    return out + against(unfused, [(f"flight alone, N = {N}: 10 x Quadrotor.step(controller(...)) (per env step)",
                                    unfused),
                                   (f"flight alone, N = {N}: BodyRateController.fly (per env step)", fused)],
                         column="ratio_vs_unfused_flight")


def main(repeats: int = 5) -> list[dict[str, Any]]:
    result = rows(repeats)
    report("tracking", result)
    return result


if __name__ == "__main__":
    main()
