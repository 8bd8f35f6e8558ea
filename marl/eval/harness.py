"""The evaluation harness: every controller on every condition, through one code path.

A *condition* is one robot variant (name, end-effector mass, dynamics model, anchor
error, cable failures), one trajectory, one pose-estimation error and one seed. :func:`run_evaluation` runs every
controller on every combination (the full product of the lists it is given) and returns
an :class:`Evaluation` holding the per-step records; :func:`evaluate` does the same and
returns the summary table, writing every artefact when given a folder.

Episodes are stepped through the core directly, not the PettingZoo dict layer: every run
of an evaluation is a row of one ``marl._core.BatchGroup``. A PID's runs on one robot
variant and trajectory share a batch, their PIDs acting inside the core: all PID runs go
to their ends in one core call, one task per run. Any other controller's run is a batch of
one whose actions come from the controller's ``act`` (:class:`marl.eval.ObservationBatch`
of one env; see :class:`_Member` for why not more); those runs step together, one core
call per step. Controllers with state (``stateless = False``) run one run at a time. The
core records each run's outputs; a run's records equal those of the same run stepped
alone (tests/test_eval.py).
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

import marl
from marl import _core
from marl._util import deep_merge
from marl.envs.spec import EnvSpec, check_integer, check_seed
from marl.eval.artifacts import Evaluation
from marl.eval.controllers import Controller, IncompatibleRobotError, ObservationBatch, PIDController, as_controller
from marl.eval.faults import NO_FAULT, failure_time, fault_id, fault_overrides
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
    faults: str | Sequence[str] = NO_FAULT,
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
        faults: cable-failure conditions, each ``cable_K:KIND@TIME`` (KIND ``break``,
            ``stuck`` or ``weak``; several joined by ``,``) or ``"none"``
            (:mod:`marl.eval.faults`, docs/faults.md).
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
    fault_list = [str(f) for f in _as_list(faults, "faults")]
    fault_settings = {f: fault_overrides(f) for f in fault_list}  # parse errors before any robot is built

    # Build (and so validate) every robot variant and env before running anything; a
    # controller that reads another observation layout gets the same robot with that layout.
    layouts = sorted({c.observation_layout for c in resolved if c.observation_layout is not None})
    variants = []
    for robot_name, mass, model, anchors, fault in itertools.product(
        _as_list(robots, "robots"), _as_list(masses, "masses"), _as_list(dynamics, "dynamics"), anchor_list, fault_list
    ):
        overrides = deep_merge(robot_overrides or {}, _robot_overrides(mass, model, j_max, anchors))
        overrides = deep_merge(overrides, fault_settings[fault])
        robot = Robot(robot_name, **overrides)
        by_layout = {robot.observation_layout: robot}
        for layout in layouts:
            if layout not in by_layout:
                by_layout[layout] = Robot(robot_name, **deep_merge(overrides, {"observation": {"layout": layout}}))
        specs = {}
        for layout, r in by_layout.items():
            specs[layout] = {t: EnvSpec.build(r, _REWARD_MODE, t, _episode_cap(r, t, max_cycles)) for t in trajectory_list}
            for spec in specs[layout].values():
                spec.core_env(0)  # the robot's own checks of the trajectory (a recorded track's file, ...)
        variants.append(_Variant(
            robot=robot, by_layout=by_layout, specs=specs, anchor_error=anchors, fault=fault,
            infeasible={t: _path_infeasible_shares(robot, t, failure_time(fault)) for t in trajectory_list},
            target_floors={t: _target_current_floor(robot, t, anchors, fault) for t in trajectory_list},
        ))

    jobs = [
        _Job(controller, variant, trajectory, noise, seed)
        for variant in variants
        for trajectory in trajectory_list
        for noise in noise_list
        for seed in seed_list
        for controller in resolved
    ]
    runs = [_new_run(job) for job in jobs]
    started = time.perf_counter()
    with tqdm(total=len(jobs), desc="evaluate", unit="run", disable=not progress, file=sys.stderr) as bar:
        for wave in _waves(jobs, runs):
            members = []
            for member in wave:
                if member.core_pid:
                    members.append(member)
                    continue
                (run,) = member.runs
                try:
                    member.controller.reset(member.spec.robot, seeds=(run.seed,), pose_noise_std=run.pose_noise_m)
                except IncompatibleRobotError as error:
                    if on_incompatible == "raise":
                        raise
                    run.status, run.message = "incompatible", str(error)
                    bar.update(1)
                else:
                    members.append(member)
            _run_together(members, bar)
    for job, run in zip(jobs, runs):
        if _floor_bounds_current(job.robot, run.anchor_error_m, run.fault):
            run.current_floor_a, run.current_floor_within_limits_a = _current_floors(job.robot, run.ee_position)
    elapsed = time.perf_counter() - started

    config = {
        "marl_version": marl.__version__,
        "controllers": {c.name: c.describe() for c in resolved},
        "robots": list(dict.fromkeys(v.robot.name for v in variants)),
        "trajectories": trajectory_list,
        "masses_kg": sorted({v.robot.mass for v in variants}),
        "dynamics": sorted({v.robot.dynamics for v in variants}),
        "pose_noise_m": noise_list,
        "anchor_error_m": anchor_list,
        "faults": fault_list,
        "seeds": seed_list,
        "j_max": j_max,
        "max_cycles": max_cycles,
        "robot_overrides": dict(robot_overrides or {}),
        "reward_mode": _REWARD_MODE,
    }
    robot_yaml = {
        f"{v.robot.name}__m{v.robot.mass:g}__{v.robot.dynamics}" + (f"__ae{v.anchor_error:g}" if v.anchor_error else "")
        + fault_id(v.fault): v.robot.to_yaml()
        for v in variants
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


def _path_infeasible_shares(robot: Robot, trajectory: str, fault_time: float) -> tuple[float, float]:
    """Share of the path's points the cables cannot follow within the current limits, and
    share of those from the first failure at ``fault_time`` s on (NaN without one) that the
    remaining cables cannot hold (the env's per-step check: the episode ends only there).
    The core counts the robot's scheduled failures from their steps."""
    feasible = robot._core.path_feasibility(trajectory)
    if feasible is None:
        return float("nan"), float("nan")
    # Point i is the target of control step i, the step a failure at i dt acts in.
    after = np.arange(feasible.size) * robot.dt >= fault_time - 1e-9 * robot.dt
    holdable = robot._core.path_holdability(trajectory)[after] if after.any() else None
    return float(1.0 - feasible.mean()), float("nan") if holdable is None else float(1.0 - holdable.mean())


def _floor_bounds_current(robot: Robot, anchor_error: float, fault: str) -> bool:
    """Whether the core's path current floor bounds the current of a run: ideal cables
    (an elastic drum's inertia takes current too), all cables working, and the simulated
    anchors where ``robot`` has them."""
    return robot.dynamics == "ideal" and anchor_error == 0.0 and fault == NO_FAULT


def _target_current_floor(robot: Robot, trajectory: str, anchor_error: float, fault: str) -> tuple[float, float]:
    """The mean current floors along the target's path, with tensions >= 0 and within the
    current limits (NaN without a path or where the floor bounds nothing)."""
    path = robot.trajectory_path(trajectory)
    if path is None or not _floor_bounds_current(robot, anchor_error, fault):
        return float("nan"), float("nan")
    return tuple(_finite_mean(robot.path_current_floor(path, within_limits=w)) for w in (False, True))


def _current_floors(robot: Robot, positions: np.ndarray) -> tuple[float, float]:
    """The mean current floors along a run's recorded positions, their two ends left out
    (no acceleration is known there); NaN for runs of fewer than three steps."""
    if len(positions) < 3:
        return float("nan"), float("nan")
    return tuple(_finite_mean(robot.path_current_floor(positions, within_limits=w)[1:-1]) for w in (False, True))


def _finite_mean(floor: np.ndarray) -> float:
    """The mean over the points that have a floor (NaN where none has: no tensions within
    the limits produce the force anywhere)."""
    finite = floor[np.isfinite(floor)]
    return float(finite.mean()) if finite.size else float("nan")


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


@dataclass
class _Variant:
    """One robot variant of an evaluation: the robot, its copies for the observation
    layouts other controllers read, their env specs per trajectory, and what the core says
    of each trajectory's path on it."""

    robot: Robot
    by_layout: dict[str, Robot]
    specs: dict[str, dict[str, EnvSpec]]
    anchor_error: float
    fault: str
    #: Per trajectory: :func:`_path_infeasible_shares`.
    infeasible: dict[str, tuple[float, float]]
    #: Per trajectory: :func:`_target_current_floor`.
    target_floors: dict[str, tuple[float, float]]


@dataclass
class _Job:
    """One run to make: a controller on a variant, trajectory, pose-estimation error and seed."""

    controller: Controller
    variant: _Variant
    trajectory: str
    pose_noise: float
    seed: int

    @property
    def layout(self) -> str:
        """The observation layout the controller reads (the robot's own if it reads any)."""
        return self.controller.observation_layout or self.variant.robot.observation_layout

    @property
    def robot(self) -> Robot:
        return self.variant.by_layout[self.layout]

    @property
    def spec(self) -> EnvSpec:
        return self.variant.specs[self.layout][self.trajectory]


def _new_run(job: _Job) -> Run:
    """The record of ``job`` before it runs: its condition and what the core says of its path."""
    robot, spec = job.robot, job.spec
    infeasible, target_floor = job.variant.infeasible[job.trajectory], job.variant.target_floors[job.trajectory]
    return Run(
        controller=job.controller.name,
        robot=robot.name,
        n_cables=robot.n_cables,
        dof=robot.dof,
        trajectory=spec.trajectory,
        j_max=int(robot.config["trajectories"]["spiral"]["j_max"]) if spec.trajectory == "spiral" else None,
        mass_kg=robot.mass,
        dynamics=robot.dynamics,
        pose_noise_m=job.pose_noise,
        seed=job.seed,
        dt=robot.dt,
        anchor_error_m=job.variant.anchor_error,
        nominal_point=_nominal_point(robot) if spec.trajectory == "noisy_fixed" else None,
        path_infeasible_share=infeasible[0],
        path_unholdable_after_fault_share=infeasible[1],
        target_current_floor_a=target_floor[0],
        target_current_floor_within_limits_a=target_floor[1],
        fault=job.variant.fault,
        fault_time_s=failure_time(job.variant.fault),
    )


#: The outputs a run records each step.
_RECORDED = ("tracking_error", "ee_position", "target_position", "current", "tension", "set_speed", "action", "saturated")


@dataclass
class _Member:
    """Runs that one core batch steps: every run of a PID on one robot variant and
    trajectory (one row each, the core's PIDs driving them), or one run of any other
    controller (whose ``act`` gets that run's batch of one: torch's matrix products round
    differently for other batch sizes, so a batch of several would change its numbers)."""

    controller: Controller
    spec: EnvSpec
    runs: list[Run]

    @property
    def core_pid(self) -> bool:
        return _runs_in_core(self.controller)


def _runs_in_core(controller: Controller) -> bool:
    """Whether the core's PID can stand in for ``controller``: a PIDController whose
    ``act`` is the shipped one (a subclass that overrides ``act`` runs through it)."""
    return isinstance(controller, PIDController) and type(controller).act is PIDController.act


def _waves(jobs: list[_Job], runs: list[Run]) -> list[list[_Member]]:
    """The members stepped together, wave by wave: the PIDs' and stateless controllers'
    in the first; a controller with state runs one run per wave."""
    pid_members: dict[tuple[int, int], _Member] = {}
    waves: list[list[_Member]] = [[]]
    stateful_runs: dict[int, int] = {}
    for job, run in zip(jobs, runs):
        controller, spec = job.controller, job.spec
        if _runs_in_core(controller):
            key = (id(controller), id(spec))
            if key not in pid_members:
                pid_members[key] = _Member(controller, spec, [])
                waves[0].append(pid_members[key])
            pid_members[key].runs.append(run)
            continue
        wave = 0
        if not controller.stateless:
            wave = stateful_runs[id(controller)] = stateful_runs.get(id(controller), -1) + 1
        while len(waves) <= wave:
            waves.append([])
        waves[wave].append(_Member(controller, spec, [run]))
    return waves


def _observation_batch(out: dict[str, np.ndarray]) -> ObservationBatch:
    """What a controller sees before the next step (copies: it may keep them)."""
    return ObservationBatch(
        observation=out["observation"].copy(),
        central_observation=out["central_observation"].copy(),
        cable_length=out["cable_length"].copy(),
        current=out["current"].copy(),
        set_speed=out["set_speed"].copy(),
        winding_speed=out["winding_speed"].copy(),
        target_position=out["target_position"].copy(),
        fault_kind=out["fault_kind"].copy(),
    )


def _run_together(members: list[_Member], bar: tqdm) -> None:
    """Every run of ``members`` from its seed to its episode's end through one
    ``_core.BatchGroup``, which records the outputs a run keeps: first every PID run in one
    core call (the core's PIDs acting inside it, one task per run), then the other
    controllers' runs together, one core call per step, their actions from each
    controller's ``act`` on its run's batch of one."""
    if not members:
        return
    group = _core.BatchGroup(record=_RECORDED)
    for member in members:
        pid = [(member.controller.core_settings(run.pose_noise_m), run.seed) for run in member.runs] if member.core_pid else None
        spec = member.spec
        group.add(spec.robot._core, spec.reward_mode, spec.trajectory, spec.max_cycles, len(member.runs), pid)
    group.reset([[run.seed for run in member.runs] for member in members])
    group.run_pid_episodes()
    bar.update(sum(len(member.runs) for member in members if member.core_pid))
    views = {k: group.buffers(k) for k, member in enumerate(members) if not member.core_pid}
    running = len(views)
    while running:
        actions: list[np.ndarray | None] = [None] * len(members)
        for k, out in views.items():
            if not (out["terminated"][0] or out["truncated"][0]):
                controller = members[k].controller
                actions[k] = _checked_actions(controller, controller.act(_observation_batch(out)), members[k].spec.robot.n_cables)
        still_running = group.step(actions)
        bar.update(running - still_running)
        running = still_running
    for k, member in enumerate(members):
        history, terminated = group.history(k), group.buffers(k)["terminated"]
        for row, run in enumerate(member.runs):
            run.status = "terminated" if terminated[row] else "completed"
            run.tracking_error = history["tracking_error"][row]
            run.ee_position = history["ee_position"][row]
            run.target_position = history["target_position"][row]
            run.current = history["current"][row]
            run.tension = history["tension"][row]
            run.set_speed = history["set_speed"][row]
            run.action = history["action"][row]
            run.saturated = history["saturated"][row]


def _checked_actions(controller: Controller, actions: Any, n: int) -> np.ndarray:
    """The controller's (1, n) actions as a contiguous float64 array, or a clear error."""
    array = np.asarray(actions, dtype=np.float64)
    if array.shape != (1, n):
        raise ValueError(f"controller {controller.name!r} returned actions of shape {array.shape}, expected (1, {n})")
    if not np.isfinite(array).all():
        bad = np.flatnonzero(~np.isfinite(array[0])).tolist()
        raise ValueError(f"controller {controller.name!r} returned non-finite actions for cables {bad}: {array[0, bad].tolist()}")
    return np.ascontiguousarray(array)
