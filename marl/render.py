"""Matplotlib pictures of a cable robot, for the environments' ``render()``.

:class:`Renderer` keeps the robot's recent states and draws the latest one: the frame,
the workspace and target box, the anchors, the cables coloured by tension, the end
effector, the target and their traces. Planar robots are drawn in their (x, z) plane;
spatial ones in 3D or in one orthographic projection (``"xz"``, ``"xy"``, ``"yz"``).

Pictures are drawn with Agg, off-screen, so rendering works without a display.
``"human"`` opens a window only when matplotlib's backend is interactive; with any
other backend it draws off-screen and shows nothing.
"""

from __future__ import annotations

import math
import numbers
import os
import time
from collections import deque
from itertools import product
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib import colormaps
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import offset_copy
from mpl_toolkits.axes_grid1 import make_axes_locatable
from mpl_toolkits.mplot3d.art3d import Line3D, Line3DCollection

if TYPE_CHECKING:
    from marl.robot import Robot

__all__ = ["RENDER_MODES", "Renderer", "views"]

RENDER_MODES: tuple[str, ...] = ("human", "rgb_array")

# Coordinate indices that a projection of a spatial (x, y, z) robot shows.
_PROJECTIONS: dict[str, tuple[int, int]] = {"xz": (0, 2), "xy": (0, 1), "yz": (1, 2)}
_DPI = 100  # of a 640 x 480 picture; scaled with the size of others
_MIN_DPI = 20
_MARGIN = 0.15  # m of empty space around the frame
_CMAP = "viridis"


def views(dof: int) -> tuple[str, ...]:
    """The views a robot with ``dof`` coordinates can be drawn in; the first is the default."""
    return ("xz",) if dof == 2 else ("3d", *_PROJECTIONS)


class Renderer:
    """Draws one robot's latest recorded state with matplotlib.

    Args:
        robot: the robot to draw.
        render_mode: ``"rgb_array"`` (:meth:`render` returns the picture) or
            ``"human"`` (:meth:`render` shows it in a window, at most ``fps`` frames
            per second, where matplotlib's backend is interactive).
        view: ``"xz"`` for planar robots; ``"3d"`` (default), ``"xz"``, ``"xy"`` or
            ``"yz"`` for spatial ones.
        width, height: picture size in pixels.
        trace_length: how many recent states the end-effector and target traces show.
        fps: the most frames per second a ``"human"`` window shows.

    Raises:
        ValueError: an unknown ``render_mode`` or ``view``, or a size, trace length or
            frame rate out of range.
    """

    def __init__(
        self,
        robot: Robot,
        render_mode: str,
        *,
        view: str | None = None,
        width: int = 640,
        height: int = 480,
        trace_length: int = 300,
        fps: float = 25.0,
    ) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {list(RENDER_MODES)}, got {render_mode!r}")
        valid_views = views(robot.dof)
        view = valid_views[0] if view is None else view
        if view not in valid_views:
            raise ValueError(
                f"view must be one of {list(valid_views)} for {robot.name} (dof={robot.dof}), got {view!r}"
            )
        for name, value, least in (("width", width, 1), ("height", height, 1), ("trace_length", trace_length, 0)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
                raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")
        if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not 0 < fps < math.inf:
            raise ValueError(f"fps must be a positive finite number, got {fps!r}")

        self.robot = robot
        self.render_mode = render_mode
        self.view = view
        self.fps = float(fps)
        self._3d = view == "3d"
        self._dims = list(range(robot.dof)) if self._3d or robot.dof == 2 else list(_PROJECTIONS[view])
        self._ee_trace: deque[np.ndarray] = deque(maxlen=int(trace_length))
        self._target_trace: deque[np.ndarray] = deque(maxlen=int(trace_length))
        self._latest: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._records = 0
        self._first_step = 0
        self._last_frame = -math.inf  # when the window last showed a frame; -inf: never
        self._figure: Figure | None = None
        self._background: Any = None  # the static picture, for _blit
        self._window = render_mode == "human" and _interactive_backend()
        self._build(int(width), int(height))

    # -- state -----------------------------------------------------------------------

    def reset(self, first_step: int = 0) -> None:
        """Forget the recorded states (a new episode begins); the next state recorded is
        step ``first_step`` (1 for records that start after the first step)."""
        self._ee_trace.clear()
        self._target_trace.clear()
        self._latest = None
        self._records = 0
        self._first_step = int(first_step)

    def record(self, ee_position: np.ndarray, target_position: np.ndarray, tension: np.ndarray) -> None:
        """Keep one state: end-effector centre and target (m, length ``dof``) and cable
        tensions (N, length ``n_cables``). The first state after :meth:`reset` is
        step 0. Draws nothing, so it is cheap enough to call every step.

        Raises:
            ValueError: an input of the wrong shape.
        """
        ee = _vector("ee_position", ee_position, self.robot.dof)
        target = _vector("target_position", target_position, self.robot.dof)
        tension = _vector("tension", tension, self.robot.n_cables)
        self._ee_trace.append(ee)
        self._target_trace.append(target)
        self._latest = (ee, target, tension)
        self._records += 1

    # -- drawing ---------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """Draw the latest recorded state (the start pose, slack, if none since reset).

        Returns:
            ``"rgb_array"``: the picture, an array (height, width, 3) of uint8.
            ``"human"``: None, after showing the picture.

        Raises:
            RuntimeError: the renderer was closed.
        """
        figure = self._current_figure()
        self._update()
        if self._window:
            self._show(figure)
            return None
        self._blit(figure)
        if self.render_mode == "rgb_array":
            return np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()
        return None

    def _blit(self, figure: Figure) -> None:
        """Draw off-screen: the static picture once, then only the changing artists on a
        copy of it (a full draw, with all its tick and text layout, is many times slower)."""
        canvas = figure.canvas
        if self._background is None:
            # The title is hidden by emptying it: matplotlib would place an invisible
            # title off the figure.
            title = self._title.get_text()
            self._title.set_text("")
            for artist in self._moving:
                artist.set_visible(False)
            canvas.draw()
            self._background = canvas.copy_from_bbox(figure.bbox)
            for artist in self._moving:
                artist.set_visible(True)
            self._title.set_text(title)
        else:
            canvas.restore_region(self._background)
        for artist in self._moving:
            if isinstance(artist, Line3DCollection):
                artist.do_3d_projection()  # a full 3D draw would do it; draw_artist does not
            self._axes.draw_artist(artist)
        self._axes.draw_artist(self._title)

    def _show(self, figure: Figure) -> None:
        """Update the window; full draws, since its user may resize or rotate it."""
        import matplotlib.pyplot as plt

        # A window the user has closed stays closed: rendering then shows nothing.
        if not plt.fignum_exists(figure.number):
            return
        if self._last_frame == -math.inf:
            figure.canvas.manager.show()
        figure.canvas.draw_idle()
        # Run the GUI event loop (so the window repaints) until the next frame is due.
        wait = self._last_frame + 1.0 / self.fps - time.perf_counter()
        figure.canvas.start_event_loop(max(wait, 1e-3))
        self._last_frame = time.perf_counter()

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the picture of the latest recorded state to ``path`` as PNG.

        Raises:
            RuntimeError: the renderer was closed.
        """
        figure = self._current_figure()
        self._update()
        figure.savefig(path, format="png", dpi=figure.dpi)

    def close(self) -> None:
        """Release the figure and close its window, if any; calling it again does nothing."""
        if self._figure is not None and self._window:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
        self._figure = None

    def _current_figure(self) -> Figure:
        if self._figure is None:
            raise RuntimeError("the renderer is closed")
        return self._figure

    def _build(self, width: int, height: int) -> None:
        """Create the figure and every artist once; frames only update their data."""
        robot = self.robot
        # Scaling the dpi with the picture keeps the layout (laid out for 640 x 480 at
        # 100 dpi) and the text in proportion at any size; fonts need some pixels, though.
        # A quarter pixel more, so that inches * dpi cannot round down to one pixel short.
        dpi = max(_DPI * min(width / 640, height / 480), _MIN_DPI)
        size = ((width + 0.25) / dpi, (height + 0.25) / dpi)
        if self._window:
            import matplotlib.pyplot as plt

            figure = plt.figure(figsize=size, dpi=dpi)
            figure.canvas.manager.set_window_title(f"marl: {robot.name}")
        else:
            figure = Figure(figsize=size, dpi=dpi)
            FigureCanvasAgg(figure)
        self._figure = figure

        frame = robot.frame[:, self._dims]
        names = "xyz" if robot.dof == 3 else "xz"
        labels = [f"{names[k]} (m)" for k in self._dims]
        if self._3d:
            ax = figure.add_axes((0.0, 0.12, 0.84, 0.8), projection="3d")
            ax.set_box_aspect(tuple(np.ptp(frame, axis=0) + 2 * _MARGIN), zoom=1.05)
            ax.locator_params(nbins=5)  # fewer ticks: the default ones crowd the short axes
            ax.view_init(elev=20, azim=-60)
            ax.set_zlim(frame[0, 2] - _MARGIN, frame[1, 2] + _MARGIN)
            ax.set_zlabel(labels[2])
            colorbar_axes = figure.add_axes((0.87, 0.25, 0.025, 0.6))
        else:
            figure.subplots_adjust(left=0.1, right=0.88, bottom=0.24, top=0.92)
            ax = figure.add_subplot()
            ax.set_aspect("equal")
            # Divided off the main axes, the colorbar keeps the height of the equal-aspect plot.
            colorbar_axes = make_axes_locatable(ax).append_axes("right", size="2.5%", pad=0.12)
        ax.set_xlim(frame[0, 0] - _MARGIN, frame[1, 0] + _MARGIN)
        ax.set_ylim(frame[0, 1] - _MARGIN, frame[1, 1] + _MARGIN)
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        self._axes = ax

        self._lines(_box_edges(robot.frame[:, self._dims]), colors="0.35", linewidths=1.5, label="frame")
        self._lines(
            _box_edges(robot.workspace[:, self._dims]),
            colors="0.6",
            linewidths=1.0,
            linestyles="--",
            label="workspace",
        )
        self._lines(
            _box_edges(robot.target_box[:, self._dims]),
            colors="tab:red",
            linewidths=1.0,
            linestyles=":",
            alpha=0.6,
            label="target box",
        )
        self._plot(robot.anchors, "s", color="black", markersize=5, label="anchors")
        nothing = _EMPTY[robot.dof]
        trace = {"linewidth": 1.0, "alpha": 0.7}
        self._ee_trail = self._plot(nothing, "-", color="tab:blue", **trace, label="end-effector trace")
        self._target_trail = self._plot(nothing, "--", color="tab:red", **trace, label="target trace")
        self._cables = self._lines(
            np.zeros((robot.n_cables, 2, len(self._dims))),
            cmap=colormaps[_CMAP],
            norm=Normalize(*robot.tension_limits),
            linewidths=2.0,
            label="cables",
        )
        self._cables.set_array(np.zeros(robot.n_cables))
        figure.colorbar(self._cables, cax=colorbar_axes, label="tension (N)")

        half = robot.end_effector_half_extents[self._dims]
        self._ee_outline: LineCollection | None = None
        self._ee_point: Line2D | None = None
        if np.any(half > 0):
            self._ee_edges = _box_edges(np.stack([-half, half]))
            self._ee_outline = self._lines(self._ee_edges, colors="black", linewidths=1.5, label="end effector")
        else:
            self._ee_point = self._plot(nothing, "o", color="black", markersize=6, label="end effector")
        self._target = self._plot(nothing, "x", color="tab:red", markersize=9, markeredgewidth=2.0, label="target")
        self._title = ax.set_title("")
        # What _blit draws over the static picture, in this order (then the title).
        self._moving: list[Artist] = [
            self._ee_trail,
            self._target_trail,
            self._cables,
            self._ee_outline if self._ee_outline is not None else self._ee_point,
            self._target,
        ]
        if self._3d:
            place = {"loc": "lower center", "bbox_to_anchor": (0.45, 0.0), "bbox_transform": figure.transFigure}
        else:
            # Under the x-axis label, wherever the equal aspect puts the axes.
            below = offset_copy(ax.transAxes, figure, y=-36, units="points")
            place = {"loc": "upper center", "bbox_to_anchor": (0.5, 0.0), "bbox_transform": below}
        ax.legend(**place, ncol=4, fontsize="small", frameon=False)

    def _lines(self, segments: np.ndarray, **style: Any) -> LineCollection:
        """Add a collection of line segments (shape (k, 2, 2 or 3)) to the axes."""
        if self._3d:
            lines: LineCollection = Line3DCollection(segments, **style)
            self._axes.add_collection3d(lines)
        else:
            lines = LineCollection(segments, **style)
            self._axes.add_collection(lines, autolim=False)
        return lines

    def _plot(self, points: np.ndarray, fmt: str, **style: Any) -> Line2D:
        """Add a line or markers through ``points`` (robot coordinates, shape (k, dof))."""
        return self._axes.plot(*points[:, self._dims].T, fmt, **style)[0]

    def _set_points(self, line: Line2D, points: np.ndarray) -> None:
        """Move a line from :meth:`_plot` to ``points`` (robot coordinates, shape (k, dof))."""
        shown = points[:, self._dims].T
        if isinstance(line, Line3D):
            line.set_data_3d(*shown)
        else:
            line.set_data(*shown)

    def _update(self) -> None:
        """Put the latest state (or the slack start pose) into the artists."""
        robot = self.robot
        if self._latest is None:
            ee, target, tension = robot.start, _EMPTY[robot.dof], np.zeros(robot.n_cables)
        else:
            ee, target, tension = self._latest[0], self._latest[1][None], self._latest[2]
        ends = ee + robot.attachments
        self._cables.set_segments(np.stack([robot.anchors, ends], axis=1)[..., self._dims])
        self._cables.set_array(tension)
        if self._ee_outline is not None:
            self._ee_outline.set_segments(self._ee_edges + ee[self._dims])
        else:
            self._set_points(self._ee_point, ee[None])
        self._set_points(self._target, target)
        self._set_points(self._ee_trail, np.asarray(self._ee_trace).reshape(-1, robot.dof))
        self._set_points(self._target_trail, np.asarray(self._target_trace).reshape(-1, robot.dof))
        step = self._first_step + max(self._records - 1, 0)
        self._title.set_text(f"{robot.name}   step {step}   t = {step * robot.dt:.2f} s")


# No points, for artists that have nothing to show yet.
_EMPTY = {dof: np.empty((0, dof)) for dof in (2, 3)}


def _box_edges(box: np.ndarray) -> np.ndarray:
    """Edges (k, 2, d) of the axis-aligned box ``box`` = [min; max] (shape (2, d)):
    the corner pairs that differ in exactly one coordinate."""
    d = box.shape[1]
    corners = [np.array(c) for c in product((0, 1), repeat=d)]
    pick = np.arange(d)
    edges = [
        (box[a, pick], box[b, pick]) for i, a in enumerate(corners) for b in corners[i + 1 :] if np.sum(a != b) == 1
    ]
    return np.array(edges, dtype=float)


def _vector(name: str, values: Any, length: int) -> np.ndarray:
    array = np.array(values, dtype=float)  # a copy: the caller may reuse its buffer
    if array.shape != (length,):
        raise ValueError(f"{name} must have shape ({length},), got {array.shape}")
    return array


def _interactive_backend() -> bool:
    """Whether matplotlib's backend shows windows (so pyplot may be used)."""
    backend = matplotlib.get_backend()
    try:
        from matplotlib.backends import backend_registry
    except ImportError:  # matplotlib < 3.9
        return backend.lower() in {name.lower() for name in matplotlib.rcsetup.interactive_bk}
    # The GUI framework it needs: None for Agg, PDF, the notebooks' inline backend, ...
    return backend_registry.resolve_backend(backend)[1] is not None
