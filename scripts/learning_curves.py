"""Learning curves of training runs (`marl train` folders), grouped by algorithm, reward
mode and policy kind: validation error and episode return against frames, the mean over
seeds with the min-max spread, and a table of the time each run needed to reach the
PID's error (and 1.5x it) on the same validation path (the PID is evaluated here, with the harness,
on each group's validation settings).

    python scripts/learning_curves.py runs/* --out docs/results/learning_curves.png --table docs/results/learning_curves.md

With ``--per-run`` every run folder is its own curve (for ablations of one algorithm).
"""

from __future__ import annotations

import argparse
import functools
import math
import warnings
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pandas as pd
import yaml
from matplotlib.figure import Figure

from marl.eval import PIDController
from marl.eval.artifacts import markdown_table
from marl.train.config import TrainConfig
from marl.train.trainer import validate_controller


def load_run(folder: Path) -> tuple[dict, pd.DataFrame] | None:
    if not (folder / "metrics.csv").is_file() or not (folder / "config.yaml").is_file():
        return None
    return yaml.safe_load((folder / "config.yaml").read_text()), pd.read_csv(folder / "metrics.csv")


def pid_validation_error(config: dict) -> float:
    """The PID's mean error on the run's validation path (the trainer's own validation)."""
    # Runs recorded before faults existed have no validation_fault (then: none).
    keys = ("robot", "validation_trajectory", "validation_j_max", "validation_fault", "env_overrides")
    return _pid_error(yaml.safe_dump({k: config[k] for k in keys if k in config}))


@functools.cache  # one evaluation per distinct validation setting: groups usually share it
def _pid_error(settings_yaml: str) -> float:
    settings = TrainConfig(**yaml.safe_load(settings_yaml))
    return validate_controller(PIDController(), settings)["error_mean_m"]


def first_reaching(metrics: pd.DataFrame, bound: float) -> tuple[float, float]:
    """(frames, wall seconds) of the first validation with a finished path and a mean
    error at most ``bound``; NaN if none."""
    val = metrics.dropna(subset=["val_error_mean_m"])
    hit = val[(val["val_error_mean_m"] <= bound) & (~val["val_terminated"].astype(bool))]
    if hit.empty:
        return math.nan, math.nan
    return float(hit.iloc[0]["frames"]), float(hit.iloc[0]["wall_s"])


def observation_layout(config: dict) -> str:
    """The observation layout a run trained on (its env overrides; the thesis's by default)."""
    return TrainConfig(**config).observation_layout


def validation_paths(config: dict) -> tuple[str, ...]:
    """The trajectories a run validated on, in order."""
    return tuple(TrainConfig(**config).validation_trajectories())


def group_runs(folders: list[Path], per_run: bool) -> dict[tuple, list[tuple[dict, pd.DataFrame, Path]]]:
    """Run folders grouped by (algo, reward mode, policy kind, layout[, folder name])."""
    groups: dict[tuple, list[tuple[dict, pd.DataFrame, Path]]] = defaultdict(list)
    for folder in folders:
        run = load_run(folder)
        if run is not None:
            config, metrics = run
            key = (config["algo"], config["reward_mode"], config["policy"], observation_layout(config))
            groups[(*key, folder.name) if per_run else key].append((config, metrics, folder))
    if not groups:
        raise SystemExit("no run folders with metrics.csv and config.yaml")
    return dict(sorted(groups.items()))


def run_row(config: dict, metrics: pd.DataFrame, folder: Path, layout: str, pid: float) -> dict:
    """One run's line of the table: its best validation and when it reached the PID's error."""
    val = metrics.dropna(subset=["val_error_mean_m"])
    frames, wall = first_reaching(metrics, pid)
    frames_15, wall_15 = first_reaching(metrics, 1.5 * pid)
    return {
        "run": folder.name, "algo": config["algo"], "reward_mode": config["reward_mode"], "policy": config["policy"],
        "layout": layout, "seed": config["seed"],
        "frames": int(metrics["frames"].max()), "wall_s": round(float(metrics["wall_s"].max())),
        "best_val_error_m": val[~val["val_terminated"].astype(bool)]["val_error_mean_m"].min(), "pid_val_error_m": pid,
        "frames_to_pid": frames, "wall_s_to_pid": wall,
        "frames_to_1.5x_pid": frames_15, "wall_s_to_1.5x_pid": wall_15,
    }


def learning_table(groups: dict[tuple, list[tuple[dict, pd.DataFrame, Path]]], summary: bool = False) -> str:
    """The markdown table this script writes with ``--table``, from :func:`group_runs`
    (tests/test_docs.py regenerates the committed ones): one row per run, or with
    ``summary`` one row per group (:func:`summary_row`)."""
    rows = []
    for (_, _, _, layout, *_), runs in groups.items():
        pid = pid_validation_error(runs[0][0])
        run_rows = [run_row(config, metrics, folder, layout, pid) for config, metrics, folder in runs]
        rows += [summary_row(run_rows)] if summary else run_rows
    return markdown_table(pd.DataFrame(rows))


def summary_row(runs: list[dict]) -> dict:
    """One group's line: its seeds' best validation errors, how many came within the
    issue's 1.2x of the PID's error, and the median and range of the wall time to the
    PID's error (runs that never reached it count as not reached: the median is then
    only given when more than half of them did)."""
    first = runs[0]
    best = sorted(r["best_val_error_m"] for r in runs)
    walls = sorted(r["wall_s_to_pid"] for r in runs if r["wall_s_to_pid"] == r["wall_s_to_pid"])
    reached = len(walls) > len(runs) / 2
    return {
        "algo": first["algo"], "reward_mode": first["reward_mode"], "policy": first["policy"], "layout": first["layout"],
        "seeds": len(runs), "frames": max(r["frames"] for r in runs),
        "best_val_error_cm": ", ".join(f"{100 * b:.2f}" for b in best),
        "within_1.2x_pid": f"{sum(b <= 1.2 * first['pid_val_error_m'] for b in best)}/{len(runs)}",
        "pid_val_error_cm": round(100 * first["pid_val_error_m"], 2),
        "median_wall_s_to_pid": round(float(np.median(walls + [np.inf] * (len(runs) - len(walls))))) if reached else "-",
        "wall_s_to_pid_range": f"{walls[0]:.0f}-{walls[-1]:.0f}" if walls else "-",
        "reached_pid": f"{len(walls)}/{len(runs)}",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=Path("learning_curves.png"))
    parser.add_argument("--table", type=Path, default=None)
    parser.add_argument("--per-run", action="store_true", help="one curve per run folder instead of per algorithm")
    parser.add_argument("--summary", action="store_true", help="the table has one row per group (seeds summarised) instead of one per run")
    args = parser.parse_args()
    groups = group_runs(args.runs, args.per_run)

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax_err, ax_ret = fig.subplots(1, 2)
    for ax in (ax_err, ax_ret):  # 20 distinct colours: per-run ablations have more than 10 curves
        ax.set_prop_cycle(color=matplotlib.colormaps["tab20"].colors)
    for (algo, reward, policy, layout, *name), runs in groups.items():
        kind = " central" if policy == "central" else "" if layout == "thesis" else f" {layout}"
        label = name[0] if name else f"{algo} {reward}{kind}"
        pid = pid_validation_error(runs[0][0])
        horizon = min(m["frames"].max() for _, m, _ in runs)
        grid = np.linspace(0, horizon, 60)
        curves, returns = [], []
        for _, metrics, _ in runs:
            val = metrics.dropna(subset=["val_error_mean_m"])
            curves.append(np.interp(grid, val["frames"], val["val_error_mean_m"], left=np.nan))
            ret = metrics.dropna(subset=["episode_return"])
            returns.append(np.interp(grid, ret["frames"], ret["episode_return"], left=np.nan))
        for ax, data in ((ax_err, np.array(curves)), (ax_ret, np.array(returns))):
            with warnings.catch_warnings():  # grid points before a run's first validation are NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, low, high = np.nanmean(data, axis=0), np.nanmin(data, axis=0), np.nanmax(data, axis=0)
            line = ax.plot(grid, mean, label=f"{label} ({len(runs)} seed{'s' if len(runs) > 1 else ''})")[0]
            ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2)
        ax_err.axhline(pid, color="0.3", linestyle=":", linewidth=1)
    paths = {validation_paths(config) for runs in groups.values() for config, _, _ in runs}
    on = " + ".join(paths.pop()) if len(paths) == 1 else "each run's paths"
    ax_err.set(xlabel="frames (robot steps)", ylabel="validation mean error (m)", yscale="log",
               title=f"validation on {on} (dotted: PID)")
    ax_ret.set(xlabel="frames (robot steps)", ylabel="episode return per cable", title="training episodes")
    # Outside the axes, below them: with many runs an inside legend hides curves.
    handles, labels = ax_err.get_legend_handles_labels()
    # As many columns as the longest label leaves room for (about 0.06 in a character at 8 pt).
    ncols = max(1, min(4, int(10.5 // (0.4 + 0.06 * max(map(len, labels))))))
    fig.set_figheight(4.2 + 0.22 * -(-len(labels) // ncols))
    fig.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize=8)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    table = learning_table(groups, args.summary)
    print(table)
    if args.table:
        args.table.write_text(table + "\n")


if __name__ == "__main__":
    main()
