"""Zero-shot transfer: run a policy trained on one robot, unchanged, on others.

:func:`transfer` evaluates one or more policies next to the PID baseline and the PID with
feed-forward (and optionally a centralised policy, which cannot run on another number of
cables: its runs are recorded as incompatible, never hidden) with the evaluation harness,
in the folders the robustness report reads, and writes the report:

- ``cables/``: every robot on the test trajectories (spiral, cardioid, insect);
- ``mass/``: the training robot at other end-effector masses;
- ``noisy/``: the training robot on ``noisy_fixed``;
- ``pose/``: the training robot with pose-estimation noise (only the PID estimates a
  pose; the policy's runs are there for the comparison);
- ``mismatch/``: the training robot with the elastic cable dynamics (model mismatch);
- ``params/``: the training robot with its anchors off (parameter errors);
- ``report.md``: thesis table 5.1 with the numbers behind every mark, and
  ``transfer.md``: per robot and trajectory, the policy's and the PID's median, mean,
  p95 and largest error, share of steps over 5 cm and early terminations side by side,
  the Mann-Whitney mark, and the policy's error relative to the PID's and to its own on
  the training robot.

Every robot is built with the policy's observation settings
(:func:`marl.train.env_overrides`), so it sees what it saw in training.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from marl.eval import PIDController, run_evaluation
from marl.eval.artifacts import Evaluation, markdown_table
from marl.eval.metrics import ERROR_THRESHOLD_M
from marl.eval.report import write_report
from marl.eval.stats import MARK_LEGEND, side_by_side
from marl.train.checkpoint import env_overrides, load_policy
from marl.train.config import TRACKING_TRAJECTORIES, TRANSFER_MASSES, TRANSFER_ROBOTS

__all__ = ["transfer", "transfer_table"]

#: Controller labels end up in file names (``steps/<controller>__...csv``).
_LABEL = re.compile(r"[A-Za-z0-9_.\-]+")
#: The baselines every transfer runs, whose names a policy's label may not take.
_BASELINES = ("pid", "pid_ff")


def _split_label(spec: str | os.PathLike[str]) -> tuple[str | None, Path]:
    """``NAME=PATH`` -> (NAME, PATH); a plain path (or an existing file whose name holds
    ``=``) -> (None, PATH)."""
    text = os.fspath(spec)
    name, sep, path = text.partition("=")
    if not sep or Path(text).exists() or "/" in name or os.sep in name:
        return None, Path(text)
    if not _LABEL.fullmatch(name):
        raise ValueError(f"policy: label {name!r} of {text!r} must be letters, digits, '_', '-' or '.'")
    return name, Path(path)


def transfer(
    policy: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    robots: Sequence[str] = TRANSFER_ROBOTS,
    out: str | os.PathLike[str] = "transfer",
    *,
    central: str | os.PathLike[str] | None = None,
    trajectories: Sequence[str] = TRACKING_TRAJECTORIES,
    masses: Sequence[float] = TRANSFER_MASSES,
    pose_noise: float = 0.01,
    anchor_error: float = 0.01,
    seeds: Sequence[int] = (0,),
    j_max: int | None = None,
    robustness_robots: Sequence[str] | None = None,
    plots: bool = True,
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Evaluate ``policy`` (a checkpoint of :mod:`marl.train`, or several trained on the
    same robot; ``NAME=PATH`` names one NAME, :attr:`LoadedPolicy.default_name` the others) on
    ``robots`` and the robustness conditions next to the PID and the PID with
    feed-forward; returns the summaries and the report paths.

    The robustness conditions (mass, noisy target, pose error, model mismatch, parameter
    errors) run on the training robot, and on ``robustness_robots`` too when given (zero
    shot: ``report.md`` then holds a table per robot)."""
    specs = [policy] if isinstance(policy, (str, os.PathLike)) else list(policy)
    if not specs:
        raise ValueError("policy: give at least one checkpoint")
    labels, paths = zip(*(_split_label(spec) for spec in specs))
    loaded = [load_policy(path) for path in paths]
    trained = loaded[0].metadata["robot"]["name"]
    for path, one in zip(paths, loaded):
        if one.metadata["robot"]["name"] != trained:
            raise ValueError(
                f"policy: {path} was trained on {one.metadata['robot']['name']}, {paths[0]} on {trained}; "
                "transfer compares policies trained on the same robot"
            )
    # Observation scaling and action limits are the policies' (shared by every shipped
    # policy); each robot is built in each controller's own observation layout.
    overrides = env_overrides(loaded[0])
    names = [label or one.default_name for label, one in zip(labels, loaded)]
    for index, name in enumerate(names):
        if name in _BASELINES or name in names[:index]:
            other = "a baseline's" if name in _BASELINES else f"{paths[names.index(name)]}'s"
            raise ValueError(f"policy: {paths[index]} would be called {name!r}, {other} name; label it NAME={paths[index]}")
    controllers = [one.controller(name=name) for one, name in zip(loaded, names)]
    controllers += [PIDController(), PIDController(name="pid_ff", feedforward=1.0)]
    if central is not None:
        controllers.append(load_policy(central).controller(name="central"))
    out = Path(out)
    common = dict(seeds=list(seeds), j_max=j_max, robot_overrides=overrides, progress=progress, on_incompatible="record")
    tested = list(dict.fromkeys([trained, *(robustness_robots or [])]))
    studies: dict[str, dict[str, Any]] = {
        "cables": dict(robots=list(robots), trajectories=list(trajectories)),
        "mass": dict(robots=tested, trajectories=list(trajectories), masses=list(masses)),
        "noisy": dict(robots=tested, trajectories=["noisy_fixed"]),
        "pose": dict(robots=tested, trajectories=list(trajectories), pose_noise=[pose_noise]),
        "mismatch": dict(robots=tested, trajectories=list(trajectories), dynamics=["elastic"]),
        "params": dict(robots=tested, trajectories=list(trajectories), anchor_error=[anchor_error]),
    }
    summaries, evaluations = {}, {}
    for name, study in studies.items():
        evaluation = run_evaluation(controllers, **study, **common)
        if command:
            evaluation.config["command"] = command
        evaluation.write(out / name, plots=plots, step_records=False)
        summaries[name], evaluations[name] = evaluation.summary, evaluation
    report = write_report([out / name for name in studies], out / "report.md", trained_robot=tested, command=command)
    sections = []
    for path, name in zip(paths, names):
        table = transfer_table(evaluations["cables"], name, trained)
        sections.append(f"## {name} (`{path}`)\n\n{_headline(table)}\n\n{markdown_table(table)}\n")
    over = f"{ERROR_THRESHOLD_M * 100:g} cm"
    (out / "transfer.md").write_text(
        f"# Zero-shot transfer (trained on {trained})\n\n"
        + (f"Command: `{command}`\n\n" if command else "")
        + "Per robot and trajectory, the policy's and the PID's tracking error over every step (seeds pooled): "
        f"median, mean, 95th percentile and largest error (m), the share of steps more than {over} off the target "
        "(`over_5cm_share`) and the runs that ended early; `vs_pid` is the policy's median error divided by the "
        "PID's on the same robot, `mean_vs_pid` the same for the mean, `vs_own` the policy's median divided by its "
        f"median on the training robot on the same trajectory; `mann_whitney`: {MARK_LEGEND}; "
        "`policy_smoothness_rps`: the mean change of the policy's set speed per step.\n\n"
        + "\n".join(sections)
    )
    return {"summaries": summaries, "report": report, "transfer": out / "transfer.md"}


def transfer_table(evaluation: Evaluation, policy_name: str, trained: str) -> pd.DataFrame:
    """Per robot and trajectory of the evaluation: the policy's and the PID's error
    statistics (:data:`marl.eval.stats.ERROR_STATISTICS`) and early terminations side by
    side, the policy's Mann-Whitney mark against the PID, its median and mean error
    relative to the PID's and its median relative to its own on the training robot, and
    its command smoothness."""
    stats = side_by_side(evaluation.runs)
    summary = evaluation.summary
    mine, pid = stats[stats["controller"] == policy_name], stats[stats["controller"] == "pid"]
    rows = []
    for (robot, trajectory), group in mine.groupby(["robot", "trajectory"], sort=False):
        policy = group.iloc[0]
        own = mine[(mine["robot"] == trained) & (mine["trajectory"] == trajectory)]["median_m"].median()
        reference = pid[(pid["robot"] == robot) & (pid["trajectory"] == trajectory)]
        baseline = reference.iloc[0] if len(reference) else pd.Series(float("nan"), index=stats.columns)
        smoothness = summary[
            (summary["controller"] == policy_name) & (summary["robot"] == robot) & (summary["trajectory"] == trajectory)
        ]["smoothness_rps"]
        rows.append(
            {
                "robot": robot,
                "trajectory": trajectory,
                "policy_median_m": policy["median_m"],
                "pid_median_m": baseline["median_m"],
                "vs_pid": policy["median_m"] / baseline["median_m"],
                "vs_own": policy["median_m"] / own,
                "policy_mean_m": policy["mean_m"],
                "pid_mean_m": baseline["mean_m"],
                "mean_vs_pid": policy["mean_m"] / baseline["mean_m"],
                "policy_p95_m": policy["p95_m"],
                "pid_p95_m": baseline["p95_m"],
                "policy_max_m": policy["max_m"],
                "pid_max_m": baseline["max_m"],
                "policy_over_5cm_share": policy["over_5cm_share"],
                "pid_over_5cm_share": baseline["over_5cm_share"],
                "policy_terminated": int(policy["terminated"]),
                "pid_terminated": baseline["terminated"],
                "mann_whitney": policy["mark"],
                "policy_smoothness_rps": smoothness.median(),
            }
        )
    return pd.DataFrame(rows)


def _headline(table: pd.DataFrame) -> str:
    """One sentence: on how many robot-trajectory pairs the policy beats the PID, on
    each statistic of the table."""
    pairs = len(table)
    lower = {
        label: int((table[f"policy_{column}"] < table[f"pid_{column}"]).sum())
        for label, column in [
            ("median", "median_m"), ("mean", "mean_m"), ("95th-percentile", "p95_m"), ("largest", "max_m")
        ]
    }
    fewer_over = int((table["policy_over_5cm_share"] < table["pid_over_5cm_share"]).sum())
    none_over = int(((table["policy_over_5cm_share"] == 0) & (table["pid_over_5cm_share"] == 0)).sum())
    ended = f"{int(table['policy_terminated'].sum())} early terminations against the PID's {int(table['pid_terminated'].sum())}"
    better = int(table["mann_whitney"].str.startswith("+").sum())
    worse = int(table["mann_whitney"].str.startswith("-").sum())
    return (
        f"Against the PID on {pairs} robot-trajectory pairs, the policy has the lower "
        + ", ".join(f"{label} error on {count}" for label, count in lower.items())
        + f" and fewer steps over {ERROR_THRESHOLD_M * 100:g} cm on {fewer_over} (neither has any on {none_over}), "
        f"with {ended}; "
        f"Mann-Whitney U favours the policy (+) on {better} and the PID (-) on {worse}."
    )
