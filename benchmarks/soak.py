"""Soak test: memory over a long run of batched steps and of PettingZoo steps.

    .venv/bin/python benchmarks/soak.py [--batch-steps 10000000] [--pettingzoo-steps 100000]

Steps a numpy batch (``--envs`` robots of ``--robot``, random actions, episodes reset as
they end) for ``--batch-steps`` env-steps, then a PettingZoo parallel env for
``--pettingzoo-steps`` steps, and prints the process's resident memory (RSS) at ten
points of each: flat is the target (no memory that grows with the steps taken).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import marl


def rss_mib() -> float:
    """Resident memory of this process, MiB (Linux /proc)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak_batch(robot: str, envs: int, steps: int) -> list[tuple[int, float, float]]:
    batch = marl.make_batch(robot=robot, num_envs=envs, seed=0)
    batch.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.1, 0.1, size=(64, envs, batch.n_cables)).astype(np.float32)
    iterations = max(1, steps // envs)
    marks, start = [], time.perf_counter()
    for i in range(iterations):
        batch.step(actions[i % 64])
        if (i + 1) % max(1, iterations // 10) == 0:
            marks.append(((i + 1) * envs, rss_mib(), time.perf_counter() - start))
    return marks


def soak_pettingzoo(robot: str, steps: int) -> list[tuple[int, float, float]]:
    env = marl.parallel_env(robot=robot)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    marks, start = [], time.perf_counter()
    for i in range(steps):
        if not env.agents:
            env.reset()
        env.step({a: rng.uniform(-0.1, 0.1, size=1).astype(np.float32) for a in env.agents})
        if (i + 1) % max(1, steps // 10) == 0:
            marks.append((i + 1, rss_mib(), time.perf_counter() - start))
    return marks


def table(title: str, marks: list[tuple[int, float, float]]) -> str:
    lines = [f"{title}", "", "| steps | RSS MiB | elapsed s |", "|---|---|---|"]
    lines += [f"| {n:,} | {m:.1f} | {t:.1f} |" for n, m, t in marks]
    growth = marks[-1][1] - marks[0][1]
    lines += ["", f"RSS from the first to the last mark: {growth:+.1f} MiB", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="cdpr4")
    parser.add_argument("--envs", type=int, default=1000)
    parser.add_argument("--batch-steps", type=int, default=10_000_000)
    parser.add_argument("--pettingzoo-steps", type=int, default=100_000)
    args = parser.parse_args()
    print(f"start: RSS {rss_mib():.1f} MiB\n")
    print(table(f"Batch of {args.envs} x {args.robot}:", soak_batch(args.robot, args.envs, args.batch_steps)))
    print(table(f"PettingZoo parallel env ({args.robot}):", soak_pettingzoo(args.robot, args.pettingzoo_steps)))


if __name__ == "__main__":
    main()
