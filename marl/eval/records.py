"""The record of one evaluation run: its condition and per-step data.

A module of its own, below everything that reads runs (metrics, statistics, pictures,
artefacts) and the harness that fills them, so that none of them imports another in a
circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from marl.eval.faults import NO_FAULT, fault_id

__all__ = ["Run"]


@dataclass
class Run:
    """One controller on one condition: the condition and the per-step records (one row
    per control step, after the step)."""

    controller: str
    robot: str
    n_cables: int
    dof: int
    trajectory: str
    j_max: int | None
    mass_kg: float
    dynamics: str
    pose_noise_m: float
    seed: int
    dt: float
    #: Largest anchor offset per coordinate of the simulated robot, m (drawn from the
    #: seed; controllers know the nominal anchors): thesis table 5.1's parameter errors.
    anchor_error_m: float = 0.0
    #: noisy_fixed: the target's noise-free point (robot coordinates); None otherwise.
    nominal_point: np.ndarray | None = None
    #: Share of the target path's points whose acceleration needs more force than the
    #: current limits give (the core's path feasibility); NaN for targets without a path.
    path_infeasible_share: float = float("nan")
    #: Share of the path's points from the first failure on where the remaining cables
    #: cannot hold the end effector (the env's per-step wrench check; 0: the remaining
    #: path stays wrench feasible); NaN without a failure.
    path_unholdable_after_fault_share: float = float("nan")
    #: The current floors of the target's path (the core's path current floor, model.md
    #: §8, averaged over the path), A: the least mean current over the cables that moves
    #: the end effector along it with tensions >= 0, and with the tensions of the current
    #: limits. NaN for targets without a path and where the floor bounds nothing (below).
    target_current_floor_a: float = float("nan")
    target_current_floor_within_limits_a: float = float("nan")
    #: The same along the path the run took (its recorded positions): what the run's mean
    #: current has above them is internal tension, cables pulling against each other. NaN
    #: where the floor bounds nothing: elastic cables (the drums' inertia takes current
    #: too), cable failures, anchors off their nominal places.
    current_floor_a: float = float("nan")
    current_floor_within_limits_a: float = float("nan")
    #: The cable-failure condition (``cable_3:break@2.0``, :mod:`marl.eval.faults`) and
    #: when its first failure happens, s (NaN for ``none``).
    fault: str = NO_FAULT
    fault_time_s: float = float("nan")
    status: str = "completed"  # completed | terminated | incompatible
    message: str = ""
    tracking_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ee_position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    target_position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    current: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    tension: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    set_speed: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    action: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    saturated: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))

    @property
    def terminated(self) -> bool:
        return self.status == "terminated"

    @property
    def after_fault(self) -> np.ndarray:
        """Per step, whether it reports the state after the first failure (all False
        without one). Step s reports the state at s dt; a failure at T acts in the step
        that starts at T."""
        return np.arange(1, self.tracking_error.size + 1) * self.dt > self.fault_time_s + 1e-9 * self.dt

    def condition_row(self) -> dict[str, Any]:
        """The columns that identify this run in every table."""
        return {
            "controller": self.controller,
            "robot": self.robot,
            "n_cables": self.n_cables,
            "trajectory": self.trajectory,
            "j_max": self.j_max,
            "mass_kg": self.mass_kg,
            "dynamics": self.dynamics,
            "pose_noise_m": self.pose_noise_m,
            "anchor_error_m": self.anchor_error_m,
            "fault": self.fault,
            "seed": self.seed,
            "status": self.status,
        }

    @property
    def run_id(self) -> str:
        """A file-name-safe identifier of the run."""
        trajectory = self.trajectory if self.j_max is None else f"{self.trajectory}{self.j_max}"
        anchors = f"__ae{self.anchor_error_m:g}" if self.anchor_error_m else ""
        return (
            f"{self.controller}__{self.robot}__{trajectory}__m{self.mass_kg:g}__{self.dynamics}"
            f"__pn{self.pose_noise_m:g}{anchors}{fault_id(self.fault)}__s{self.seed}"
        )

    def steps_frame(self) -> pd.DataFrame:
        """Per-step records as a table: time, end-effector and target coordinates, error,
        and per cable current, tension, applied set speed, action and saturation."""
        axes = ("x", "z") if self.dof == 2 else ("x", "y", "z")
        steps = self.tracking_error.size
        columns: dict[str, Any] = {"step": np.arange(1, steps + 1), "t_s": np.arange(1, steps + 1) * self.dt}
        columns |= {f"ee_{a}_m": self.ee_position[:, i] for i, a in enumerate(axes)}
        columns |= {f"target_{a}_m": self.target_position[:, i] for i, a in enumerate(axes)}
        columns["error_m"] = self.tracking_error
        for name, values in (
            ("current_a", self.current),
            ("tension_n", self.tension),
            ("set_speed_rps", self.set_speed),
            ("action", self.action),
            ("saturated", self.saturated.astype(np.int8)),
        ):
            columns |= {f"{name}_{k}": values[:, k] for k in range(self.n_cables)}
        return pd.DataFrame(columns)
