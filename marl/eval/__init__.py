"""Evaluation of controllers on the thesis's protocol (design: docs/results.md).

- :mod:`marl.eval.controllers`: one interface (``reset(robot)`` / ``act(batch)``) for the
  PID baseline, shared actuator-level and centralised torch policies, and any callable;
- :mod:`marl.eval.harness`: :func:`evaluate` / :func:`run_evaluation` run every controller
  on every combination of robot, mass, dynamics, trajectory, pose-estimation error,
  cable failure and seed, through the core;
- :mod:`marl.eval.metrics`, :mod:`marl.eval.stats`, :mod:`marl.eval.plots`: the metrics,
  the Mann-Whitney tests against the PID, the pictures;
- :mod:`marl.eval.records`: :class:`Run`, one controller on one condition;
- :mod:`marl.eval.faults`: cable-failure conditions (``cable_3:break@2.0``, docs/faults.md);
- :mod:`marl.eval.artifacts`: :class:`Evaluation` (the runs and their settings) and the
  files it writes;
- :mod:`marl.eval.report`: the robustness table (thesis table 5.1) from written results.
"""

from marl.eval.artifacts import Evaluation
from marl.eval.controllers import (
    ActuatorPolicy,
    CallableController,
    CentralPolicy,
    Controller,
    IncompatibleRobotError,
    ObservationBatch,
    PIDController,
    as_controller,
    controller_from_spec,
)
from marl.eval.harness import DEFAULT_TRAJECTORIES, evaluate, run_evaluation
from marl.eval.records import Run
from marl.eval.stats import compare_to_baseline, mark

__all__ = [
    "DEFAULT_TRAJECTORIES",
    "ActuatorPolicy",
    "CallableController",
    "CentralPolicy",
    "Controller",
    "Evaluation",
    "IncompatibleRobotError",
    "ObservationBatch",
    "PIDController",
    "Run",
    "as_controller",
    "compare_to_baseline",
    "controller_from_spec",
    "evaluate",
    "mark",
    "run_evaluation",
]
