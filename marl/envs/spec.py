"""The one env spec behind every front end.

``parallel_env``, ``single_agent_env``, ``make_batch``, ``CDPREnv`` and the evaluation
harness all build their core env from an :class:`EnvSpec`, so the same input gives the
same error everywhere. Python only normalises what Python users pass (a trajectory
mapping, a Robot object, integer types); ranges and names are validated by the core
(``EnvOptions::parse`` and the robot config), which names the field at fault.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from marl import _core
from marl.robot import Robot

__all__ = ["EnvSpec", "check_seed", "check_integer", "check_positive_integer"]

_I64 = 2**63


def check_seed(seed: Any, name: str = "seed") -> int:
    """A seed: a non-negative integer below 2**64 (the core's RNG seeds), else ValueError."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
        raise ValueError(f"{name} must be a non-negative integer below 2**64, got {seed!r}")
    return int(seed)


def check_integer(name: str, value: Any) -> int:
    """An integer whose range the core checks (floats and bools are refused here, where
    they would otherwise be truncated or read as 0/1)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not -_I64 <= int(value) < _I64:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


def check_positive_integer(name: str, value: Any, *, optional: bool = False) -> int | None:
    """A count of the Python layer (envs, threads): a positive integer, or None if optional."""
    if optional and value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        allowed = "None or a positive integer" if optional else "a positive integer"
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class EnvSpec:
    """What an env is made of: the robot (with its overrides applied), the reward mode,
    the trajectory kind and the episode cap. Build it with :meth:`build`."""

    robot: Robot
    reward_mode: str
    trajectory: str
    max_cycles: int

    @classmethod
    def build(
        cls,
        robot: str | os.PathLike[str] | Robot = "cdpr4",
        reward_mode: str = "collaborative",
        trajectory: str | Mapping[str, Any] = "random",
        max_cycles: int = 1000,
        overrides: Mapping[str, Any] | None = None,
    ) -> EnvSpec:
        """Validate the arguments every env API shares.

        ``trajectory`` is a name or ``{"kind": name, **parameters}`` (the parameters
        become an override of ``trajectories.<kind>``); ``overrides`` are robot-config
        keys, applied to a robot given by name or path (not to a :class:`marl.Robot`).

        Raises:
            marl.ConfigError: an unknown robot, reward mode or trajectory, a
                ``max_cycles`` out of range, a bad override; the message names it.
            ValueError / TypeError: arguments of the wrong Python type.
        """
        overrides = dict(overrides or {})
        kind = _trajectory_kind(trajectory, overrides)
        max_cycles = check_integer("max_cycles", max_cycles)
        _core.check_env_options(str(reward_mode), kind, max_cycles)
        return cls(_make_robot(robot, overrides), str(reward_mode), kind, max_cycles)

    def core_env(self, seed: int) -> _core.Env:
        """A core env of this spec, seeded ``seed`` until a reset gives another."""
        return _core.Env(self.robot._core, self.reward_mode, self.trajectory, self.max_cycles, check_seed(seed))

    def core_batch(self, seed: int, num_envs: int, auto_reset: bool, num_threads: int | None) -> _core.Batch:
        """A core batch of ``num_envs`` envs of this spec (env i seeded ``env_seed(seed, i)``)."""
        return _core.Batch(
            self.robot._core,
            self.reward_mode,
            self.trajectory,
            self.max_cycles,
            check_seed(seed),
            check_positive_integer("num_envs", num_envs),
            bool(auto_reset),
            check_positive_integer("num_threads", num_threads, optional=True),
        )


def _make_robot(robot: str | os.PathLike[str] | Robot, overrides: dict[str, Any]) -> Robot:
    """A Robot from a name, a YAML path or an existing Robot (then without overrides)."""
    if isinstance(robot, Robot):
        if overrides:
            raise TypeError(
                f"overrides {sorted(overrides)} cannot be applied to an existing Robot; "
                "pass the robot's name or path instead"
            )
        return robot
    return Robot(robot, **overrides)


def _trajectory_kind(trajectory: str | Mapping[str, Any], overrides: dict[str, Any]) -> str:
    """The kind of ``"spiral"`` or ``{"kind": "spiral", "j_max": 12}``; a mapping's
    parameters are merged into ``overrides["trajectories"][kind]``."""
    if isinstance(trajectory, str):
        return trajectory
    if isinstance(trajectory, Mapping):
        params = dict(trajectory)
        kind = params.pop("kind", None)
        if not isinstance(kind, str):
            raise ValueError(f"a trajectory mapping needs a 'kind' naming one of {_core.trajectory_names()}")
        if params:
            merged = dict(overrides.get("trajectories", {}))
            merged[kind] = {**merged.get(kind, {}), **params}
            overrides["trajectories"] = merged
        return kind
    raise TypeError(f"trajectory must be a name or a mapping with a 'kind', got {type(trajectory).__name__}")
