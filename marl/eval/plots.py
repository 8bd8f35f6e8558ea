"""Pictures of an evaluation: violin plots of tracking error and current per trajectory
and controller (thesis fig. 4.4-5.6, annotated with the Mann-Whitney marks against the
PID), and overlays of the target and actual paths.

Figures are drawn with matplotlib's object API on the Agg canvas, so they work headless
and leave pyplot's state alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.cbook import violin_stats
from matplotlib.figure import Figure
from scipy.stats import gaussian_kde

if TYPE_CHECKING:
    from marl.eval.harness import Run

__all__ = ["overlay_figure", "violin_figure"]

_DPI = 90


def _colours(controllers: Sequence[str]) -> dict[str, str]:
    palette = [f"C{i}" for i in range(10)]
    return {c: palette[i % len(palette)] for i, c in enumerate(controllers)}


def _kde(values: np.ndarray, coords: np.ndarray) -> np.ndarray:
    """Gaussian kernel density (Scott's bandwidth, as matplotlib's own) of ``values`` at
    ``coords``; scipy's is vectorised, matplotlib's default loops in Python."""
    if np.ptp(values) == 0:
        return np.where(coords == values[0], 1.0, 0.0)
    return gaussian_kde(values)(coords)


def violin_figure(runs: Sequence[Run], marks: pd.DataFrame, title: str, path: Path) -> Path:
    """Tracking error (top) and |current| (bottom) per trajectory (groups) and
    controller (violins), seeds pooled; each non-baseline violin carries its mark."""
    trajectories = list(dict.fromkeys(r.trajectory for r in runs))
    controllers = list(dict.fromkeys(r.controller for r in runs))
    colours = _colours(controllers)
    width = 0.8 / len(controllers)
    fig = Figure(figsize=(max(6.0, 2.2 * len(trajectories) * max(1, len(controllers)) ** 0.5), 6.4), dpi=_DPI)
    ax_error, ax_current = fig.subplots(2, 1, sharex=True)
    for t_index, trajectory in enumerate(trajectories):
        for c_index, controller in enumerate(controllers):
            selected = [r for r in runs if r.trajectory == trajectory and r.controller == controller and r.tracking_error.size]
            if not selected:
                continue
            x = t_index + (c_index - (len(controllers) - 1) / 2) * width
            errors = np.concatenate([r.tracking_error for r in selected]) * 100.0
            currents = np.concatenate([np.abs(r.current).ravel() for r in selected])
            for ax, values in ((ax_error, errors), (ax_current, currents)):
                parts = ax.violin(violin_stats([values], _kde), positions=[x], widths=width * 0.9, showmedians=True)
                for body in parts["bodies"]:
                    body.set_facecolor(colours[controller])
                    body.set_alpha(0.6)
                for line in ("cbars", "cmins", "cmaxes", "cmedians"):
                    parts[line].set_color(colours[controller])
            row = marks[(marks["trajectory"] == trajectory) & (marks["controller"] == controller)] if len(marks) else marks
            if len(row):
                ax_error.annotate(
                    str(row["mark"].iloc[0]), (x, float(np.percentile(errors, 99))), ha="center", va="bottom", fontsize=9
                )
    ax_error.set_ylabel("tracking error (cm)")
    ax_current.set_ylabel("|current| (A)")
    ax_current.set_xticks(range(len(trajectories)), trajectories)
    for ax in (ax_error, ax_current):
        ax.grid(axis="y", alpha=0.3)
    handles = [ax_error.plot([], [], color=colours[c], lw=6, alpha=0.6, label=c)[0] for c in controllers]
    ax_error.legend(handles=handles, loc="upper left", fontsize=8)
    ax_error.set_title(title, fontsize=10)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.94, bottom=0.07, hspace=0.08)  # tight_layout costs a draw
    fig.savefig(path)
    return path


def overlay_figure(runs: Sequence[Run], title: str, path: Path) -> Path:
    """Target path (dashed) and each controller's path per trajectory (first seed):
    the x-z plane, plus the x-y plane for spatial robots."""
    trajectories = list(dict.fromkeys(r.trajectory for r in runs))
    controllers = list(dict.fromkeys(r.controller for r in runs))
    colours = _colours(controllers)
    spatial = runs[0].dof == 3
    planes = [("x", "z", 0, -1), ("x", "y", 0, 1)] if spatial else [("x", "z", 0, 1)]
    fig = Figure(figsize=(3.2 * len(trajectories), 3.0 * len(planes) + 0.6), dpi=_DPI)
    axes = np.atleast_2d(fig.subplots(len(planes), len(trajectories), squeeze=False))
    for col, trajectory in enumerate(trajectories):
        selected = [r for r in runs if r.trajectory == trajectory and r.tracking_error.size]
        first_seed = min((r.seed for r in selected), default=None)
        selected = [r for r in selected if r.seed == first_seed]
        for row, (h_name, v_name, h, v) in enumerate(planes):
            ax = axes[row, col]
            if selected:
                target = selected[0].target_position
                ax.plot(target[:, h], target[:, v], "k--", lw=1.0, label="target")
            for run in selected:
                ax.plot(run.ee_position[:, h], run.ee_position[:, v], color=colours[run.controller], lw=1.0, label=run.controller)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(f"{h_name} (m)")
            ax.set_ylabel(f"{v_name} (m)")
            if row == 0:
                ax.set_title(trajectory, fontsize=10)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.88 if spatial else 0.8, bottom=0.1 if spatial else 0.17, wspace=0.35, hspace=0.35)
    fig.savefig(path)
    return path
