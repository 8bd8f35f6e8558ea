"""An evaluation's result (:class:`Evaluation`) and the folder it writes.

    out/
      config.json          seeds, controllers' settings, robots, trajectories, ...
      robots/*.yaml        the full validated config of every robot variant
      summary.csv          one row per run: condition and metrics
      summary.md           the same as tables, the controllers' error statistics side by side with
                           the Mann-Whitney marks, the pictures
      mann_whitney.csv     every comparison against the PID (U, both p-values, mark)
      steps/<run>.csv      per-step records (first line: the run's condition as JSON)
      plots/violin_*.png   tracking error and current per trajectory and controller
      plots/paths_*.png    target vs actual paths
      timing.json          wall time of the suite (kept out of the reproducible files)
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from marl.eval.faults import NO_FAULT, fault_id
from marl.eval.metrics import METRIC_COLUMNS, summarize_run
from marl.eval.plots import fault_violin_figure, overlay_figure, violin_figure
from marl.eval.records import Run
from marl.eval.stats import ERROR_STATISTICS, GROUP_KEYS, MARK_LEGEND, compare_to_baseline, side_by_side

__all__ = ["Evaluation", "markdown_table", "write_artifacts"]


@dataclass
class Evaluation:
    """What :func:`run_evaluation` produced: the runs, the configuration that produced
    them (seeds, controllers' settings, robots' full configs) and the suite time."""

    runs: list[Run]
    config: dict[str, Any]
    robot_yaml: dict[str, str]
    elapsed_s: float

    @property
    def summary(self) -> pd.DataFrame:
        """One row per run: the condition and the metrics of :mod:`marl.eval.metrics`."""
        return pd.DataFrame([summarize_run(run) for run in self.runs])

    def write(self, out: str | os.PathLike[str], *, plots: bool = True, step_records: bool = True) -> Path:
        """Write every artefact to ``out`` (see :func:`write_artifacts`)."""
        return write_artifacts(self, Path(out), plots=plots, step_records=step_records)


def _write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def _format(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.4g}"
    if value is None:
        return "-"
    return str(value)


def markdown_table(frame: pd.DataFrame, columns: Sequence[str] | None = None) -> str:
    """A pandas frame as a GitHub markdown table (no extra dependency)."""
    columns = list(columns or frame.columns)
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, row in frame[columns].iterrows():
        lines.append("| " + " | ".join(_format(None if pd.isna(v) and not isinstance(v, str) else v) for v in row) + " |")
    return "\n".join(lines)


def _plot_groups(runs: Sequence[Run]) -> dict[tuple, list[Run]]:
    """Runs by what one picture shows: a condition but for its trajectory and seed."""
    groups: dict[tuple, list[Run]] = {}
    for run in runs:
        groups.setdefault((run.robot, run.mass_kg, run.dynamics, run.pose_noise_m, run.anchor_error_m, run.fault), []).append(run)
    return groups


def _group_name(key: tuple) -> str:
    robot, mass, dynamics, noise, anchors, fault = key
    return f"{robot}_m{mass:g}_{dynamics}_pn{noise:g}" + (f"_ae{anchors:g}" if anchors else "") + fault_id(fault)


def write_artifacts(evaluation: Evaluation, out: Path, *, plots: bool = True, step_records: bool = True) -> Path:
    """Write the artefacts listed in the module docs; returns ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    config = evaluation.config
    _write_json(out / "config.json", config)
    _write_json(out / "timing.json", {"elapsed_s": round(evaluation.elapsed_s, 3), "runs": len(evaluation.runs)})
    robots_dir = out / "robots"
    robots_dir.mkdir(exist_ok=True)
    for name, text in evaluation.robot_yaml.items():
        (robots_dir / f"{name}.yaml").write_text(text)

    summary = evaluation.summary
    summary.to_csv(out / "summary.csv", index=False)
    comparisons = compare_to_baseline(evaluation.runs)
    comparisons.to_csv(out / "mann_whitney.csv", index=False)

    if step_records:
        steps_dir = out / "steps"
        steps_dir.mkdir(exist_ok=True)
        for run in evaluation.runs:
            if run.tracking_error.size:
                path = steps_dir / f"{run.run_id}.csv"
                frame = run.steps_frame()
                with open(path, "w", newline="") as f:
                    f.write("# " + json.dumps(run.condition_row() | {"dt_s": run.dt}) + "\n")
                    f.write(",".join(frame.columns) + "\n")
                    # numpy writes 4x faster than DataFrame.to_csv; every column is numeric.
                    np.savetxt(f, frame.to_numpy(dtype=float), fmt="%.7g", delimiter=",")

    pictures: list[Path] = []
    if plots:
        plots_dir = out / "plots"
        plots_dir.mkdir(exist_ok=True)
        seeds = ", ".join(str(s) for s in config["seeds"])
        for key, runs in _plot_groups(evaluation.runs).items():
            if not any(r.tracking_error.size for r in runs):
                continue
            robot, mass, dynamics, noise, anchors, fault = key
            label = f"{robot}, m = {mass:g} kg, {dynamics}, pose noise {noise:g} m, seeds {seeds}"
            if anchors:
                label += f", anchors off by up to {anchors:g} m"
            if fault != NO_FAULT:
                label += f", failure {fault}"
            selection = comparisons
            if len(comparisons):
                selection = comparisons[
                    (comparisons["robot"] == robot)
                    & (comparisons["mass_kg"] == mass)
                    & (comparisons["dynamics"] == dynamics)
                    & (comparisons["pose_noise_m"] == noise)
                    & (comparisons["anchor_error_m"] == anchors)
                    & (comparisons["fault"] == fault)
                ]
            name = _group_name(key)
            pictures.append(violin_figure(runs, selection, label, plots_dir / f"violin_{name}.png"))
            pictures.append(overlay_figure(runs, label, plots_dir / f"paths_{name}.png"))
        # Before and after the failure, every failure condition of a robot in one picture.
        failed: dict[tuple, list[Run]] = {}
        for key, runs in _plot_groups(evaluation.runs).items():
            if key[-1] != NO_FAULT:
                failed.setdefault(key[:-1], []).extend(runs)
        for (robot, mass, dynamics, noise, anchors), runs in failed.items():
            if not any(r.tracking_error.size and r.after_fault.any() for r in runs):
                continue
            conditions = list(dict.fromkeys(r.fault for r in runs))
            faults = ", ".join(conditions) if len(conditions) <= 3 else f"{len(conditions)} conditions, {conditions[0]} ... {conditions[-1]}"
            label = f"{robot}, m = {mass:g} kg, {dynamics}, before and after a cable failure ({faults}), seeds {seeds}"
            name = _group_name((robot, mass, dynamics, noise, anchors, NO_FAULT))
            pictures.append(fault_violin_figure(runs, label, plots_dir / f"violin_faults_{name}.png"))

    (out / "summary.md").write_text(_summary_markdown(evaluation, summary, comparisons, pictures, out))
    return out


def _summary_markdown(
    evaluation: Evaluation, summary: pd.DataFrame, comparisons: pd.DataFrame, pictures: list[Path], out: Path
) -> str:
    config = evaluation.config
    condition = ["controller", "robot", "trajectory", "j_max", "mass_kg", "dynamics", "pose_noise_m", "anchor_error_m", "fault", "seed", "status"]
    metrics = [c for c in METRIC_COLUMNS if c in summary.columns]
    lines = [
        "# Evaluation summary",
        "",
        f"marl {config['marl_version']}; seeds {config['seeds']}; robots {config['robots']}; "
        f"trajectories {config['trajectories']}; masses {config['masses_kg']} kg; dynamics {config['dynamics']}; "
        f"pose-estimation noise {config['pose_noise_m']} m; spiral j_max {config['j_max'] or 'from the robot config'}; "
        f"episode cap {config['max_cycles'] or 'none (paths run to their end, others 1000 steps)'}. Controllers and their settings: `config.json`; "
        "robot configs: `robots/`.",
        "",
    ]
    if "command" in config:
        lines += [f"Command: `{config['command']}`", ""]
    lines += [
        "## Metrics per run",
        "",
        markdown_table(summary, condition + metrics),
        "",
        "Columns: " + "; ".join(f"`{k}`: {v}" for k, v in METRIC_COLUMNS.items()) + ". Slack-cable and collision "
        "counts are not reported: the ideal dynamics model has neither.",
        "",
    ]
    incompatible = [r for r in evaluation.runs if r.status == "incompatible"]
    if incompatible:
        lines += ["## Runs that could not start", ""]
        lines += [f"- {r.controller} on {r.robot} ({r.trajectory}, seed {r.seed}): {r.message}" for r in incompatible]
        lines.append("")
    lines += ["## Controllers side by side, with Mann-Whitney U against the PID (per-step tracking errors, seeds pooled)", ""]
    lines += [markdown_table(side_by_side(evaluation.runs), [*GROUP_KEYS, "controller", "runs", "terminated", *ERROR_STATISTICS, "mark", "p_less", "p_greater"]), ""]
    if len(comparisons):
        lines.append(
            "Columns: `runs` with steps, `terminated` of them ended early; "
            + "; ".join(f"`{k}`: {v}" for k, v in ERROR_STATISTICS.items())
            + f"; `mark`: {MARK_LEGEND} (x = the PID's errors, y = the controller's; U and sample sizes in "
            "`mann_whitney.csv`)."
        )
    else:
        lines.append("No comparison: evaluate the PID (`pid`) together with another controller.")
    lines.append("")
    if pictures:
        lines += ["## Pictures", ""]
        lines += [f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in pictures]
        lines.append("")
    return "\n".join(lines)

