"""How Ray workers send their batches: with Ray's zero-copy tensor serialisation (what
``marl.train`` does, ``ray_backend.ZERO_COPY_TENSORS``), pickled as torch pickles tensors
(Ray's default, marl's until 2026-12-22: "as collected" in earlier tables), and pickled
after packing into one storage (``TensorDict.consolidate()``), and zero-copy with the
policy weights sent through Ray's object store without waiting for the actors (torchrl's
older ``RayWeightUpdater``: one ``ray.put``, a call per actor queued before its next batch,
instead of ``RayWeightSyncScheme``'s gloo sends and acknowledgements): collection frames/s
of two Ray actors, with two process workers as the reference, alternated in one run
(docs/scaling.md, benchmarks/RESULTS.md "Ray's batch transport").

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/ray_transport_ab.py --repeats 4

Each case is `benchmarks/scaling.py`'s collection measurement (its smoke preset per
worker: 16 envs and 512 frames a batch per worker, 30 timed batches).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import warnings
from pathlib import Path

import torchrl.collectors.distributed as distributed
from tensordict import TensorDict
from torchrl.collectors import RayWeightUpdater

import marl.train.ray_backend as ray_backend
import marl.train.trainer as trainer
from marl.train.ray_backend import connect
from scaling import collection


class _Consolidated(trainer._SeededCollector):
    """The trainer's Ray worker, sending each batch packed into one storage."""

    def next(self):
        batch = super().next()
        return None if batch is None else batch.consolidate()


@contextlib.contextmanager
def object_store_weights():
    """The trainer's RayCollector, made inside, with the weights sent by ``RayWeightUpdater``
    (which needs the actors RayCollector starts: its list is filled in after)."""
    real = distributed.RayCollector

    class WithObjectStoreWeights(real):
        def __init__(self, create_env_fn, policy, **kwargs):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # the updater is the older API
                updater = RayWeightUpdater(policy_weights=TensorDict.from_module(policy).data, remote_collectors=[])
            super().__init__(create_env_fn, policy, weight_updater=updater, **kwargs)
            updater.remote_collectors = self.remote_collectors
            updater._batches_since_weight_update = [0] * len(self.remote_collectors)

    distributed.RayCollector = WithObjectStoreWeights
    try:
        yield
    finally:
        distributed.RayCollector = real


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument("--batches", type=int, default=30)
    cli = parser.parse_args()
    args = argparse.Namespace(algo="ppo", preset="smoke", robot="cdpr4", num_envs=16, frames_per_batch=512,
                              batches=cli.batches, per_worker=True)
    # The actors import this file as a module (not as __main__), so that they unpickle
    # _Consolidated by name and its base is the trainer's own class.
    here = str(Path(__file__).resolve().parent)
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")]))
    from ray_transport_ab import _Consolidated as consolidated

    connect(None)
    as_collected = trainer._SeededCollector
    zero_copy = ray_backend.ZERO_COPY_TENSORS
    # name: backend, the actors' class (what make_collector hands RayCollector), their env,
    # how the weights travel
    sync_scheme, object_store = contextlib.nullcontext, object_store_weights
    cases = {"process, 2 workers": ("process", as_collected, zero_copy, sync_scheme),
             "ray, zero-copy": ("ray", as_collected, zero_copy, sync_scheme),
             "ray, pickled": ("ray", as_collected, {}, sync_scheme),
             "ray, pickled and consolidated": ("ray", consolidated, {}, sync_scheme),
             "ray, zero-copy, object-store weights": ("ray", as_collected, zero_copy, object_store)}
    rows: dict[str, list[dict[str, float]]] = {name: [] for name in cases}
    for _ in range(cli.repeats):
        for name, (backend, worker_class, actor_env, weights) in cases.items():  # alternated
            trainer._SeededCollector, ray_backend.ZERO_COPY_TENSORS = worker_class, actor_env
            with weights():
                rows[name].append(collection(args, backend, 2))
    trainer._SeededCollector, ray_backend.ZERO_COPY_TENSORS = as_collected, zero_copy
    reference = statistics.median(r["collect_fps"] for r in rows["process, 2 workers"])
    print(f"smoke preset per worker, 2 workers, {cli.batches} batches, median of {cli.repeats} alternated repeats\n")
    print("| case | collection frames/s | against process | batch (ms) | weight update (ms) | frames/s of each repeat |")
    print("|---|---|---|---|---|---|")
    for name, runs in rows.items():
        fps = statistics.median(r["collect_fps"] for r in runs)
        each = ", ".join(f"{r['collect_fps']:,.0f}" for r in runs)
        print(f"| {name} | {fps:,.0f} | {fps / reference - 1:+.0%} | {1e3 * statistics.median(r['batch_s'] for r in runs):.1f} "
              f"| {statistics.median(r['update_ms'] for r in runs):.2f} | {each} |")


if __name__ == "__main__":  # the process workers start by spawning
    main()
