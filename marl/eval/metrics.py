"""Per-run metrics of the evaluation protocol (``docs/results.md``, design evaluation.md).

Every number is computed from the per-step records the core reported; nothing here
evaluates the robot model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from marl.eval.records import Run

__all__ = ["ERROR_THRESHOLD_M", "METRIC_COLUMNS", "summarize_run"]

#: Tracking error above which a step counts as off the path, m: the report's default
#: pass bound on a run's mean error (``marl.eval.report.DEFAULT_ERROR_BOUND_M``), so the
#: share of steps over it shows how much of a run a mean within the bound can hide.
#: Column names spell it (``error_over_5cm_share``): rename them with it.
ERROR_THRESHOLD_M = 0.05

#: Metric columns of ``summary.csv``, with their meaning.
METRIC_COLUMNS = {
    "steps": "control steps run",
    "terminated": "the episode ended early (end effector left the workspace)",
    "error_mean_m": "mean tracking error |X_target - X|, m",
    "error_median_m": "median tracking error, m",
    "error_p95_m": "95th percentile of the tracking error, m",
    "error_max_m": "largest tracking error, m",
    "error_over_5cm_share": f"share of steps with a tracking error above {ERROR_THRESHOLD_M * 100:g} cm",
    "error_nominal_mean_m": "noisy_fixed only: mean distance to the target's noise-free point, m",
    "error_before_fault_median_m": "median tracking error up to the first cable failure, m (NaN without one)",
    "error_after_fault_median_m": "median tracking error after the first cable failure, m (NaN without one, or "
    "when the run ended before it)",
    "current_mean_a": "mean |i| over steps and cables, A",
    "current_peak_a": "largest |i| of a step and cable, A",
    "current_floor_a": "the least mean current that moves the end effector along the path the run took, with "
    "tensions >= 0 (the core's path current floor, model.md §8): current_mean_a above it is internal tension, "
    "cables pulling against each other; NaN for elastic cables, cable failures and anchor errors, where it bounds "
    "nothing",
    "current_floor_within_limits_a": "the same with the tensions of the current limits: the least a controller "
    "whose currents stay inside them draws (a step's current drifts out of them as the winding speed changes, so "
    "this is no strict bound), averaged over the points where such tensions exist",
    "target_current_floor_a": "current_floor_a along the target's path: what a controller that tracks it exactly "
    "draws at least (NaN for targets without a path)",
    "target_current_floor_within_limits_a": "current_floor_within_limits_a along the target's path",
    "energy_a2s": "energy proxy: sum over steps and cables of i^2 dt, A^2 s",
    "saturation_share": "share of (step, cable) commands the current limits changed",
    "zero_tension_share": "share of (step, cable) measurements with zero tension (a cable not pulling)",
    "smoothness_rps": "command smoothness: mean |u_t - u_t-1| of the applied set speeds, rps",
    "path_infeasible_share": "share of the target path's points whose acceleration needs more force than the current "
    "limits give (no controller can follow them exactly; NaN for targets without a path)",
    "path_unholdable_after_fault_share": "share of the path's points from the first cable failure on where the "
    "remaining cables cannot hold the end effector (the env's wrench check; 0: the rest of the path stays wrench "
    "feasible; NaN without a failure)",
}


def summarize_run(run: Run) -> dict[str, Any]:
    """One row of ``summary.csv``: the run's condition and its metrics (NaN where the run
    has no steps, e.g. a controller that cannot drive the robot)."""
    row: dict[str, Any] = run.condition_row()
    e = run.tracking_error
    if e.size == 0:
        return (
            row
            | {"steps": 0, "terminated": False}
            | {k: float("nan") for k in list(METRIC_COLUMNS)[2:]}
            | {"path_infeasible_share": run.path_infeasible_share,
               "path_unholdable_after_fault_share": run.path_unholdable_after_fault_share,
               "target_current_floor_a": run.target_current_floor_a,
               "target_current_floor_within_limits_a": run.target_current_floor_within_limits_a}
        )
    current = run.current
    after = run.after_fault
    failed = not np.isnan(run.fault_time_s)
    smoothness = float(np.abs(np.diff(run.set_speed, axis=0)).mean()) if len(run.set_speed) > 1 else 0.0
    return row | {
        "steps": int(e.size),
        "terminated": bool(run.terminated),
        "error_mean_m": float(e.mean()),
        "error_median_m": float(np.median(e)),
        "error_p95_m": float(np.percentile(e, 95)),
        "error_max_m": float(e.max()),
        "error_over_5cm_share": float((e > ERROR_THRESHOLD_M).mean()),
        "error_nominal_mean_m": (
            float(np.linalg.norm(run.ee_position - run.nominal_point, axis=1).mean())
            if run.nominal_point is not None
            else float("nan")
        ),
        "error_before_fault_median_m": float(np.median(e[~after])) if failed and (~after).any() else float("nan"),
        "error_after_fault_median_m": float(np.median(e[after])) if failed and after.any() else float("nan"),
        "current_mean_a": float(np.abs(current).mean()),
        "current_peak_a": float(np.abs(current).max()),
        "current_floor_a": run.current_floor_a,
        "current_floor_within_limits_a": run.current_floor_within_limits_a,
        "target_current_floor_a": run.target_current_floor_a,
        "target_current_floor_within_limits_a": run.target_current_floor_within_limits_a,
        "energy_a2s": float((current**2).sum() * run.dt),
        "saturation_share": float(run.saturated.mean()),
        "zero_tension_share": float((run.tension <= 0.0).mean()),
        "smoothness_rps": smoothness,
        "path_infeasible_share": run.path_infeasible_share,
        "path_unholdable_after_fault_share": run.path_unholdable_after_fault_share,
    }
