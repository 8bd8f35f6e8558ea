"""Environments: the PettingZoo parallel env (one agent per cable, ``cdpr_v0``) and the
gymnasium env of the conventional centralised controller."""

from marl.envs.cdpr import CDPRParallelEnv
from marl.envs.single_agent import CDPRSingleAgentEnv

__all__ = ["CDPRParallelEnv", "CDPRSingleAgentEnv"]
