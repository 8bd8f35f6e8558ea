"""Mann-Whitney U tests of every controller against the PID baseline (thesis 4.4.3).

For each evaluation condition, the per-step tracking errors of the baseline (x) and of a
controller (y), pooled over seeds, are compared with ``scipy.stats.mannwhitneyu`` under
both one-sided alternatives. The thesis's notation reads from the controller's side:

- ``-***`` / ``-**`` / ``-*``: alternative "less" holds at p < 0.001 / 0.01 / 0.05: the
  PID's errors are stochastically smaller (the controller is worse);
- ``+***`` / ``+**`` / ``+*``: alternative "greater" holds: the controller's errors are
  stochastically smaller (it beats the PID);
- ``n.s.``: neither at p < 0.05.

:func:`side_by_side` puts every controller's error statistics (median, mean, p95, max,
share of steps over :data:`marl.eval.metrics.ERROR_THRESHOLD_M`, early terminations)
next to the baseline's and the mark, so that no table compares on one statistic alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu

from marl.eval.metrics import ERROR_THRESHOLD_M
from marl.eval.records import Run

__all__ = ["ERROR_STATISTICS", "GROUP_KEYS", "MARK_LEGEND", "compare_to_baseline", "error_statistics", "mark", "side_by_side"]

#: The columns that define one evaluation condition (seeds are pooled).
GROUP_KEYS = ("robot", "trajectory", "j_max", "mass_kg", "dynamics", "pose_noise_m", "anchor_error_m", "fault")

_LEVELS = ((0.001, "***"), (0.01, "**"), (0.05, "*"))

#: The statistics of pooled per-step tracking errors every comparison shows, with their meaning.
ERROR_STATISTICS = {
    "median_m": "median tracking error, m",
    "mean_m": "mean tracking error, m",
    "p95_m": "95th percentile of the tracking error, m",
    "max_m": "largest tracking error, m",
    "over_5cm_share": f"share of steps with a tracking error above {ERROR_THRESHOLD_M * 100:g} cm",
}

#: What a mark means, for captions and table notes.
MARK_LEGEND = (
    "Mann-Whitney U of the per-step errors against the PID's (seeds pooled): `+` the controller's errors are "
    "stochastically smaller, `-` larger, at `*` p < 0.05, `**` p < 0.01, `***` p < 0.001; `n.s.` neither"
)


def mark(p_less: float, p_greater: float) -> str:
    """The thesis's star notation for one comparison (see the module docs)."""
    for level, stars in _LEVELS:
        if p_less < level:
            return "-" + stars
        if p_greater < level:
            return "+" + stars
    return "n.s."


def error_statistics(errors: np.ndarray) -> dict[str, float]:
    """:data:`ERROR_STATISTICS` of one sample of per-step tracking errors (m)."""
    return {
        "median_m": float(np.median(errors)),
        "mean_m": float(errors.mean()),
        "p95_m": float(np.percentile(errors, 95)),
        "max_m": float(errors.max()),
        "over_5cm_share": float((errors > ERROR_THRESHOLD_M).mean()),
    }


def _pool(runs: Sequence[Run]) -> dict[tuple, dict[str, list[Run]]]:
    """Runs with steps by condition (the values of :data:`GROUP_KEYS`) and controller."""
    pooled: dict[tuple, dict[str, list[Run]]] = {}
    for run in runs:
        if run.tracking_error.size:
            key = tuple(run.condition_row()[k] for k in GROUP_KEYS)
            pooled.setdefault(key, {}).setdefault(run.controller, []).append(run)
    return pooled


def _errors(runs: Sequence[Run]) -> np.ndarray:
    return np.concatenate([r.tracking_error for r in runs])


def _test(x: np.ndarray, y: np.ndarray) -> dict[str, float | str]:
    """Both one-sided Mann-Whitney U tests of the baseline's sample ``x`` against ``y``."""
    less = mannwhitneyu(x, y, alternative="less")
    greater = mannwhitneyu(x, y, alternative="greater")
    return {
        "u_statistic": float(less.statistic),
        "p_less": float(less.pvalue),
        "p_greater": float(greater.pvalue),
        "mark": mark(less.pvalue, greater.pvalue),
    }


def compare_to_baseline(runs: Sequence[Run], baseline: str = "pid") -> pd.DataFrame:
    """One row per (condition, controller other than ``baseline``): sample sizes, the U
    statistic of the baseline's sample, both p-values, the mark and both medians. Empty
    when the baseline or no other controller was run."""
    rows = []
    for key, by_controller in _pool(runs).items():
        if baseline not in by_controller:
            continue
        x = _errors(by_controller[baseline])
        for controller, selected in by_controller.items():
            if controller == baseline:
                continue
            y = _errors(selected)
            rows.append(
                dict(zip(GROUP_KEYS, key))
                | {"controller": controller, "baseline": baseline, "n_baseline": x.size, "n_controller": y.size}
                | _test(x, y)
                | {"baseline_median_m": float(np.median(x)), "controller_median_m": float(np.median(y))}
            )
    columns = [*GROUP_KEYS, "controller", "baseline", "n_baseline", "n_controller", "u_statistic", "p_less", "p_greater", "mark", "baseline_median_m", "controller_median_m"]
    return pd.DataFrame(rows, columns=columns)


def side_by_side(runs: Sequence[Run], baseline: str = "pid") -> pd.DataFrame:
    """One row per (condition, controller that ran on it), the baseline included: runs,
    early terminations, :data:`ERROR_STATISTICS` of the per-step errors (seeds pooled),
    and the Mann-Whitney mark and p-values against the baseline (empty on the baseline's
    own rows and where it was not run)."""
    rows = []
    for key, by_controller in _pool(runs).items():
        x = _errors(by_controller[baseline]) if baseline in by_controller else None
        for controller, selected in by_controller.items():
            y = _errors(selected)
            test = _test(x, y) if x is not None and controller != baseline else {}
            rows.append(
                dict(zip(GROUP_KEYS, key))
                | {"controller": controller, "runs": len(selected), "terminated": sum(r.terminated for r in selected)}
                | error_statistics(y)
                | {"mark": test.get("mark", ""), "p_less": test.get("p_less", float("nan")), "p_greater": test.get("p_greater", float("nan"))}
            )
    columns = [*GROUP_KEYS, "controller", "runs", "terminated", *ERROR_STATISTICS, "mark", "p_less", "p_greater"]
    return pd.DataFrame(rows, columns=columns)
