"""A robot's geometry and parameters, as numpy arrays and floats.

The numbers come from the Rust core, which loads and validates the YAML config; this
class only presents them. Arrays are read-only: to change a robot, build a new one with
overrides (``Robot("cdpr4", mass=1.45)``).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from marl import _core

__all__ = ["Robot", "shipped_robots"]


def shipped_robots() -> list[str]:
    """Names of the robots shipped with marl (``configs/robots/*.yaml``)."""
    return list(_core.shipped_robots())


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class Robot:
    """One cable robot: a shipped name (``"cdpr4"``) or a path to a YAML file, plus
    keyword overrides of config keys (``mass=1.45``, ``dt=0.005``,
    ``obs_noise=0.0``, ``reward={"alpha": [1, 0, 0, 0]}``, ...).

    Coordinates are (x, z) for planar robots (``dof == 2``) and (x, y, z) for spatial
    ones; SI units throughout, winch speeds in revolutions per second.

    Raises:
        marl.ConfigError: an unknown robot or key, or a value that fails validation;
            the message names the field.
    """

    def __init__(self, robot: str | os.PathLike[str] = "cdpr4", **overrides: Any) -> None:
        self._bind(_core.Robot(os.fspath(robot), overrides or None))

    # Pickled as the core robot alone (its validated config); the arrays are read back from it.
    def __getstate__(self) -> dict[str, Any]:
        return {"_core": self._core}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._bind(state["_core"])

    def _bind(self, core: _core.Robot) -> None:
        """Present ``core``'s numbers as attributes."""
        self._core = core
        config = self._core.config()
        motor = config["motor"]
        observation = config["observation"]
        self.config: dict[str, Any] = config
        self.name: str = config["name"]
        self.description: str = config["description"]
        self.dof: int = self._core.dof
        self.n_cables: int = self._core.n_cables
        self.anchors = _frozen(self._core.anchors)
        self.attachments = _frozen(self._core.attachments)
        self.frame = _frozen(self._core.frame)
        self.workspace = _frozen(self._core.workspace)
        self.target_box = _frozen(self._core.target_box)
        self.start = _frozen(self._core.start)
        self.end_effector_half_extents = _frozen(np.asarray(config["end_effector"]["half_extents"], dtype=float))
        self.mass: float = float(config["mass"])
        self.gravity: float = float(config["gravity"])
        self.cable_radius: float = float(config["cable_radius"])
        self.parallelogram_pairs: list[tuple[int, int]] = [tuple(p) for p in config["parallelogram_pairs"]]
        #: Obstacles as configured (``{"shape": "box" | "sphere" | "convex", ...}``).
        self.obstacles: list[dict[str, Any]] = config["obstacles"]
        #: Which checks end an episode (``checks.terminate_on``).
        self.terminate_on: list[str] = list(config["checks"]["terminate_on"])
        self.torque_constant: float = float(motor["torque_constant"])
        self.speed_gain: float = float(motor["speed_gain"])
        self.drum_radius: float = float(motor["drum_radius"])
        self.current_limits: tuple[float, float] = tuple(float(i) for i in motor["current_limits"])
        self.speed_limit: float = float(motor["speed_limit"])
        self.tension_limits: tuple[float, float] = self._core.tension_limits
        self.dt: float = float(config["dt"])
        self.substeps: int = int(config["substeps"])
        self.dynamics: str = config["dynamics"]
        self.length_scale: float = float(observation["length_scale"])
        self.current_range: tuple[float, float] = tuple(float(i) for i in observation["current_range"])
        #: ``observation.layout``: ``"thesis"`` (eq. 5.2), ``"anticipation"`` (eq. 5.2 and L_target,t-1),
        #: ``"incremental"`` (anticipation and u_t-1, the last applied set speed) or ``"integral"``
        #: (anticipation and E_t, the integral of the length error).
        self.observation_layout: str = observation["layout"]
        #: The entries of each agent's observation, in order (docs/model.md §5).
        self.observation_entries: tuple[str, ...] = tuple(self._core.observation_entries)
        #: Whether the ``randomize`` section draws physical parameters per episode (docs/model.md §9).
        self.randomized: bool = self._core.randomized
        #: Entries of the per-episode parameters (infos ``episode``), in the core's order.
        self.episode_parameter_names: tuple[str, ...] = tuple(self._core.episode_parameter_names)

    @property
    def cable_names(self) -> list[str]:
        """Agent names, one per cable: ``cable_0 ... cable_{n-1}``."""
        return [f"cable_{k}" for k in range(self.n_cables)]

    def inverse_kinematics(self, position: np.ndarray) -> np.ndarray:
        """Cable lengths (m) with the end-effector centre at ``position``."""
        return self._core.inverse_kinematics(_coords(position))

    def jacobian(self, position: np.ndarray) -> np.ndarray:
        """Jacobian J (n x dof) at ``position``: dL/dt = J dX/dt."""
        return self._core.jacobian(_coords(position))

    def forward_kinematics(self, lengths: np.ndarray) -> np.ndarray:
        """End-effector centre from cable lengths (least squares if inconsistent)."""
        return self._core.forward_kinematics(_coords(lengths))

    def static_tensions(self, position: np.ndarray) -> np.ndarray:
        """Minimum-norm tensions (N) within the current limits that hold the end
        effector still at ``position``; raises ValueError where none exist."""
        return self._core.static_tensions(_coords(position))

    def path_current_floor(self, points: np.ndarray, dt: float | None = None, *, within_limits: bool = False) -> np.ndarray:
        """The current floor of a path: for each row of ``points`` (end-effector centres,
        shape (n, dof), every ``dt`` s, default the control period), the least mean current
        over the cables (A) whose tensions produce the force its acceleration needs: with
        tensions >= 0, a bound on the current of any controller that moves the end
        effector along the path; ``within_limits``, with the tensions of the current
        limits. NaN where no tensions do (model.md §8).
        """
        return self._core.path_current_floor(np.ascontiguousarray(points, dtype=np.float64), dt, within_limits)

    def trajectory_path(self, trajectory: str) -> np.ndarray | None:
        """Target positions (steps + 1, dof) of a precomputed trajectory (``spiral``,
        ``cardioid``, ``insect``, ``recorded``), or None for ``random``/``noisy_fixed``."""
        return self._core.trajectory_path(trajectory)

    def to_yaml(self) -> str:
        """The validated configuration as YAML (loadable with ``Robot(path)``)."""
        return self._core.to_yaml()

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, n_cables={self.n_cables}, mass={self.mass})"


def _coords(values: Any) -> list[float]:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"expected a 1-D array of coordinates or lengths, got shape {array.shape}")
    return array.tolist()
