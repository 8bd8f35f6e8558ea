"""The evaluation harness: every controller on every condition, through one code path.

A *condition* is one robot variant (name, end-effector mass, dynamics model, anchor
error), one trajectory, one pose-estimation error and one seed. :func:`run_evaluation` runs every
controller on every combination (the full product of the lists it is given) and returns
an :class:`Evaluation` holding the per-step records; :func:`evaluate` does the same and
returns the summary table, writing every artefact when given a folder.

Episodes are stepped through the core (``marl._core.Env``) directly, not the PettingZoo
dict layer; one env per condition, a batch of one, read by output name. The controllers already take a batch
(:class:`marl.eval.ObservationBatch`), so a batched core can replace the loop in
:func:`_run_episode` without touching them.
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

import marl
from marl import _core
from marl._util import deep_merge
from marl.envs.spec import EnvSpec, check_integer, check_seed
from marl.eval.artifacts import Evaluation
from marl.eval.controllers import Controller, IncompatibleRobotError, ObservationBatch, as_controller
from marl.eval.records import Run
from marl.robot import Robot

__all__ = ["DEFAULT_TRAJECTORIES", "evaluate", "run_evaluation"]

#: The thesis's test trajectories and the robustness target (design evaluation.md).
DEFAULT_TRAJECTORIES = ("spiral", "cardioid", "insect", "noisy_fixed")
#: Episode length of trajectories without an end (noisy_fixed, random), steps.
_UNBOUNDED_STEPS = 1000
#: Reward mode of the evaluation envs (rewards are not part of the metrics).
_REWARD_MODE = "collaborative"


def _as_list(values: Any, what: str) -> list:
    if values is None:
        return [None]
    if isinstance(values, (str, bytes, os.PathLike)) or not isinstance(values, Iterable):
        return [values]
    values = list(values)
    if not values:
        raise ValueError(f"{what}: give at least one value")
    return values


def _controllers(controllers: Any) -> list[Controller]:
    if isinstance(controllers, Mapping):
        resolved = [as_controller(c, name=str(name)) for name, c in controllers.items()]
    else:
        resolved = [as_controller(c) for c in _as_list(controllers, "controllers")]
    names = [c.name for c in resolved]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise ValueError(f"controller names must be unique, got {duplicated} more than once; name them (NAME=KIND)")
    return resolved


def _robot_overrides(mass: float | None, dynamics: str | None, j_max: int | None, anchor_error: float) -> dict[str, Any]:
    overrides: dict[str, Any] = {}
    if anchor_error:
        overrides["randomize"] = {"anchor_error": anchor_error}
    if mass is not None:
        overrides["mass"] = mass
    if dynamics is not None:
        overrides["dynamics"] = dynamics
    if j_max is not None:
        overrides["trajectories"] = {"spiral": {"j_max": j_max}}
    return overrides


def run_evaluation(
    controllers: Any = "pid",
    robots: str | Sequence[str] = "cdpr4",
    trajectories: str | Sequence[str] = DEFAULT_TRAJECTORIES,
    *,
    masses: float | Sequence[float] | None = None,
    dynamics: str | Sequence[str] | None = None,
    pose_noise: float | Sequence[float] = 0.0,
    anchor_error: float | Sequence[float] = 0.0,
    seeds: int | Sequence[int] = 0,
    j_max: int | None = None,
    max_cycles: int | None = None,
    robot_overrides: Mapping[str, Any] | None = None,
    progress: bool = True,
    on_incompatible: str = "raise",
) -> Evaluation:
    """Run every controller on every combination of robot, mass, dynamics, anchor error,
    trajectory, pose-estimation error and seed.

    Args:
        controllers: ``"pid"``, a :class:`Controller`, a callable of the batch, a list of
            these, or a mapping of names to them.
        robots: shipped robot names or YAML paths.
        trajectories: trajectory names (default: spiral, cardioid, insect, noisy_fixed).
        masses: end-effector masses, kg (default: each robot's own).
        dynamics: dynamics models passed to the robot config (default: each robot's own).
        pose_noise: standard deviations of the pose-estimation error, m (applies to
            controllers that estimate the pose: the PID).
        anchor_error: calibration errors, m: the simulated robot's anchors move by up to
            this per coordinate (``randomize.anchor_error``, drawn from the run's seed)
            while controllers and targets use the nominal ones.
        seeds: env seeds (targets of ``noisy_fixed``, observation noise, pose noise).
        j_max: spiral turns (default: the robot config's, 24 for the shipped robots).
        max_cycles: episode length cap, steps. Default: a path trajectory (spiral,
            cardioid, insect, recorded) runs to its end, an unbounded one (noisy_fixed,
            random) for 1000 steps (10 s, the thesis's episode).
        robot_overrides: robot-config overrides applied to every robot before the
            condition's mass, dynamics and ``j_max`` (for instance a policy's observation
            settings, :func:`marl.train.env_overrides`).
        progress: show a progress bar.
        on_incompatible: ``"raise"`` (default) or ``"record"``: what to do when a
            controller cannot drive a robot (a centralised policy on another number of
            cables); recorded runs have status ``incompatible`` and no steps.

    Raises:
        marl.ConfigError: an unknown robot or trajectory, an invalid mass, an
            unknown dynamics model; the message names it.
        ValueError: an unknown controller, or bad actions from a controller.
        IncompatibleRobotError: with ``on_incompatible="raise"``.
    """
    if on_incompatible not in ("raise", "record"):
        raise ValueError(f"on_incompatible must be 'raise' or 'record', got {on_incompatible!r}")
    if max_cycles is not None:
        max_cycles = check_integer("max_cycles", max_cycles)
    resolved = _controllers(controllers)
    trajectory_list = [str(t) for t in _as_list(trajectories, "trajectories")]
    for trajectory in trajectory_list:  # before any robot is built; the range of max_cycles too
        _core.check_env_options(_REWARD_MODE, trajectory, 1 if max_cycles is None else max_cycles)
    seed_list = [check_seed(s, "seeds") for s in _as_list(seeds, "seeds")]
    noise_list = [float(p) for p in _as_list(pose_noise, "pose_noise")]
    if any(not np.isfinite(p) or p < 0 for p in noise_list):
        raise ValueError(f"pose_noise must be finite and >= 0, got {noise_list}")
    anchor_list = [float(a) for a in _as_list(anchor_error, "anchor_error")]

    # Build (and so validate) every robot variant and env before running anything; a
    # controller that reads another observation layout gets the same robot with that layout.
    layouts = sorted({c.observation_layout for c in resolved if c.observation_layout is not None})
    variants = []
    for robot_name, mass, model, anchors in itertools.product(
        _as_list(robots, "robots"), _as_list(masses, "masses"), _as_list(dynamics, "dynamics"), anchor_list
    ):
        overrides = deep_merge(robot_overrides or {}, _robot_overrides(mass, model, j_max, anchors))
        robot = Robot(robot_name, **overrides)
        by_layout = {robot.observation_layout: robot}
        for layout in layouts:
            if layout not in by_layout:
                by_layout[layout] = Robot(robot_name, **deep_merge(overrides, {"observation": {"layout": layout}}))
        envs = {
            layout: {t: EnvSpec.build(r, _REWARD_MODE, t, _episode_cap(r, t, max_cycles)).core_env(0) for t in trajectory_list}
            for layout, r in by_layout.items()
        }
        infeasible = {t: _path_infeasible_share(robot, t) for t in trajectory_list}
        variants.append((robot, by_layout, envs, anchors, infeasible))

    jobs = [
        (controller, by_layout[layout], envs[layout], trajectory, noise, seed, anchors, infeasible[trajectory])
        for robot, by_layout, envs, anchors, infeasible in variants
        for trajectory in trajectory_list
        for noise in noise_list
        for seed in seed_list
        for controller in resolved
        for layout in [controller.observation_layout or robot.observation_layout]
    ]
    runs: list[Run] = []
    started = time.perf_counter()
    with tqdm(total=len(jobs), desc="evaluate", unit="run", disable=not progress, file=sys.stderr) as bar:
        for controller, robot, envs, trajectory, noise, seed, anchors, infeasible_share in jobs:
            run = Run(
                controller=controller.name,
                robot=robot.name,
                n_cables=robot.n_cables,
                dof=robot.dof,
                trajectory=trajectory,
                j_max=int(robot.config["trajectories"]["spiral"]["j_max"]) if trajectory == "spiral" else None,
                mass_kg=robot.mass,
                dynamics=robot.dynamics,
                pose_noise_m=noise,
                seed=seed,
                dt=robot.dt,
                anchor_error_m=anchors,
                nominal_point=_nominal_point(robot) if trajectory == "noisy_fixed" else None,
                path_infeasible_share=infeasible_share,
            )
            bar.set_postfix_str(run.run_id, refresh=False)
            try:
                controller.reset(robot, seeds=(seed,), pose_noise_std=noise)
            except IncompatibleRobotError as error:
                if on_incompatible == "raise":
                    raise
                run.status, run.message = "incompatible", str(error)
            else:
                _run_episode(controller, envs[trajectory], run)
            runs.append(run)
            bar.update(1)
    elapsed = time.perf_counter() - started

    config = {
        "marl_version": marl.__version__,
        "controllers": {c.name: c.describe() for c in resolved},
        "robots": list(dict.fromkeys(robot.name for robot, *_ in variants)),
        "trajectories": trajectory_list,
        "masses_kg": sorted({robot.mass for robot, *_ in variants}),
        "dynamics": sorted({robot.dynamics for robot, *_ in variants}),
        "pose_noise_m": noise_list,
        "anchor_error_m": anchor_list,
        "seeds": seed_list,
        "j_max": j_max,
        "max_cycles": max_cycles,
        "robot_overrides": dict(robot_overrides or {}),
        "reward_mode": _REWARD_MODE,
    }
    robot_yaml = {
        f"{robot.name}__m{robot.mass:g}__{robot.dynamics}" + (f"__ae{anchors:g}" if anchors else ""): robot.to_yaml()
        for robot, _, _, anchors, _ in variants
    }
    return Evaluation(runs=runs, config=config, robot_yaml=robot_yaml, elapsed_s=elapsed)


def evaluate(
    controllers: Any = "pid",
    robots: str | Sequence[str] = "cdpr4",
    trajectories: str | Sequence[str] = DEFAULT_TRAJECTORIES,
    *,
    out: str | os.PathLike[str] | None = None,
    plots: bool = True,
    step_records: bool = True,
    **options: Any,
) -> pd.DataFrame:
    """Evaluate controllers and return the summary table (one row per run).

    Takes the arguments of :func:`run_evaluation`; with ``out``, also writes the
    artefacts there: per-step CSV records, ``summary.csv``, ``summary.md``,
    ``mann_whitney.csv``, violin plots and path overlays, ``config.json`` and the robots'
    full configs (see :func:`marl.eval.artifacts.write_artifacts`).

    Example::

        summary = marl.eval.evaluate("pid", robots=["cdpr4", "cdpr8"], trajectories="spiral", j_max=12)
    """
    evaluation = run_evaluation(controllers, robots, trajectories, **options)
    if out is not None:
        evaluation.write(out, plots=plots, step_records=step_records)
    return evaluation.summary


def _path_infeasible_share(robot: Robot, trajectory: str) -> float:
    """Share of the path's points the cables cannot follow within the current limits."""
    feasible = robot._core.path_feasibility(trajectory)
    return float("nan") if feasible is None else float(1.0 - feasible.mean())


def _nominal_point(robot: Robot) -> np.ndarray:
    """The noise-free point of ``noisy_fixed`` (its ``base``, else the workspace centre)."""
    base = robot.config["trajectories"]["noisy_fixed"]["base"]
    return np.asarray(base if base is not None else robot.workspace.mean(axis=0), dtype=float)


def _episode_cap(robot: Robot, trajectory: str, max_cycles: int | None) -> int:
    """``max_cycles``, or by default a path's whole length and 1000 steps otherwise."""
    if max_cycles is not None:
        return max_cycles
    path = robot.trajectory_path(trajectory)
    return len(path) - 1 if path is not None else _UNBOUNDED_STEPS


#: The per-cable outputs a run records each step (besides the end effector's).
_RECORDED_PER_CABLE = ("current", "tension", "set_speed", "action", "saturated")


def _run_episode(controller: Controller, env: _core.Env, run: Run) -> None:
    """One episode of ``controller`` on ``env`` (reset with the run's seed), recorded in
    ``run``."""
    n, dof = run.n_cables, run.dof
    steps = env.episode_length
    out = env.buffers()  # views, refilled in place by every reset and step
    error = np.empty(steps)
    ee = np.empty((steps, dof))
    target = np.empty((steps, dof))
    per_cable = {name: np.empty((steps, n), dtype=out[name].dtype) for name in _RECORDED_PER_CABLE}
    env.reset(run.seed)
    done = 0
    terminated = False
    while done < steps:
        # Copies: a controller may keep what it was given.
        batch = ObservationBatch(
            observation=out["observation"][None].copy(),
            central_observation=out["central_observation"][None].copy(),
            cable_length=out["cable_length"][None].copy(),
            current=out["current"][None].copy(),
            set_speed=out["set_speed"][None].copy(),
            winding_speed=out["winding_speed"][None].copy(),
            target_position=out["target_position"][None].copy(),
        )
        env.step(_checked_actions(controller, controller.act(batch), n))
        error[done] = out["tracking_error"]
        ee[done] = out["ee_position"]
        target[done] = out["target_position"]
        for name, record in per_cable.items():
            record[done] = out[name]
        done += 1
        terminated, truncated = out["terminated"].item(), out["truncated"].item()
        if terminated or truncated:
            break
    run.status = "terminated" if terminated else "completed"
    run.tracking_error = error[:done]
    run.ee_position = ee[:done]
    run.target_position = target[:done]
    run.current = per_cable["current"][:done]
    run.tension = per_cable["tension"][:done]
    run.set_speed = per_cable["set_speed"][:done]
    run.action = per_cable["action"][:done]
    run.saturated = per_cable["saturated"][:done]


def _checked_actions(controller: Controller, actions: Any, n: int) -> np.ndarray:
    """The controller's (1, n) actions as a contiguous float64 (n,) array, or a clear error."""
    array = np.asarray(actions, dtype=np.float64)
    if array.shape != (1, n):
        raise ValueError(f"controller {controller.name!r} returned actions of shape {array.shape}, expected (1, {n})")
    if not np.isfinite(array).all():
        bad = np.flatnonzero(~np.isfinite(array[0])).tolist()
        raise ValueError(f"controller {controller.name!r} returned non-finite actions for cables {bad}: {array[0, bad].tolist()}")
    return np.ascontiguousarray(array[0])

