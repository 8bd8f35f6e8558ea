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
  ``transfer.md``: the per-robot error table with its ratio to the policy's own error on
  the training robot.

Every robot is built with the policy's observation settings
(:func:`marl.train.env_overrides`), so it sees what it saw in training.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from marl.eval import PIDController, run_evaluation
from marl.eval.artifacts import markdown_table
from marl.eval.report import write_report
from marl.train.checkpoint import env_overrides, load_policy
from marl.train.config import TRACKING_TRAJECTORIES, TRANSFER_MASSES, TRANSFER_ROBOTS

__all__ = ["transfer", "transfer_table"]


def _policy_name(path: str | os.PathLike[str]) -> str:
    """``runs/NAME/best.pt`` -> NAME, ``runs/NAME/final.pt`` -> NAME_final,
    ``policies/cdpr4_actuator.pt`` -> cdpr4_actuator."""
    path = Path(path)
    if path.stem == "best" and path.parent.name:
        return path.parent.name
    if path.stem == "final" and path.parent.name:
        return f"{path.parent.name}_final"
    return path.stem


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
    same robot) on ``robots`` and the robustness conditions next to the PID and the PID with
    feed-forward; returns the summaries and the report paths.

    The robustness conditions (mass, noisy target, pose error, model mismatch, parameter
    errors) run on the training robot, and on ``robustness_robots`` too when given (zero
    shot: ``report.md`` then holds a table per robot)."""
    paths = [policy] if isinstance(policy, (str, os.PathLike)) else list(policy)
    if not paths:
        raise ValueError("policy: give at least one checkpoint")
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
    names = [_policy_name(path) for path in paths]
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
    summaries = {}
    for name, study in studies.items():
        evaluation = run_evaluation(controllers, **study, **common)
        if command:
            evaluation.config["command"] = command
        evaluation.write(out / name, plots=plots, step_records=False)
        summaries[name] = evaluation.summary
    report = write_report([out / name for name in studies], out / "report.md", trained_robot=tested, command=command)
    sections = [
        f"## `{path}`\n\n" + markdown_table(transfer_table(summaries["cables"], name, trained)) + "\n"
        for path, name in zip(paths, names)
    ]
    (out / "transfer.md").write_text(
        f"# Zero-shot transfer (trained on {trained})\n\n"
        + (f"Command: `{command}`\n\n" if command else "")
        + "Median tracking error (m), command smoothness (rps) and early terminations per robot and trajectory; "
        "`vs own` is the policy's median error divided by its median error on the training robot on the same "
        "trajectory, `vs pid` by the PID's on the same robot.\n\n"
        + "\n".join(sections)
    )
    return {"summaries": summaries, "report": report, "transfer": out / "transfer.md"}


def transfer_table(summary: pd.DataFrame, policy_name: str, trained: str) -> pd.DataFrame:
    """Per robot and trajectory: the policy's and the PID's median error, smoothness and
    terminations, and the policy's error relative to its own on the training robot."""
    rows = []
    mine = summary[summary["controller"] == policy_name]
    pid = summary[summary["controller"] == "pid"]
    for (robot, trajectory), group in mine.groupby(["robot", "trajectory"], sort=False):
        own = mine[(mine["robot"] == trained) & (mine["trajectory"] == trajectory)]["error_median_m"].median()
        reference = pid[(pid["robot"] == robot) & (pid["trajectory"] == trajectory)]["error_median_m"].median()
        median = group["error_median_m"].median()
        rows.append(
            {
                "robot": robot,
                "trajectory": trajectory,
                "policy_median_m": median,
                "vs_own": median / own,
                "pid_median_m": reference,
                "vs_pid": median / reference,
                "policy_smoothness_rps": group["smoothness_rps"].median(),
                "policy_terminated": int(group["terminated"].sum()),
            }
        )
    return pd.DataFrame(rows)
