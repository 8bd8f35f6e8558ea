"""Pictures of an evaluation: violin plots of tracking error and current per trajectory
and controller (thesis fig. 4.4-5.6, annotated with the Mann-Whitney marks against the
PID), and overlays of the target and actual paths.

Figures are drawn with matplotlib's object API on the Agg canvas, so they work headless
and leave pyplot's state alone. Every figure is at least :data:`MIN_SIZE_IN` and uses
constrained layout, so titles, labels and the legends (outside the axes) are never cut.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.cbook import violin_stats
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter
from scipy.stats import gaussian_kde

from marl.eval.records import Run
from marl.eval.stats import MARK_LEGEND

__all__ = ["MIN_SIZE_IN", "fault_violin_figure", "fault_violin_plot", "overlay_figure", "overlay_plot", "violin_figure", "violin_plot"]

_DPI = 100
#: Smallest figure, inches (640 x 480 pixels): a one-trajectory picture keeps its labels.
MIN_SIZE_IN = (6.4, 4.8)
#: Errors below this are drawn at it on the logarithmic error axis, cm (0.1 mm).
_ERROR_FLOOR_CM = 0.01
_LEGEND_WIDTH_IN = 1.6


def _figure(width: float, height: float) -> Figure:
    return Figure(figsize=(max(width, MIN_SIZE_IN[0]), max(height, MIN_SIZE_IN[1])), dpi=_DPI, layout="constrained")


def _wrap(text: str, figure: Figure, fontsize: float) -> str:
    """``text`` broken into lines that fit the figure's width (about 0.55 em a character)."""
    return textwrap.fill(text, width=max(20, int(figure.get_figwidth() * 72 / (0.55 * fontsize))))


def _colours(controllers: Sequence[str]) -> dict[str, str]:
    palette = [f"C{i}" for i in range(10)]
    return {c: palette[i % len(palette)] for i, c in enumerate(controllers)}


def _kde(values: np.ndarray, coords: np.ndarray) -> np.ndarray:
    """Gaussian kernel density (Scott's bandwidth, as matplotlib's own) of ``values`` at
    ``coords``; scipy's is vectorised, matplotlib's default loops in Python."""
    if np.ptp(values) == 0:
        return np.where(coords == values[0], 1.0, 0.0)
    return gaussian_kde(values)(coords)


def _log_violin_stats(values: np.ndarray) -> dict:
    """Violin statistics of positive ``values`` with the density estimated in log10
    space (where a log axis shows it), mapped back to the values' units."""
    stats = violin_stats([np.log10(values)], _kde)[0]
    for key in ("coords", "mean", "median", "min", "max"):
        stats[key] = 10.0 ** stats[key]
    return stats


def violin_plot(runs: Sequence[Run], marks: pd.DataFrame, title: str) -> Figure:
    """Tracking error (top, log scale) and |current| (bottom) per trajectory (groups) and
    controller (violins), seeds pooled; each non-baseline violin carries its mark just
    above its largest error, explained under the figure."""
    trajectories = list(dict.fromkeys(r.trajectory for r in runs))
    controllers = list(dict.fromkeys(r.controller for r in runs))
    colours = _colours(controllers)
    width = 0.8 / len(controllers)
    fig = _figure(2.2 * len(trajectories) * max(1, len(controllers)) ** 0.5 + _LEGEND_WIDTH_IN, 6.8)
    ax_error, ax_current = fig.subplots(2, 1, sharex=True)
    ax_error.set_yscale("log")
    clipped = False
    for t_index, trajectory in enumerate(trajectories):
        for c_index, controller in enumerate(controllers):
            selected = [r for r in runs if r.trajectory == trajectory and r.controller == controller and r.tracking_error.size]
            if not selected:
                continue
            x = t_index + (c_index - (len(controllers) - 1) / 2) * width
            errors = np.concatenate([r.tracking_error for r in selected]) * 100.0
            clipped |= bool((errors < _ERROR_FLOOR_CM).any())
            error_stats = _log_violin_stats(np.maximum(errors, _ERROR_FLOOR_CM))
            currents = np.concatenate([np.abs(r.current).ravel() for r in selected])
            for ax, stats in ((ax_error, error_stats), (ax_current, violin_stats([currents], _kde)[0])):
                parts = ax.violin([stats], positions=[x], widths=width * 0.9, showmedians=True)
                for body in parts["bodies"]:
                    body.set_facecolor(colours[controller])
                    body.set_alpha(0.6)
                for line in ("cbars", "cmins", "cmaxes", "cmedians"):
                    parts[line].set_color(colours[controller])
            row = marks[(marks["trajectory"] == trajectory) & (marks["controller"] == controller)] if len(marks) else marks
            if len(row):
                # A few points above the whisker's end, whatever the scale.
                ax_error.annotate(
                    str(row["mark"].iloc[0]), (x, error_stats["max"]), xytext=(0, 3), textcoords="offset points",
                    ha="center", va="bottom", fontsize=8,
                )
    ax_error.margins(y=0.15)  # in log space: room for the marks above the tallest violin
    ax_error.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    ax_error.set_ylabel("tracking error (cm, log scale)")
    ax_current.set_ylabel("|current| (A)")
    ax_current.set_xticks(range(len(trajectories)), trajectories)
    for ax in (ax_error, ax_current):
        ax.grid(axis="y", alpha=0.3)
    handles = [Line2D([], [], color=colours[c], lw=6, alpha=0.6, label=c) for c in controllers]
    fig.legend(handles=handles, loc="outside right center", fontsize=8, title="controller", title_fontsize=8)
    fig.suptitle(_wrap(title, fig, 10), fontsize=10)
    notes = []
    if len(marks):
        notes.append("Marks: " + MARK_LEGEND.replace("`", "") + ".")
    if clipped:
        notes.append(f"Errors under {_ERROR_FLOOR_CM:g} cm are drawn at {_ERROR_FLOOR_CM:g} cm.")
    if notes:
        fig.supxlabel(_wrap(" ".join(notes), fig, 8), fontsize=8, ha="left", x=0.01)
    return fig


def fault_violin_plot(runs: Sequence[Run], title: str) -> Figure:
    """Tracking error before (left half, light) and after (right half, dark) the first
    cable failure, per trajectory (groups) and controller, the runs of every failure
    condition pooled (log scale); the share of runs that finished under each pair."""
    runs = [r for r in runs if r.tracking_error.size and r.after_fault.any()]
    trajectories = list(dict.fromkeys(r.trajectory for r in runs))
    controllers = list(dict.fromkeys(r.controller for r in runs))
    colours = _colours(controllers)
    width = 0.8 / max(len(controllers), 1)
    fig = _figure(2.2 * len(trajectories) * max(1, len(controllers)) ** 0.5 + _LEGEND_WIDTH_IN, 4.8)
    ax = fig.subplots()
    ax.set_yscale("log")
    for t_index, trajectory in enumerate(trajectories):
        for c_index, controller in enumerate(controllers):
            selected = [r for r in runs if r.trajectory == trajectory and r.controller == controller]
            if not selected:
                continue
            x = t_index + (c_index - (len(controllers) - 1) / 2) * width
            for side, alpha, pick in (("low", 0.35, lambda r: ~r.after_fault), ("high", 0.8, lambda r: r.after_fault)):
                errors = np.concatenate([r.tracking_error[pick(r)] for r in selected]) * 100.0
                if not errors.size:
                    continue
                stats = _log_violin_stats(np.maximum(errors, _ERROR_FLOOR_CM))
                parts = ax.violin([stats], positions=[x], widths=width * 0.9, showmedians=True, side=side)
                for body in parts["bodies"]:
                    body.set_facecolor(colours[controller])
                    body.set_alpha(alpha)
                for line in ("cbars", "cmins", "cmaxes", "cmedians"):
                    parts[line].set_color(colours[controller])
            finished = sum(not r.terminated for r in selected)
            ax.annotate(f"{finished}/{len(selected)}", (x, 0), xycoords=("data", "axes fraction"), xytext=(0, 3),
                        textcoords="offset points", ha="center", va="bottom", fontsize=7)
    ax.margins(y=0.12)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    ax.set_ylabel("tracking error (cm, log scale)")
    ax.set_xticks(range(len(trajectories)), trajectories)
    ax.grid(axis="y", alpha=0.3)
    handles = [Line2D([], [], color=colours[c], lw=6, alpha=0.6, label=c) for c in controllers]
    fig.legend(handles=handles, loc="outside right center", fontsize=8, title="controller", title_fontsize=8)
    fig.suptitle(_wrap(title, fig, 10), fontsize=10)
    fig.supxlabel(
        _wrap("Each violin: left half (light) before the failure, right half (dark) after it; runs of every failure "
              "condition pooled. Under each: runs that finished / runs.", fig, 8),
        fontsize=8, ha="left", x=0.01,
    )
    return fig


def fault_violin_figure(runs: Sequence[Run], title: str, path: Path) -> Path:
    """:func:`fault_violin_plot` written to ``path``."""
    fault_violin_plot(runs, title).savefig(path)
    return path


def violin_figure(runs: Sequence[Run], marks: pd.DataFrame, title: str, path: Path) -> Path:
    """:func:`violin_plot` written to ``path``."""
    violin_plot(runs, marks, title).savefig(path)
    return path


def overlay_plot(runs: Sequence[Run], title: str) -> Figure:
    """Target path (dashed) and each controller's path per trajectory (first seed with
    steps): the x-z plane, plus the x-y plane for spatial robots."""
    trajectories = list(dict.fromkeys(r.trajectory for r in runs))
    controllers = list(dict.fromkeys(r.controller for r in runs))
    colours = _colours(controllers)
    spatial = runs[0].dof == 3
    planes = [("x", "z", 0, -1), ("x", "y", 0, 1)] if spatial else [("x", "z", 0, 1)]
    fig = _figure(3.2 * len(trajectories) + _LEGEND_WIDTH_IN, 3.0 * len(planes) + 0.8)
    axes = fig.subplots(len(planes), len(trajectories), squeeze=False)
    for col, trajectory in enumerate(trajectories):
        selected = [r for r in runs if r.trajectory == trajectory and r.tracking_error.size]
        first_seed = min((r.seed for r in selected), default=None)
        selected = [r for r in selected if r.seed == first_seed]
        for row, (h_name, v_name, h, v) in enumerate(planes):
            ax = axes[row, col]
            if selected:
                target = selected[0].target_position
                ax.plot(target[:, h], target[:, v], "k--", lw=1.0, zorder=3)  # over the paths that hide it
            for run in selected:
                ax.plot(run.ee_position[:, h], run.ee_position[:, v], color=colours[run.controller], lw=1.0)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(f"{h_name} (m)")
            ax.set_ylabel(f"{v_name} (m)")
            if row == 0:
                ax.set_title(trajectory, fontsize=10)
    handles = [Line2D([], [], color="k", ls="--", lw=1.0, label="target")]
    handles += [Line2D([], [], color=colours[c], lw=1.0, label=c) for c in controllers]
    fig.legend(handles=handles, loc="outside right center", fontsize=8)
    seed = min(r.seed for r in runs)
    fig.suptitle(_wrap(f"{title}; paths of seed {seed}", fig, 10), fontsize=10)
    return fig


def overlay_figure(runs: Sequence[Run], title: str, path: Path) -> Path:
    """:func:`overlay_plot` written to ``path``."""
    overlay_plot(runs, title).savefig(path)
    return path
