"""An exponential moving average of a network's weights (Polyak averaging).

A DQN's greedy policy is read off a Q network that keeps moving: every
gradient step shifts the argmax in some states, and the test curves of
Fig 4.12 rise and fall between evaluation points although the data behind
them changes little. Polyak and Juditsky (1992) showed that averaging the
iterates of a stochastic-gradient method estimates better than the last
iterate; here the average is taken over the online network's weights at
episode ends,

    theta_bar <- (1 - w_n) theta_bar + w_n theta,   w_n = max(rate, 1 / n),

where ``n`` counts the updates so far. Up to ``n = 1 / rate`` this is the plain
mean of all the weights seen, after that an exponential average over about
``1 / rate`` episodes, so the first weights never linger with a weight the
rate alone would give them. The average is only ever *evaluated*: training,
its target network and its exploration go on from the online weights.

In the ``train`` of :mod:`locsafe_core.experiments.ch4.outdoor` this is
``TrainConfig.weight_average`` (ours; the thesis evaluates the trained
network itself).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import torch


class WeightAverage:
    """The running average of a network's weights, updated by :meth:`update`."""

    def __init__(self, rate: float):
        if not (np.isfinite(rate) and 0.0 < rate <= 1.0):
            raise ValueError(f"rate must lie in (0, 1], got {rate!r}")
        self.rate = float(rate)
        self.updates = 0
        self._average: dict[str, torch.Tensor] | None = None

    def update(self, weights: Mapping[str, torch.Tensor]) -> None:
        """Fold in one set of weights (a ``state_dict``, left untouched)."""
        self.updates += 1
        w = max(self.rate, 1.0 / self.updates)
        with torch.no_grad():
            if self._average is None:
                self._average = {k: v.detach().clone() for k, v in weights.items()}
                return
            if set(weights) != set(self._average):
                raise ValueError(f"weights hold {sorted(weights)}, the average {sorted(self._average)}")
            for k, v in weights.items():
                if not torch.is_floating_point(v):
                    self._average[k].copy_(v)  # counters and the like are not averaged
                else:
                    self._average[k].mul_(1.0 - w).add_(v.detach(), alpha=w)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """A copy of the averaged weights, to load into the network's twin."""
        if self._average is None:
            raise RuntimeError("no weights averaged yet: call update() first")
        return {k: v.clone() for k, v in self._average.items()}

    def state(self) -> dict:
        """Everything a checkpoint needs to resume the average exactly."""
        return {"rate": self.rate, "updates": self.updates,
                "average": None if self._average is None else self.state_dict()}

    @classmethod
    def from_state(cls, state: dict) -> "WeightAverage":
        out = cls(state["rate"])
        out.updates = int(state["updates"])
        out._average = state["average"]
        return out
