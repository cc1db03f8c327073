"""Named experiment budgets: ``smoke`` < ``ci`` < ``paper``.

- ``smoke``: seconds; used by unit tests.
- ``ci``: every notebook together well inside the CI limit.
- ``paper``: the thesis's scale; trained once and committed under ``results/``.

What a budget *means* (steps, episodes, evaluation tasks, seeds) is defined
per experiment, in one place: the experiment's ``configs`` table (see
:class:`locsafe_core.repro.experiment.Experiment`). This module only names
the budgets and reads the one the reader chose from ``LOCSAFE_BUDGET``.
"""

from __future__ import annotations

import enum
import os
from typing import Iterator, Mapping, TypeVar

ENV_VAR = "LOCSAFE_BUDGET"
DEFAULT = "ci"


class UnknownBudgetError(ValueError):
    """A budget name that is not ``smoke``, ``ci`` or ``paper``."""


class Budget(str, enum.Enum):
    SMOKE = "smoke"
    CI = "ci"
    PAPER = "paper"

    @property
    def rank(self) -> int:
        return list(Budget).index(self)

    def __lt__(self, other: object) -> bool:  # smoke < ci < paper
        if not isinstance(other, Budget):
            return NotImplemented
        return self.rank < other.rank

    def __str__(self) -> str:
        return self.value


VALID = tuple(b.value for b in Budget)


def parse_budget(value: "str | Budget") -> Budget:
    """``"ci"`` -> ``Budget.CI``; anything else is a clear error."""
    if isinstance(value, Budget):
        return value
    text = str(value).strip().lower()
    try:
        return Budget(text)
    except ValueError:
        raise UnknownBudgetError(
            f"unknown budget {value!r}; valid budgets are {', '.join(VALID)}"
        ) from None


def current_budget() -> Budget:
    """The budget selected by ``LOCSAFE_BUDGET`` (default ``ci``)."""
    raw = os.environ.get(ENV_VAR, DEFAULT)
    try:
        return parse_budget(raw)
    except UnknownBudgetError as err:
        raise UnknownBudgetError(f"{ENV_VAR}: {err}") from None


T = TypeVar("T")


class BudgetTable(Mapping[Budget, T]):
    """One value per budget, all three required: what a budget means for one
    experiment (a config dataclass, an episode count, ...).

    >>> episodes = BudgetTable(smoke=2, ci=20, paper=500)
    >>> episodes.pick("ci")
    20
    """

    def __init__(self, *, smoke: T, ci: T, paper: T):
        self._values = {Budget.SMOKE: smoke, Budget.CI: ci, Budget.PAPER: paper}

    def __getitem__(self, budget: "Budget | str") -> T:
        return self._values[parse_budget(budget)]

    def __iter__(self) -> Iterator[Budget]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def pick(self, budget: "Budget | str | None" = None) -> T:
        """The value for ``budget`` (default: the one ``LOCSAFE_BUDGET`` selects)."""
        return self[budget if budget is not None else current_budget()]

    def __repr__(self) -> str:
        inner = ", ".join(f"{b.value}={v!r}" for b, v in self._values.items())
        return f"BudgetTable({inner})"
