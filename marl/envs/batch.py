"""Many robots of one configuration, stepped together by the Rust core: the numpy batch API.

``marl.make_batch(robot="cdpr4", num_envs=1024)`` steps ``num_envs`` copies of the
robot in one call into Rust (in parallel, without the GIL) and returns numpy arrays that
*view* the core's buffers: observations ``(num_envs, n_cables, 6)`` float32, rewards
``(num_envs, n_cables)``, terminations and truncations ``(num_envs, n_cables)``, and the
same infos as :func:`marl.parallel_env` as arrays over the envs. Physics, observations
and rewards are those of ``parallel_env`` (the same core code computes both): env ``i``
of a batch seeded ``s`` replays ``parallel_env(...).reset(seed=env_seed(s, i))`` given
the same actions.

The returned arrays are overwritten in place by the next ``step`` or ``reset``: keep a
copy (``np.copy``, or ``make_batch(..., copy=True)``) of anything you store.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Mapping
from typing import Any

import numpy as np

from marl import _core
from marl._util import CoreViews, exclusive, in_use_error
from marl.envs.cdpr import episode_infos, info_views
from marl.envs.spec import EnvSpec, check_seed
from marl.robot import Robot

__all__ = ["CDPRBatch", "env_seed", "make_batch"]

def env_seed(seed: int, index: int) -> int:
    """Seed of env ``index`` in a batch seeded ``seed``: the ``index + 1``-th output of a
    SplitMix64 generator started at ``seed``. A :func:`marl.parallel_env` reset with this
    seed replays that env's episode."""
    return _core.env_seed(check_seed(seed), int(index))


class CDPRBatch(CoreViews):
    """``num_envs`` cable robots of one configuration, stepped together.

    Args:
        robot, reward_mode, trajectory, max_cycles, **overrides: as for
            :class:`marl.envs.cdpr.CDPRParallelEnv`; every env shares them.
        num_envs: number of robots.
        seed: batch seed used until ``reset`` is given another (if None, the first reset
            draws one); env ``i`` is seeded with :func:`env_seed` ``(seed, i)``.
        num_threads: threads stepping the batch. None: rayon's global pool, one thread per
            core unless the ``RAYON_NUM_THREADS`` environment variable says otherwise
            (read once, when the first batch steps); 1: the calling thread only.
        auto_reset: reset an env in the step in which its episode ends (default). Its
            final observation and infos then come in ``infos["final_observation"]`` and
            ``infos["final_info"]``; ``observations`` and the other infos already belong
            to its next episode, while ``rewards``, ``terminated`` and ``truncated`` belong
            to the step that ended. With ``auto_reset=False`` an ended env must be reset
            with ``reset(env_mask=...)`` before the next step.
        copy: return fresh arrays from ``reset`` and ``step`` instead of views of the
            core's buffers (slower; for callers that keep the arrays of several steps).

    Actions: shape ``(num_envs, n_cables)`` (or ``(num_envs, n_cables, 1)``), real numbers;
    they are converted to C-contiguous float32 (no copy when they already are), values
    outside [-1, 1] are clipped, NaN or infinite values raise ``ValueError`` naming the env
    and agent, and no env moves.

    Thread safety: do not read the returned arrays from another thread while ``step`` runs
    (it releases the GIL and writes them in place).

    Pickle, cloudpickle and ``copy.deepcopy`` copy the batch with its full state (every
    env's RNG streams included): a copy continues exactly as the original would
    (docs/scaling.md). The arrays a copy returns view the copy's own buffers.
    """

    def __init__(
        self,
        robot: str | os.PathLike[str] | Robot = "cdpr4",
        num_envs: int = 1024,
        reward_mode: str = "collaborative",
        trajectory: str | Mapping[str, Any] = "random",
        max_cycles: int = 1000,
        seed: int | None = None,
        num_threads: int | None = None,
        auto_reset: bool = True,
        copy: bool = False,
        **overrides: Any,
    ) -> None:
        spec = EnvSpec.build(robot, reward_mode, trajectory, max_cycles, overrides)
        self.robot = spec.robot
        self.reward_mode = spec.reward_mode
        self.n_cables = self.robot.n_cables
        self.possible_agents: list[str] = self.robot.cable_names
        self.copy = bool(copy)
        batch_seed = secrets.randbits(64) if seed is None else seed
        self._core = spec.core_batch(batch_seed, num_envs, auto_reset, num_threads)  # checks num_envs
        # Without a seed, the first reset without one draws a seed, so that copies of a
        # never-reset batch run episodes of their own (docs/scaling.md).
        self._seeded = seed is not None
        self.num_envs = self._core.num_envs
        self._action_shape = (self.num_envs, self.n_cables)
        self._bind()

    _derived = ("_buffers", "_infos", "_terminated", "_truncated")

    def _bind(self) -> None:
        # Views of the core's buffers, made once: every step refills them in place.
        self._buffers = self._core.buffers()
        self._infos = _infos(self._buffers, self.robot)
        self._terminated = np.broadcast_to(self._buffers["terminated"][:, None], self._action_shape)
        self._truncated = np.broadcast_to(self._buffers["truncated"][:, None], self._action_shape)
        final = self._core.final_buffers()
        if final is not None:
            self._infos["final_observation"] = final["observation"]
            self._infos["final_info"] = _infos(final, self.robot)

    # -- properties -----------------------------------------------------------------

    @property
    def auto_reset(self) -> bool:
        return self._core.auto_reset

    @property
    def max_cycles(self) -> int:
        return self._core.max_cycles

    @property
    def trajectory(self) -> str:
        return self._core.trajectory

    @property
    def episode_length(self) -> int:
        """Steps an episode lasts unless terminated early."""
        return self._core.episode_length

    @property
    def episode_steps(self) -> np.ndarray:
        """Steps taken in each env's current episode, shape ``(num_envs,)``."""
        return self._core.steps()

    def state(self) -> np.ndarray:
        """Centralised state of every env (as :meth:`CDPRParallelEnv.state`), ``(num_envs, 5 dof + n)``."""
        return self._out(self._buffers["state"])

    def env_seed(self, index: int, seed: int) -> int:
        """Seed that env ``index`` gets from ``reset(seed)``."""
        return env_seed(seed, index)

    # -- episode --------------------------------------------------------------------

    @exclusive
    def reset(self, seed: int | None = None, *, env_mask: Any = None):
        """Reset every env (or those where ``env_mask``, bool ``(num_envs,)``, is true);
        with a seed, env ``i`` is reseeded with ``env_seed(seed, i)``, without one its RNG
        streams continue. Returns ``(observations, infos)``."""
        if seed is not None:
            seed = check_seed(seed)
        elif not self._seeded:
            seed = secrets.randbits(64)
        if env_mask is None:
            try:
                self._core.reset(seed)
            except RuntimeError as error:
                raise in_use_error(error, self) from None
        else:
            mask = np.asarray(env_mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(
                    f"env_mask must be a boolean array of shape ({self.num_envs},), got {mask.dtype} {mask.shape}"
                )
            try:
                self._core.reset_envs(np.ascontiguousarray(mask), seed)
            except RuntimeError as error:
                raise in_use_error(error, self) from None
        self._seeded = True
        return self._out(self._buffers["observation"]), self._out_infos()

    @exclusive
    def step(self, actions: Any):
        """Step every env. Returns ``(observations, rewards, terminated, truncated,
        infos)``: arrays ``(num_envs, n_cables, 6)``, ``(num_envs, n_cables)`` x 3 and a
        dict of arrays (see the class docs for ended episodes)."""
        try:
            self._core.step(self._check_actions(actions))
        except RuntimeError as error:
            raise in_use_error(error, self) from None
        b = self._buffers
        return (
            self._out(b["observation"]),
            self._out(b["reward"]),
            self._out(self._terminated),
            self._out(self._truncated),
            self._out_infos(),
        )

    def _check_actions(self, actions: Any) -> np.ndarray:
        array = actions if type(actions) is np.ndarray else np.asarray(actions)
        if array.dtype.kind not in "fiu":
            raise TypeError(f"actions must be real numbers, got dtype {array.dtype}")
        if array.ndim == 3 and array.shape[-1] == 1:
            array = array[..., 0]
        if array.shape != self._action_shape:
            raise ValueError(
                f"actions must have shape (num_envs, n_cables) = {self._action_shape} "
                f"(or with a trailing axis of 1), got {array.shape}"
            )
        if array.dtype != np.float32:
            # Check before narrowing: a huge finite value would overflow to inf in float32.
            bad = ~np.isfinite(array)
            if bad.any():
                env, cable = (int(i) for i in np.argwhere(bad)[0])
                raise ValueError(f"action of env {env}, agent cable_{cable} is not finite ({array[env, cable]})")
            array = np.clip(array, -2.0, 2.0)  # the core clips to [-1, 1]
        return np.ascontiguousarray(array, dtype=np.float32)

    def _out(self, array: np.ndarray) -> np.ndarray:
        return array.copy() if self.copy else array

    def _out_infos(self) -> dict[str, Any]:
        if not self.copy:
            return self._infos
        return {k: _copy(v) for k, v in self._infos.items()}

    def __repr__(self) -> str:
        return (
            f"CDPRBatch(robot={self.robot.name!r}, num_envs={self.num_envs}, reward_mode={self.reward_mode!r}, "
            f"trajectory={self.trajectory!r})"
        )


def _infos(buffers: dict[str, np.ndarray], robot: Robot) -> dict[str, Any]:
    """The parallel env's info keys, as arrays over the envs (per-cable keys (num_envs,
    n_cables), vectors (num_envs, dof), the other robot-wide values (num_envs,))."""
    infos = {key: view for key, view, _ in info_views(buffers)}
    infos.update(episode_infos(robot, buffers["episode_parameters"]))
    return infos


def _copy(value: Any) -> Any:
    return {k: v.copy() for k, v in value.items()} if isinstance(value, dict) else value.copy()


def make_batch(
    robot: str | os.PathLike[str] | Robot = "cdpr4",
    num_envs: int = 1024,
    reward_mode: str = "collaborative",
    trajectory: str | Mapping[str, Any] = "random",
    max_cycles: int = 1000,
    seed: int | None = None,
    **kwargs: Any,
) -> CDPRBatch:
    """``num_envs`` robots stepped together; see :class:`CDPRBatch`."""
    return CDPRBatch(
        robot=robot,
        num_envs=num_envs,
        reward_mode=reward_mode,
        trajectory=trajectory,
        max_cycles=max_cycles,
        seed=seed,
        **kwargs,
    )
