"""PettingZoo parallel env: one agent per cable of a cable-driven parallel robot.

The physics, observations and rewards are computed by the Rust core in one call per
step; this module only turns its arrays into PettingZoo's dicts and checks the actions.

Agents are ``cable_0 ... cable_{n-1}``. Each observes its own cable (eq. 5.2 of the
thesis, every entry normalised to [-1, 1]):

    [L_{t-3}, L_{t-2}, L_{t-1}, L_t, L_target,t, I_t]

and sets its own winch speed with an action in [-1, 1] (x ``speed_limit`` rps), which
the core saturates so that the motor current stays within its limits. Because nothing
depends on the number of cables, one policy can drive any robot.

A cable that breaks (the robot config's ``faults:`` section, docs/faults.md) ends its
agent's episode: it gets ``terminations[agent] = True`` and leaves ``env.agents``, its info
says why and when (``alive`` False, ``fault_kind`` 1, ``fault_time`` in s), and the other
agents go on until the remaining cables cannot hold the pose.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from marl import _core
from marl._util import CoreViews, exclusive, in_use_error
from marl.envs.spec import EnvSpec, check_integer, check_seed
from marl.robot import Robot

__all__ = [
    "CDPRParallelEnv",
    "EPISODE_INFO_KEYS",
    "INFO_KEYS",
    "OUTPUT_FIELDS",
    "ROBOT_INFO_KEYS",
    "episode_infos",
    "info_views",
]

#: What a step reports, from the core's one table (rust/cdpr/src/outputs.rs), in its
#: order: dicts of ``name``, ``dtype``, ``shape`` (``"cable"``: one value per cable,
#: ``"scalar"``, ``"point"``: dof coordinates, ...), ``info`` (reported among the infos)
#: and ``doc``. ``_core.Env.buffers()`` and ``_core.Batch.buffers()`` hold one array each.
OUTPUT_FIELDS: tuple[dict[str, Any], ...] = tuple(_core.output_fields())
_INFO_FIELDS = tuple(f for f in OUTPUT_FIELDS if f["info"])

#: What an episode drew (docs/model.md §9), as infos set at reset: the robot-wide
#: parameters (``episode_mass``, ``episode_observation_noise``, ...,
#: ``episode_trajectory_component``: the mixture component, -1 for other kinds), then this
#: cable's ``episode_anchor_offset`` and ``episode_attachment_offset`` (dof,), m.
_EPISODE_ROBOT_KEYS = tuple(f"episode_{name}" for name in _core.episode_scalar_parameters())
EPISODE_INFO_KEYS = (*_EPISODE_ROBOT_KEYS, "episode_anchor_offset", "episode_attachment_offset")

#: The infos that are one value per robot (the same in every agent's dict); the other
#: keys of INFO_KEYS are the agent's own cable's.
ROBOT_INFO_KEYS = (*(f["name"] for f in _INFO_FIELDS if f["shape"] != "cable"), *_EPISODE_ROBOT_KEYS)

#: Keys of every agent's info dict (all present from reset on): the core's info outputs
#: (end effector, per-cable measurements, the checks of docs/model.md §8), then the draws.
INFO_KEYS = (*(f["name"] for f in _INFO_FIELDS), *EPISODE_INFO_KEYS)


def info_views(buffers: Mapping[str, np.ndarray]) -> list[tuple[str, np.ndarray, bool]]:
    """(key, view, per cable) of the core's info outputs among ``buffers``, in INFO_KEYS
    order."""
    return [(f["name"], buffers[f["name"]], f["shape"] == "cable") for f in _INFO_FIELDS]


def episode_infos(robot: Robot, parameters: np.ndarray) -> dict[str, np.ndarray]:
    """The episode parameters of ``Env.episode_parameters`` (one row) or the batch's
    ``episode_parameters`` buffer (rows over the envs) as EPISODE_INFO_KEYS: robot-wide
    entries ``(...)``, offsets ``(..., n_cables, dof)``; views, not copies."""
    n, dof = robot.n_cables, robot.dof
    scalars = len(_EPISODE_ROBOT_KEYS)
    infos = {key: parameters[..., j] for j, key in enumerate(_EPISODE_ROBOT_KEYS)}
    offsets = parameters[..., scalars:].reshape(*parameters.shape[:-1], 2, n, dof)
    infos["episode_anchor_offset"] = offsets[..., 0, :, :]
    infos["episode_attachment_offset"] = offsets[..., 1, :, :]
    return infos


class CDPRParallelEnv(CoreViews, ParallelEnv):
    """A cable-driven parallel robot as a PettingZoo ``ParallelEnv``.

    Args:
        robot: a shipped robot name (``cdpr4``, ``cdpr8``, ``cdpr8_crossed``,
            ``cdpr12``), a path to a robot YAML file, or a :class:`marl.Robot`.
        reward_mode: ``"collaborative"`` (every cable gets the reward of the end-effector
            error, thesis eq. 3.11) or ``"individual"`` (each cable is rewarded on its
            own length error, eq. 5.11).
        trajectory: ``random`` (training), ``spiral``, ``cardioid``, ``insect``,
            ``recorded`` or ``noisy_fixed``; or a mapping ``{"kind": ..., **params}``.
        max_cycles: steps before truncation (finite trajectories also end with their path).
        render_mode: ``None``, ``"human"`` or ``"rgb_array"``.
        **overrides: config keys of the robot YAML (``mass``, ``dt``, ``substeps``,
            ``obs_noise``, ``reward={"alpha": [...], "scale": ...}``,
            ``trajectories={"spiral": {"j_max": 12}}``, ...), validated by the core.

    Actions outside [-1, 1] are clipped; NaN or infinite actions raise ValueError.
    ``reset(options=...)`` accepts and ignores options (none are defined yet).

    Pickle, cloudpickle and ``copy.deepcopy`` copy the env with its full state (RNG
    streams included): a copy continues exactly as the original would (docs/scaling.md).
    A renderer's frames are not copied.
    """

    metadata = {
        "name": "cdpr_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 25,
    }

    def __init__(
        self,
        robot: str | os.PathLike[str] | Robot = "cdpr4",
        reward_mode: str = "collaborative",
        trajectory: str | Mapping[str, Any] = "random",
        max_cycles: int = 1000,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        spec = EnvSpec.build(robot, reward_mode, trajectory, max_cycles, overrides)
        self.robot = spec.robot
        self.reward_mode = spec.reward_mode
        self.render_mode = render_mode
        self._core = spec.core_env(secrets.randbits(64))
        self._bind()
        # Every agent's info dict is a copy of this one (INFO_KEYS order; updating keeps it)
        # with its own cable's values written in.
        self._info_template: dict[str, Any] = dict.fromkeys(INFO_KEYS)
        self.possible_agents: list[str] = self.robot.cable_names
        self.agents: list[str] = []
        self._index = {agent: k for k, agent in enumerate(self.possible_agents)}
        # One space object per agent, created once: PettingZoo requires the same object
        # on every call (so that seeding a space sticks).
        self.observation_spaces = {
            agent: spaces.Box(-1.0, 1.0, shape=(len(self.robot.observation_entries),), dtype=np.float32) for agent in self.possible_agents
        }
        self.action_spaces = {agent: spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32) for agent in self.possible_agents}
        state_dim = _core.central_dims(self.robot.n_cables, self.robot.dof)[1]
        self.state_space = spaces.Box(-1.0, 1.0, shape=(state_dim,), dtype=np.float32)
        self._actions = np.zeros(self.robot.n_cables, dtype=np.float64)
        self._action_values = [0.0] * self.robot.n_cables
        self._episode_over = False
        # Until a reset: the first reset without a seed draws one, so that copies of a
        # never-reset env run episodes of their own (as gymnasium envs do; docs/scaling.md).
        self._seeded = False

    _derived = ("_buffers", "_renderer")

    def _bind(self) -> None:
        # Views of the core's outputs, made once: every reset and step refills them in place.
        self._buffers = self._core.buffers()
        self._renderer = make_renderer(self.robot, self.render_mode, self.metadata["render_fps"])

    # -- spaces ---------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; this robot's agents are {self.possible_agents[0]} ... {self.possible_agents[-1]}")
        return agent

    # -- episode --------------------------------------------------------------------

    @property
    def max_cycles(self) -> int:
        return self._core.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        self._core.max_cycles = check_integer("max_cycles", value)

    @property
    def trajectory(self) -> str:
        return self._core.trajectory

    @property
    def episode_length(self) -> int:
        """Steps an episode lasts unless terminated early."""
        return self._core.episode_length

    @exclusive
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            seed = check_seed(seed)
        elif not self._seeded:
            seed = secrets.randbits(64)
        try:
            self._core.reset(seed)
        except RuntimeError as error:
            raise in_use_error(error, self) from None
        self._seeded = True
        self.agents = self.possible_agents[:]
        self._episode_over = False
        episode = episode_infos(self.robot, self._buffers["episode_parameters"].copy())
        # Each agent sees the robot-wide draws and its own cable's offsets.
        self._info_template.update((key, float(value)) for key, value in episode.items() if key in ROBOT_INFO_KEYS)
        # ... as (key, one value per cable) pairs, set beside the per-cable outputs.
        self._episode_columns = [(key, list(value)) for key, value in episode.items() if key not in ROBOT_INFO_KEYS]
        observations, _, infos = self._unpack(self.agents)
        if self._renderer is not None:
            self._renderer.reset()
            record_frame(self._renderer, self._buffers)
        return observations, infos

    @exclusive
    def step(self, actions: Mapping[str, Any]):
        if not self.agents:
            raise _core.EnvStateError(
                "the episode has ended; call reset() first" if self._episode_over else "step() called before reset()"
            )
        self._gather(actions)
        try:
            self._core.step(self._actions)
        except RuntimeError as error:
            raise in_use_error(error, self) from None
        live = self.agents
        observations, rewards, infos = self._unpack(live)
        terminated, truncated = self._buffers["terminated"].item(), self._buffers["truncated"].item()
        alive = self._buffers["alive"].tolist()  # a list: all() on a few bools beats numpy's
        if all(alive):
            terminations = dict.fromkeys(live, terminated)
        else:
            # An agent whose cable broke at this step terminates; the others go on.
            terminations = {agent: terminated or not alive[self._index[agent]] for agent in live}
            live = [agent for agent in live if alive[self._index[agent]]]
        truncations = dict.fromkeys(terminations, truncated)
        if terminated or truncated:
            self.agents = []
            self._episode_over = True
        else:
            self.agents = live
        if self._renderer is not None:
            record_frame(self._renderer, self._buffers)
            if self.render_mode == "human":
                self._renderer.render()
        return observations, rewards, terminations, truncations, infos

    def _gather(self, actions: Mapping[str, Any]) -> None:
        """Copy the per-agent actions into one float64 array, with clear errors."""
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict mapping agent names to actions, got {type(actions).__name__}")
        some_left = len(self.agents) != len(self.possible_agents)
        if (
            len(actions) != len(self.agents)
            or any(a not in self._index for a in actions)
            or (some_left and set(actions) != set(self.agents))
        ):
            unknown = [a for a in actions if a not in self._index]
            if unknown:
                raise ValueError(f"actions for unknown agents {unknown}; agents are {self.possible_agents}")
            left = [a for a in actions if a not in self.agents]
            if left:
                raise ValueError(f"actions for agents that have left (their cable broke): {left}")
            missing = [a for a in self.agents if a not in actions]
            if missing:
                raise ValueError(f"missing actions for live agents {missing} (every live cable must act each step)")
        values = self._action_values  # filled per agent, copied into the core's array at once
        for agent, action in actions.items():
            k = self._index[agent]
            # Fast path: what action_space.sample() and most policies produce.
            if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
                values[k] = action.item()
                continue
            values[k] = _scalar_action(agent, action)
        # Non-finite values are left to the core, which refuses them naming the cable.
        self._actions[:] = values

    def _unpack(self, agents: list[str]):
        """Observations, rewards and infos of the last reset/step for ``agents`` (those
        live at its start), as objects of their own (the buffers are overwritten by the
        next step)."""
        b = self._buffers
        template = self._info_template
        self._core.copy_infos(template, cables=False)  # the robot-wide infos of this step
        if len(agents) == len(self.possible_agents):  # every agent: no gather
            observations = dict(zip(agents, b["observation"].copy()))
            rewards = dict(zip(agents, b["reward"].tolist()))
            infos = dict(zip(agents, self._core.cable_infos(template, self._episode_columns)))
        else:
            index = [self._index[agent] for agent in agents]
            observations = dict(zip(agents, b["observation"][index]))
            rewards = dict(zip(agents, b["reward"][index].tolist()))
            infos = dict(zip(agents, self._core.cable_infos(template, self._episode_columns, index)))
        return observations, rewards, infos

    def state(self) -> np.ndarray:
        """Centralised state: (X_t, X_t-1, e_t, e_t-1, I_t) of thesis eq. 5.1 plus the
        target position, normalised to [-1, 1], without observation noise."""
        return self._buffers["state"].copy()

    # -- rendering ------------------------------------------------------------------

    def render(self):
        if self.render_mode is None:
            return None
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()

    def __repr__(self) -> str:
        return f"CDPRParallelEnv(robot={self.robot.name!r}, reward_mode={self.reward_mode!r}, trajectory={self.trajectory!r})"


def make_renderer(robot: Robot, render_mode: str | None, fps: float):
    """A renderer for the given mode (matplotlib is only imported when rendering)."""
    if render_mode is None:
        return None
    from marl.render import Renderer

    return Renderer(robot, render_mode, fps=fps)


def record_frame(renderer, buffers: Mapping[str, np.ndarray]) -> None:
    """Hand the last reset/step's end effector, target and tensions to the renderer."""
    renderer.record(buffers["ee_position"].copy(), buffers["target_position"].copy(), buffers["tension"].copy())


def _scalar_action(agent: str, action: Any) -> float:
    """Validate one agent's action: a real number or an array of shape (1,) or ()."""
    if isinstance(action, (bool, np.bool_)):
        raise TypeError(f"action of {agent} must be a real number, got a boolean {action!r}")
    if isinstance(action, (int, np.integer)):
        # Clipped before the conversion, which overflows for ints beyond float range.
        return float(max(-2, min(2, int(action))))
    if isinstance(action, (float, np.floating)):
        return float(action)
    try:
        array = np.asarray(action)
    except Exception as error:  # noqa: BLE001 - re-raised with the agent named
        raise TypeError(f"action of {agent} is not array-like: {action!r}") from error
    if array.dtype.kind not in "fiu":
        raise TypeError(f"action of {agent} must be a real number, got dtype {array.dtype} ({action!r})")
    if array.shape not in ((1,), ()):
        raise ValueError(f"action of {agent} must have shape (1,), got shape {array.shape}")
    return float(array.reshape(()))
