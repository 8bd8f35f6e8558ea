"""Instructions per step of the Python-facing envs (valgrind callgrind), against another
checkout: a comparison of two commits' per-step cost that this VM's timing noise does
not blur (alternated timings of the same code vary by 30 % here).

    .venv/bin/python benchmarks/env_instructions.py [--baseline OTHER_CHECKOUT] [--robots cdpr4 cdpr12] [--apis dict single torchrl] [--envs 1]

For each robot and API, a short and a long run of the step loop of
``benchmarks/pettingzoo_steps.py`` (the same precomputed actions in [-0.1, 0.1], episodes
reset when they end) run under callgrind with ``PYTHONPATH`` set to the checkout; the
difference of the two instruction totals over the extra steps is the cost of one step,
free of imports and start-up. APIs: ``dict`` (``marl.parallel_env(...).step(dict)``,
observations, rewards and infos dicts built every step), ``single``
(``marl.single_agent_env(...).step(float32 array)``), ``torchrl`` (``--apis``: one env of
``marl.torchrl.CDPREnv`` of ``--envs`` envs, ``step_and_maybe_reset`` as a collector
calls it, on the spiral, stepped on one thread so that no thread pool's spinning is
counted; counted per batch step). ``OTHER_CHECKOUT`` needs its own
build of the extension in its ``marl/`` folder; this script runs with this checkout's
virtualenv for both. Instructions are not time (memory stalls and branch misses are not
counted), but for interpreter-bound code like these layers they follow it closely.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from core_instructions import callgrind_instructions

ROOT = Path(__file__).resolve().parents[1]

# The step loop, run in a fresh interpreter against the checkout on PYTHONPATH. It uses
# only the API both sides share: marl.parallel_env, marl.single_agent_env, marl.Robot.
LOOP = """
import sys, warnings
warnings.filterwarnings("ignore")
import numpy as np
import marl
api, robot, steps, num_envs = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
n = marl.Robot(robot).n_cables
actions = np.random.default_rng(0).uniform(-0.1, 0.1, size=(1000, n))
if api == "dict":
    env = marl.parallel_env(robot=robot)
    dicts = [{a: row[k : k + 1] for k, a in enumerate(env.possible_agents)} for row in actions]
    env.reset(seed=0)
    for i in range(steps):
        env.step(dicts[i % 1000])
        if not env.agents:
            env.reset()
elif api == "torchrl":
    import torch
    from marl.torchrl import CDPREnv
    env = CDPREnv(robot=robot, num_envs=num_envs, trajectory="spiral", max_cycles=1000, seed=0, num_threads=1)
    batch_actions = [torch.from_numpy(np.repeat(row[None, :, None], num_envs, 0).astype(np.float32)) for row in actions[:100]]
    td = env.reset()
    for i in range(steps):
        td = td.set(("cable", "action"), batch_actions[i % 100])
        _, td = env.step_and_maybe_reset(td)
else:
    env = marl.single_agent_env(robot=robot)
    rows = actions.astype(np.float32)
    env.reset(seed=0)
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(rows[i % 1000])
        if terminated or truncated:
            env.reset()
"""


def instructions(checkout: Path, api: str, robot: str, steps: int, num_envs: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        return callgrind_instructions(
            [sys.executable, "-c", LOOP, api, robot, str(steps), str(num_envs)],
            env={**os.environ, "PYTHONPATH": str(checkout), "OMP_NUM_THREADS": "1"},
            cwd=tmp,  # not the checkout: its marl/ would shadow PYTHONPATH's
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, nargs=2, default=(500, 2000), metavar=("SHORT", "LONG"))
    parser.add_argument("--robots", nargs="+", default=["cdpr4", "cdpr12"])
    parser.add_argument("--apis", nargs="+", default=["dict", "single"], choices=["dict", "single", "torchrl"])
    parser.add_argument("--envs", type=int, default=1, help="envs in the torchrl API's batch (default 1)")
    parser.add_argument("--baseline", type=Path, default=None, help="another checkout, with its extension built")
    args = parser.parse_args()
    if args.baseline is not None and not any((args.baseline / "marl").glob("_core*.so")):
        raise SystemExit(f"{args.baseline}/marl has no built extension (_core*.so)")
    short, long = args.steps

    def per_step(checkout: Path, api: str, robot: str) -> float:
        envs = args.envs if api == "torchrl" else 1
        return (instructions(checkout, api, robot, long, envs) - instructions(checkout, api, robot, short, envs)) / (long - short)

    header = "| robot | API | instructions / step |"
    if args.baseline:
        header += " baseline instructions / step | this / baseline |"
    print(header)
    print("|---" * (header.count("|") - 1) + "|")
    for robot in args.robots:
        for api in args.apis:
            count = per_step(ROOT, api, robot)
            line = f"| {robot} | {api} | {count:,.0f} |"
            if args.baseline:
                reference = per_step(args.baseline, api, robot)
                line += f" {reference:,.0f} | {count / reference:.3f} |"
            print(line, flush=True)


if __name__ == "__main__":
    main()
