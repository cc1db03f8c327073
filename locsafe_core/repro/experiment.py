"""Named experiments and ``train_or_load``.

An :class:`Experiment` bundles a name, one config per budget (the single place
that says what ``smoke``, ``ci`` and ``paper`` mean for it) and a ``train``
function. :func:`train_or_load` returns a trained result, training only when
no valid stored one exists:

- ``smoke``/``ci`` results are cached under ``results/cache/`` (git-ignored).
- ``paper`` results live under ``results/paper/`` and are committed. When the
  book asks for ``paper`` and none is committed yet, the ``ci`` result is used
  instead and :attr:`TrainedResult.budget` says so, so every figure made from
  it can be stamped with the budget it really ran at. Training at ``paper``
  happens only when asked for (``train_paper=True``, ``LOCSAFE_TRAIN_PAPER=1``
  or ``python -m locsafe_core.repro train NAME --budget paper``).

:func:`train_or_load_many` does the same for several requests, training the
ones that must train side by side in worker processes
(:mod:`locsafe_core.repro.parallel`).

The ``train`` function receives a :class:`TrainContext` with a progress bar
factory and a checkpoint store, so a long run resumes where it stopped.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import torch

from .. import paths
from . import atomic, provenance
from .artifacts import Artifact, ArtifactError, StaleArtifactError
from .budgets import Budget, BudgetTable, current_budget, parse_budget

#: Every Experiment constructed, by name (the CLI's ``train`` finds them here).
EXPERIMENTS: dict[str, "Experiment"] = {}


class ConfigFieldError(ValueError):
    """An override naming a field the experiment's config does not have."""


class TrainContext:
    """What a ``train`` function gets besides its config.

    ``progress(total, desc)`` returns a tqdm bar (silent when
    ``LOCSAFE_PROGRESS=0``). ``load_checkpoint()`` returns the last state given
    to ``save_checkpoint(state)`` by an interrupted run of the same config, or
    ``None``; checkpoints are written atomically. A ``paper`` run's checkpoints
    go where they are committed (:func:`locsafe_core.paths.paper_checkpoint_dir`),
    so it can resume in a later session.
    """

    def __init__(self, experiment: "Experiment", budget: Budget, config_hash: str):
        self.experiment = experiment
        self.budget = budget
        self.config_hash = config_hash
        root = paths.paper_checkpoint_dir() if budget is Budget.PAPER else paths.cache_dir() / "checkpoints"
        self.checkpoint_path = root / f"{experiment.name}-{config_hash[:12]}.pt"

    def progress(self, total: int | None = None, desc: str | None = None, **kwargs: Any):
        from tqdm.auto import tqdm

        disable = os.environ.get("LOCSAFE_PROGRESS", "1") == "0"
        return tqdm(total=total, desc=desc or self.experiment.name, disable=disable, **kwargs)

    @property
    def checkpoint_dir(self) -> Path:
        """A directory for checkpoints made of several files (e.g. an SB3 model
        zip and its replay buffer); removed with the checkpoint on success.
        Write into it atomically (``repro.atomic``)."""
        return self.checkpoint_path.with_suffix("")

    def save_checkpoint(self, state: dict[str, Any]) -> Path:
        buffer = io.BytesIO()
        torch.save(state, buffer)
        return atomic.write_bytes(self.checkpoint_path, buffer.getvalue())

    def load_checkpoint(self) -> dict[str, Any] | None:
        if not self.checkpoint_path.is_file():
            return None
        try:
            return torch.load(self.checkpoint_path, map_location="cpu", weights_only=False)
        except Exception as err:
            warnings.warn(f"ignoring unreadable checkpoint {self.checkpoint_path}: {err}")
            return None

    def clear_checkpoint(self) -> None:
        import shutil

        self.checkpoint_path.unlink(missing_ok=True)
        shutil.rmtree(self.checkpoint_dir, ignore_errors=True)


TrainFn = Callable[[Any, TrainContext], Artifact]


@dataclass(frozen=True)
class Experiment:
    """A named, budgeted training run.

    ``configs`` maps every budget to a config (a frozen dataclass); ``version``
    is bumped when the training code changes in a way that invalidates stored
    results. The config's ``seed`` field, if any, is recorded in provenance.
    """

    name: str
    configs: Mapping[Budget, Any]
    train: TrainFn
    version: int = 1
    description: str = ""

    def __post_init__(self) -> None:
        configs = {parse_budget(k): v for k, v in self.configs.items()}
        missing = [b.value for b in Budget if b not in configs]
        if missing:
            raise ValueError(f"experiment {self.name!r}: no config for budget(s) {missing}")
        object.__setattr__(self, "configs", configs)
        EXPERIMENTS[self.name] = self

    def config(self, budget: "Budget | str | None" = None, **overrides: Any) -> Any:
        """The config for ``budget`` (default: ``LOCSAFE_BUDGET``) with overrides."""
        base = self.configs[parse_budget(budget) if budget is not None else current_budget()]
        if not overrides:
            return base
        names = {f.name for f in dataclasses.fields(base)}
        bad = sorted(set(overrides) - names)
        if bad:
            raise ConfigFieldError(
                f"experiment {self.name!r}: unknown config field(s) {bad}; "
                f"fields are {sorted(names)}"
            )
        return dataclasses.replace(base, **overrides)

    def config_hash(self, config: Any) -> str:
        return provenance.config_hash(self.name, config, self.version)

    def is_stored(self, budget: "Budget | str", **overrides: Any) -> bool:
        """Whether a (valid-looking) artifact exists for this budget and overrides."""
        budget = parse_budget(budget)
        config = self.config(budget, **overrides)
        path = self.artifact_dir(budget, self.config_hash(config))
        return (path / "manifest.json").is_file()

    def artifact_dir(self, budget: Budget, config_hash: str) -> Path:
        root = paths.paper_dir() if budget is Budget.PAPER else paths.cache_dir() / budget.value
        return root / self.name / config_hash[:12]


@dataclass
class TrainedResult:
    """A trained (or loaded) result and where it came from."""

    experiment: str
    budget: Budget  # the budget it really ran at
    requested_budget: Budget
    config: Any
    state: dict[str, Any]
    metrics: dict[str, Any]
    provenance: dict[str, Any]
    path: Path
    loaded: bool = field(default=False)

    @property
    def downgraded(self) -> bool:
        return self.budget is not self.requested_budget


def _train_paper_requested() -> bool:
    return os.environ.get("LOCSAFE_TRAIN_PAPER", "0") == "1"


def _stored_seed(path: Path) -> int | None:
    """The seed an artifact folder's provenance records (``None`` if unreadable)."""
    try:
        return json.loads((path / "provenance.json").read_text()).get("seed")
    except (OSError, ValueError, AttributeError):
        return None


def train_or_load(
    experiment: Experiment,
    budget: "Budget | str | None" = None,
    *,
    train_paper: bool | None = None,
    retrain: bool = False,
    **overrides: Any,
) -> TrainedResult:
    """Load the stored result of ``experiment`` at ``budget``, or train it.

    A corrupt or mismatched artifact is reported (a warning naming the path
    and the reason) and retrained; it is never partly used. ``overrides``
    change config fields (e.g. ``seed=3``) and are part of the cache key.
    """
    requested = parse_budget(budget) if budget is not None else current_budget()
    config = experiment.config(requested, **overrides)
    digest = experiment.config_hash(config)
    dest = experiment.artifact_dir(requested, digest)

    if not retrain:
        if dest.exists():
            try:
                art = Artifact.load(dest, expected_hash=digest)
                return TrainedResult(experiment.name, requested, requested, config,
                                     art.state, art.metrics, art.provenance, dest, loaded=True)
            except ArtifactError as err:
                warnings.warn(f"{experiment.name}: unusable artifact, retraining: {err}", stacklevel=2)
        elif requested is Budget.PAPER:
            others = [p.name for p in dest.parent.glob("*") if p.is_dir()] if dest.parent.exists() else []
            if hasattr(config, "seed"):  # another seed's artifact is not a stale one of this seed
                others = [name for name in others if _stored_seed(dest.parent / name) in (None, config.seed)]
            if others:
                warnings.warn(
                    f"{experiment.name}: committed paper artifact(s) {others} were trained for "
                    f"another config (wanted {digest[:12]}); the config changed since",
                    stacklevel=2,
                )

    if requested is Budget.PAPER and not (train_paper if train_paper is not None else _train_paper_requested()):
        warnings.warn(
            f"{experiment.name}: no committed paper artifact; using the ci budget instead "
            f"(train it with `python -m locsafe_core.repro train {experiment.name} --budget paper`)",
            stacklevel=2,
        )
        result = train_or_load(experiment, Budget.CI, retrain=retrain, **overrides)
        result.requested_budget = requested
        return result

    ctx = TrainContext(experiment, requested, digest)
    code = provenance.git_commit()  # the code that runs, not what is checked out when it ends
    start = time.perf_counter()
    art = experiment.train(config, ctx)
    if not isinstance(art, Artifact):
        raise TypeError(f"{experiment.name}: train() must return an Artifact, got {type(art).__name__}")
    art.provenance = provenance.collect(
        experiment=experiment.name,
        config=config,
        config_hash=digest,
        budget=requested.value,
        wall_time_s=time.perf_counter() - start,
        seed=getattr(config, "seed", None),
        git=code,
    ) | {"resumed_from_checkpoint": bool(art.provenance.get("resumed_from_checkpoint", False))}
    art.save(dest, digest)
    ctx.clear_checkpoint()
    return TrainedResult(experiment.name, requested, requested, config,
                         art.state, art.metrics, art.provenance, dest, loaded=False)


#: One request of :func:`train_or_load_many`: an experiment and its config overrides.
Request = tuple[Experiment, Mapping[str, Any]]


def train_or_load_many(
    requests: "list[Request] | tuple[Request, ...]",
    budget: "Budget | str | None" = None,
    *,
    train_paper: bool | None = None,
    retrain: bool = False,
    workers: int | None = None,
    desc: str | None = None,
) -> list[TrainedResult]:
    """``[train_or_load(exp, budget, **overrides) for exp, overrides in requests]``,
    the trainings run side by side (:func:`locsafe_core.repro.parallel.map_jobs`).

    Requests whose stored artifact exists (at ``budget``, or at ``ci`` where
    ``train_or_load`` falls back to it) are loaded here. The others are trained
    in worker processes, each by ``train_or_load`` itself, which writes its
    artifact atomically where a sequential call would; then every result is
    loaded here by ``train_or_load`` again. The numbers are those of the
    sequential calls; a result trained by this call says ``loaded=False``, as
    a sequential call's would. A worker finds its experiment by name in
    :data:`EXPERIMENTS` after importing the module that defines it, so every
    experiment must be a module-level object of an importable module.
    """
    from . import parallel

    requested = parse_budget(budget) if budget is not None else current_budget()
    items = [(experiment, dict(overrides)) for experiment, overrides in requests]
    for experiment, overrides in items:  # a bad request is reported before anything trains
        experiment.config(requested, **overrides)
        if EXPERIMENTS.get(experiment.name) is not experiment:
            raise ValueError(f"experiment {experiment.name!r} is not the one registered under its name "
                             "(another Experiment took the name); a worker process would find that one")
    paper_ok = train_paper if train_paper is not None else _train_paper_requested()
    to_train = {i for i, (experiment, overrides) in enumerate(items)
                if _trains(experiment, requested, overrides, paper_ok, retrain)}
    jobs: dict[tuple[str, str], _TrainJob] = {}  # one training per distinct config
    for i in sorted(to_train):
        experiment, overrides = items[i]
        key = (experiment.name, experiment.config_hash(experiment.config(requested, **overrides)))
        jobs.setdefault(key, _TrainJob(_defining_module(experiment), experiment.name, requested.value,
                                       overrides, paper_ok, retrain))
    parallel.map_jobs(_train_job, list(jobs.values()), workers=workers, desc=desc)
    results = []
    for i, (experiment, overrides) in enumerate(items):
        if i in to_train and retrain:  # trained already; load what the worker stored
            result = _load_retrained(experiment, requested, overrides, paper_ok)
        else:
            result = train_or_load(experiment, requested, train_paper=paper_ok, **overrides)
        if i in to_train:
            result.loaded = False
        results.append(result)
    return results


def committed_artifacts(experiments: "Sequence[Experiment]") -> list[Path]:
    """The committed ``paper`` artifacts of ``experiments`` (the directories under
    ``results/paper/<name>/`` that hold a manifest), sorted. Read from the repository itself,
    whatever :func:`~locsafe_core.paths.paper_dir` points at, so tests see what is committed."""
    root = paths.RESULTS_DIR / "paper"
    return sorted(p for e in experiments for p in (root / e.name).glob("*") if (p / "manifest.json").is_file())


def committed_config(experiments: "Sequence[Experiment]", path: Path) -> Any:
    """The ``paper`` config that the code asks for now for the committed artifact at ``path``
    (its experiment and seed read from its provenance); ``StaleArtifactError`` naming the path
    when the artifact was trained with another config (its directory name is the config hash)."""
    prov = json.loads((Path(path) / "provenance.json").read_text())
    by_name = {e.name: e for e in experiments}
    if prov.get("experiment") not in by_name:
        raise ValueError(f"{path}: experiment {prov.get('experiment')!r} is not among {sorted(by_name)}")
    experiment = by_name[prov["experiment"]]
    config = experiment.config("paper", seed=prov["seed"])
    if Path(path).name != experiment.config_hash(config)[:12]:
        raise StaleArtifactError(f"{path} is stale: the paper config changed since it was trained")
    return config


#: Training seeds per budget: one at ``smoke`` and ``ci``, three at ``paper`` (for a spread over seeds).
SEEDS = BudgetTable(smoke=(0,), ci=(0,), paper=(0, 1, 2))


def train_seeds(experiments: "Sequence[Experiment]", budget: "Budget | str | None" = None, *,
                seeds: "BudgetTable[tuple[int, ...]] | None" = None,
                desc: str | None = "training") -> dict[str, list[TrainedResult]]:
    """Every experiment of ``experiments`` trained or loaded for each seed of ``seeds``
    (:data:`SEEDS` by default) at ``budget``, keyed by experiment name.

    At ``paper``, an experiment's seeds with a committed artifact are loaded; with none, it
    falls back (through :func:`train_or_load`) to the ``ci`` budget and its ``ci`` seeds, so a
    book build without committed agents stays short, every result says which budget it really
    ran at, and one experiment's seeds never mix budgets. Every training needed runs side by
    side (:func:`train_or_load_many`), with the numbers of one training after another."""
    seeds = SEEDS if seeds is None else seeds
    requested = parse_budget(budget) if budget is not None else current_budget()
    requests: list[Request] = []
    for experiment in experiments:
        mine = seeds[requested]
        if requested is Budget.PAPER:
            mine = [s for s in mine if experiment.is_stored(requested, seed=s)] or seeds[Budget.CI]
        requests += [(experiment, {"seed": s}) for s in mine]
    results = train_or_load_many(requests, requested, desc=desc)
    out: dict[str, list[TrainedResult]] = {e.name: [] for e in experiments}
    for (experiment, _), result in zip(requests, results):
        out[experiment.name].append(result)
    return out


def _trains(experiment: Experiment, requested: Budget, overrides: dict[str, Any], train_paper: bool,
            retrain: bool) -> bool:
    """Whether ``train_or_load`` would train for this request (and not load):
    the same decisions, in the same order. An artifact that exists but is
    unusable counts as stored: ``train_or_load`` reports and retrains it here."""
    config = experiment.config(requested, **overrides)
    if not retrain and experiment.artifact_dir(requested, experiment.config_hash(config)).exists():
        return False
    if requested is Budget.PAPER and not train_paper:
        return _trains(experiment, Budget.CI, overrides, train_paper, retrain)
    return True


def _load_retrained(experiment: Experiment, requested: Budget, overrides: dict[str, Any],
                    train_paper: bool) -> TrainedResult:
    """What ``train_or_load(..., retrain=True)`` returned in a worker, read back:
    at ``paper`` without ``train_paper`` it retrained ``ci`` (even where a
    paper artifact exists), so the ``ci`` result is loaded."""
    if requested is Budget.PAPER and not train_paper:
        result = train_or_load(experiment, Budget.CI, **overrides)
        result.requested_budget = requested
        return result
    return train_or_load(experiment, requested, train_paper=train_paper, **overrides)


@dataclass(frozen=True)
class _TrainJob:
    """One training of :func:`train_or_load_many`, in picklable form."""

    module: str
    experiment: str
    budget: str
    overrides: dict[str, Any]
    train_paper: bool
    retrain: bool

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.overrides.items())
        return f"{self.experiment} at {self.budget}" + (f" ({args})" if args else "")


def _train_job(job: _TrainJob) -> None:
    """Worker side: import the experiment's module, find it by name, train it."""
    import importlib

    importlib.import_module(job.module)
    try:
        experiment = EXPERIMENTS[job.experiment]
    except KeyError:
        raise LookupError(f"module {job.module} registers no experiment {job.experiment!r}") from None
    train_or_load(experiment, job.budget, train_paper=job.train_paper, retrain=job.retrain, **job.overrides)


def _defining_module(experiment: Experiment) -> str:
    """The name of an importable module holding ``experiment`` as a global
    (where a worker process finds it)."""
    import sys

    for name, module in list(sys.modules.items()):
        if name in {"__main__", "__mp_main__"} or module is None:
            continue
        if any(value is experiment for value in list(getattr(module, "__dict__", {}).values())):
            return name
    main = sys.modules.get("__main__")
    if getattr(main, "__file__", None) is not None and any(
            value is experiment for value in vars(main).values()):
        return "__main__"
    raise ValueError(f"experiment {experiment.name!r} is not a global of any importable module; "
                     "worker processes could not find it (define it in a module)")
