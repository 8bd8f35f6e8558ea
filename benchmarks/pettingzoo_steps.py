"""PettingZoo parallel-env steps per second for each shipped robot, the gymnasium
single-agent env's and the binding's per-step cost, measured alternately in one run.

    .venv/bin/python benchmarks/pettingzoo_steps.py [--steps 20000] [--repeats 7]

For every repeat, every robot is measured once through the dict API
(``marl.parallel_env(...).step(dict)``, observations, rewards and infos dicts built
every step), once through the centralised gymnasium env (``marl.single_agent_env(...)
.step(array)``) and once through the bare binding (``marl._core.Env.step(array)``), with the
same precomputed random actions in [-0.1, 0.1]; episodes are reset when they end and the
resets are included. Prints a Markdown table of medians (and min-max) over the repeats.
The pure-Rust step time is measured by ``cargo run --release -p cdpr --example step_time``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

import marl


def _dict_api(robot: str, actions: np.ndarray) -> float:
    env = marl.parallel_env(robot=robot)
    agents = env.possible_agents
    action_dicts = [{a: row[k : k + 1] for k, a in enumerate(agents)} for row in actions[:1000]]
    env.reset(seed=0)
    start = time.perf_counter()
    for step in range(len(actions)):
        env.step(action_dicts[step % len(action_dicts)])
        if not env.agents:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def _single_agent(robot: str, actions: np.ndarray) -> float:
    env = marl.single_agent_env(robot=robot)
    rows = actions.astype(np.float32)
    env.reset(seed=0)
    start = time.perf_counter()
    for row in rows:
        _, _, terminated, truncated, _ = env.step(row)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def _binding(robot: str, actions: np.ndarray) -> float:
    core = marl._core.Env(marl.Robot(robot)._core, "collaborative", "random", 1000, 0)
    out = core.buffers()
    terminated, truncated = out["terminated"], out["truncated"]
    core.reset(0)
    start = time.perf_counter()
    for row in actions:
        core.step(row)
        if terminated or truncated:
            core.reset()
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    robots = marl.shipped_robots()
    rng = np.random.default_rng(0)
    actions = {r: rng.uniform(-0.1, 0.1, size=(args.steps, marl.Robot(r).n_cables)) for r in robots}
    results: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.repeats):
        for robot in robots:
            for name, fn in (("dict", _dict_api), ("single", _single_agent), ("binding", _binding)):
                results.setdefault((robot, name), []).append(fn(robot, actions[robot]))
    print(f"python {platform.python_version()}, {platform.processor() or platform.machine()}, "
          f"{args.steps} steps x {args.repeats} repeats\n")
    print("| robot | cables | parallel_env steps/s (median, min-max) | binding steps/s (median) | binding us/step | dict layer us/step | single_agent_env us/step |")
    print("|---|---|---|---|---|---|---|")
    for robot in robots:
        d, b = results[(robot, "dict")], results[(robot, "binding")]
        dm, bm, sm = statistics.median(d), statistics.median(b), statistics.median(results[(robot, "single")])
        print(
            f"| {robot} | {marl.Robot(robot).n_cables} | {dm:,.0f} ({min(d):,.0f}-{max(d):,.0f}) | {bm:,.0f} | "
            f"{1e6 / bm:.1f} | {1e6 / dm - 1e6 / bm:.1f} | {1e6 / sm:.2f} |"
        )


if __name__ == "__main__":
    main()
