"""DDPG, TD3, SAC and PPO for the shared actuator-level policy, from torchrl's building blocks.

Every algorithm works on the ``"cable"`` group of :class:`marl.torchrl.CDPREnv`:
observations ``[B, n, d]`` (d: the robot's observation layout), actions, rewards and dones ``[B, n, 1]``. Actor and critics are
one network shared by every cable (a plain MLP on each cable's features; torchrl's
``MultiAgentMLP`` for the centralised critics) behind the fixed
:class:`~marl.train.networks.CableFeatures`; the losses are torchrl's
(``DDPGLoss``, ``TD3Loss``, ``SACLoss``, ``ClipPPOLoss``), target networks follow ``SoftUpdate``,
off-policy data goes through a ``TensorDictReplayBuffer``, DDPG explores with additive
Gaussian noise (``AdditiveGaussianModule``).

An :class:`Algorithm` owns its networks, loss, optimiser and (off-policy) replay buffer;
the training loop (:mod:`marl.train.trainer`) only collects batches and calls
:meth:`Algorithm.update`. :meth:`Algorithm.deploy_module` copies the current actor into
the plain module that checkpoints store and the evaluation harness runs.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.modules import AdditiveGaussianModule, MultiAgentMLP, ProbabilisticActor, TanhDelta, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss, DDPGLoss, SACLoss, SoftUpdate, TD3Loss, ValueEstimators

from marl.torchrl.env import GROUP
from marl.train.config import TrainConfig
from marl.train.networks import (
    ACTIVATIONS,
    ActuatorPolicyNet,
    CableFeatures,
    CentralFeatures,
    CentralPolicyNet,
    RecurrentActuatorPolicyNet,
    RecurrentCableNet,
    ResidualLaw,
    StateIndependentScale,
    make_mlp,
)

__all__ = ["ALGORITHM_CLASSES", "Algorithm", "make_algorithm"]

OBS = (GROUP, "observation")
FEATURES = (GROUP, "features")
ACTION = (GROUP, "action")
#: A recurrent policy's state per cable (its memory), and the flag of an episode's first
#: step (torchrl's ``InitTracker``): the env carries the first, the policy resets on the second.
RECURRENT_STATE = (GROUP, "recurrent_state")
IS_INIT = "is_init"
CENTRAL_OBS = "central_observation"
CENTRAL_FEATURES = "central_features"
#: Whether each cable is still alive after a transition's step (False from the step it
#: breaks in): with failures in training, only these transitions reach the losses.
ALIVE_AFTER = ("next", GROUP, "mask")
#: The loss terms of the critics (value networks), the only ones stepped while the actor is held.
_CRITIC_TERMS = ("loss_critic", "loss_value", "loss_qvalue")


def _shared_mlp(
    config: TrainConfig, n_agents: int, inputs: int, outputs: int, centralised: bool = False, share_params: bool = True
) -> nn.Module:
    """A network over the cables ``[..., n, inputs] -> [..., n, outputs]``. One network shared
    by cables that each see their own input is a plain MLP on the last dimension: torchrl's
    ``MultiAgentMLP`` computes the same (same initial weights, same outputs) but swaps its
    parameters into the module on every call (3-11 % of a collection step:
    benchmarks/shared_mlp_ab.py)."""
    if share_params and not centralised:
        return make_mlp(inputs, outputs, config.hidden_units, config.hidden_layers, config.activation)
    return MultiAgentMLP(
        n_agent_inputs=inputs,
        n_agent_outputs=outputs,
        n_agents=n_agents,
        centralised=centralised,
        share_params=share_params,
        depth=config.hidden_layers,
        num_cells=config.hidden_units,
        activation_class=ACTIVATIONS[config.activation],
    )


class _ObsAction(nn.Module):
    """Q-network input: the features of a cable's observation next to its action."""

    def __init__(self, mlp: nn.Module) -> None:
        super().__init__()
        self.mlp = mlp

    def forward(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([features, action], dim=-1))


class _PerCable(nn.Module):
    """A centralised network's flat output ``[..., n k]`` as per-cable outputs ``[..., n, k]``."""

    def __init__(self, mlp: nn.Module, n_cables: int, outputs: int) -> None:
        super().__init__()
        self.mlp, self.n_cables, self.outputs = mlp, n_cables, outputs

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.mlp(observation).unflatten(-1, (self.n_cables, self.outputs))


class _RecurrentActor(nn.Module):
    """The recurrent actor as trained: features -> :class:`RecurrentCableNet` -> ``head``.
    One step per call while collecting (``[B, n, d]``, the state reset where ``is_init``);
    whole collected sequences (``[M, T, n, d]``) while ``sequences`` is set, for the losses."""

    def __init__(self, features: nn.Module, net: RecurrentCableNet, head: nn.Module) -> None:
        super().__init__()
        self.features, self.net, self.head = features, net, head
        self.sequences = False

    def forward(self, observation: torch.Tensor, state: torch.Tensor, is_init: torch.Tensor):
        x = self.features(observation)
        if self.sequences:
            out, next_state = self.net.unroll(x, state, is_init)
        else:
            out, next_state = self.net(x, self.net.restart(state, is_init))
        return (*self.head(out), next_state)


class _CentralCritic(nn.Module):
    """V(central observation) or Q(central observation, every cable's action): one value
    per robot, repeated for each cable so the losses see the group's ``[..., n, 1]``
    layout (the collaborative reward is the same for every cable)."""

    def __init__(self, mlp: nn.Module, n_cables: int) -> None:
        super().__init__()
        self.mlp, self.n_cables = mlp, n_cables

    def forward(self, observation: torch.Tensor, action: torch.Tensor | None = None) -> torch.Tensor:
        inputs = observation if action is None else torch.cat([observation, action.flatten(-2)], dim=-1)
        value = self.mlp(inputs).unsqueeze(-2)
        return value.expand(*value.shape[:-2], self.n_cables, 1)


class Algorithm:
    """Networks, loss and optimiser of one algorithm, bound to an env's specs."""

    off_policy = True

    def __init__(self, config: TrainConfig, env: Any) -> None:
        self.config = config
        self.n_agents = env.n_cables
        self.action_spec = env.full_action_spec_unbatched
        #: The training env breaks cables: broken cables' transitions are left out of the
        #: losses (no gradient from a dead cable). Off only, so that runs without
        #: failures reduce their losses exactly as before.
        self.masked = config.trains_with_faults
        #: ``policy: central``: one network on the centralised observation (eq. 5.1).
        self.central = config.policy == "central"
        self.central_dim = env.observation_spec[CENTRAL_OBS].shape[-1] if self.central else 0
        if self.central:
            central = CentralFeatures(env.robot.dof, self.n_agents, config.difference_gain)
            self.central_features = TensorDictModule(central, in_keys=[CENTRAL_OBS], out_keys=[CENTRAL_FEATURES])
        #: The robot's observation layout (``observation.layout``), which the policy records.
        self.layout = env.robot.observation_layout
        features = CableFeatures(config.difference_gain, self.layout)
        self.obs_dim = features.dim
        self.features = TensorDictModule(features, in_keys=[OBS], out_keys=[FEATURES])
        self.actor_mlp: nn.Module
        self.actor_body: TensorDictModule
        self.policy: TensorDictModule
        self.loss: Any
        self.optimizer: torch.optim.Optimizer
        self.target_updater: SoftUpdate | None = None
        self.buffer: TensorDictReplayBuffer | None = None
        #: False while only the critics learn (``critic_warmup_frames``; set by the trainer).
        self.actor_learns = True

    # -- what the loop uses -----------------------------------------------------------

    @property
    def collection_policy(self) -> TensorDictModule:
        """The policy the collector runs (with exploration)."""
        return self.policy

    def update(self, batch: TensorDictBase, learn: bool = True) -> dict[str, float]:
        """Take in one collected batch ``[num_envs, T]`` and, if ``learn``, learn from it;
        returns mean losses. Off-policy (this default): the batch joins the replay buffer
        (warm-up batches only fill it), then ``updates_per_batch`` sampled minibatches."""
        assert self.buffer is not None
        self.buffer.extend(batch.reshape(-1))
        if not learn:
            return {}
        return self._learn(self.buffer.sample() for _ in range(self.config.updates_per_batch))

    @property
    def actor_outputs(self) -> int:
        return 1

    def deploy_module(self) -> ActuatorPolicyNet | CentralPolicyNet:
        """A copy of the current actor as a plain module: on ``[..., 6]`` for the actuator
        policy, on the centralised observation for the central one."""
        c = self.config
        shape = (c.hidden_units, c.hidden_layers, c.activation)
        if self.central:
            net = CentralPolicyNet(self.central_dim, self.n_agents, *shape, self.actor_outputs, c.difference_gain)
        elif c.recurrent_units:
            net = RecurrentActuatorPolicyNet(*shape, c.difference_gain, self.actor_outputs, self.layout, c.recurrent_units)
        else:
            net = ActuatorPolicyNet(*shape, c.difference_gain, self.actor_outputs, self.layout, c.residual_gain)
        self._trained_part(net).load_state_dict({k: v.detach().clone() for k, v in self.actor_mlp.state_dict().items()})
        net.eval()
        return net

    def load_actor(self, module: ActuatorPolicyNet | RecurrentActuatorPolicyNet | CentralPolicyNet) -> None:
        """Set the actor, and the target actor where there is one, to the weights of a
        deployed ``module`` of this shape (:meth:`deploy_module` the other way round)."""
        self.actor_mlp.load_state_dict(self._trained_part(module).state_dict())  # in place: the loss's parameters
        target = getattr(self.loss, "target_actor_network_params", None)  # DDPG's, TD3's
        if target is not None:
            target.data.update_(self.loss.actor_network_params.data)

    def _trained_part(self, module: nn.Module) -> nn.Module:
        """The part of a deployed module whose weights are :attr:`actor_mlp`'s."""
        return module.net if self.config.recurrent_units else module.mlp

    @property
    def policy_kind(self) -> str:
        return "central" if self.central else "actuator"

    def network_metadata(self) -> dict[str, Any]:
        c = self.config
        return {
            "hidden_units": c.hidden_units,
            "hidden_layers": c.hidden_layers,
            "activation": c.activation,
            "difference_gain": c.difference_gain,
            "residual_gain": c.residual_gain,
            "recurrent_units": c.recurrent_units,
            "outputs": self.actor_outputs,
            "head": "tanh of the first output (the mean for stochastic policies)",
        }

    def state_dict(self) -> dict[str, Any]:
        state = {"loss": self.loss.state_dict(), "optimizer": self.optimizer.state_dict()}
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])

    # -- helpers ------------------------------------------------------------------------

    def _loss_terms(self, losses: TensorDictBase) -> list[str]:
        """The loss terms this optimiser step minimises (all of them by default)."""
        return [key for key in losses.keys() if key.startswith("loss_")]

    def _step(self, losses: TensorDictBase) -> None:
        terms = self._loss_terms(losses)
        if not self.actor_learns:
            terms = [key for key in terms if key in _CRITIC_TERMS]
        total = sum(losses[key] for key in terms)
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.config.max_grad_norm)
        self.optimizer.step()
        if self.target_updater is not None:
            self.target_updater.step()

    def _make_buffer(self) -> TensorDictReplayBuffer:
        c = self.config
        return TensorDictReplayBuffer(
            storage=LazyTensorStorage(c.buffer_size), sampler=RandomSampler(), batch_size=c.batch_size
        )

    def _learn(self, minibatches: Iterable[TensorDictBase]) -> dict[str, float]:
        """One optimiser step per minibatch; the mean of each loss term over the steps."""
        totals: dict[str, float] = {}
        count = 0
        for minibatch in minibatches:
            losses = self.loss(minibatch)
            self._step(losses)
            count += 1
            for key, value in losses.items():
                if key.startswith("loss_"):
                    totals[key] = totals.get(key, 0.0) + float(value.detach())
        return {k: v / max(count, 1) for k, v in totals.items()}

    def _mlp(self, inputs: int, outputs: int) -> nn.Module:
        c = self.config
        return make_mlp(inputs, outputs, c.hidden_units, c.hidden_layers, c.activation)

    def _actor_body(self, out_keys: list[Any], head: nn.Module | None = None) -> TensorDictModule:
        """Observation -> the actor's distribution parameters under ``out_keys``: the
        shared per-cable network behind the cable features, or the centralised network."""
        outputs = self.actor_outputs
        if self.config.recurrent_units:
            c = self.config
            self.actor_mlp = RecurrentCableNet(self.obs_dim, outputs, c.recurrent_units, c.hidden_units, c.hidden_layers, c.activation)
            assert head is not None  # PPO's log std
            actor = _RecurrentActor(self.features.module, self.actor_mlp, head)
            self.actor_body = TensorDictModule(
                actor, in_keys=[OBS, RECURRENT_STATE, IS_INIT], out_keys=[*out_keys, ("next", *RECURRENT_STATE)]
            )
            return self.actor_body
        if self.central:
            self.actor_mlp = self._mlp(self.central_dim, self.n_agents * outputs)
            net: nn.Module = _PerCable(self.actor_mlp, self.n_agents, outputs)
            features = self.central_features
        else:
            self.actor_mlp = _shared_mlp(self.config, self.n_agents, self.obs_dim, outputs)
            net, features = self.actor_mlp, self.features
            if self.config.residual_gain:
                net = ResidualLaw(net, self.config.residual_gain)
        # One module from observation to parameters, not a sequence of a features module
        # and a network: each tensordict module a step passes through has a fixed cost.
        layers = [features.module, net] + ([] if head is None else [head])
        #: Observation -> distribution parameters (what deploy_module reproduces).
        self.actor_body = TensorDictModule(nn.Sequential(*layers), in_keys=features.in_keys, out_keys=out_keys)
        return self.actor_body

    def _tanh_normal_actor(self, head: nn.Module) -> ProbabilisticActor:
        """A stochastic actor: ``head`` turns the network's output into loc and scale of a
        Gaussian squashed into the action range by tanh."""
        params = [(GROUP, "loc"), (GROUP, "scale")]
        return ProbabilisticActor(
            module=self._actor_body(params, head),
            spec=self.action_spec,
            in_keys=params,
            out_keys=[ACTION],
            distribution_class=TanhNormal,
            distribution_kwargs={"low": -1.0, "high": 1.0},
            return_log_prob=True,
        )

    def _deterministic_actor(self) -> ProbabilisticActor:
        """DDPG's and TD3's actor: the network's output squashed into the action range."""
        return ProbabilisticActor(
            module=self._actor_body([(GROUP, "param")]),
            spec=self.action_spec,
            in_keys=[(GROUP, "param")],
            out_keys=[ACTION],
            distribution_class=TanhDelta,
            distribution_kwargs={"low": -1.0, "high": 1.0},
            return_log_prob=False,
        )

    def _exploration(self) -> AdditiveGaussianModule:
        """Additive Gaussian exploration noise of constant ``exploration_std``."""
        std = float(self.config.exploration_std)
        return AdditiveGaussianModule(
            spec=self.action_spec, sigma_init=std, sigma_end=std, annealing_num_steps=1, action_key=ACTION
        )

    def _q_network(self) -> TensorDictModule:
        out_keys = [(GROUP, "state_action_value")]
        if self.central:
            critic = _CentralCritic(self._mlp(self.central_dim + self.n_agents, 1), self.n_agents)
            return TensorDictSequential(self.central_features, ValueOperator(critic, in_keys=[CENTRAL_FEATURES, ACTION], out_keys=out_keys))
        # centralised_critic: Q_k of every cable's features and action, one network per
        # cable (MADDPG). It sees the other winches' commands, so dQ_k/da_k is the effect
        # of cable k's own command with the others held: what a decentralised critic
        # cannot tell apart from the commands of the other cables that the shared policy
        # correlates with its own (docs/training.md).
        centralised = self.config.centralised_critic
        mlp = _shared_mlp(self.config, self.n_agents, self.obs_dim + 1, 1, centralised=centralised, share_params=not centralised)
        value = ValueOperator(_ObsAction(mlp), in_keys=[FEATURES, ACTION], out_keys=out_keys)
        # The critic computes its own features so it never depends on what was stored.
        return TensorDictSequential(self.features, value)

    def _v_network(self) -> TensorDictModule:
        out_keys = [(GROUP, "state_value")]
        if self.central:
            critic = _CentralCritic(self._mlp(self.central_dim, 1), self.n_agents)
            return TensorDictSequential(self.central_features, ValueOperator(critic, in_keys=[CENTRAL_FEATURES], out_keys=out_keys))
        mlp = _shared_mlp(self.config, self.n_agents, self.obs_dim, 1, centralised=self.config.centralised_critic)
        return TensorDictSequential(self.features, ValueOperator(mlp, in_keys=[FEATURES], out_keys=out_keys))

    def _set_group_keys(self, **extra: Any) -> None:
        self.loss.set_keys(
            reward=(GROUP, "reward"), done=(GROUP, "done"), terminated=(GROUP, "terminated"), **extra
        )
        if self.masked and self.off_policy:
            # torchrl's losses reduce over the positions where this entry is True. The
            # break step itself is out too: its reward is the env's 0, not the cable's.
            # (PPO marks its valid positions in update, after the advantages.)
            self.loss.loss_mask_key = ALIVE_AFTER

    def _param_groups(self, actor_params: Any, critic_params: Any) -> list[dict[str, Any]]:
        return [
            {"params": list(actor_params.values(True, True)), "lr": self.config.actor_lr},
            {"params": list(critic_params.values(True, True)), "lr": self.config.critic_lr},
        ]


class DDPG(Algorithm):
    """Deterministic policy gradient with a Q critic, shared per cable or (``centralised_critic``)
    one per cable on every cable (thesis 1.4, 4.2.1)."""

    def __init__(self, config: TrainConfig, env: Any) -> None:
        super().__init__(config, env)
        self.actor = self._deterministic_actor()
        self.policy = TensorDictSequential(self.actor, self._exploration())
        self.loss = DDPGLoss(actor_network=self.actor, value_network=self._q_network(), delay_actor=True, delay_value=True)
        self._set_group_keys(state_action_value=(GROUP, "state_action_value"))
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=config.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=config.tau)
        self.optimizer = torch.optim.Adam(self._param_groups(self.loss.actor_network_params, self.loss.value_network_params))
        self.buffer = self._make_buffer()


class TD3(Algorithm):
    """DDPG with the three fixes of Fujimoto et al. (2018) that keep its critic honest:
    two Q critics and the smaller of their targets, smoothed target actions (clipped
    Gaussian noise on the target policy's action) and a delayed actor (one actor step per
    ``policy_delay`` critic steps)."""

    def __init__(self, config: TrainConfig, env: Any) -> None:
        super().__init__(config, env)
        self.actor = self._deterministic_actor()
        self.policy = TensorDictSequential(self.actor, self._exploration())
        self.loss = TD3Loss(
            actor_network=self.actor,
            qvalue_network=self._q_network(),
            action_spec=self.action_spec[ACTION],
            num_qvalue_nets=2,
            policy_noise=float(config.target_noise),
            noise_clip=float(config.target_noise_clip),
            loss_function="l2",
        )
        self._set_group_keys(state_action_value=(GROUP, "state_action_value"), action=ACTION)
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=config.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=config.tau)
        self.optimizer = torch.optim.Adam(self._param_groups(self.loss.actor_network_params, self.loss.qvalue_network_params))
        self.buffer = self._make_buffer()
        self._critic_steps = 0

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "critic_steps": self._critic_steps}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self._critic_steps = int(state["critic_steps"])

    def _loss_terms(self, losses: TensorDictBase) -> list[str]:
        # The actor every policy_delay critic steps (the target networks follow every step).
        self._critic_steps += 1
        if self._critic_steps % self.config.policy_delay:
            return ["loss_qvalue"]
        return ["loss_actor", "loss_qvalue"]


class SAC(Algorithm):
    """Soft actor-critic with two Q critics, shared per cable or (``centralised_critic``)
    one per cable on every cable (thesis 1.4, 4.2.3)."""

    def __init__(self, config: TrainConfig, env: Any) -> None:
        super().__init__(config, env)
        self.actor = self._tanh_normal_actor(NormalParamExtractor())
        self.policy = self.actor
        self.loss = SACLoss(
            actor_network=self.actor,
            qvalue_network=self._q_network(),
            num_qvalue_nets=2,
            alpha_init=float(config.alpha),
            fixed_alpha=bool(config.fixed_alpha),
            action_spec=self.action_spec,
            delay_qvalue=True,
        )
        self._set_group_keys(state_action_value=(GROUP, "state_action_value"), action=ACTION)
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=config.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=config.tau)
        groups = self._param_groups(self.loss.actor_network_params, self.loss.qvalue_network_params)
        if not config.fixed_alpha:
            groups.append({"params": [self.loss.log_alpha], "lr": config.actor_lr})
        self.optimizer = torch.optim.Adam(groups)
        self.buffer = self._make_buffer()

    @property
    def actor_outputs(self) -> int:
        return 2


class PPO(Algorithm):
    """Clipped PPO with GAE; a per-cable or (``centralised_critic``) centralised value
    network (thesis 1.4, 4.2.2)."""

    off_policy = False

    def __init__(self, config: TrainConfig, env: Any) -> None:
        super().__init__(config, env)
        self.actor = self._tanh_normal_actor(StateIndependentScale(1, config.init_log_std))
        self.policy = self.actor
        self.loss = ClipPPOLoss(
            actor_network=self.actor,
            critic_network=self._v_network(),
            clip_epsilon=config.clip_epsilon,
            entropy_coeff=config.entropy_coef,
            # Standardise advantages over envs and cables together (one shared policy).
            normalize_advantage=True,
            normalize_advantage_exclude_dims=(-1,),
        )
        self._set_group_keys(
            action=ACTION,
            value=(GROUP, "state_value"),
            advantage=(GROUP, "advantage"),
            value_target=(GROUP, "value_target"),
            sample_log_prob=(GROUP, "action_log_prob"),
        )
        self.loss.make_value_estimator(ValueEstimators.GAE, gamma=config.gamma, lmbda=config.gae_lambda)
        self.optimizer = torch.optim.Adam(self._param_groups(self.loss.actor_network_params, self.loss.critic_network_params))

    def hold_log_std(self, value: float) -> None:
        """Set the policy's log std to ``value`` and stop learning it (``fixed_log_std``);
        the collection policy shares the parameter, so it explores with that std too."""
        (log_std,) = [p for name, p in self.loss.named_parameters() if name.endswith("log_std")]
        with torch.no_grad():
            log_std.fill_(value)
        log_std.requires_grad_(False)

    def update(self, batch: TensorDictBase, learn: bool = True) -> dict[str, float]:
        """Write GAE's advantages and value targets into ``batch`` and, if ``learn``, take
        ``epochs`` passes of minibatch steps over it; returns mean losses."""
        if self.masked:
            _end_at_breaks(batch)
        with torch.no_grad():
            self.loss.value_estimator(
                batch, params=self.loss.critic_network_params, target_params=self.loss.target_critic_network_params
            )
        if self.masked:
            # torchrl 0.14's ClipPPOLoss standardises advantages over the positions where
            # "shifted_valid" is True, and (loss_mask_key "auto") reduces its losses over them.
            batch.set("shifted_valid", batch.get(ALIVE_AFTER).unsqueeze(-1))
        if not learn:
            return {}
        if self.config.recurrent_units:
            return self._learn_sequences(batch)
        data = batch.reshape(-1)
        size = data.shape[0]
        minibatch = min(self.config.minibatch_size, size)

        def minibatches() -> Iterator[TensorDictBase]:
            for _ in range(self.config.epochs):
                order = torch.randperm(size)
                for start in range(0, size - minibatch + 1, minibatch):
                    yield data[order[start : start + minibatch]]

        return self._learn(minibatches())

    def _learn_sequences(self, batch: TensorDictBase) -> dict[str, float]:
        """A recurrent policy's epochs: minibatches of whole env segments ``[M, T]``
        (``minibatch_size`` / T envs each), which its actor unrolls from their first
        step's collected state."""
        envs, steps = batch.shape
        per_minibatch = max(1, min(envs, self.config.minibatch_size // steps))
        actor = self.actor_body.module

        def minibatches() -> Iterator[TensorDictBase]:
            for _ in range(self.config.epochs):
                order = torch.randperm(envs)
                for start in range(0, envs - per_minibatch + 1, per_minibatch):
                    yield batch[order[start : start + per_minibatch]]

        actor.sequences = True
        try:
            return self._learn(minibatches())
        finally:
            actor.sequences = False


def _end_at_breaks(batch: TensorDictBase) -> None:
    """Make a broken cable's trajectory end (truncated: bootstrapped from its value) at the
    step it breaks in, so GAE carries nothing back from the steps after, where its
    observation is zero and its reward the env's 0."""
    left = ~batch.get(ALIVE_AFTER).unsqueeze(-1)
    for flag in ("done", "truncated"):
        key = ("next", GROUP, flag)
        batch.set(key, batch.get(key) | left)


ALGORITHM_CLASSES: dict[str, type[Algorithm]] = {"ddpg": DDPG, "td3": TD3, "sac": SAC, "ppo": PPO}


def make_algorithm(config: TrainConfig, env: Any) -> Algorithm:
    """The algorithm ``config.algo`` for ``env`` (a :class:`marl.torchrl.CDPREnv`)."""
    return ALGORITHM_CLASSES[config.algo](config, env)
