"""Networks of the actuator-level policy and its critics.

One small network is shared by every winch: it maps one cable's observation
(eq. 5.2: L_t-3, L_t-2, L_t-1, L_t, L_target,t, I_t, normalised to [-1, 1]) to that
winch's action. During training it is a torchrl ``MultiAgentMLP`` with
``share_params=True`` over the ``"cable"`` group; for deployment the same weights are
loaded into :class:`ActuatorPolicyNet`, a plain module on ``[..., 6]`` that runs on any
number of cables.

:class:`CableFeatures` is a fixed (not learned) linear map placed in front of every
network: length *differences* matter at the millimetre scale, which in the normalised
observation is ~1e-4, far below what a freshly initialised network resolves. The map
turns the observation into the target-length error and the three most recent length
changes, multiplied by ``difference_gain``, plus L_t and I_t unchanged. It is part of the
policy (recorded in every checkpoint) and identical for every cable, so it changes
nothing about transfer; ``difference_gain=0`` selects the thesis's raw vector instead.
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP

__all__ = [
    "ACTIVATIONS",
    "OBSERVATION_LAYOUT",
    "ActuatorPolicyNet",
    "CableFeatures",
    "CentralPolicyNet",
    "StateIndependentScale",
    "make_mlp",
]

#: The per-cable observation a policy expects (thesis eq. 5.2), in order.
OBSERVATION_LAYOUT = ("L_t-3", "L_t-2", "L_t-1", "L_t", "L_target_t", "I_t")
OBS_DIM = len(OBSERVATION_LAYOUT)

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


class CableFeatures(nn.Module):
    """[L_t - L_target, L_t - L_t-1, L_t-1 - L_t-2, L_t-2 - L_t-3] x gain, then L_t, I_t.

    With ``gain == 0`` the observation passes through unchanged (the thesis's vector).
    """

    def __init__(self, difference_gain: float = 100.0) -> None:
        super().__init__()
        self.difference_gain = float(difference_gain)
        if self.difference_gain == 0.0:
            weight = torch.eye(OBS_DIM)
        else:
            g = self.difference_gain
            weight = torch.zeros(OBS_DIM, OBS_DIM)
            l3, l2, l1, l0, target, current = range(OBS_DIM)
            for column, (plus, minus) in enumerate(((l0, target), (l0, l1), (l1, l2), (l2, l3))):
                weight[plus, column] = g
                weight[minus, column] = -g
            weight[l0, 4] = 1.0
            weight[current, 5] = 1.0
        # A buffer, not a parameter: the map is fixed, and it travels with the weights.
        self.register_buffer("weight", weight)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation @ self.weight


def make_mlp(in_features: int, out_features: int, hidden_units: int, hidden_layers: int, activation: str) -> MLP:
    """A plain MLP with the same structure (and parameter names) as the per-agent network
    a ``MultiAgentMLP`` builds with ``depth=hidden_layers, num_cells=hidden_units``."""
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


class ActuatorPolicyNet(nn.Module):
    """The deployable shared policy: features -> MLP -> tanh of the first output (the
    deterministic action; stochastic policies keep their mean). Works on ``[..., 6]``
    for any number of cables and returns ``[..., 1]`` in [-1, 1]."""

    def __init__(self, hidden_units: int, hidden_layers: int, activation: str, difference_gain: float, outputs: int) -> None:
        super().__init__()
        self.features = CableFeatures(difference_gain)
        self.mlp = make_mlp(OBS_DIM, outputs, hidden_units, hidden_layers, activation)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.mlp(self.features(observation))[..., :1])


class CentralPolicyNet(nn.Module):
    """The deployable conventional policy: the centralised observation of eq. 5.1
    (length 4 dof + n) -> n actions in [-1, 1]. Its sizes fix the number of cables."""

    def __init__(self, in_features: int, n_cables: int, hidden_units: int, hidden_layers: int, activation: str, outputs_per_cable: int) -> None:
        super().__init__()
        self.n_cables = n_cables
        self.outputs_per_cable = outputs_per_cable
        self.mlp = make_mlp(in_features, n_cables * outputs_per_cable, hidden_units, hidden_layers, activation)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        out = self.mlp(observation).unflatten(-1, (self.n_cables, self.outputs_per_cable))
        return torch.tanh(out[..., 0])
