"""Workspace analysis of a cable robot: where it can hold its end effector, where its
cables interfere, how stiff it is.

The Rust core evaluates every check on a grid (:func:`analyze`); this module only
presents the arrays, saves them and draws them (:func:`plot`). The checks are those the
environments run every step (``docs/model.md`` §8):

- **wrench-feasible**: cable tensions within the limits implied by the current limits
  hold the end effector against gravity (and produce every force of the robot's
  ``checks.required_wrench`` box);
- **capacity margin** (N): how much more force the cables could produce in the weakest
  direction (negative where infeasible), from the hyperplane-shifting method;
- **interference-free**: no two cables that may interfere come closer than two cable
  radii; ``min_cable_distance`` is the smallest centre-line distance (m);
- **collision-free**: no cable crosses the end-effector body, nothing touches an obstacle;
- **stiffness** (N/m): the smallest translational stiffness c lambda_min(sum n n^T) of the
  cables (thesis fig. 2.3), with c = ``elastic.cable_stiffness``.

Example::

    import marl.workspace
    m = marl.workspace.analyze("cdpr4", resolution=0.05)
    m.wrench_feasible.mean()          # share of the workspace that can be held
    marl.workspace.plot(m).savefig("cdpr4.png")
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from marl import _core
from marl.robot import Robot

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["METHODS", "WorkspaceMap", "analyze", "capacity_margin", "check_pose", "plot", "wrench_feasible"]

#: Ways to decide wrench feasibility: the closed form, or one LP per pose (Clarabel).
METHODS: tuple[str, ...] = ("hyperplane", "lp")

_QUANTITIES = (
    "wrench_feasible",
    "capacity_margin",
    "interference_free",
    "min_cable_distance",
    "collision_free",
    "stiffness",
)


@dataclass(frozen=True)
class WorkspaceMap:
    """Every check on a grid of end-effector positions.

    Arrays have one axis per entry of ``axes`` (``("x", "z")`` for a planar robot,
    ``("x", "y", "z")`` for a spatial one, two of them for a plane), indexed like
    ``coordinates``: ``wrench_feasible[i, j]`` is the pose ``(coordinates["x"][i],
    coordinates["z"][j])``.
    """

    robot: str
    resolution: float
    method: str
    axes: tuple[str, ...]
    coordinates: dict[str, np.ndarray]
    #: (axis, value) of the plane a spatial robot was cut in, or None.
    plane: tuple[str, float] | None
    wrench_feasible: np.ndarray
    capacity_margin: np.ndarray
    interference_free: np.ndarray
    min_cable_distance: np.ndarray
    collision_free: np.ndarray
    stiffness: np.ndarray
    #: Workspace and target box of the robot, [[min...], [max...]] in its coordinates.
    workspace: np.ndarray
    target_box: np.ndarray
    robot_axes: tuple[str, ...]
    #: The robot's scheduled failures the map is after (``cable_3 break``; broken cables
    #: take no part, weak ones hold with their lowered limit); empty for the intact robot.
    failures: tuple[str, ...] = ()

    @property
    def shape(self) -> tuple[int, ...]:
        return self.wrench_feasible.shape

    def summary(self) -> dict[str, float]:
        """Shares of the grid (0-1) that pass each check, and stiffness statistics."""
        usable = self.wrench_feasible & self.interference_free & self.collision_free
        return {
            "points": float(self.wrench_feasible.size),
            "wrench_feasible": float(self.wrench_feasible.mean()),
            "interference_free": float(self.interference_free.mean()),
            "collision_free": float(self.collision_free.mean()),
            "usable": float(usable.mean()),
            "stiffness_min_n_per_m": float(self.stiffness.min()),
            "stiffness_median_n_per_m": float(np.median(self.stiffness)),
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write every array, the coordinates and the metadata to an ``.npz`` file."""
        path = Path(path)
        arrays = {name: getattr(self, name) for name in _QUANTITIES}
        arrays.update({f"coordinate_{axis}": values for axis, values in self.coordinates.items()})
        np.savez_compressed(
            path,
            robot=self.robot,
            resolution=self.resolution,
            method=self.method,
            axes=np.array(self.axes),
            plane_axis="" if self.plane is None else self.plane[0],
            plane_value=np.nan if self.plane is None else self.plane[1],
            workspace=self.workspace,
            target_box=self.target_box,
            failures=np.array(self.failures, dtype=str),
            **arrays,
        )
        return path

    def slice(self, axis: str, value: float) -> WorkspaceMap:
        """The plane of a 3D map nearest to ``axis = value`` (e.g. ``("y", 1.5)``)."""
        if len(self.axes) != 3:
            raise ValueError(f"only a 3D map can be sliced; this one has axes {self.axes}")
        if axis not in self.axes:
            raise ValueError(f"axis must be one of {self.axes}, got {axis!r}")
        dim = self.axes.index(axis)
        coords = self.coordinates[axis]
        index = int(np.argmin(np.abs(coords - value)))
        arrays = {name: np.take(getattr(self, name), index, axis=dim) for name in _QUANTITIES}
        return WorkspaceMap(
            robot=self.robot,
            resolution=self.resolution,
            method=self.method,
            axes=tuple(a for a in self.axes if a != axis),
            coordinates={a: c for a, c in self.coordinates.items() if a != axis},
            plane=(axis, float(coords[index])),
            workspace=self.workspace,
            target_box=self.target_box,
            robot_axes=self.robot_axes,
            failures=self.failures,
            **arrays,
        )


def _robot(robot: str | os.PathLike[str] | Robot) -> Robot:
    return robot if isinstance(robot, Robot) else Robot(robot)


def _plane(plane: Any) -> tuple[str, float] | None:
    if plane is None:
        return None
    if isinstance(plane, Mapping):
        if len(plane) != 1:
            raise ValueError(f"plane must name one axis, e.g. {{'y': 1.5}}, got {dict(plane)!r}")
        plane = next(iter(plane.items()))
    if isinstance(plane, str) and "=" in plane:
        axis, _, value = plane.partition("=")
        plane = (axis.strip(), value)
    if not (isinstance(plane, Sequence) and len(plane) == 2):
        raise ValueError(f"plane must be (axis, value), {{axis: value}} or 'axis=value', got {plane!r}")
    axis, value = plane
    try:
        value = float(value)
    except (TypeError, ValueError) as error:
        raise ValueError(f"plane value must be a number, got {value!r}") from error
    return str(axis), value


def analyze(
    robot: str | os.PathLike[str] | Robot,
    resolution: float = 0.05,
    plane: Any = None,
    *,
    method: str = "hyperplane",
    progress: bool | Any = True,
) -> WorkspaceMap:
    """Evaluate every check on a grid over the robot's workspace.

    Args:
        robot: a shipped robot name, a YAML path or a :class:`marl.Robot`.
        resolution: grid spacing, m. The grid is centred in the workspace box.
        plane: for spatial robots, map only one plane: ``("y", 1.5)``, ``{"y": 1.5}``
            or ``"y=1.5"``; None maps the whole box (a 3D grid).
        method: ``"hyperplane"`` (closed form, fast) or ``"lp"`` (one linear programme
            per pose, slower) for ``wrench_feasible``; the capacity margin always comes
            from the closed form.

    A robot with scheduled failures (``marl.Robot("cdpr8", faults={"scheduled": [{"cable": 3,
    "kind": "break", "time": 0.0}]})``) is mapped after all of them, whatever their times:
    where the remaining cables can hold the end effector (by hyperplane shifting only).
        progress: show a progress bar (True), none (False), or a tqdm bar to update.

    Raises:
        marl.ConfigError: a bad resolution, plane or method.
    """
    robot = _robot(robot)
    if method not in METHODS:
        raise _core.ConfigError(f"`method`: must be one of {METHODS}, got {method!r}")
    plane = _plane(plane)
    # A bar of this module's own opens at the core's first report, after the core
    # validated the resolution and plane; a caller's bar (any other ``progress``) is used as is.
    owned = progress is True
    shown = progress is not False and progress is not None  # identity: a tqdm bar compares oddly
    bar = progress if shown and not owned else None
    callback = None
    if shown:

        def callback(done: int, total: int) -> None:
            nonlocal bar
            if bar is None:
                from tqdm import tqdm

                bar = tqdm(desc=f"workspace {robot.name}", unit="pose")
            if bar.total != total:
                bar.reset(total=total)
            bar.update(done - bar.n)

    try:
        raw = _core.workspace_map(robot._core, float(resolution), plane, method, callback)
    finally:
        if owned and bar is not None:
            bar.close()
    axes = tuple(raw["axes"])
    return WorkspaceMap(
        robot=robot.name,
        resolution=float(resolution),
        method=method,
        axes=axes,
        coordinates=dict(zip(axes, raw["coordinates"])),
        plane=plane,
        workspace=robot.workspace,
        target_box=robot.target_box,
        robot_axes=("x", "z") if robot.dof == 2 else ("x", "y", "z"),
        failures=tuple(f"cable_{f['cable']} {f['kind']}" for f in robot.config["faults"]["scheduled"]),
        **{name: raw[name] for name in _QUANTITIES},
    )


def wrench_feasible(
    robot: str | os.PathLike[str] | Robot,
    position: Sequence[float],
    *,
    wrench: tuple[Sequence[float], Sequence[float]] | None = None,
    method: str = "lp",
) -> bool:
    """Whether tensions within the limits hold the end effector at ``position``.

    ``wrench`` = (min, max) is a box of net forces (N, robot coordinates) the cables
    must also be able to produce; by default the robot's ``checks.required_wrench`` (none:
    holding the weight only). ``method``: ``"lp"`` (Clarabel) or ``"hyperplane"``.
    """
    robot = _robot(robot)
    if method not in METHODS:
        raise _core.ConfigError(f"`method`: must be one of {METHODS}, got {method!r}")
    return robot._core.wrench_feasible(_coords(position), method, _wrench(wrench))


def capacity_margin(
    robot: str | os.PathLike[str] | Robot,
    position: Sequence[float],
    *,
    wrench: tuple[Sequence[float], Sequence[float]] | None = None,
) -> float:
    """Capacity margin (N) at ``position``: positive inside the wrench-feasible workspace."""
    return _robot(robot)._core.capacity_margin(_coords(position), _wrench(wrench))


def check_pose(robot: str | os.PathLike[str] | Robot, position: Sequence[float]) -> dict[str, Any]:
    """Every per-step check at ``position`` (the keys of the env's infos, plus
    ``closest_pair``: the interfering or closest pair of cables)."""
    return _robot(robot)._core.check_pose(_coords(position))


def _coords(values: Any) -> list[float]:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"position must be a 1-D array of coordinates, got shape {array.shape}")
    return array.tolist()


def _wrench(wrench: Any) -> tuple[list[float], list[float]] | None:
    if wrench is None:
        return None
    if len(wrench) != 2:
        raise ValueError(f"wrench must be (min, max), got {wrench!r}")
    return _coords(wrench[0]), _coords(wrench[1])


# -- pictures ------------------------------------------------------------------------


#: Percentiles of a map's values that bound its colour scale: a few extreme poses (a
#: singular corner, a pair of cables meeting at an anchor) must not flatten the rest.
_ROBUST_PERCENTILES = (1.0, 99.0)
_PANEL_WIDTH_IN = 4.2


def plot(workspace_map: WorkspaceMap, planes: Sequence[tuple[str, float]] | None = None) -> Figure:
    """Draw a map: one row per plane, columns capacity margin (feasible where >= 0,
    black contour; red below 0, green above, centred at 0), smallest cable distance
    (log scale; interference in red, body or obstacle collisions in grey, named in the
    title where the plane has them) and stiffness. Colour scales span the 1st to 99th percentile of the plane's values (the colour
    bars' arrows mark values beyond). A 3D map is cut in ``planes`` (default: the x-z
    plane through the workspace centre, the x-y plane through the target box centre and
    the x-y plane 0.1 m under the top of the workspace, where the top cables flatten)."""
    from matplotlib.figure import Figure

    m = workspace_map
    if len(m.axes) == 3:
        if planes is None:
            ws, tb = m.workspace, m.target_box
            planes = [("y", float(ws[:, 1].mean())), ("z", float(tb[:, 2].mean())), ("z", float(ws[1, 2] - 0.1))]
        rows = [m.slice(axis, value) for axis, value in planes]
    else:
        rows = [m]
    # Rows as tall as their widest-to-tallest plane needs (equal aspect), plus labels.
    aspect = max(np.ptp(r.coordinates[r.axes[1]]) / max(np.ptp(r.coordinates[r.axes[0]]), 1e-9) for r in rows)
    figure = Figure(figsize=(15, len(rows) * (_PANEL_WIDTH_IN * min(aspect, 1.5) + 1.3) + 0.6), dpi=100, layout="constrained")
    axes = figure.subplots(len(rows), 3, squeeze=False)
    for row, plane_map in zip(axes, rows):
        _draw_row(row, plane_map)
    summary = m.summary()
    figure.suptitle(
        f"{m.robot}{' after ' + ', '.join(m.failures) if m.failures else ''}: wrench-feasible {100 * summary['wrench_feasible']:.1f} %, interference-free "
        f"{100 * summary['interference_free']:.1f} %, collision-free {100 * summary['collision_free']:.1f} % "
        f"of {int(summary['points'])} poses ({m.resolution:g} m grid, {m.method})"
    )
    return figure


def _robust_range(values: np.ndarray, keep_signs: bool = False) -> tuple[float, float, str]:
    """(low, high, colour bar ``extend``) of finite ``values`` from the robust percentiles;
    with ``keep_signs``, a sign the values take stays in the range, however few take it."""
    finite = values[np.isfinite(values)]
    low, high = (float(v) for v in np.percentile(finite, _ROBUST_PERCENTILES))
    if keep_signs:
        low = float(finite.min()) if finite.min() < 0.0 <= low else low
        high = float(finite.max()) if finite.max() > 0.0 >= high else high
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max", (True, True): "both"}
    return low, high, extend[(bool(finite.min() < low), bool(finite.max() > high))]


def _margin_scale(low: float, high: float):
    """(norm, colour map, ticks) of the capacity margin: red-yellow-green centred at 0 N,
    ticks on both sides of 0 when the values are (only one half of the map otherwise)."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap, Normalize, TwoSlopeNorm
    from matplotlib.ticker import MaxNLocator

    cmap = colormaps["RdYlGn"]
    if low < 0.0 < high:
        below = [t for t in MaxNLocator(3).tick_values(low, 0.0) if low <= t < 0.0]
        above = [t for t in MaxNLocator(4).tick_values(0.0, high) if 0.0 < t <= high]
        return TwoSlopeNorm(0.0, low, high), cmap, [*below, 0.0, *above]
    if low >= 0.0:
        return Normalize(0.0, max(high, 1e-6)), ListedColormap(cmap(np.linspace(0.5, 1.0, 128))), None
    return Normalize(min(low, -1e-6), 0.0), ListedColormap(cmap(np.linspace(0.0, 0.5, 128))), None


def _draw_row(row, m: WorkspaceMap) -> None:
    from matplotlib.colors import LogNorm

    h_axis, v_axis = m.axes
    h, v = m.coordinates[h_axis], m.coordinates[v_axis]
    extent = (h[0] - m.resolution / 2, h[-1] + m.resolution / 2, v[0] - m.resolution / 2, v[-1] + m.resolution / 2)
    where = "" if m.plane is None else f", {m.plane[0]} = {m.plane[1]:.2f} m"

    def show(ax, values, title, *, note="", bar=True, extend="neither", ticks=None, **style):
        image = ax.imshow(values.T, origin="lower", extent=extent, aspect="equal", interpolation="nearest", **style)
        ax.set_title("\n".join(filter(None, [title + where, note])), fontsize=10)
        ax.set_xlabel(f"{h_axis} (m)")
        ax.set_ylabel(f"{v_axis} (m)")
        _draw_box(ax, m, h_axis, v_axis)
        if bar:
            ax.figure.colorbar(image, ax=ax, shrink=0.85, extend=extend, ticks=ticks)
        return image

    margin = m.capacity_margin
    if np.isfinite(margin).any():
        low, high, extend = _robust_range(margin, keep_signs=True)
        norm, cmap, ticks = _margin_scale(low, high)
        values = np.where(np.isfinite(margin), margin, low)
        show(row[0], values, "capacity margin (N)", extend=extend, ticks=ticks, cmap=cmap, norm=norm)
        if np.nanmin(margin) < 0.0 < np.nanmax(margin):
            row[0].contour(h, v, margin.T, levels=[0.0], colors="k", linewidths=1.0)
    else:
        show(row[0], np.zeros_like(m.stiffness), "no capacity margin", bar=False, cmap="Greys", vmin=0, vmax=1)

    distance = np.where(np.isfinite(m.min_cable_distance), m.min_cable_distance, np.nan)
    if np.isfinite(distance).any():
        distance = np.maximum(distance, 1e-4)  # touching cables (0 m) on the log scale
        # The scale of the poses drawn in colour: interfering ones are painted red over it.
        coloured = m.interference_free & np.isfinite(distance)
        shown = distance[coloured] if coloured.any() else distance
        low, high, extend = _robust_range(shown)
        notes = []
        if high < 1.5 * low:  # a nearly constant distance: a decade around it, not its noise
            notes.append(f"about {np.median(shown):.2g} m everywhere")
            low, high = low / 3.0, high * 3.0
        notes += [text for text, mask in (("red: interference", m.interference_free), ("grey: collision", m.collision_free)) if not mask.all()]
        title = "smallest cable distance (m)"
        show(row[1], distance, title, note=", ".join(notes), extend=extend, cmap="viridis", norm=LogNorm(vmin=low, vmax=high))
    else:
        show(row[1], np.zeros_like(m.stiffness), "no cable pair can interfere", bar=False, cmap="Greys", vmin=0, vmax=1)
    _overlay(row[1], ~m.interference_free, extent, color=(0.85, 0.0, 0.0, 0.9))
    _overlay(row[1], ~m.collision_free, extent, color=(0.3, 0.3, 0.3, 0.8))

    stiffness = m.stiffness / 1000.0
    low, high, extend = _robust_range(stiffness)
    show(row[2], stiffness, "translational stiffness (kN/m)", extend=extend, cmap="viridis", vmin=low, vmax=max(high, low + 1e-9))


def _overlay(ax, mask: np.ndarray, extent, color) -> None:
    if mask.any():
        rgba = np.zeros((*mask.T.shape, 4))
        rgba[mask.T] = color
        ax.imshow(rgba, origin="lower", extent=extent, aspect="equal", interpolation="nearest")


def _draw_box(ax, m: WorkspaceMap, h_axis: str, v_axis: str) -> None:
    """Outline the target box (dashed) in the plot's plane, if the plane cuts it."""
    if m.plane is not None:
        axis = m.robot_axes.index(m.plane[0])
        if not m.target_box[0, axis] <= m.plane[1] <= m.target_box[1, axis]:
            return
    hi, vi = m.robot_axes.index(h_axis), m.robot_axes.index(v_axis)
    (h0, v0), (h1, v1) = m.target_box[0, [hi, vi]], m.target_box[1, [hi, vi]]
    ax.plot([h0, h1, h1, h0, h0], [v0, v0, v1, v1, v0], "k--", linewidth=0.8, label="target box")
