"""Speed of independent trainings side by side (:mod:`locsafe_core.repro.parallel`).

``python -m locsafe_core.benchmarks.parallel [--budget ci|smoke] [--jobs 4] [--workers 2]``

Trains four one-seed runs of the Chapter 3 from-scratch DQN (Eq 3.24,
``ch3-dqn-scratch``, seeds 0-3) at the ``ci`` budget one after another in
this process (the reference, after one untimed warm-up run), then the same
four with :func:`~locsafe_core.repro.experiment.train_or_load_many` in two
spawned workers, into a fresh cache each, and checks that both give the
same weights bit for bit. The parallel time includes starting the workers
(a fresh interpreter that imports torch and the experiment), which is what a
notebook pays. ``load_after`` is the 1-minute load average after each case:
on a shared machine, above the job's own process count it means other work
took the cores, and the ratio understates the gain.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import torch

from . import report


def _equal(a: object, b: object) -> bool:
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    return a == b


def main(budget: str = "ci", jobs: int = 4, workers: int = 2) -> list[dict]:
    from ..experiments.ch3.dqn import DQN_SCRATCH
    from ..repro.experiment import train_or_load, train_or_load_many

    requests = [(DQN_SCRATCH, {"seeds": (seed,)}) for seed in range(jobs)]
    saved = {k: os.environ.get(k) for k in ("LOCSAFE_CACHE_DIR", "LOCSAFE_PROGRESS")}
    os.environ["LOCSAFE_PROGRESS"] = "0"
    try:
        with tempfile.TemporaryDirectory(prefix="locsafe-bench-parallel-") as root:
            os.environ["LOCSAFE_CACHE_DIR"] = str(Path(root) / "warmup")
            train_or_load(DQN_SCRATCH, "smoke", seeds=(jobs,))  # imports, first-call costs
            os.environ["LOCSAFE_CACHE_DIR"] = str(Path(root) / "sequential")
            loads = []
            start = time.perf_counter()
            sequential = [train_or_load(exp, budget, **overrides) for exp, overrides in requests]
            sequential_s = time.perf_counter() - start
            loads.append(os.getloadavg()[0])
            os.environ["LOCSAFE_CACHE_DIR"] = str(Path(root) / "parallel")
            start = time.perf_counter()
            parallel = train_or_load_many(requests, budget, workers=workers)
            parallel_s = time.perf_counter() - start
            loads.append(os.getloadavg()[0])
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    same = all(_equal(p.state, s.state) for p, s in zip(parallel, sequential))
    if not same:
        raise AssertionError("train_or_load_many trained other weights than the sequential train_or_load calls")
    label = f"{jobs} x {DQN_SCRATCH.name} at {budget}, one seed each"
    rows = [
        {"case": f"{label}, one after another (reference)", "wall_s": sequential_s,
         "ratio_vs_sequential": 1.0, "same_weights": True, "load_after": loads[0]},
        {"case": f"{label}, train_or_load_many, {workers} workers", "wall_s": parallel_s,
         "ratio_vs_sequential": sequential_s / parallel_s, "same_weights": same, "load_after": loads[1]},
    ]
    report("parallel", rows)
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", default="ci", choices=("smoke", "ci"))
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    main(args.budget, args.jobs, args.workers)
