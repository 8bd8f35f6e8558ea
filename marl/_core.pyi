"""Type stubs of the compiled core (rust/py). Use the public API in `marl` instead."""

import os
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class ConfigError(ValueError): ...
class EnvStateError(RuntimeError): ...
class InternalError(RuntimeError): ...

def _force_panic() -> None: ...

class Robot:
    def __init__(self, robot: str, overrides: dict[str, Any] | None = None) -> None: ...
    name: str
    source: str
    description: str
    dof: int
    n_cables: int
    observation_entries: list[str]
    episode_parameter_names: list[str]
    randomized: bool
    anchors: npt.NDArray[np.float64]
    attachments: npt.NDArray[np.float64]
    frame: npt.NDArray[np.float64]
    workspace: npt.NDArray[np.float64]
    target_box: npt.NDArray[np.float64]
    start: npt.NDArray[np.float64]
    mass: float
    tension_limits: tuple[float, float]
    tension_per_amp: float
    def config(self) -> dict[str, Any]: ...
    def to_yaml(self) -> str: ...
    def inverse_kinematics(self, position: list[float]) -> npt.NDArray[np.float64]: ...
    def jacobian(self, position: list[float]) -> npt.NDArray[np.float64]: ...
    def forward_kinematics(self, lengths: list[float]) -> npt.NDArray[np.float64]: ...
    def static_tensions(self, position: list[float]) -> npt.NDArray[np.float64]: ...
    def trajectory_path(self, trajectory: str) -> npt.NDArray[np.float64] | None: ...
    # Per path point: can the cables follow it (force of its acceleration) / hold it (the
    # env's per-step check)? Scheduled failures count from their steps.
    def path_feasibility(self, trajectory: str) -> npt.NDArray[np.bool_] | None: ...
    def path_current_floor(
        self, points: npt.NDArray[np.float64], dt: float | None = None, within_limits: bool = False
    ) -> npt.NDArray[np.float64]: ...
    def path_holdability(self, trajectory: str) -> npt.NDArray[np.bool_] | None: ...
    # Pose checks (docs/model.md §8).
    def check_pose(self, position: list[float]) -> dict[str, Any]: ...
    def wrench_feasible(
        self, position: list[float], method: str, wrench: tuple[list[float], list[float]] | None = None
    ) -> bool: ...
    def capacity_margin(self, position: list[float], wrench: tuple[list[float], list[float]] | None = None) -> float: ...
    def stiffness(self, position: list[float]) -> float: ...
    def __reduce__(self) -> tuple[Any, tuple[str, str, os.PathLike[str] | None]]:
        """Pickled as (Robot._from_config, (validated config YAML, source, absolute folder))."""
    @classmethod
    def _from_config(cls, yaml: str, source: str, config_dir: str | os.PathLike[str] | None) -> Robot: ...

class Env:
    """One robot; its outputs are one row of a batch's."""

    def __init__(self, robot: Robot, reward_mode: str, trajectory: str, max_cycles: int, seed: int) -> None: ...
    def reset(self, seed: int | None = None) -> None: ...
    def step(self, actions: npt.NDArray[np.float64] | npt.NDArray[np.float32]) -> None: ...
    def buffers(self) -> dict[str, npt.NDArray[Any]]:
        """Zero-copy views by output name (output_fields()), overwritten in place by every
        reset/step: one row of Batch.buffers(), without the env axis (scalars 0-d)."""
    def copy_infos(self, into: dict[str, Any], cables: bool = True) -> None:
        """Set copies of the info outputs into ``into``: arrays for per-cable and point
        fields (as buffers() shows them), Python floats and bools for scalars; only the
        robot-wide ones unless ``cables``."""
    def cable_infos(
        self, template: dict[str, Any], extra: list[tuple[str, list[Any]]], cables: list[int] | None = None
    ) -> list[dict[str, Any]]:
        """One dict per cable of ``cables`` (default every cable): a copy of ``template``
        with the cable's per-cable info outputs (Python floats and bools) and its entry of
        each ``(key, values)`` of ``extra`` set. ValueError for a cable out of range."""
    def __reduce__(self) -> tuple[type[Env], tuple[Any, ...], bytes]:
        """(Env, constructor arguments, state snapshot): pickle and copy keep the full state."""
    def __setstate__(self, state: bytes) -> None:
        """Continue from a snapshot; ValueError (env unchanged) for another env's, another
        format version's or a damaged one."""
    steps: int
    episode_length: int
    max_cycles: int
    trajectory: str
    reward_mode: str

class PidController:
    def __init__(self, robot: Robot, overrides: dict[str, Any] | None = None, seed: int = 0) -> None: ...
    def reset(self, seed: int | None = None) -> None: ...
    def act(
        self,
        cable_length: npt.NDArray[np.float64],
        winding_speed: npt.NDArray[np.float64],
        target_position: npt.NDArray[np.float64],
        fault_kind: npt.NDArray[np.float64] | None = None,
    ) -> npt.NDArray[np.float64]: ...
    pose_estimate: npt.NDArray[np.float64]
    velocity_command: npt.NDArray[np.float64]
    commanded_current: npt.NDArray[np.float64]
    qp_fallbacks: int
    def __reduce__(self) -> tuple[Any, tuple[Robot, str], bytes]:
        """(PidController._from_config, (robot, settings YAML), state snapshot)."""
    @classmethod
    def _from_config(cls, robot: Robot, config: str) -> PidController: ...
    def __setstate__(self, state: bytes) -> None:
        """As Env.__setstate__, for a controller of the same robot and settings."""

def pid_config(overrides: dict[str, Any] | None = None) -> dict[str, Any]: ...
def default_pid_yaml() -> str: ...

class Batch:
    """num_envs robots stepped together; outputs live in buffers the batch owns."""

    def __init__(
        self,
        robot: Robot,
        reward_mode: str,
        trajectory: str,
        max_cycles: int,
        seed: int,
        num_envs: int,
        auto_reset: bool = True,
        num_threads: int | None = None,
    ) -> None: ...
    def reset(self, seed: int | None = None) -> None: ...
    def reset_envs(self, mask: npt.NDArray[np.bool_], seed: int | None = None) -> None: ...
    def step(self, actions: npt.NDArray[np.float32]) -> None:
        """actions: float32, C-contiguous, (num_envs, n_cables). Releases the GIL."""
    def buffers(self) -> dict[str, npt.NDArray[Any]]:
        """Zero-copy views by output name (one per output_fields() entry, in its order),
        overwritten in place by every reset/step: (N, *shape) of the field's dtype, where
        shape is () for "scalar", (n,) for "cable", (n, len(Robot.observation_entries))
        for "observation", (dof,) for "point", (4 dof + n,) for "central_observation",
        (5 dof + n,) for "state", (len(Robot.episode_parameter_names),) for
        "episode_parameters"."""
    def final_buffers(self) -> dict[str, npt.NDArray[Any]] | None:
        """As buffers(), for the step that ended each env's last episode (auto_reset only)."""
    def steps(self) -> npt.NDArray[np.uint64]: ...
    def __reduce__(self) -> tuple[type[Batch], tuple[Any, ...], bytes]:
        """(Batch, constructor arguments, state snapshot): pickle and copy keep the full state."""
    def __setstate__(self, state: bytes) -> None:
        """As Env.__setstate__; the batch's size, max_cycles and auto_reset must match too."""
    num_envs: int
    auto_reset: bool
    episode_length: int
    max_cycles: int
    trajectory: str
    reward_mode: str

class BatchGroup:
    """Batches of different robots and trajectories (no auto-reset) stepped together, each
    env driven by its PID in the core or by given actions, each env recording the outputs
    named in `record` after each of its steps (the evaluation harness)."""

    def __init__(self, record: list[str] = ...) -> None: ...
    def add(
        self,
        robot: Robot,
        reward_mode: str,
        trajectory: str,
        max_cycles: int,
        num_envs: int,
        pid: list[tuple[dict[str, Any] | None, int]] | None = None,
    ) -> int:
        """Add a batch; with pid, one (PID overrides or None, PID seed) per env. Returns
        its index."""
    def reset(self, seeds: list[list[int]]) -> None:
        """Reset env i of batch k with exactly seeds[k][i] (not env_seed), and every PID."""
    def run_pid_episodes(self) -> None:
        """Run every env of every batch with PIDs to the end of its episode, one task per
        env; the other batches do not move. Releases the GIL."""
    def step(self, actions: list[npt.NDArray[np.float64] | None]) -> int:
        """Step every running env: actions[k] is None for a batch its PIDs drive (or whose
        envs have all ended), else float64 (num_envs, n_cables), C-contiguous. Envs whose
        episode ended are not stepped. Returns how many envs still run. Releases the GIL."""
    def buffers(self, member: int) -> dict[str, npt.NDArray[Any]]:
        """As Batch.buffers(), for batch `member`."""
    def history(self, member: int) -> dict[str, list[npt.NDArray[Any]]]:
        """By recorded output name, one array (steps, *shape) per env of batch `member`:
        what it reported after each step since its reset (copies)."""
    def __len__(self) -> int: ...

def env_seed(seed: int, index: int) -> int: ...
def shipped_robots() -> list[str]: ...
def shipped_robot_yaml(name: str) -> str: ...
def trajectory_names() -> list[str]: ...
def reward_modes() -> list[str]: ...
def check_env_options(reward_mode: str, trajectory: str, max_cycles: int) -> None:
    """Raise ConfigError naming the field if an env of these options cannot be built."""
def observation_layouts() -> list[tuple[str, list[str]]]: ...
def episode_scalar_parameters() -> list[str]: ...
def central_dims(n: int, dof: int) -> tuple[int, int]: ...
def output_fields() -> list[dict[str, Any]]:
    """The core's outputs in table order: name, dtype ("f32", "f64", "bool"), shape
    ("scalar", "cable", "observation", "point", "central_observation", "state",
    "episode_parameters"), info (bool: reported among the env APIs' infos), doc."""
def workspace_map(
    robot: Robot,
    resolution: float,
    plane: tuple[str, float] | None = None,
    method: str = "hyperplane",
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]:
    """Keys: axes (list[str]), coordinates (list of 1-D arrays), and arrays of the grid's
    shape: wrench_feasible, capacity_margin, interference_free, min_cable_distance,
    collision_free, stiffness."""

def synthesize_insect_csv(
    seed: int,
    duration: float,
    dt: float,
    bounds_min: tuple[float, float, float],
    bounds_max: tuple[float, float, float],
    max_speed: float,
    max_acceleration: float,
) -> str: ...
