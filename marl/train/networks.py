"""Networks of the actuator-level policy and its critics.

One small network is shared by every winch: it maps one cable's observation
(eq. 5.2: L_t-3, L_t-2, L_t-1, L_t, L_target,t, I_t, normalised to [-1, 1]) to that
winch's action. During training it is one MLP applied to every cable of the ``"cable"``
group (what a torchrl ``MultiAgentMLP`` with ``share_params=True`` computes, without
its per-call cost); for deployment the same weights are loaded into
:class:`ActuatorPolicyNet`, a plain module on ``[..., 6]`` that runs on any number of
cables. The ``anticipation`` layout (``observation.layout`` of the robot config)
appends L_target,t-1, so that the policy can feed the target's rate forward as a tracking
controller does; its networks take ``[..., 7]``. The ``incremental`` layout appends
u_t-1, the winch's last applied set speed, as well (``[..., 8]``): a policy can then
step from its last command, the velocity form of integral action. The ``integral``
layout appends E_t instead, the integral of the cable's length error (``[..., 8]``):
integral action itself, as in the PID.

:class:`CableFeatures` is a fixed (not learned) linear map placed in front of every
network: length *differences* matter at the millimetre scale, which in the normalised
observation is ~1e-4, far below what a freshly initialised network resolves. The map
turns the observation into the target-length error and the three most recent length
changes, multiplied by ``difference_gain``, plus L_t and I_t unchanged. It is part of the
policy (recorded in every checkpoint) and identical for every cable, so it changes
nothing about transfer; ``difference_gain=0`` selects the thesis's raw vector instead.
For the other layouts it adds the target-length change L_target,t - L_target,t-1 and
passes u_t-1 or E_t unchanged.

:class:`RecurrentCableNet` gives the shared network a memory of its own cable: a GRU cell
between the features and the MLP, its state carried from step to step (and reset with the
episode). The observation stays the layout's, so a recurrent policy on the thesis layout
still sees only eq. 5.2, and its memory is per cable, so it runs on any number of cables;
:class:`RecurrentActuatorPolicyNet` is its deployable form.
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP

from marl.train.config import OBSERVATION_LAYOUTS

__all__ = [
    "ACTIVATIONS",
    "OBSERVATION_LAYOUTS",
    "ActuatorPolicyNet",
    "CableFeatures",
    "CentralFeatures",
    "CentralPolicyNet",
    "RecurrentActuatorPolicyNet",
    "RecurrentCableNet",
    "ResidualLaw",
    "StateIndependentScale",
    "layout_name",
    "make_mlp",
]

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


def layout_name(entries: tuple[str, ...] | list[str]) -> str:
    """The name of the layout with these entries; ValueError for any other list."""
    for name, layout in OBSERVATION_LAYOUTS.items():
        if tuple(entries) == layout:
            return name
    raise ValueError(f"unknown observation layout {list(entries)}; this version of marl has {list(OBSERVATION_LAYOUTS)}")


class _FixedMap(nn.Module):
    """A fixed (not learned) square linear map on the last axis, stored as the buffer
    ``weight`` so that it travels with the weights."""

    def __init__(self, weight: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("weight", weight)

    @property
    def dim(self) -> int:
        return self.weight.shape[0]

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation @ self.weight


class CableFeatures(_FixedMap):
    """[L_t - L_target, L_t - L_t-1, L_t-1 - L_t-2, L_t-2 - L_t-3] x gain, then L_t, I_t;
    for the other layouts also (L_target,t - L_target,t-1) x gain, the target's rate, and
    their last entry (u_t-1 or E_t) unchanged.

    With ``gain == 0`` the observation passes through unchanged (the thesis's vector).
    """

    def __init__(self, difference_gain: float = 100.0, layout: str = "thesis") -> None:
        g = float(difference_gain)
        dim = len(OBSERVATION_LAYOUTS[layout])
        if g == 0.0:
            weight = torch.eye(dim)
        else:
            weight = torch.zeros(dim, dim)
            l3, l2, l1, l0, target, current = range(6)
            differences = [(l0, target), (l0, l1), (l1, l2), (l2, l3)]
            for column, (plus, minus) in enumerate(differences):
                weight[plus, column] = g
                weight[minus, column] = -g
            weight[l0, 4] = 1.0
            weight[current, 5] = 1.0
            entries = OBSERVATION_LAYOUTS[layout]
            if "L_target_t-1" in entries:
                previous_target = entries.index("L_target_t-1")
                weight[target, previous_target] = g
                weight[previous_target, previous_target] = -g
            # u_t-1 (the action's units) and E_t (normalised by integral_scale) pass unchanged.
            for name in ("u_t-1", "E_t"):
                if name in entries:
                    weight[entries.index(name), entries.index(name)] = 1.0
        super().__init__(weight)
        self.difference_gain = g


class CentralFeatures(_FixedMap):
    """The centralised observation of eq. 5.1 (X_t, X_t-1, e_t, e_t-1, I_t, normalised
    by the workspace extent R) as [X_t, (X_t - X_t-1) x gain, e_t x gain,
    (e_t - e_t-1) x gain, I_t]: a centimetre of error is 0.0015 in the observation, too
    little for a fresh network, and O(0.1) here (the role of :class:`CableFeatures`).
    ``gain == 0`` passes the observation through unchanged."""

    def __init__(self, dof: int, n_cables: int, gain: float = 100.0) -> None:
        dim = 4 * dof + n_cables
        if gain == 0.0:
            weight = torch.eye(dim)
        else:
            weight = torch.zeros(dim, dim)
            x, x_prev, e, e_prev = (range(k * dof, (k + 1) * dof) for k in range(4))
            for i, j, ie, je in zip(x, x_prev, e, e_prev):
                weight[i, i] = 1.0
                weight[i, j], weight[j, j] = gain, -gain
                weight[ie, ie] = gain
                weight[ie, je], weight[je, je] = gain, -gain
            for k in range(4 * dof, dim):
                weight[k, k] = 1.0
        super().__init__(weight)


def make_mlp(in_features: int, out_features: int, hidden_units: int, hidden_layers: int, activation: str) -> MLP:
    """A plain MLP with the same structure, parameter names and initial weights as the
    per-agent network a ``MultiAgentMLP`` builds with ``depth=hidden_layers,
    num_cells=hidden_units``."""
    return MLP(
        in_features=in_features,
        out_features=out_features,
        depth=hidden_layers,
        num_cells=hidden_units,
        activation_class=ACTIVATIONS[activation],
    )


class StateIndependentScale(nn.Module):
    """Appends a learned, state-independent standard deviation to a network's mean output
    (PPO's Gaussian policy; the thesis initialises its log-std at -1.3, table 4.3)."""

    def __init__(self, action_dim: int, init_log_std: float) -> None:
        super().__init__()
        self.log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))

    def forward(self, loc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return loc, self.log_std.exp().expand_as(loc)


class ResidualLaw(nn.Module):
    """A residual policy's network: ``gain`` x the length-error feature (the first of
    :class:`CableFeatures`, ``difference_gain`` x (L_t - L_target)) added to the first
    output of ``net``, so that before the tanh the policy is a per-cable proportional law
    on the length error plus a learned correction (``gain`` 0.8 with ``difference_gain``
    100 is a = 80 (L_t - L_target) in normalised units, the README's example law)."""

    def __init__(self, net: nn.Module, gain: float) -> None:
        super().__init__()
        self.net, self.gain = net, float(gain)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        out = self.net(features)
        base = torch.zeros_like(out)
        base[..., :1] = self.gain * features[..., :1]
        return out + base


class ActuatorPolicyNet(nn.Module):
    """The deployable shared policy: features -> MLP -> tanh of the first output (the
    deterministic action; stochastic policies keep their mean). Works on ``[..., d]``
    (d: the layout's length) for any number of cables and returns ``[..., 1]`` in [-1, 1]."""

    def __init__(
        self, hidden_units: int, hidden_layers: int, activation: str, difference_gain: float, outputs: int,
        layout: str = "thesis", residual_gain: float = 0.0,
    ) -> None:
        super().__init__()
        self.features = CableFeatures(difference_gain, layout)
        self.mlp = make_mlp(self.features.dim, outputs, hidden_units, hidden_layers, activation)
        #: Gain of the proportional base law of a residual policy (0: a pure policy).
        self.residual_gain = float(residual_gain)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        features = self.features(observation)
        return torch.tanh(self.mlp(features)[..., :1] + self.residual_gain * features[..., :1])


class RecurrentCableNet(nn.Module):
    """The shared per-cable network with memory: a GRU cell of ``units`` units reads the
    cable's features each step, and the MLP maps the features beside the new state to the
    outputs (the features reach the MLP directly, so the memory adds to the feed-forward
    policy rather than stand between it and its inputs). Works on ``[..., d]`` features
    with a ``[..., units]`` state, for any leading shape (robots, cables)."""

    def __init__(self, in_features: int, outputs: int, units: int, hidden_units: int, hidden_layers: int, activation: str) -> None:
        super().__init__()
        self.units = int(units)
        self.cell = nn.GRUCell(in_features, self.units)
        self.mlp = make_mlp(in_features + self.units, outputs, hidden_units, hidden_layers, activation)

    def initial_state(self, shape: tuple[int, ...], like: torch.Tensor) -> torch.Tensor:
        """The state at an episode's start: zeros of ``[*shape, units]``."""
        return like.new_zeros((*shape, self.units))

    @staticmethod
    def restart(state: torch.Tensor, is_init: torch.Tensor) -> torch.Tensor:
        """``state [B, ..., units]`` with zeros for every robot whose episode starts here
        (``is_init``: one flag per robot, any trailing singleton dims)."""
        start = is_init.reshape(-1, *([1] * (state.ndim - 1)))
        return torch.where(start, torch.zeros_like(state), state)

    def forward(self, features: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: (outputs ``[..., outputs]``, the next state ``[..., units]``)."""
        lead = features.shape[:-1]
        state = self.cell(features.reshape(-1, features.shape[-1]), state.reshape(-1, self.units)).reshape(*lead, self.units)
        return self.mlp(torch.cat([features, state], dim=-1)), state

    def unroll(self, features: torch.Tensor, state: torch.Tensor, is_init: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Outputs over sequences, for the losses: ``features [M, T, ..., d]``, the state
        each step started from as collected ``[M, T, ..., units]`` (only its first step and
        the episode starts are read) and ``is_init [M, T]`` (True where an episode starts).
        The state runs through the sequence from its first step's, restarting from zeros
        at each episode start, so gradients flow through the memory (back-propagation
        through time over the collected segment). Returns the outputs ``[M, T, ...,
        outputs]`` and the states after each step ``[M, T, ..., units]``."""
        h = state[:, 0]
        outputs, states = [], []
        for t in range(features.shape[1]):
            out, h = self(features[:, t], self.restart(h, is_init[:, t]))
            outputs.append(out)
            states.append(h)
        return torch.stack(outputs, dim=1), torch.stack(states, dim=1)


class RecurrentActuatorPolicyNet(nn.Module):
    """The deployable recurrent shared policy: ``forward(observation [..., d], state
    [..., units])`` returns (the action ``[..., 1]`` in [-1, 1], the next state); the
    caller carries the state and starts each episode from :meth:`initial_state`."""

    def __init__(
        self, hidden_units: int, hidden_layers: int, activation: str, difference_gain: float, outputs: int,
        layout: str, recurrent_units: int,
    ) -> None:
        super().__init__()
        self.features = CableFeatures(difference_gain, layout)
        self.net = RecurrentCableNet(self.features.dim, outputs, recurrent_units, hidden_units, hidden_layers, activation)

    @property
    def recurrent_units(self) -> int:
        return self.net.units

    def initial_state(self, observation: torch.Tensor) -> torch.Tensor:
        """Zeros for every cable of ``observation [..., d]``."""
        return self.net.initial_state(observation.shape[:-1], observation)

    def forward(self, observation: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out, state = self.net(self.features(observation), state)
        return torch.tanh(out[..., :1]), state


class CentralPolicyNet(nn.Module):
    """The deployable conventional policy: the centralised observation of eq. 5.1
    (length 4 dof + n) -> n actions in [-1, 1]. Its sizes fix the number of cables."""

    def __init__(
        self, in_features: int, n_cables: int, hidden_units: int, hidden_layers: int, activation: str,
        outputs_per_cable: int, feature_gain: float = 0.0,
    ) -> None:
        super().__init__()
        self.n_cables = n_cables
        self.outputs_per_cable = outputs_per_cable
        dof = (in_features - n_cables) // 4
        self.features = CentralFeatures(dof, n_cables, feature_gain)
        self.mlp = make_mlp(in_features, n_cables * outputs_per_cable, hidden_units, hidden_layers, activation)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        out = self.mlp(self.features(observation)).unflatten(-1, (self.n_cables, self.outputs_per_cable))
        return torch.tanh(out[..., 0])
