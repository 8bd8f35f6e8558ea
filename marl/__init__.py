"""marl: multi-agent reinforcement-learning environments for cable-driven parallel robots.

One agent per winch: ``marl.parallel_env(robot="cdpr4")`` is a PettingZoo parallel env
whose agents ``cable_0 ... cable_{n-1}`` each see their own cable and set their own motor
speed, so one shared policy can drive robots with any number of cables. The physics lives
in a Rust core (``marl._core``); see ``docs/model.md`` for the model.

For training, ``marl.make_batch(robot="cdpr4", num_envs=1024)`` steps many robots in one
call (numpy arrays), and ``marl.torchrl.CDPREnv`` is the same batch as a torchrl env.
"""

from pettingzoo import register as _register

from marl import _core
from marl._core import ConfigError, EnvStateError, InternalError
from marl._core import __version__ as __version__  # the Cargo workspace version
from marl.envs.batch import CDPRBatch, env_seed, make_batch
from marl.envs.cdpr import INFO_KEYS, CDPRParallelEnv
from marl.envs.cdpr_v0 import env, parallel_env, raw_env
from marl.envs.single_agent import CDPRSingleAgentEnv, single_agent_env
from marl.robot import Robot, shipped_robots
from marl import workspace  # noqa: E402  (marl.workspace.analyze after `import marl`)

# The core's exceptions are marl's: tracebacks and reprs name them marl.ConfigError, ...
for _error in (ConfigError, EnvStateError, InternalError):
    _error.__module__ = "marl"

__all__ = [
    "CDPRBatch",
    "CDPRParallelEnv",
    "CDPRSingleAgentEnv",
    "ConfigError",
    "EnvStateError",
    "INFO_KEYS",
    "InternalError",
    "Robot",
    "env",
    "env_seed",
    "make_batch",
    "parallel_env",
    "raw_env",
    "reward_modes",
    "shipped_robots",
    "single_agent_env",
    "trajectory_names",
    "workspace",
]


def __getattr__(name: str):
    # `marl.eval` (the evaluation harness) imports pandas, scipy and matplotlib: load it
    # on first use so that `import marl` stays light.
    if name == "eval":
        import importlib

        return importlib.import_module("marl.eval")
    raise AttributeError(f"module 'marl' has no attribute {name!r}")


def trajectory_names() -> list[str]:
    """Names accepted by the ``trajectory`` argument."""
    return list(_core.trajectory_names())


def reward_modes() -> list[str]:
    """Names accepted by the ``reward_mode`` argument."""
    return list(_core.reward_modes())


# pettingzoo.make("parallel", "marl/cdpr_v0", robot="cdpr12") after `import marl`.
_register("parallel", "marl/cdpr_v0", entry_point="marl.envs.cdpr_v0:parallel_env")
_register("aec", "marl/cdpr_v0", entry_point="marl.envs.cdpr_v0:env")
