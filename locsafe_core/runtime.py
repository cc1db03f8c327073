"""Process-wide runtime settings: torch threads and seeding, set in one place.

On the 2-core machines this project targets, one torch thread was faster than
two for every stable-baselines3 run measured (the networks are small, so
thread synchronisation costs more than it saves). ``LOCSAFE_TORCH_THREADS``
overrides the default.

Denormal floats are flushed to zero. Adam's second-moment estimates of
rarely-active weights sink into the denormal range, where x86 arithmetic is
several times slower: flushing cut the fused Adam step of the Chapter 4a DQN
from about 1.6 to 0.35 ms (``python -m locsafe_core.benchmarks.dqn_update``). Such
values are below 1e-38, so no result the book reports depends on them.
"""

from __future__ import annotations

import os
import random

import numpy as np

DEFAULT_TORCH_THREADS = 1


def configure_torch(threads: int | None = None) -> int:
    """Set torch's intra-op thread count (and flush denormals, see the module
    docstring); returns the thread count set.

    Called by every module of the library that imports torch, so a notebook
    never has to remember it.
    """
    import torch

    if threads is None:
        threads = int(os.environ.get("LOCSAFE_TORCH_THREADS", DEFAULT_TORCH_THREADS))
    if threads < 1:
        raise ValueError(f"torch thread count must be >= 1, got {threads}")
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    return threads


def seed_everything(seed: int) -> np.random.Generator:
    """Seed Python, numpy and (if imported) torch; return a numpy Generator.

    Library code takes explicit ``np.random.Generator`` objects; this is for
    the global state third-party code (SB3, gymnasium spaces) may touch.
    """
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    random.seed(seed)
    np.random.seed(seed % 2**32)
    try:
        import sys

        if "torch" in sys.modules:
            import torch

            torch.manual_seed(seed)
    except ImportError:  # pragma: no cover - torch is a hard dependency
        pass
    return np.random.default_rng(seed)


def silence_sb3_logger(model) -> None:
    """Give an SB3 model a logger with no outputs. Left to itself, SB3's
    ``learn`` calls ``configure()`` without a folder, which makes an empty
    ``SB3-<date>`` directory in the system's temp folder on every run (the
    test suite alone left hundreds); what it would log we record ourselves."""
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))
