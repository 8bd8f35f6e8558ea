"""A native batched torchrl environment over the Rust core's batch.

One ``step`` of :class:`CDPREnv` is one call into Rust that steps every robot of the
batch in parallel (:class:`marl.envs.batch.CDPRBatch`), so a collector gets thousands of
cable transitions per Python round trip. The keys follow torchrl's multi-agent
convention, with the group name torchrl's ``PettingZooWrapper`` gives our agents
(``cable_0 ... cable_{n-1}`` -> group ``"cable"``), so policies and losses written for
the wrapped PettingZoo env work unchanged:

================================  ===================  ========================
key                               shape                dtype
================================  ===================  ========================
``("cable", "observation")``      ``[B, n, d]``        float32, in [-1, 1]
``("cable", "mask")``             ``[B, n]``           bool, False for a broken cable
``("cable", "action")``           ``[B, n, 1]``        float32, in [-1, 1]
``("cable", "reward")``           ``[B, n, 1]``        float32
``("cable", "done")`` (and
``"terminated"``, ``"truncated"``)  ``[B, n, 1]``        bool
``"done"``, ``"terminated"``,
``"truncated"``                   ``[B, 1]``           bool
``"state"`` (``return_state``)    ``[B, 5 dof + n]``   float32
``"central_observation"``
(``return_central_observation``)  ``[B, 4 dof + n]``   float32
``("cable", "info", key)``
(``return_info``)                 ``[B, n, ...]``      float32
================================  ===================  ========================

With ``return_info``, the ``episode_*`` infos carry what each env's episode drew (domain
randomisation, the mixture's component; ``marl.envs.cdpr.EPISODE_INFO_KEYS``).

d is the length of the robot's observation layout (6 for the thesis's eq. 5.2, 7 for
``observation.layout: anticipation``, 8 for ``incremental`` and ``integral``;
``robot.observation_entries`` names them).

A cable that breaks (the robot config's ``faults:``, docs/faults.md) stays in the batch with
``("cable", "mask")`` False and a zero reward from the step it breaks in, and a zero
observation after that step's (its final one) until its env's episode ends; losses leave
such entries out (the convention of torchrl's multi-agent envs).

Episodes end per env (all cables of a robot end together); torchrl resets ended envs
through ``"_reset"`` (``Collector`` and ``rollout`` do this), and only those envs move to
a new episode. Seeding: ``set_seed(s)`` makes the next reset seed env ``i`` with
``marl.env_seed(s, i)``, as ``marl.make_batch(seed=s)`` does.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from marl.envs.batch import CDPRBatch
from marl.envs.cdpr import INFO_KEYS, ROBOT_INFO_KEYS
from marl.envs.spec import check_seed
from marl.robot import Robot

__all__ = ["GROUP", "CDPREnv"]

#: The agents' group name (torchrl's PettingZooWrapper derives it from ``cable_k``).
GROUP = "cable"

_CPU = torch.device("cpu")


class CDPREnv(EnvBase):
    """``num_envs`` cable robots as one batched multi-agent torchrl environment.

    Args:
        robot: a shipped robot name, a YAML path or a :class:`marl.Robot`.
        num_envs: the batch size B.
        device: where the tensors go (``"cpu"`` by default; the physics always runs on
            the CPU, so another device costs one host-to-device copy per step).
        reward_mode, trajectory, max_cycles, **overrides: as for :func:`marl.parallel_env`.
        seed: the batch seed until :meth:`set_seed` gives another (random if None).
        num_threads: threads stepping the batch (see :class:`marl.envs.batch.CDPRBatch`);
            with several collector processes on few cores, 1 per process avoids
            oversubscription.
        return_state: add the centralised state (:meth:`CDPRParallelEnv.state`) as ``"state"``.
        return_info: add the parallel env's infos under ``("cable", "info", key)``.
        return_central_observation: add the conventional centralised observation
            (eq. 5.1, the observation of :func:`marl.single_agent_env`) as
            ``"central_observation"``; with the collaborative reward this is a batch of
            single-agent envs (the centralised baseline of ``marl train --policy central``).

    The outputs are copied out of the core's buffers each step (torchrl keeps every
    step's tensors, for instance in ``rollout``, so it needs tensors of its own); the
    actions go in without a copy when they are float32 on the CPU.

    Speed on few cores: after each of its own operations torch's OpenMP threads spin for
    a while, taking cores from the threads that step the robots. Setting
    ``OMP_WAIT_POLICY=PASSIVE`` in the environment before torch is imported avoids this
    (on the 2-core benchmark machine, cdpr4 x 4096: 10.5 -> 6.3 ms per step; see
    ``benchmarks/RESULTS.md``). Worker processes must be started with ``spawn`` (torchrl's
    default), not ``fork``: the core's thread pool does not survive a fork.

    Pickle, cloudpickle and ``copy.deepcopy`` copy the env with its full state (every
    robot's RNG streams and a seed given to :meth:`set_seed` included): a copy continues
    exactly as the original would (docs/scaling.md).
    """

    batch_locked = True

    def __init__(
        self,
        robot: str | os.PathLike[str] | Robot = "cdpr4",
        num_envs: int = 1024,
        device: torch.device | str = "cpu",
        reward_mode: str = "collaborative",
        trajectory: str | Mapping[str, Any] = "random",
        max_cycles: int = 1000,
        seed: int | None = None,
        num_threads: int | None = None,
        return_state: bool = False,
        return_info: bool = False,
        return_central_observation: bool = False,
        **overrides: Any,
    ) -> None:
        self._batch = CDPRBatch(
            robot,
            num_envs=num_envs,
            reward_mode=reward_mode,
            trajectory=trajectory,
            max_cycles=max_cycles,
            seed=seed,
            num_threads=num_threads,
            auto_reset=False,
            **overrides,
        )
        super().__init__(device=device, batch_size=torch.Size([self._batch.num_envs]))
        self.robot = self._batch.robot
        self.possible_agents = self._batch.possible_agents
        self.group_map = {GROUP: list(self.possible_agents)}
        self.return_state = bool(return_state)
        self.return_info = bool(return_info)
        self.return_central_observation = bool(return_central_observation)
        self._pending_seed: int | None = None
        # The batch's views of its buffers (not `_buffers`: that is nn.Module's registry).
        self._views = self._batch._buffers
        self._make_specs()

    # -- pickling -------------------------------------------------------------------

    # nn.Module (EnvBase's base) pickles the __dict__; the batch pickles itself, and the
    # views of its buffers are taken from the copy of the batch, not pickled as arrays.
    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        del state["_views"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._views = self._batch._buffers

    # -- specs ----------------------------------------------------------------------

    @property
    def num_envs(self) -> int:
        return self._batch.num_envs

    @property
    def n_cables(self) -> int:
        return self._batch.n_cables

    def _make_specs(self) -> None:
        b, n, device = self.num_envs, self.n_cables, self.device
        obs_dim = len(self.robot.observation_entries)
        group_obs = {
            "observation": Bounded(-1.0, 1.0, shape=(b, n, obs_dim), dtype=torch.float32, device=device),
            "mask": Categorical(2, shape=(b, n), dtype=torch.bool, device=device),
        }
        if self.return_info:
            group_obs["info"] = Composite(
                {key: Unbounded(shape=(b, n, *self._info(key).shape[2:]), device=device) for key in INFO_KEYS},
                shape=(b, n),
                device=device,
            )
        observation = {GROUP: Composite(group_obs, shape=(b, n), device=device)}
        if self.return_state:
            dim = self._views["state"].shape[1]
            observation["state"] = Bounded(-1.0, 1.0, shape=(b, dim), dtype=torch.float32, device=device)
        if self.return_central_observation:
            dim = self._views["central_observation"].shape[1]
            observation["central_observation"] = Bounded(-1.0, 1.0, shape=(b, dim), dtype=torch.float32, device=device)
        self.observation_spec = Composite(observation, shape=(b,), device=device)
        action = Bounded(-1.0, 1.0, shape=(b, n, 1), dtype=torch.float32, device=device)
        self.action_spec = Composite({GROUP: Composite({"action": action}, shape=(b, n))}, shape=(b,), device=device)
        reward = Unbounded(shape=(b, n, 1), dtype=torch.float32, device=device)
        self.reward_spec = Composite({GROUP: Composite({"reward": reward}, shape=(b, n))}, shape=(b,), device=device)
        flags = ("done", "terminated", "truncated")
        done = {key: Categorical(2, shape=(b, 1), dtype=torch.bool, device=device) for key in flags}
        done[GROUP] = Composite(
            {key: Categorical(2, shape=(b, n, 1), dtype=torch.bool, device=device) for key in flags}, shape=(b, n)
        )
        self.done_spec = Composite(done, shape=(b,), device=device)

    # -- episode --------------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        # Taken by the next reset; the same seed rule as every other env API.
        self._pending_seed = None if seed is None else check_seed(seed)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        seed, self._pending_seed = self._pending_seed, None
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is None or bool(reset.all()):
            self._batch.reset(seed)
        else:
            self._batch.reset(seed, env_mask=reset.reshape(self.num_envs).cpu().numpy())
        return self._output(with_reward=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action"))
        if action.device.type != "cpu":
            action = action.cpu()
        self._batch.step(action.detach().numpy())
        return self._output(with_reward=True)

    def _output(self, with_reward: bool) -> TensorDictBase:
        buffers, b, n = self._views, self.num_envs, self.n_cables
        terminated = torch.from_numpy(buffers["terminated"]).unsqueeze(-1)
        truncated = torch.from_numpy(buffers["truncated"]).unsqueeze(-1)
        flags = {"terminated": terminated.clone(), "truncated": truncated.clone(), "done": terminated | truncated}
        group: dict[str, Any] = {
            "observation": torch.from_numpy(buffers["observation"]).clone(),
            "mask": torch.from_numpy(buffers["alive"]).clone(),
        }
        if with_reward:
            # float64 -> float32 makes the copy torchrl needs.
            group["reward"] = torch.from_numpy(buffers["reward"]).to(torch.float32).unsqueeze(-1)
        for key, value in flags.items():
            group[key] = value.unsqueeze(1).expand(b, n, 1).clone()
        # Built on the CPU, where the core's buffers are, with the device named: a
        # TensorDict without one goes through `.to(device)`, which costs as much as the
        # rest of this method even when the device is the CPU (measured at one env).
        if self.return_info:
            group["info"] = TensorDict({key: self._info(key) for key in INFO_KEYS}, batch_size=(b, n), device=_CPU)
        out = {GROUP: TensorDict(group, batch_size=(b, n), device=_CPU), **flags}
        if self.return_state:
            out["state"] = torch.from_numpy(buffers["state"]).clone()
        if self.return_central_observation:
            out["central_observation"] = torch.from_numpy(buffers["central_observation"]).clone()
        tensordict = TensorDict(out, batch_size=(b,), device=_CPU)
        return tensordict if self.device == _CPU else tensordict.to(self.device, non_blocking=True)

    def _info(self, key: str) -> torch.Tensor:
        """One info as float32 [B, n, ...] (a copy: infos are float64 or bool in the core);
        per-env values are repeated for every cable, as PettingZoo gives them per agent."""
        value = torch.from_numpy(np.ascontiguousarray(self._batch._infos[key])).to(torch.float32)
        if key in ROBOT_INFO_KEYS:
            value = value.unsqueeze(1).expand(self.num_envs, self.n_cables, *value.shape[1:]).contiguous()
        return value

    def __repr__(self) -> str:
        return f"CDPREnv(robot={self.robot.name!r}, num_envs={self.num_envs}, device={self.device})"
