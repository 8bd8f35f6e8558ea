"""torchrl interface: :class:`CDPREnv`, a native batched multi-agent ``EnvBase`` whose
step is one call into the Rust core for every robot of the batch.

Importing this package imports torch and torchrl; ``import marl`` alone does not.
"""

from marl.torchrl.env import GROUP, CDPREnv

__all__ = ["GROUP", "CDPREnv"]
