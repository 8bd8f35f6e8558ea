"""Cable-agent steps per second of every way to step many robots, measured alternately.

    .venv/bin/python benchmarks/throughput.py [--repeats 5] [--min-time 0.3] [--plot benchmarks/throughput.png]
    .venv/bin/python benchmarks/throughput.py --smoke     # seconds: CI's check that it runs

For each robot (cdpr4, cdpr8, cdpr12) and batch size (1, 16, 256, 1024, 4096), every
repeat times each path once, in rotating order, on the ``spiral`` trajectory with
episodes of 1000 steps (resets included) and precomputed random actions near the static
hold:

- ``numpy batch``: ``marl.make_batch(...).step(actions)`` (one call into Rust per step),
  on rayon's default threads (one per core) and, for comparison, ``num_threads=1``;
- ``torchrl env``: ``marl.torchrl.CDPREnv(...).step_and_maybe_reset(td)``, as a collector
  calls it;
- ``pettingzoo``: ``batch`` instances of ``marl.parallel_env`` stepped with action dicts in
  a Python loop;
- ``torchrl wrapper``: ``batch`` instances of torchrl's ``PettingZooWrapper`` around
  ``marl.parallel_env`` in a ``SerialEnv`` (the bare wrapper at batch 1);
- ``numpy baseline``: ``benchmarks/numpy_baseline.py``, the same ideal model written with
  vectorised numpy, as a user would (its agreement with the core is checked first).

A measurement runs whole steps until ``--min-time`` seconds have passed (at least one
step). The per-instance paths (pettingzoo, torchrl wrapper) cost the same per env at any
batch size. One wrapped env costs tens of milliseconds per step and hundreds to build, so
above ``--max-wrapper-envs`` envs (default 16) the wrapper path is measured on a
``SerialEnv`` of that many envs and that agent-steps/s is reported for the larger batch
(marked ``*``: measured on fewer envs, not at that batch size).
Prints Markdown tables of medians over the repeats and the ratios of medians.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import marl  # noqa: E402
from numpy_baseline import NumpyBatch, agreement  # noqa: E402

ROBOTS = ["cdpr4", "cdpr8", "cdpr12"]
BATCHES = [1, 16, 256, 1024, 4096]
PATHS = ["numpy batch", "numpy batch 1 thread", "torchrl env", "pettingzoo", "torchrl wrapper", "numpy baseline"]
MAX_CYCLES = 1000


def _actions(robot: marl.Robot, num_envs: int, count: int = 4) -> list[np.ndarray]:
    tension_per_amp = robot.torque_constant / robot.drum_radius
    hold = robot.static_tensions(robot.trajectory_path("spiral")[0]) / tension_per_amp / robot.speed_gain
    rng = np.random.default_rng(0)
    return [
        (hold / robot.speed_limit + rng.uniform(-0.02, 0.02, (num_envs, robot.n_cables))).astype(np.float32)
        for _ in range(count)
    ]


def _timed(step, min_time: float) -> tuple[int, float]:
    """Run ``step(i)`` until ``min_time`` has passed; (steps, seconds)."""
    start = time.perf_counter()
    steps = 0
    while True:
        step(steps)
        steps += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return steps, elapsed


#: Wrapped envs built so far, by (robot, count): building one takes ~0.1-0.4 s.
_WRAPPERS: dict[tuple[str, int], tuple] = {}


class Runner:
    """Builds each path once per (robot, batch) and times it on demand."""

    def __init__(self, robot_name: str, num_envs: int, max_wrapper_envs: int):
        self.robot = marl.Robot(robot_name)
        self.name, self.num_envs = robot_name, num_envs
        self.actions = _actions(self.robot, num_envs)
        self.wrapper_envs = min(num_envs, max_wrapper_envs)
        self._built: dict[str, object] = {}

    def agent_steps_per_s(self, path: str, min_time: float) -> float:
        step, envs = self._step_fn(path)
        steps, seconds = _timed(step, min_time)
        return steps * envs * self.robot.n_cables / seconds

    def _step_fn(self, path: str):
        if path not in self._built:
            if path == "torchrl wrapper":
                key = (self.name, self.wrapper_envs)
                if key not in _WRAPPERS:
                    _WRAPPERS[key] = self._build_torchrl_wrapper()
                self._built[path] = _WRAPPERS[key]
            else:
                self._built[path] = getattr(self, "_build_" + path.replace(" ", "_"))()
        return self._built[path]

    def _build_numpy_batch(self, num_threads=None):
        batch = marl.make_batch(
            robot=self.name, num_envs=self.num_envs, trajectory="spiral", max_cycles=MAX_CYCLES, seed=0, num_threads=num_threads
        )
        batch.reset()
        actions = self.actions
        return (lambda i: batch.step(actions[i % len(actions)])), self.num_envs

    def _build_numpy_batch_1_thread(self):
        return self._build_numpy_batch(num_threads=1)

    def _build_torchrl_env(self):
        import torch

        from marl.torchrl import CDPREnv

        env = CDPREnv(robot=self.name, num_envs=self.num_envs, trajectory="spiral", max_cycles=MAX_CYCLES, seed=0)
        actions = [torch.from_numpy(a[..., None]) for a in self.actions]
        state = {"td": env.reset()}

        def step(i):
            td = state["td"].set(("cable", "action"), actions[i % len(actions)])
            _, state["td"] = env.step_and_maybe_reset(td)

        return step, self.num_envs

    def _build_pettingzoo(self):
        envs = [marl.parallel_env(robot=self.name, trajectory="spiral", max_cycles=MAX_CYCLES) for _ in range(self.num_envs)]
        agents = envs[0].possible_agents
        for k, env in enumerate(envs):
            env.reset(seed=k)
        dicts = [[{a: row[j : j + 1] for j, a in enumerate(agents)} for row in actions] for actions in self.actions]

        def step(i):
            rows = dicts[i % len(dicts)]
            for env, actions in zip(envs, rows):
                env.step(actions)
                if not env.agents:
                    env.reset()

        return step, self.num_envs

    def _build_torchrl_wrapper(self):
        import torch
        from torchrl.envs import PettingZooWrapper, SerialEnv

        def make():
            return PettingZooWrapper(env=marl.parallel_env(robot=self.name, trajectory="spiral", max_cycles=MAX_CYCLES))

        count = self.wrapper_envs
        env = make() if count == 1 else SerialEnv(count, make)
        actions = [torch.from_numpy(a[:count, :, None] if count > 1 else a[0, :, None]) for a in self.actions]
        state = {"td": env.reset()}

        def step(i):
            td = state["td"].set(("cable", "action"), actions[i % len(actions)])
            _, state["td"] = env.step_and_maybe_reset(td)

        return step, count

    def _build_numpy_baseline(self):
        base = NumpyBatch(self.robot, self.num_envs, max_cycles=MAX_CYCLES)
        actions = self.actions
        return (lambda i: base.step(actions[i % len(actions)])), self.num_envs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--min-time", type=float, default=0.3, help="seconds per measurement")
    parser.add_argument("--robots", nargs="+", default=ROBOTS)
    parser.add_argument("--batches", nargs="+", type=int, default=BATCHES)
    parser.add_argument("--paths", nargs="+", default=PATHS, choices=PATHS)
    parser.add_argument("--max-wrapper-envs", type=int, default=16)
    parser.add_argument("--plot", type=Path, default=None, help="write a log-log plot here")
    parser.add_argument("--json", type=Path, default=None, help="write the raw samples here")
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run: cdpr4, batch 1 and 16, 1 repeat")
    args = parser.parse_args()
    if args.smoke:
        args.robots, args.batches, args.repeats, args.min_time, args.max_wrapper_envs = ["cdpr4"], [1, 16], 1, 0.05, 4
    # torchrl warns that it was tested with another PettingZoo version.
    warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")

    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{args.repeats} repeats, >= {args.min_time} s per measurement\n")
    agreement_steps = 60 if args.smoke else 300
    print(f"Agreement of the numpy baseline with the core ({agreement_steps} spiral steps, noise off, max abs difference):\n")
    for robot in args.robots:
        worst = agreement(robot, steps=agreement_steps)
        print(f"- {robot}: " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
        tolerance = {"ee_position_m": 1e-9, "cable_length_m": 1e-9, "observation": 1e-6, "reward": 1e-9}
        bad = {k: v for k, v in worst.items() if k in tolerance and v > tolerance[k]}
        if bad:
            raise SystemExit(f"the numpy baseline disagrees with the core on {robot}: {bad} (tolerances {tolerance})")
    print()

    samples: dict[tuple[str, int, str], list[float]] = {}
    for robot in args.robots:
        for num_envs in args.batches:
            runner = Runner(robot, num_envs, args.max_wrapper_envs)
            for repeat in range(args.repeats):
                order = args.paths[repeat % len(args.paths):] + args.paths[: repeat % len(args.paths)]
                for path in order:
                    samples.setdefault((robot, num_envs, path), []).append(runner.agent_steps_per_s(path, args.min_time))
            print(f"  measured {robot} x {num_envs}", file=sys.stderr, flush=True)

    medians = {key: statistics.median(v) for key, v in samples.items()}
    for robot in args.robots:
        print(f"### {robot} ({marl.Robot(robot).n_cables} cables): cable-agent steps/s, median of {args.repeats}\n")
        print("| batch | " + " | ".join(args.paths) + " |")
        print("|---" * (len(args.paths) + 1) + "|")
        for num_envs in args.batches:
            cells = []
            for path in args.paths:
                mark = "*" if path == "torchrl wrapper" and num_envs > args.max_wrapper_envs else ""
                cells.append(f"{medians[(robot, num_envs, path)]:,.0f}{mark}")
            print(f"| {num_envs} | " + " | ".join(cells) + " |")
        print()
    ratio_pairs = [("numpy batch", "numpy baseline"), ("torchrl env", "torchrl wrapper"), ("numpy batch", "pettingzoo")]
    ratio_pairs = [p for p in ratio_pairs if p[0] in args.paths and p[1] in args.paths]
    if ratio_pairs:
        print("### Ratios of medians\n")
        print("| robot | batch | " + " | ".join(f"{a} / {b}" for a, b in ratio_pairs) + " |")
        print("|---|---" + "|---" * len(ratio_pairs) + "|")
        for robot in args.robots:
            for num_envs in args.batches:
                cells = [f"{medians[(robot, num_envs, a)] / medians[(robot, num_envs, b)]:,.1f}x" for a, b in ratio_pairs]
                print(f"| {robot} | {num_envs} | " + " | ".join(cells) + " |")
        print()
    if args.json:
        args.json.write_text(json.dumps([{"robot": r, "batch": b, "path": p, "agent_steps_per_s": v} for (r, b, p), v in samples.items()], indent=1))
    if args.plot:
        _plot(args, medians)


def _plot(args, medians) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(args.robots), figsize=(4.2 * len(args.robots), 3.8), sharey=True, squeeze=False)
    for ax, robot in zip(axes[0], args.robots):
        for path in args.paths:
            ax.plot(args.batches, [medians[(robot, b, path)] for b in args.batches], marker="o", label=path)
        ax.set(xscale="log", yscale="log", title=robot, xlabel="batch (robots)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("cable-agent steps / s")
    axes[0][-1].legend(fontsize=8)
    fig.suptitle(f"Throughput, median of {args.repeats} ({platform.machine()}, 2 cores)")
    fig.tight_layout()
    fig.savefig(args.plot, dpi=120)
    print(f"plot written to {args.plot}")


if __name__ == "__main__":
    main()
