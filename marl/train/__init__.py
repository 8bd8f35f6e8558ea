"""Training of the shared actuator-level policy (and the conventional centralised one)
with torchrl on the native batched env :class:`marl.torchrl.CDPREnv`.

- :mod:`marl.train.config`: presets (``marl/train/presets/{ddpg,sac,ppo}.yaml``) and overrides;
- :mod:`marl.train.networks`: the shared policy network, its fixed input features and
  the deployable modules;
- :mod:`marl.train.algorithms`: DDPG, SAC and PPO from torchrl's losses;
- :mod:`marl.train.trainer`: the loop (collection, updates, validation, checkpoints,
  logs, resume);
- :mod:`marl.train.checkpoint`: policy files that carry their observation settings;
- :mod:`marl.train.zero_shot`: zero-shot transfer to other robots, with the report.

Example::

    from marl.train import load_config, train
    result = train(load_config("ddpg", "fast", {"seed": 1}), "runs/ddpg_fast_1")
"""

from importlib import import_module
from typing import Any

# Names are imported on first use, so that `marl.train.config` (and the command line's
# argument parsing) does not pay for importing torch.
_EXPORTS = {
    "LoadedPolicy": "checkpoint",
    "PolicyMismatchError": "checkpoint",
    "check_compatible": "checkpoint",
    "env_overrides": "checkpoint",
    "load_policy": "checkpoint",
    "save_policy": "checkpoint",
    "Algorithm": "algorithms",
    "make_algorithm": "algorithms",
    "TrainConfig": "config",
    "load_config": "config",
    "parse_overrides": "config",
    "TrainResult": "trainer",
    "train": "trainer",
    "make_training_env": "trainer",
    "validate_policy": "trainer",
    "validate_controller": "trainer",
    "transfer": "zero_shot",
}

__all__ = [
    "Algorithm",
    "LoadedPolicy",
    "PolicyMismatchError",
    "TrainConfig",
    "TrainResult",
    "check_compatible",
    "env_overrides",
    "load_config",
    "load_policy",
    "make_algorithm",
    "make_training_env",
    "parse_overrides",
    "save_policy",
    "train",
    "transfer",
    "validate_controller",
    "validate_policy",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(f"marl.train.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'marl.train' has no attribute {name!r}")
