"""Sweeps: many training runs of one preset, a grid or a search over any ``--set`` key,
run by Ray Tune on this machine or a Ray cluster (``marl sweep``, docs/scaling.md).

A sweep file (``configs/sweeps/*.yaml``)::

    algo: ppo                  # marl train --algo
    preset: fast               # marl train --preset
    set:                       # fixed overrides, as marl train --set (dotted keys)
      robot: cdpr4
    grid:                      # every combination of these values
      seed: [0, 1, 2]
    search:                    # and num_samples draws of these (uniform, loguniform: [low, high];
      actor_lr: {loguniform: [1.0e-4, 1.0e-3]}   # randint: [low, high); choice: [values])
    num_samples: 4             # draws per grid point (default 1)
    search_seed: 0             # seed of the draws (default 0)
    resources: {cpu: 1, gpu: 0}   # what each trial asks of the cluster (default 1 CPU, no GPU)

Each trial is one training run in a Ray process of its own, in ``OUT/runs/ID_KEY=VALUE``;
``OUT/results.csv`` and ``OUT/results.md`` tabulate their final and best validation
errors with their run folders. ``OUT/tune/`` holds Tune's state, from which an
interrupted sweep resumes (``resume=True``): finished trials are kept, unfinished ones
start again and continue their run folder from its last checkpoint.
"""

from __future__ import annotations

import csv
import itertools
import json
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from marl._util import atomic_write_text, deep_merge
from marl.train.config import load_config, nest_overrides
from marl.train.ray_backend import connect, require_ray

__all__ = ["Sweep", "SweepResult", "load_sweep", "run_sweep"]

_KEYS = {"description", "algo", "preset", "set", "grid", "search", "num_samples", "search_seed", "resources"}
_DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")
_RESOURCES = ("cpu", "gpu")
_COLUMNS = ("trial", "status", "final_val_error_m", "final_val_terminated", "best_val_error_m", "best_val_terminated",
            "frames", "wall_s", "run")


@dataclass
class Sweep:
    """A sweep file, checked: every grid point's configuration loads."""

    algo: str
    preset: str
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    search: dict[str, dict[str, list[Any]]] = field(default_factory=dict)
    num_samples: int = 1
    search_seed: int = 0
    resources: dict[str, float] = field(default_factory=lambda: {"cpu": 1, "gpu": 0})

    @property
    def keys(self) -> list[str]:
        """The swept keys, grid first."""
        return [*self.grid, *self.search]

    def overrides(self, params: dict[str, Any]) -> dict[str, Any]:
        """The training overrides of one trial: the fixed ones, then its swept values."""
        return deep_merge(nest_overrides(list(self.fixed.items())), nest_overrides(list(params.items())))

    def to_dict(self) -> dict[str, Any]:
        return {"algo": self.algo, "preset": self.preset, "set": self.fixed, "grid": self.grid, "search": self.search,
                "num_samples": self.num_samples, "search_seed": self.search_seed, "resources": self.resources}


def load_sweep(path: str | Path, extra: dict[str, Any] | None = None) -> Sweep:
    """Read and check a sweep file; ``extra``: fixed overrides added to its ``set``
    (``marl sweep --set``). Raises ValueError naming the key or value at fault."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)  # one line, not PyYAML's excerpt of the file
        where = f" at line {mark.line + 1}" if mark else ""
        raise ValueError(f"{path}: not a YAML sweep file ({getattr(error, 'problem', error)}{where})") from error
    if not isinstance(document, dict):
        raise ValueError(f"{path}: a sweep file is a mapping of {', '.join(sorted(_KEYS))}")
    unknown = sorted(set(document) - _KEYS)
    if unknown:
        raise ValueError(f"{path}: unknown sweep keys {unknown}; valid ones are: {', '.join(sorted(_KEYS))}")
    for name in ("set", "grid", "search", "resources"):
        if not isinstance(document.get(name) or {}, dict):
            raise ValueError(f"{path}: {name} must be a mapping, got {document[name]!r}")
    fixed = dict(document.get("set") or {})
    fixed.update(extra or {})
    grid = dict(document.get("grid") or {})
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{path}: grid.{key} must be a non-empty list of values, got {values!r}")
    search = dict(document.get("search") or {})
    for key, spec in search.items():
        kind = next(iter(spec), None) if isinstance(spec, dict) and len(spec) == 1 else None
        if kind not in _DISTRIBUTIONS or not isinstance(spec[kind], list) or len(spec[kind]) < (1 if kind == "choice" else 2):
            raise ValueError(
                f"{path}: search.{key} must be one of {{{', '.join(f'{d}: [...]' for d in _DISTRIBUTIONS)}}}, got {spec!r}"
            )
    overlap = sorted((set(grid) | set(search)) & set(fixed))
    if overlap or set(grid) & set(search):
        raise ValueError(f"{path}: keys {overlap or sorted(set(grid) & set(search))} are both fixed and swept, or in grid and search")
    resources = {"cpu": 1, "gpu": 0, **(document.get("resources") or {})}
    bad = sorted(set(resources) - set(_RESOURCES))
    if bad or any(not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0 for v in resources.values()):
        raise ValueError(f"{path}: resources takes cpu and gpu, each a number >= 0, got {resources!r}")
    for name in ("num_samples", "search_seed"):
        value = document.get(name, 1 if name == "num_samples" else 0)
        if isinstance(value, bool) or not isinstance(value, int) or value < (1 if name == "num_samples" else 0):
            raise ValueError(f"{path}: {name} must be an integer >= {1 if name == 'num_samples' else 0}, got {value!r}")
    sweep = Sweep(
        algo=document.get("algo", "ppo"), preset=document.get("preset", "fast"), fixed=fixed, grid=grid, search=search,
        num_samples=document.get("num_samples", 1), search_seed=document.get("search_seed", 0), resources=resources,
    )
    # Every grid point (with each search key at its first value) must load, before Ray starts.
    first = {key: spec[next(iter(spec))][0] for key, spec in search.items()}
    for point in itertools.product(*grid.values()):
        params = dict(zip(grid, point)) | first
        try:
            load_config(sweep.algo, sweep.preset, sweep.overrides(params))
        except ValueError as error:
            raise ValueError(f"{path}: trial {params}: {error}") from error
    return sweep


@dataclass
class SweepResult:
    out: Path
    #: One row per trial, sorted by trial: :data:`_COLUMNS` and the swept keys.
    rows: list[dict[str, Any]]
    table_csv: Path
    table_md: Path


def _run_name(trial_id: str, params: dict[str, Any]) -> str:
    """``00003_seed=3``: Tune's trial number (stable when a sweep resumes) and its values."""
    values = ",".join(f"{key}={json.dumps(value)}" for key, value in params.items())
    return re.sub(r"[^A-Za-z0-9._=,+-]+", "_", f"{trial_id.rsplit('_', 1)[-1]}_{values}").strip("_")[:200]


def run_trial(sweep: Sweep, params: dict[str, Any], run: Path) -> dict[str, Any]:
    """Train one trial into ``run``, continuing the run there if an earlier attempt left
    one (a resumed sweep); returns the row of the results table."""
    from marl.train.trainer import _resume_state, train

    config = load_config(sweep.algo, sweep.preset, sweep.overrides(params))
    resume = _resume_state(run) is not None
    if not resume and run.exists():
        shutil.rmtree(run)  # an attempt killed before its first checkpoint: nothing to keep
    result = train(config, run, resume=resume, progress=False)
    return {
        "final_val_error_m": result.final_validation_error_m,
        "final_val_terminated": result.final_validation_terminated,
        "best_val_error_m": result.best_validation_error_m,
        "best_val_terminated": result.best_validation_terminated,
        "frames": result.frames,
        "wall_s": round(result.wall_s, 1),
        "run": str(run),
    }


def _trainable(params: dict[str, Any], sweep: Sweep, runs: Path) -> None:
    """One Tune trial (in its own Ray process)."""
    from ray import tune

    trial_id = tune.get_context().get_trial_id()
    tune.report(run_trial(sweep, params, runs / _run_name(trial_id, params)))


def _param_space(sweep: Sweep) -> dict[str, Any]:
    from ray import tune

    space: dict[str, Any] = {key: tune.grid_search(values) for key, values in sweep.grid.items()}
    for key, spec in sweep.search.items():
        kind, args = next(iter(spec.items()))
        space[key] = tune.choice(args) if kind == "choice" else getattr(tune, kind)(*args)
    return space


def run_sweep(
    sweep: Sweep, out: str | Path, *, resume: bool = False, ray_address: str | None = None, verbose: int = 1,
) -> SweepResult:
    """Run ``sweep`` with Ray Tune into ``out`` (see the module docs), joining the cluster
    at ``ray_address`` (default: a local Ray instance with this machine's cores).

    Raises:
        FileExistsError: ``out`` holds a sweep and ``resume`` is False.
        FileNotFoundError: ``resume`` is True but ``out`` holds no sweep to resume.
        ValueError: resuming with a sweep that differs from the one in ``out``.
    """
    require_ray("marl sweep")
    from ray import tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    # Tune wants absolute paths; a cluster's nodes must all see this one (docs/scaling.md).
    out = Path(out).resolve()
    state, spec = out / "tune", out / "sweep.yaml"
    if resume and not (spec.is_file() and tune.Tuner.can_restore(str(state))):
        raise FileNotFoundError(f"{out} holds no sweep to resume; start it without --resume")
    if not resume and spec.exists():
        raise FileExistsError(f"{out} already holds a sweep; pass --resume to continue it, or choose another folder")
    if resume and yaml.safe_load(spec.read_text()) != yaml.safe_load(yaml.safe_dump(sweep.to_dict())):
        raise ValueError(f"cannot resume {out} with a different sweep (its own is in {spec})")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(spec, yaml.safe_dump(sweep.to_dict(), sort_keys=False))
    runs = out / "runs"
    runs.mkdir(exist_ok=True)

    connect(ray_address)
    trainable = tune.with_resources(tune.with_parameters(_trainable, sweep=sweep, runs=runs), dict(sweep.resources))
    if resume:
        tuner = tune.Tuner.restore(str(state), trainable, resume_unfinished=True, resume_errored=True)
    else:
        tuner = tune.Tuner(
            trainable,
            param_space=_param_space(sweep),
            tune_config=tune.TuneConfig(
                num_samples=sweep.num_samples, search_alg=BasicVariantGenerator(random_state=sweep.search_seed),
            ),
            run_config=tune.RunConfig(storage_path=str(out), name="tune", verbose=verbose),
        )
    grid = tuner.fit()
    rows = []
    for result in grid:
        # Tune's trial folder (``_trainable_ID_NUMBER_...``) names trials that reported nothing.
        number = re.search(r"_[0-9a-f]+_(\d+)_", Path(result.path).name)
        row = {"trial": number.group(1) if number else Path(result.path).name, **{key: result.config.get(key) for key in sweep.keys}}
        if result.error is not None:
            row.update(status=f"error: {type(result.error).__name__}")
        elif "final_val_error_m" not in result.metrics:
            row.update(status="unfinished")  # the sweep was interrupted: --resume runs it
        else:
            row.update(status="done", **{k: result.metrics[k] for k in _COLUMNS if k in result.metrics})
        rows.append(row)
    rows.sort(key=lambda row: row["trial"])
    return _write_table(out, rows, sweep.keys)


def _write_table(out: Path, rows: list[dict[str, Any]], keys: list[str]) -> SweepResult:
    import pandas as pd

    from marl.eval.artifacts import markdown_table

    columns = ["trial", *keys, *_COLUMNS[1:]]
    table_csv, table_md = out / "results.csv", out / "results.md"
    with open(table_csv, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=columns)
        writer.writeheader()
        writer.writerows({c: row.get(c, "") for c in columns} for row in rows)
    frame = pd.DataFrame([{c: row.get(c) for c in columns} for row in rows], columns=columns)
    if keys:
        frame[keys] = frame[keys].map(json.dumps)
    atomic_write_text(table_md, markdown_table(frame) + "\n")
    return SweepResult(out=out, rows=rows, table_csv=table_csv, table_md=table_md)
