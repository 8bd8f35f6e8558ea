"""Mann-Whitney U tests of every controller against the PID baseline (thesis 4.4.3).

For each evaluation condition, the per-step tracking errors of the baseline (x) and of a
controller (y), pooled over seeds, are compared with ``scipy.stats.mannwhitneyu`` under
both one-sided alternatives. The thesis's notation reads from the controller's side:

- ``-***`` / ``-**`` / ``-*``: alternative "less" holds at p < 0.001 / 0.01 / 0.05: the
  PID's errors are stochastically smaller (the controller is worse);
- ``+***`` / ``+**`` / ``+*``: alternative "greater" holds: the controller's errors are
  stochastically smaller (it beats the PID);
- ``n.s.``: neither at p < 0.05.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu

if TYPE_CHECKING:
    from marl.eval.harness import Run

__all__ = ["GROUP_KEYS", "compare_to_baseline", "mark"]

#: The columns that define one evaluation condition (seeds are pooled).
GROUP_KEYS = ("robot", "trajectory", "j_max", "mass_kg", "dynamics", "pose_noise_m", "anchor_error_m")

_LEVELS = ((0.001, "***"), (0.01, "**"), (0.05, "*"))


def mark(p_less: float, p_greater: float) -> str:
    """The thesis's star notation for one comparison (see the module docs)."""
    for level, stars in _LEVELS:
        if p_less < level:
            return "-" + stars
        if p_greater < level:
            return "+" + stars
    return "n.s."


def compare_to_baseline(runs: Sequence[Run], baseline: str = "pid") -> pd.DataFrame:
    """One row per (condition, controller other than ``baseline``): sample sizes, the U
    statistic of the baseline's sample, both p-values, the mark and both medians. Empty
    when the baseline or no other controller was run."""
    pooled: dict[tuple, dict[str, list[np.ndarray]]] = {}
    for run in runs:
        if run.tracking_error.size:
            key = tuple(run.condition_row()[k] for k in GROUP_KEYS)
            pooled.setdefault(key, {}).setdefault(run.controller, []).append(run.tracking_error)
    rows = []
    for key, by_controller in pooled.items():
        if baseline not in by_controller:
            continue
        x = np.concatenate(by_controller[baseline])
        for controller, samples in by_controller.items():
            if controller == baseline:
                continue
            y = np.concatenate(samples)
            less = mannwhitneyu(x, y, alternative="less")
            greater = mannwhitneyu(x, y, alternative="greater")
            rows.append(
                dict(zip(GROUP_KEYS, key))
                | {
                    "controller": controller,
                    "baseline": baseline,
                    "n_baseline": x.size,
                    "n_controller": y.size,
                    "u_statistic": float(less.statistic),
                    "p_less": float(less.pvalue),
                    "p_greater": float(greater.pvalue),
                    "mark": mark(less.pvalue, greater.pvalue),
                    "baseline_median_m": float(np.median(x)),
                    "controller_median_m": float(np.median(y)),
                }
            )
    columns = [*GROUP_KEYS, "controller", "baseline", "n_baseline", "n_controller", "u_statistic", "p_less", "p_greater", "mark", "baseline_median_m", "controller_median_m"]
    return pd.DataFrame(rows, columns=columns)
