"""Wall time of the evaluation harness: the full PID suite and `marl transfer`.

    .venv/bin/python benchmarks/pid_suite.py --repeats 3
    .venv/bin/python benchmarks/pid_suite.py --repeats 3 --transfer --validation --baseline /path/to/other/checkout
    .venv/bin/python benchmarks/pid_suite.py --smoke      # seconds: a check that it runs

The PID suite is `marl evaluate` on 4 trajectories x 3 robots x 4 masses (48 runs). Each
repeat runs every command end to end in a fresh process (start-up, imports, episodes,
artefacts): the suite with every artefact (per-step CSV records, pictures, summaries),
the suite with `--no-plots --no-steps`, and with `--transfer` also `marl transfer
--policy policies/cdpr4_actuator.pt` (its defaults: four robots, every robustness row).
It prints the median and range of each, and for the suite the harness's own
episodes-only time (timing.json). With `--validation`, it also times the trainer's
validation of the shipped policy (`validate_controller` with the default TrainConfig,
five times in one process after a first call that starts torch; the median). With
`--baseline DIR`, every command also runs with DIR's checkout (its `.venv`, from DIR),
alternating with this one's in each repeat.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUITE = [
    "evaluate", "--controller", "pid", "--robot", "cdpr4", "cdpr8", "cdpr12",
    "--trajectory", "spiral", "cardioid", "insect", "noisy_fixed", "--mass", "0.5", "1.0", "1.45", "2.0", "--quiet",
]  # fmt: skip
SMOKE_SUITE = ["evaluate", "--controller", "pid", "--robot", "cdpr4", "--trajectory", "spiral", "--j-max", "1", "--quiet"]
TRANSFER = ["transfer", "--policy", "policies/cdpr4_actuator.pt", "--quiet"]
SMOKE_TRANSFER = [*TRANSFER, "--robots", "cdpr4", "--trajectory", "spiral", "--j-max", "1", "--seed", "0", "--mass", "1.0"]


VALIDATION = """
import statistics, time
from marl.train import TrainConfig, load_policy
from marl.train.trainer import validate_controller
policy, config = load_policy("policies/cdpr4_actuator.pt"), TrainConfig()
validate_controller(policy.controller(), config)  # starts torch
times = []
for _ in range(5):
    started = time.perf_counter()
    validate_controller(policy.controller(), config)
    times.append(time.perf_counter() - started)
print(statistics.median(times))
"""


def validation(root: Path) -> tuple[float, None]:
    """Median time of one trainer validation in `root`'s checkout."""
    result = subprocess.run([str(root / ".venv/bin/python"), "-c", VALIDATION], cwd=root, check=True, capture_output=True, text=True)
    return float(result.stdout.split()[-1]), None


def run(root: Path, command: list[str], out: Path) -> tuple[float, float | None]:
    """Wall time of `python -m marl COMMAND --out OUT` in `root`'s checkout, and the
    harness's episode time when the command writes timing.json."""
    started = time.perf_counter()
    subprocess.run([str(root / ".venv/bin/python"), "-m", "marl", *command, "--out", str(out)], cwd=root, check=True, capture_output=True)
    wall = time.perf_counter() - started
    timing = out / "timing.json"
    return wall, json.loads(timing.read_text())["elapsed_s"] if timing.exists() else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--transfer", action="store_true", help="also time marl transfer with the shipped policy")
    parser.add_argument("--validation", action="store_true", help="also time the trainer's validation of the shipped policy")
    parser.add_argument("--baseline", type=Path, default=None, metavar="DIR", help="another checkout (with its .venv) to alternate with")
    parser.add_argument("--smoke", action="store_true", help="one repeat of a one-turn spiral on cdpr4 and a one-robot transfer")
    args = parser.parse_args()
    suite, transfer = (SMOKE_SUITE, SMOKE_TRANSFER) if args.smoke else (SUITE, TRANSFER)
    commands = {"PID suite, full artefacts": suite, "PID suite, --no-plots --no-steps": [*suite, "--no-plots", "--no-steps"]}
    if args.transfer or args.smoke:
        commands["marl transfer"] = transfer
    checkouts = {"this": ROOT} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    times: dict[tuple[str, str], list[tuple[float, float | None]]] = {(c, n): [] for n in commands for c in checkouts}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(1 if args.smoke else args.repeats):
            for index, (name, command) in enumerate(commands.items()):
                for checkout, root in checkouts.items():
                    times[checkout, name].append(run(root, command, Path(tmp) / f"{checkout}_{repeat}_{index}"))
            if args.validation or args.smoke:
                for checkout, root in checkouts.items():
                    times.setdefault((checkout, "trainer validation (one)"), []).append(validation(root))
    print("| checkout | command | wall s (median, min-max) | episodes only s (median) |")
    print("|---|---|---|---|")
    for (checkout, name), samples in times.items():
        wall = [w for w, _ in samples]
        episodes = [e for _, e in samples if e is not None]
        episode_time = f"{statistics.median(episodes):.2f}" if episodes else "-"
        print(f"| {checkout} | {name} | {statistics.median(wall):.2f} ({min(wall):.2f}-{max(wall):.2f}) | {episode_time} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
