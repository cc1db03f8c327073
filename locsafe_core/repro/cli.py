"""``python -m locsafe_core.repro``: list, run, scoreboard, train.

    list                      registry ids with their status
    run fig4.12 [--budget B]  regenerate one figure/table by executing the
                              notebook(s) that save it
    scoreboard [--json]       thesis numbers beside ours
    train NAME [--budget B]   train (or load) one named experiment
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import sys

from . import scoreboard
from .budgets import UnknownBudgetError, current_budget, parse_budget
from .figures import figures_dir
from .notebooks import NotebookError, execute_notebook, find_producers
from .registry import UnknownIdError, registry


def _budget(value: str):
    try:
        return parse_budget(value)
    except UnknownBudgetError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _cmd_list(args: argparse.Namespace) -> int:
    rows = scoreboard.build()
    print(f"{'id':<12} {'kind':<11} {'produced':<9} {'budget':<7} notebook")
    for r in rows:
        print(f"{r.id:<12} {r.kind:<11} {'yes' if r.produced else 'no':<9} "
              f"{r.budget or '-':<7} {r.notebook or '-'}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    try:
        entry = registry().get(args.id)
    except UnknownIdError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    notebooks = find_producers().get(entry.id)
    if not notebooks:
        print(f"error: no notebook produces {entry.id} yet ({entry.title})", file=sys.stderr)
        return 1
    for nb in notebooks:
        print(f"executing {nb} at budget {args.budget.value} ...", flush=True)
        try:
            run, _ = execute_notebook(nb, args.budget, timeout=args.timeout)
        except NotebookError as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
        print(f"  done in {run.seconds:.1f} s; saved {', '.join(run.saved_ids)}")
    print(f"outputs in {figures_dir()}")
    return 0


def _cmd_scoreboard(args: argparse.Namespace) -> int:
    rows = scoreboard.build()
    print(scoreboard.to_json(rows) if args.json else scoreboard.to_text(rows))
    return 0


def _load_experiments() -> None:
    try:
        package = importlib.import_module("locsafe_core.experiments")
    except ModuleNotFoundError:
        return
    for mod in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        importlib.import_module(mod.name)


def _cmd_train(args: argparse.Namespace) -> int:
    from .experiment import EXPERIMENTS, train_or_load

    _load_experiments()
    if args.name not in EXPERIMENTS:
        known = ", ".join(sorted(EXPERIMENTS)) or "(none defined yet)"
        print(f"error: unknown experiment {args.name!r}; known: {known}", file=sys.stderr)
        return 2
    overrides = {}
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep:
            print(f"error: --set expects KEY=VALUE, got {item!r}", file=sys.stderr)
            return 2
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key] = value
    result = train_or_load(EXPERIMENTS[args.name], args.budget, train_paper=True,
                           retrain=args.retrain, **overrides)
    state = "loaded" if result.loaded else "trained"
    print(f"{state} {result.experiment} at {result.budget.value}: {result.path}")
    for key, value in result.metrics.items():
        if not isinstance(value, (list, dict)):
            print(f"  {key}: {value}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m locsafe_core.repro", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="registry ids with their status").set_defaults(func=_cmd_list)

    run = sub.add_parser("run", help="regenerate one figure or table")
    run.add_argument("id")
    run.add_argument("--budget", type=_budget, default=None)
    run.add_argument("--timeout", type=int, default=1800, help="seconds per notebook cell")
    run.set_defaults(func=_cmd_run)

    board = sub.add_parser("scoreboard", help="thesis numbers beside ours")
    board.add_argument("--json", action="store_true")
    board.set_defaults(func=_cmd_scoreboard)

    train = sub.add_parser("train", help="train or load a named experiment")
    train.add_argument("name")
    train.add_argument("--budget", type=_budget, default=None)
    train.add_argument("--retrain", action="store_true")
    train.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a config field, e.g. --set seed=1 (JSON values)")
    train.set_defaults(func=_cmd_train)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "budget", "unset") is None:
        try:
            args.budget = current_budget()
        except UnknownBudgetError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    return args.func(args)
