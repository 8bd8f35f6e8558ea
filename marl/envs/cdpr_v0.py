"""``cdpr_v0``: the versioned PettingZoo module of the cable-robot env.

A change of behaviour (observations, rewards, dynamics defaults) becomes ``cdpr_v1``
instead of silently changing published results.

- ``parallel_env(**kwargs)``: the :class:`~marl.envs.cdpr.CDPRParallelEnv` itself.
- ``raw_env(**kwargs)``: its AEC view (``pettingzoo.utils.parallel_to_aec``, which also
  applies PettingZoo's ``OrderEnforcingWrapper``).
- ``env(**kwargs)``: the AEC env users should take. No action-clipping wrapper is added:
  the env clips out-of-range actions itself and rejects malformed ones with a message
  naming the agent.
"""

from pettingzoo.utils.conversions import parallel_to_aec

from marl.envs.cdpr import CDPRParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]


def parallel_env(**kwargs) -> CDPRParallelEnv:
    """The parallel env; see :class:`marl.envs.cdpr.CDPRParallelEnv` for arguments."""
    return CDPRParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC version of :func:`parallel_env`."""
    return parallel_to_aec(CDPRParallelEnv(**kwargs))


def env(**kwargs):
    """The AEC env (agents act in turn, the robot moves once all cables have acted)."""
    return raw_env(**kwargs)
