"""Ray for marl: the optional dependency and how a run or a sweep joins or starts a Ray
instance (docs/scaling.md). No torch here: the command line imports it to report errors.

Ray is installed only with the ``ray`` extra (``pip install -e ".[ray]"``); without it,
:func:`require_ray` raises :class:`MissingExtraError` naming the extra.
"""

from __future__ import annotations

import os
from typing import Any

__all__ = ["RAY_EXTRA", "WORKER_RESOURCES", "MissingExtraError", "connect", "init_options", "require_ray", "worker_options"]

RAY_EXTRA = 'pip install -e ".[ray]"'
#: What each collection actor asks of the cluster: one core and, explicitly, no GPU
#: (older torchrl releases asked for a fraction of one by default).
WORKER_RESOURCES = {"num_cpus": 1, "num_gpus": 0}
#: Set in the collection actors' environment: Ray's own zero-copy serialisation of torch
#: tensors (a raw-byte numpy view per tensor, sent out of band) for what an actor sends
#: back, its batches. Ray's default pickles every tensor through torch's storage
#: serialisation: the learner's `ray.get` of a batch took three times as long
#: (benchmarks/ray_batch_anatomy.py, docs/scaling.md). Safe
#: here because the learner never writes what it receives: RayCollector stacks the
#: workers' batches into a tensor of its own at once. Only the actors have it, so what
#: the learner sends them (the policy, settings) arrives as writable tensors as before.
ZERO_COPY_TENSORS = {"RAY_ENABLE_ZERO_COPY_TORCH_TENSORS": "1"}


def worker_options() -> dict[str, Any]:
    """``ray.remote`` options of a collection actor: :data:`WORKER_RESOURCES` and, in its
    runtime environment, :data:`ZERO_COPY_TENSORS`."""
    return {**WORKER_RESOURCES, "runtime_env": {"env_vars": dict(ZERO_COPY_TENSORS)}}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra to install."""


def require_ray(what: str) -> Any:
    """The ``ray`` module, or :class:`MissingExtraError` saying that ``what`` needs the extra."""
    try:
        import ray
        import ray.tune  # noqa: F401  (the extra is ray[tune]: a bare ray lacks it)
    except ImportError as error:
        raise MissingExtraError(
            f"{what} needs Ray, which marl installs only with its optional 'ray' extra: run {RAY_EXTRA} "
            f"in a clone (or pip install \"marl-cdpr[ray]\") ({error})"
        ) from error
    return ray


def init_options(address: str | None) -> dict[str, Any]:
    """``ray.init``'s arguments: join the cluster at ``address`` (``auto``: the one that
    ``ray start`` runs on this machine; ``ray://HOST:PORT``: a remote head through Ray
    Client), or without one start a local instance with this machine's cores and no GPU
    (``local``: even where ``ray start`` runs here or ``RAY_ADDRESS`` is set, which Ray
    would join otherwise)."""
    if address:
        return {"address": address}
    return {"address": "local", "num_cpus": os.cpu_count(), "num_gpus": 0, "include_dashboard": False}


def connect(address: str | None) -> Any:
    """Join or start Ray as :func:`init_options` says, unless this process is already
    connected (a Tune trial is: its collectors use the trial's cluster)."""
    ray = require_ray("Ray collection and sweeps")
    if not ray.is_initialized():
        ray.init(**init_options(address))
    return ray

