"""Reproduction machinery; knows no chapter.

- :mod:`.registry`: the thesis's figures and tables (project copy).
- :mod:`.budgets`: ``smoke`` / ``ci`` / ``paper`` and ``LOCSAFE_BUDGET``.
- :mod:`.experiment`: named experiments, :func:`train_or_load` and
  :func:`~.experiment.train_or_load_many` (several trainings side by side).
- :mod:`.parallel`: independent jobs in spawned worker processes.
- :mod:`.memo`: cached results of deterministic computations, keyed on their
  inputs and on the source of the code that computed them.
- :mod:`.artifacts`: verified, atomically written training artifacts.
- :mod:`.provenance`: commit, config hash, seed, versions, machine, wall time.
- :mod:`.figures`: :func:`save_figure` / :func:`save_table` and their records.
- :mod:`.notebooks`: finding and executing the chapter notebooks.
- :mod:`.scoreboard`: thesis numbers beside reproduced ones.
"""

from .budgets import Budget, UnknownBudgetError, current_budget, parse_budget
from .figures import save_figure, save_table
from .registry import UnknownIdError, registry

__all__ = [
    "Budget",
    "UnknownBudgetError",
    "UnknownIdError",
    "current_budget",
    "parse_budget",
    "registry",
    "save_figure",
    "save_table",
    "Experiment",
    "TrainedResult",
    "train_or_load",
    "train_or_load_many",
]


def __getattr__(name: str):
    # The training half imports torch; keep `import locsafe_core.repro` light.
    if name in {"Experiment", "TrainedResult", "train_or_load", "train_or_load_many"}:
        from . import experiment

        return getattr(experiment, name)
    raise AttributeError(name)
