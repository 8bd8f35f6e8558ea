"""Collection and training throughput of `marl train`'s collectors (docs/scaling.md):
frames/s of collection alone and of training, for 1 and 2 workers of the process and ray
backends (the direct collector as the reference), each backend's communication overhead
per batch, and a projection to 8-64 workers from these measurements.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/scaling.py --repeats 3

Collection: the run's own collector and policy, ``--batches`` batches timed after one
untimed batch (start-up), the weights sent to the workers after each batch as training
does. Overhead: a batch's time minus the time one worker's share of the envs takes to
step in this process with the same policy (workers step in parallel, so that is what a
batch would cost without communication). Training: ``marl.train.train`` for ``--batches``
iterations, validation and checkpoints left out of the loop.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as `marl train` does

import torch  # noqa: E402
from torchrl.collectors import Collector  # noqa: E402

from marl.train import load_config, make_algorithm, make_training_env, train  # noqa: E402
from marl.train.trainer import make_collector  # noqa: E402

CASES = [("direct", 1), ("process", 1), ("process", 2), ("ray", 1), ("ray", 2)]


def config_for(args, collector: str, workers: int, batches: int):
    # --per-worker: every worker keeps the given envs and frames (weak scaling); else the
    # run's envs and frames are split over the workers (strong scaling, what a preset does).
    scale = workers if args.per_worker else 1
    frames_per_batch = args.frames_per_batch * scale
    return load_config(args.algo, args.preset, {
        "robot": args.robot, "num_envs": args.num_envs * scale, "frames_per_batch": frames_per_batch,
        "total_frames": frames_per_batch * batches, "collector": collector, "workers": workers,
        "validation_every": 10**9, "checkpoint_every": 10**9,
    })


def batch_times(collector, batches: int, update=None) -> list[float]:
    """Seconds per batch after the first (untimed) one; ``update`` runs after each."""
    times, start = [], None
    for i, _ in enumerate(collector):
        if update is not None:
            update()
        now = time.perf_counter()
        if i >= 1:
            times.append(now - start)
        start = now
        if len(times) == batches:
            break
    collector.shutdown()
    return times


def collection(args, collector: str, workers: int) -> dict[str, float]:
    config = config_for(args, collector, workers, args.batches + 1)
    env = make_training_env(config)
    algorithm = make_algorithm(config, env.base_env)
    policy = algorithm.collection_policy
    # One worker's share stepped here, single-threaded as in a worker: the no-communication
    # time (first, while no worker of an earlier case is still exiting).
    share = Collector(make_training_env(config, worker=collector != "direct"), policy,
                      frames_per_batch=config.frames_per_batch // workers, total_frames=-1,
                      auto_register_policy_transforms=False)
    share_time = statistics.median(batch_times(share, args.batches))
    run = make_collector(config, env, policy, config.total_frames, None)
    update_times = []

    def update():
        start = time.perf_counter()
        run.update_policy_weights_()
        update_times.append(time.perf_counter() - start)

    batch = statistics.median(batch_times(run, args.batches, update))
    return {"collect_fps": config.frames_per_batch / batch, "batch_s": batch, "share_s": share_time,
            "update_ms": 1e3 * statistics.median(update_times)}


def training(args, collector: str, workers: int) -> float:
    config = config_for(args, collector, workers, args.batches)
    with tempfile.TemporaryDirectory() as out:
        result = train(config, out, progress=False)
    return result.frames / result.wall_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--preset", default="fast", help="training settings but for the batch (default fast)")
    parser.add_argument("--robot", default="cdpr4")
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--frames-per-batch", type=int, default=8192)
    parser.add_argument("--batches", type=int, default=5, help="timed batches (collection) and iterations (training)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of every case, alternated; medians reported")
    parser.add_argument("--per-worker", action="store_true",
                        help="--num-envs and --frames-per-batch per worker (weak scaling); default: split over the workers")
    parser.add_argument("--no-training", action="store_true", help="collection only (training columns read nan)")
    parser.add_argument("--cases", nargs="+", default=[f"{c}:{w}" for c, w in CASES], metavar="COLLECTOR:WORKERS")
    args = parser.parse_args()
    torch.manual_seed(0)
    cases = [(c, int(w)) for c, w in (case.split(":") for case in args.cases)]
    if any(c == "ray" for c, _ in cases):
        from marl.train.ray_backend import connect

        connect(None)  # one local instance for every ray case; its start-up is not timed
    measured: dict[tuple[str, int], list[dict[str, float]]] = {case: [] for case in cases}
    for _ in range(args.repeats):
        for case in cases:  # alternated, so that load changes hit every case alike
            row = collection(args, *case)
            row["train_fps"] = float("nan") if args.no_training else training(args, *case)
            measured[case].append(row)
    medians = {case: {k: statistics.median(r[k] for r in rows) for k in rows[0]} for case, rows in measured.items()}

    per = " per worker" if args.per_worker else ""
    print(f"{args.algo} {args.preset} on {args.robot}: {args.num_envs} envs, {args.frames_per_batch} frames per batch{per}, "
          f"{args.batches} batches, median of {args.repeats} repeats, {os.cpu_count()} cores\n")
    print("| collector | workers | collection frames/s | training frames/s | batch (ms) | share alone (ms) "
          "| overhead per batch (ms) | overhead share | weight update (ms) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (collector, workers), m in medians.items():
        overhead = m["batch_s"] - m["share_s"]
        print(f"| {collector} | {workers} | {m['collect_fps']:,.0f} | {m['train_fps']:,.0f} | {1e3 * m['batch_s']:.1f} "
              f"| {1e3 * m['share_s']:.1f} | {1e3 * overhead:.1f} | {overhead / m['batch_s']:.0%} | {m['update_ms']:.2f} |")
    for backend in ("process", "ray"):
        if (backend, 1) in medians and (backend, 2) in medians:
            project(backend, medians[(backend, 1)], medians[(backend, 2)], args)


def project(backend: str, one: dict[str, float], two: dict[str, float], args) -> None:
    """Workers W each stepping the 2-worker share on a core of their own (a cluster): a
    batch costs the share's time plus an overhead c0 + c1 W fitted to the 1- and 2-worker
    overheads; the learner's update costs what it cost per frame with one worker."""
    c1 = max((two["batch_s"] - two["share_s"]) - (one["batch_s"] - one["share_s"]), 0.0)
    c0 = max((one["batch_s"] - one["share_s"]) - c1, 0.0)
    share_frames = args.frames_per_batch if args.per_worker else args.frames_per_batch // 2
    update_per_frame = max(1 / one["train_fps"] - 1 / one["collect_fps"], 0.0)
    print(f"\n{backend}: projection (overhead {1e3 * c0:.1f} ms + {1e3 * c1:.1f} ms per worker per batch, "
          f"update {1e6 * update_per_frame:.1f} us per frame, {share_frames} frames per worker per batch)\n")
    print("| workers | frames per batch | collection frames/s | training frames/s |")
    print("|---|---|---|---|")
    for workers in (8, 16, 32, 64):
        frames = workers * share_frames
        batch = two["share_s"] + c0 + c1 * workers
        print(f"| {workers} | {frames:,} | {frames / batch:,.0f} | {frames / (batch + update_per_frame * frames):,.0f} |")


if __name__ == "__main__":
    main()
