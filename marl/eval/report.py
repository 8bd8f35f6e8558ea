"""The robustness table of thesis table 5.1, built from evaluation results.

Each row is a set of runs (selected from ``summary.csv`` of one or more result folders)
and each column a controller. A cell **passes** (✓) when the row has runs for that
controller and every one of them

1. started (the controller could drive the robot),
2. finished without early termination (the end effector stayed in the workspace), and
3. kept its mean tracking error within the stated bound;

otherwise it fails (×), and a row without runs for a controller reads "not run": nothing
is ever marked as passed without runs behind it. Slack cables are part of the thesis's
criterion; the ideal dynamics model has none, so they are not checked until the env
reports them. The numbers behind every mark are listed under the table.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from marl.eval.artifacts import markdown_table
from marl.eval.faults import NO_FAULT
from marl.eval.metrics import ERROR_THRESHOLD_M
from marl.robot import Robot

__all__ = ["DEFAULT_ERROR_BOUND_M", "ROWS", "load_results", "robustness_table", "write_report"]

#: Default bound on a run's mean tracking error for a pass, m (the threshold of the
#: metric ``error_over_5cm_share`` too, so that the numbers show what a mean can hide).
DEFAULT_ERROR_BOUND_M = ERROR_THRESHOLD_M
#: Largest share of a target path's points the current limits may fail to follow for a
#: run to count as feasible (the "feasible paths" row).
FEASIBLE_SHARE = 0.05
#: Trajectories of the tracking rows (the thesis's three test trajectories).
TRACKING = ("spiral", "cardioid", "insect")


@dataclass(frozen=True)
class Row:
    """One row of the table and which runs of ``summary.csv`` belong to it."""

    label: str
    how: str
    #: "trained": the trained robot; "other cables": robots with another number of cables.
    robots: str = "trained"
    #: "own": the trained robot's mass; "other": any other; "any".
    mass: str = "own"
    pose_noise: bool = False
    #: Whether the simulated robot's anchors are off (``anchor_error_m`` > 0).
    anchor_error: bool = False
    #: Only runs whose target path the current limits allow at (at least) 95 % of its
    #: points (``path_infeasible_share`` <= 0.05).
    feasible_only: bool = False
    #: Runs with a cable failure (``fault`` other than ``none``); the other rows have none.
    fault: bool = False
    dynamics: str = "ideal"
    trajectories: tuple[str, ...] = TRACKING

    def select(self, df: pd.DataFrame, trained: Robot) -> pd.Series:
        rows = df["trajectory"].isin(self.trajectories) & (df["dynamics"] == self.dynamics)
        rows &= (df["pose_noise_m"] > 0) if self.pose_noise else (df["pose_noise_m"] == 0)
        rows &= (df["anchor_error_m"] > 0) if self.anchor_error else (df["anchor_error_m"] == 0)
        rows &= (df["fault"] != NO_FAULT) if self.fault else (df["fault"] == NO_FAULT)
        if self.robots == "trained":
            rows &= df["robot"] == trained.name
        else:
            rows &= df["n_cables"] != trained.n_cables
        # Each run's robot at its own configured mass, or at another one.
        own_mass = df["robot"].map({name: Robot(name).mass for name in df["robot"].unique()})
        if self.mass == "own":
            rows &= df["mass_kg"] == own_mass
        elif self.mass == "other":
            rows &= df["mass_kg"] != own_mass
        if self.feasible_only:
            rows &= df["path_infeasible_share"] <= FEASIBLE_SHARE
        return rows


ROWS = (
    Row("trained configuration", "the trained robot at its own mass on spiral, cardioid, insect"),
    Row("different mass", "the trained robot at any other mass on spiral, cardioid, insect", mass="other"),
    Row(
        "different mass, feasible paths",
        "the runs of `different mass` whose target path needs no more force than the current limits give at "
        "95 % of its points or more",
        mass="other",
        feasible_only=True,
    ),
    Row("noisy fixed target", "the trained robot at its own mass on noisy_fixed", trajectories=("noisy_fixed",)),
    Row(
        "different number of cables",
        "robots with another number of cables (at their own mass, ideal, no pose noise) on spiral, cardioid, insect",
        robots="other cables",
    ),
    Row(
        "error in position estimation",
        "the trained robot at its own mass with pose-estimation noise > 0 on spiral, cardioid, insect",
        pose_noise=True,
    ),
    Row(
        "model mismatch",
        "the trained robot with `dynamics: elastic` (any mass) on spiral, cardioid, insect",
        mass="any",
        dynamics="elastic",
    ),
    Row(
        "parameter errors",
        "the trained robot at its own mass with its anchors off by up to `anchor_error_m` per coordinate "
        "(controllers know the nominal anchors) on spiral, cardioid, insect",
        anchor_error=True,
    ),
    Row(
        "cable failure",
        "the trained robot at its own mass with a cable failing during the run (`marl evaluate --fault`) on "
        "spiral, cardioid, insect; the numbers give the share of runs that finished and the median error before "
        "and after the failure",
        fault=True,
    ),
)


def load_results(folders: Sequence[str | os.PathLike[str]]) -> pd.DataFrame:
    """The ``summary.csv`` of every folder, concatenated, with a ``source`` column."""
    frames = []
    for folder in folders:
        path = Path(folder) / "summary.csv"
        if not path.is_file():
            raise ValueError(f"{path} does not exist: run `marl evaluate --out {folder}` first")
        frame = pd.read_csv(path)
        frame["source"] = str(folder)
        # Results written before the parameter-error row and the path feasibility.
        if "anchor_error_m" not in frame:
            frame["anchor_error_m"] = 0.0
        if "path_infeasible_share" not in frame:
            frame["path_infeasible_share"] = float("nan")
        if "error_over_5cm_share" not in frame:
            frame["error_over_5cm_share"] = float("nan")
        # Results written before cable failures.
        frame["fault"] = frame["fault"].fillna(NO_FAULT) if "fault" in frame else NO_FAULT
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def _cell(runs: pd.DataFrame, bound: float) -> tuple[str, str]:
    """(mark, numbers) of one controller on one row."""
    if runs.empty:
        return "not run", ""
    started = runs[runs["status"] != "incompatible"]
    failures = []
    if len(started) < len(runs):
        failures.append(f"{len(runs) - len(started)} could not start")
    terminated = int((started["status"] == "terminated").sum())
    if terminated:
        failures.append(f"{terminated} terminated")
    over = int((started["error_mean_m"] > bound).sum())
    if over:
        failures.append(f"{over} over the bound")
    numbers = f"{len(runs)} runs"
    if len(started):
        worst = started.loc[started["error_mean_m"].idxmax()]
        numbers += (
            f"; worst mean error {worst['error_mean_m']:.3f} m ({worst['robot']}, {worst['trajectory']}, "
            f"m = {worst['mass_kg']:g} kg); worst median {started['error_median_m'].max():.3f} m, "
            f"p95 {started['error_p95_m'].max():.3f} m, max {started['error_max_m'].max():.3f} m"
        )
        if started["error_over_5cm_share"].notna().any():
            numbers += f"; at most {started['error_over_5cm_share'].max():.0%} of a run's steps over {ERROR_THRESHOLD_M * 100:g} cm"
    if "path_infeasible_share" in started and (started["path_infeasible_share"] > 0.05).any():
        hard = started[started["path_infeasible_share"] > 0.05]
        worst = hard.loc[hard["path_infeasible_share"].idxmax()]
        numbers += (
            f"; {len(hard)} on paths the current limits cannot follow at over 5 % of their points "
            f"(worst {worst['path_infeasible_share']:.0%}: {worst['robot']}, {worst['trajectory']}, m = {worst['mass_kg']:g} kg)"
        )
    if "error_after_fault_median_m" in started and started["error_after_fault_median_m"].notna().any():
        finished = int((started["status"] == "completed").sum())
        numbers += (
            f"; {finished} of {len(started)} finished; median error before the failure "
            f"{started['error_before_fault_median_m'].median():.3f} m, after it {started['error_after_fault_median_m'].median():.3f} m "
            f"(medians over runs; worst after {started['error_after_fault_median_m'].max():.3f} m)"
        )
    if "error_nominal_mean_m" in started and started["error_nominal_mean_m"].notna().any():
        numbers += f"; worst mean distance to the nominal point {started['error_nominal_mean_m'].max():.3f} m"
    if failures:
        numbers += "; " + ", ".join(failures)
    return ("✓" if not failures else "×"), numbers


def robustness_table(
    results: pd.DataFrame, *, trained_robot: str = "cdpr4", error_bound: float = DEFAULT_ERROR_BOUND_M
) -> pd.DataFrame:
    """One row per table-5.1 condition (and ``cable failure`` when the results hold
    failures), per controller: the mark and its numbers."""
    trained = Robot(trained_robot)
    controllers = list(dict.fromkeys(results["controller"]))
    rows = []
    # The failure row only for results with failures (`marl evaluate --fault`): the
    # thesis's table and `marl transfer` have none.
    has_faults = bool((results["fault"] != NO_FAULT).any())
    for row in (r for r in ROWS if has_faults or not r.fault):
        selected = results[row.select(results, trained)]
        entry = {"condition": row.label, "runs": row.how}
        for controller in controllers:
            mark, numbers = _cell(selected[selected["controller"] == controller], error_bound)
            entry[controller] = mark
            entry[f"{controller} (numbers)"] = numbers
        rows.append(entry)
    return pd.DataFrame(rows)


def _result_commands(folders: Sequence[str | os.PathLike[str]]) -> list[str]:
    """The command lines that wrote the result folders (their ``config.json``), once each."""
    commands = []
    for folder in folders:
        path = Path(folder) / "config.json"
        if path.is_file():
            command = json.loads(path.read_text()).get("command")
            if command and command not in commands:
                commands.append(command)
    return commands


def _settings_line(results: pd.DataFrame) -> str:
    """The trajectory and condition settings behind the table, from the runs."""
    spiral = sorted({int(j) for j in results.loc[results["trajectory"] == "spiral", "j_max"].dropna()})
    masses = sorted(set(results["mass_kg"]))
    seeds = sorted(set(results["seed"]))
    return (
        f"**Settings.** Spiral j_max {', '.join(map(str, spiral)) or '-'}; cardioid and insect as in the robot "
        f"configs; unbounded targets (noisy_fixed) run 1000 steps (10 s); masses {', '.join(f'{m:g}' for m in masses)} kg; "
        f"seeds {', '.join(map(str, seeds))}."
    )


def write_report(
    folders: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    *,
    trained_robot: str | Sequence[str] = "cdpr4",
    error_bound: float = DEFAULT_ERROR_BOUND_M,
    command: str | None = None,
    runs_table: bool = True,
) -> Path:
    """Write the robustness report (markdown) built from the result folders: one table
    per robot of ``trained_robot`` (the configuration its rows are about), the numbers
    behind every mark and, with ``runs_table``, every run. ``command`` (the command line
    that wrote it) goes into its header."""
    if not error_bound > 0:
        raise ValueError(f"error_bound must be positive, got {error_bound}")
    robots = [trained_robot] if isinstance(trained_robot, str) else list(trained_robot)
    results = load_results(folders)
    controllers = list(dict.fromkeys(results["controller"]))
    lines = [
        "# Robustness (thesis table 5.1), from measured runs",
        "",
        f"Results: {', '.join(f'`{f}`' for f in folders)}; tables for {', '.join(f'`{r}`' for r in robots)} "
        "(each table's rows are about that robot: \"trained configuration\" is its own mass and dynamics).",
        "",
        *[f"Results written by: `{c}`" + "\n" for c in _result_commands(folders)],
        *([f"Command: `{command}`", ""] if command else []),
        f"**Pass rule.** A cell passes (✓) when the row has runs for the controller and every run started, "
        f"finished without early termination, and kept its mean tracking error within **{error_bound:g} m**. "
        "Otherwise it fails (×); a row without runs reads *not run*. Slack cables are not checked: the ideal "
        "dynamics model has none. On the noisy fixed target the error is measured against the noisy target: "
        f"standing still at the nominal point scores about 0.05 m there (the mean of |U(-0.1, 0.1)| m), so the "
        "bound asks for no worse than standing still; the distance to the nominal point is listed beside it. "
        "Only the PID estimates a pose: a policy's row with pose-estimation noise repeats its nominal runs. "
        "Runs whose target path needs more force than the current limits give at over 5 % of its points "
        "(`path_infeasible_share`, the core's path feasibility) count like the others and are listed; the row "
        "`different mass, feasible paths` repeats the mass row without them.",
        "",
        _settings_line(results),
        "",
    ]
    for robot in robots:
        table = robustness_table(results, trained_robot=robot, error_bound=error_bound)
        heading = "##" if len(robots) > 1 else ""
        if heading:
            lines += [f"## {robot}", ""]
        lines += [markdown_table(table, ["condition", *controllers]), "", f"#{heading or '#'} The numbers behind every mark" + (f" ({robot})" if heading else ""), ""]
        for _, entry in table.iterrows():
            lines.append(f"- **{entry['condition']}** ({entry['runs']}):")
            for controller in controllers:
                numbers = entry[f"{controller} (numbers)"] or "no runs"
                lines.append(f"  - {controller}: {entry[controller]}, {numbers}")
        lines.append("")
    if runs_table:
        lines += ["## Runs", ""]
        columns = ["controller", "robot", "trajectory", "j_max", "mass_kg", "dynamics", "pose_noise_m", "anchor_error_m", "fault", "seed", "status", "error_mean_m", "error_median_m", "error_p95_m", "error_max_m", "error_over_5cm_share", "error_nominal_mean_m", "path_infeasible_share", "current_mean_a", "saturation_share"]
        columns = [c for c in columns if c in results]
        lines += [markdown_table(results, columns), ""]
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
