"""The conventional centralised controller's env (thesis 5.2): one gymnasium agent sees
the whole robot and sets every winch.

Observation (eq. 5.1): (X_t, X_t-1, e_t, e_t-1, I_t), normalised to [-1, 1] as thesis
eq. 3.12-3.14, of length 4 dof + n. Action: n set speeds in [-1, 1]. Reward: the
collaborative reward (eq. 3.11). Its observation and action sizes depend on the number of
cables, which is why a policy trained on one robot cannot drive another.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from marl import _core
from marl._util import CoreViews, exclusive, in_use_error
from marl.envs.cdpr import INFO_KEYS, episode_infos, make_renderer, record_frame
from marl.envs.spec import EnvSpec, check_seed
from marl.robot import Robot

__all__ = ["CDPRSingleAgentEnv", "single_agent_env"]

_CORE_DTYPES = frozenset((np.dtype(np.float32), np.dtype(np.float64)))


class CDPRSingleAgentEnv(CoreViews, gymnasium.Env):
    """A cable robot as a single-agent gymnasium env (centralised baseline).

    Arguments are those of :class:`marl.envs.cdpr.CDPRParallelEnv` except
    ``reward_mode`` (always collaborative). ``info`` holds arrays over the cables
    (``cable_length``, ``target_length``, ``current``, ``tension``, ``set_speed``,
    ``saturated``, ``slack``), the end-effector quantities and the checks
    (``interference``, ``min_cable_distance``, ``ee_collision``, ``obstacle_collision``,
    ``wrench_feasible``, ``capacity_margin``) and what the episode drew
    (``episode_*``, :data:`marl.envs.cdpr.EPISODE_INFO_KEYS`).

    Pickle, cloudpickle and ``copy.deepcopy`` copy the env with its full state (RNG
    streams included): a copy continues exactly as the original would (docs/scaling.md).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(
        self,
        robot: str | os.PathLike[str] | Robot = "cdpr4",
        trajectory: str | Mapping[str, Any] = "random",
        max_cycles: int = 1000,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        spec = EnvSpec.build(robot, "collaborative", trajectory, max_cycles, overrides)
        self.robot = spec.robot
        self.render_mode = render_mode
        self._core = spec.core_env(secrets.randbits(64))
        self._bind()
        # The info dict's key order (INFO_KEYS'); every step fills a copy.
        self._info_template: dict[str, Any] = dict.fromkeys(INFO_KEYS)
        n, dof = self.robot.n_cables, self.robot.dof
        obs_dim = _core.central_dims(n, dof)[0]
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(obs_dim,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self._action_shape = (n,)
        # Until a reset: the first reset without a seed draws one, so that copies of a
        # never-reset env run episodes of their own (docs/scaling.md).
        self._seeded = False

    _derived = ("_buffers", "_renderer")

    def _bind(self) -> None:
        # Views of the core's outputs, made once: every reset and step refills them in place.
        self._buffers = self._core.buffers()
        self._renderer = make_renderer(self.robot, self.render_mode, self.metadata["render_fps"])

    @exclusive
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = None if seed is None else check_seed(seed)  # before gymnasium's own rule
        super().reset(seed=seed)
        core_seed = secrets.randbits(64) if seed is None and not self._seeded else seed
        try:
            self._core.reset(core_seed)
        except RuntimeError as error:
            raise in_use_error(error, self) from None
        self._seeded = True
        if self._renderer is not None:
            self._renderer.reset()
            record_frame(self._renderer, self._buffers)
        self._info_template.update(
            (key, value.copy() if value.ndim else float(value))
            for key, value in episode_infos(self.robot, self._buffers["episode_parameters"]).items()
        )
        return self._buffers["central_observation"].copy(), self._info()

    @exclusive
    def step(self, action):
        array = action if type(action) is np.ndarray else np.asarray(action)
        if array.dtype.kind not in "fiu":
            raise TypeError(f"action must be real numbers, got dtype {array.dtype}")
        if array.shape != self._action_shape:
            raise ValueError(f"action must have shape {self._action_shape} (one set speed per cable), got {array.shape}")
        if array.dtype not in _CORE_DTYPES:  # the core takes float32 and float64 as they are
            array = array.astype(np.float64)
        try:
            self._core.step(array)
        except RuntimeError as error:
            raise in_use_error(error, self) from None
        b = self._buffers
        if self._renderer is not None:
            record_frame(self._renderer, b)
            if self.render_mode == "human":
                self._renderer.render()
        # Collaborative: every live cable carries the same reward (a broken one's is masked).
        alive = b["alive"]
        reward = b["reward"].item(0 if alive.item(0) else int(np.argmax(alive)))
        observation = b["central_observation"].copy()
        return observation, reward, b["terminated"].item(), b["truncated"].item(), self._info()

    def _info(self) -> dict[str, Any]:
        """The core's info outputs, copied out of its buffers (arrays over the cables,
        robot-wide values), and the episode's draws."""
        info = self._info_template.copy()
        self._core.copy_infos(info)
        return info

    def render(self):
        if self.render_mode is None:
            return None
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()


def single_agent_env(**kwargs) -> CDPRSingleAgentEnv:
    """The centralised single-agent env; see :class:`CDPRSingleAgentEnv`."""
    return CDPRSingleAgentEnv(**kwargs)
