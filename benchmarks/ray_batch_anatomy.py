"""Where a Ray batch's time goes (docs/scaling.md, "Zero-copy batches from the Ray
actors"): the smoke preset per worker (16 envs, 512 frames a batch) on 2 Ray actors, each
batch's steps timed in the learner (weight update, wait for both results, `ray.get`,
stack) and inside the actors (stepping the batch), with the actors' batches pickled (Ray's
default) and zero-copy (``ray_backend.ZERO_COPY_TENSORS``, marl's). Medians.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/ray_batch_anatomy.py --batches 60
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as `marl train` does

import torch  # noqa: E402

import marl.train.ray_backend as ray_backend  # noqa: E402
import marl.train.trainer as trainer  # noqa: E402
from marl.train import make_algorithm, make_training_env  # noqa: E402
from scaling import config_for  # noqa: E402


class _Timed(trainer._SeededCollector):
    """The trainer's Ray worker, recording when each batch's stepping starts and ends."""

    def next(self):
        start = time.perf_counter()
        batch = super().next()
        self.__dict__.setdefault("_spans", []).append((start, time.perf_counter()))
        return batch

    def spans(self):
        return self._spans


def anatomy(batches: int, zero_copy: dict) -> dict[str, float]:
    import ray

    ray_backend.ZERO_COPY_TENSORS = zero_copy
    args = argparse.Namespace(algo="ppo", preset="smoke", robot="cdpr4", num_envs=16, frames_per_batch=512, per_worker=True)
    config = config_for(args, "ray", 2, batches + 1)
    env = make_training_env(config)
    collector = trainer.make_collector(config, env, make_algorithm(config, env.base_env).collection_policy,
                                       config.total_frames, None)
    actors, rows = collector.remote_collectors, []
    for _ in range(batches + 1):  # the first is start-up, not counted
        t0 = time.perf_counter()
        collector.update_policy_weights_()
        t1 = time.perf_counter()
        refs = [actor.next.remote() for actor in actors]
        ray.wait(refs, num_returns=len(refs))
        t2 = time.perf_counter()
        parts = [ray.get(ref) for ref in refs]
        t3 = time.perf_counter()
        torch.stack(parts).flatten(0, 1)
        rows.append({"update": t1 - t0, "wait": t2 - t1, "get": t3 - t2, "stack": time.perf_counter() - t3})
    spans = ray.get([actor.spans.remote() for actor in actors])
    collector.shutdown()
    for i, row in enumerate(rows):
        row["actor stepping"] = max(end - start for start, end in (s[i] for s in spans))
    return {k: 1e3 * statistics.median(r[k] for r in rows[1:]) for k in rows[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batches", type=int, default=60)
    cli = parser.parse_args()
    # The actors import this file as a module, so that they unpickle _Timed by name.
    here = str(Path(__file__).resolve().parent)
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")]))
    from ray_batch_anatomy import _Timed

    trainer._SeededCollector = _Timed
    ray_backend.connect(None)
    zero_copy = dict(ray_backend.ZERO_COPY_TENSORS)
    results = {"pickled": anatomy(cli.batches, {}), "zero-copy": anatomy(cli.batches, zero_copy)}
    print(f"smoke preset per worker, 2 Ray actors, median of {cli.batches} batches (ms)\n")
    keys = list(results["pickled"])
    print("| actors' batches | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for name, row in results.items():
        print(f"| {name} | " + " | ".join(f"{row[k]:.2f}" for k in keys) + " |")


if __name__ == "__main__":
    main()
