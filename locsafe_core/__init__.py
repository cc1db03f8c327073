"""locsafe_core: the library behind the locsafe book.

The library computes, the notebooks explain, the repro layer remembers:

- ``locsafe_core.rl``: reinforcement-learning algorithms (Chapter 3 onwards).
- ``locsafe_core.repro``: registry of thesis figures/tables, budgets,
  cached training artifacts with provenance, ``save_figure`` and the CLI.
- ``locsafe_core.experiments``: per chapter, the named experiments and the
  producers of each registry figure and table.
"""

__version__ = "0.1.0"
