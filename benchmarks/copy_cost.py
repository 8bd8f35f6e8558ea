"""What a copy of an env costs (docs/scaling.md): pickle size, pickle.dumps and
pickle.loads times of a mid-episode parallel env and of numpy batches, per robot.

    .venv/bin/python benchmarks/copy_cost.py --repeats 7

Copies cost nothing while an env steps; this measures the copy itself (SuperSuit and
process vector envs make one per worker at start-up).
"""

from __future__ import annotations

import argparse
import pickle
import statistics
import time

import numpy as np

import marl


def timed(fn, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def mid_episode(env, steps: int):
    rng = np.random.default_rng(0)
    if isinstance(env, marl.envs.batch.CDPRBatch):
        env.reset(seed=0)
        for _ in range(steps):
            env.step(rng.uniform(-0.1, 0.1, (env.num_envs, env.n_cables)).astype(np.float32))
    else:
        env.reset(seed=0)
        for _ in range(steps):
            env.step({a: rng.uniform(-0.1, 0.1, 1) for a in env.agents})
    return env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--robots", nargs="+", default=["cdpr4", "cdpr12"])
    parser.add_argument("--batches", nargs="+", type=int, default=[64, 1024])
    args = parser.parse_args()
    print("| robot | env | pickle size (kB) | dumps (ms, median) | loads (ms, median) |")
    print("|---|---|---|---|---|")
    for robot in args.robots:
        cases = [("parallel_env", marl.parallel_env(robot=robot))]
        cases += [(f"make_batch x {n}", marl.make_batch(robot=robot, num_envs=n, seed=0)) for n in args.batches]
        for name, env in cases:
            env = mid_episode(env, 20)
            dumps, blob = timed(lambda env=env: pickle.dumps(env), args.repeats)
            loads, _ = timed(lambda blob=blob: pickle.loads(blob), args.repeats)
            print(f"| {robot} | {name} | {len(blob) / 1e3:,.1f} | {dumps * 1e3:.2f} | {loads * 1e3:.2f} |")


if __name__ == "__main__":
    main()
