"""Instructions per step of the Python-facing envs (valgrind callgrind), against another
checkout: a comparison of two commits' per-step cost that this VM's timing noise does
not blur (alternated timings of the same code vary by 30 % here).

    .venv/bin/python benchmarks/env_instructions.py [--baseline OTHER_CHECKOUT] [--robots cdpr4 cdpr12]

For each robot and API, a short and a long run of the step loop of
``benchmarks/pettingzoo_steps.py`` (the same precomputed actions in [-0.1, 0.1], episodes
reset when they end) run under callgrind with ``PYTHONPATH`` set to the checkout; the
difference of the two instruction totals over the extra steps is the cost of one step,
free of imports and start-up. APIs: ``dict`` (``marl.parallel_env(...).step(dict)``,
observations, rewards and infos dicts built every step), ``single``
(``marl.single_agent_env(...).step(float32 array)``). ``OTHER_CHECKOUT`` needs its own
build of the extension in its ``marl/`` folder; this script runs with this checkout's
virtualenv for both. Instructions are not time (memory stalls and branch misses are not
counted), but for interpreter-bound code like these layers they follow it closely.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# The step loop, run in a fresh interpreter against the checkout on PYTHONPATH. It uses
# only the API both sides share: marl.parallel_env, marl.single_agent_env, marl.Robot.
LOOP = """
import sys, warnings
warnings.filterwarnings("ignore")
import numpy as np
import marl
api, robot, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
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
else:
    env = marl.single_agent_env(robot=robot)
    rows = actions.astype(np.float32)
    env.reset(seed=0)
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(rows[i % 1000])
        if terminated or truncated:
            env.reset()
"""


def instructions(checkout: Path, api: str, robot: str, steps: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        env = {**os.environ, "PYTHONPATH": str(checkout), "OMP_NUM_THREADS": "1"}
        subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, "-c", LOOP, api, robot, str(steps)],
            check=True,
            capture_output=True,
            env=env,
            cwd=tmp,  # not the checkout: its marl/ would shadow PYTHONPATH's
        )
        text = out.read_text()
    match = re.search(r"^(?:summary|totals):\s+(\d+)", text, flags=re.MULTILINE)
    if match is None:
        raise RuntimeError("no instruction total in the callgrind output")
    return int(match.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, nargs=2, default=(500, 2000), metavar=("SHORT", "LONG"))
    parser.add_argument("--robots", nargs="+", default=["cdpr4", "cdpr12"])
    parser.add_argument("--baseline", type=Path, default=None, help="another checkout, with its extension built")
    args = parser.parse_args()
    if args.baseline is not None and not any((args.baseline / "marl").glob("_core*.so")):
        raise SystemExit(f"{args.baseline}/marl has no built extension (_core*.so)")
    short, long = args.steps

    def per_step(checkout: Path, api: str, robot: str) -> float:
        return (instructions(checkout, api, robot, long) - instructions(checkout, api, robot, short)) / (long - short)

    header = "| robot | API | instructions / step |"
    if args.baseline:
        header += " baseline instructions / step | this / baseline |"
    print(header)
    print("|---" * (header.count("|") - 1) + "|")
    for robot in args.robots:
        for api in ("dict", "single"):
            count = per_step(ROOT, api, robot)
            line = f"| {robot} | {api} | {count:,.0f} |"
            if args.baseline:
                reference = per_step(args.baseline, api, robot)
                line += f" {reference:,.0f} | {count / reference:.3f} |"
            print(line, flush=True)


if __name__ == "__main__":
    main()
