"""Instructions the core executes per env-step (valgrind callgrind), next to an estimate
of the arithmetic the model needs.

    cargo build --release -p cdpr --example batch_step
    .venv/bin/python benchmarks/core_instructions.py [--envs 64] [--baseline OTHER_BINARY]

``--baseline`` counts a second build of ``batch_step`` (another commit's, built with its
own ``--target-dir``) the same way and adds its count and the ratio: instruction counts
are deterministic, so this compares two commits' cost without the machine's noise.

For each robot, ``target/release/examples/batch_step ROBOT ENVS STEPS 1`` (one thread) runs
under callgrind twice, with a short and a long step count; the difference of the two
instruction totals divided by the extra env-steps is the cost of one env-step, free of
start-up, config loading and the first reset (episode resets within the run are
included, amortised over 1000-step episodes).

The floor counts the floating-point operations (add, multiply, divide, square root,
compare) of one control step of the ideal model as the core formulates it, in 3D:
per sub-step and cable 40 (cable vector, length, unit vector, the taut test, its force
and the symmetric n n^T), per sub-step 91 (midpoint, the 3x3 system, its solve, the
trapezoidal update), per step and cable 100 (saturation, two inverse kinematics, winding
speeds, currents, tensions, observation, reward), per step 100; random numbers for
the observation noise (6 per cable plus 4 dof + n for the centralised observation) are
counted separately.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import marl

ROOT = Path(__file__).resolve().parents[1]
BINARY = ROOT / "target" / "release" / "examples" / "batch_step"


def floor_flops(n_cables: int, substeps: int) -> int:
    """Floating-point operations of one env-step (see the module docs)."""
    return substeps * (40 * n_cables + 91) + 100 * n_cables + 100


def callgrind_instructions(command: list[str], **run: Any) -> int:
    """Instructions `command` executes under valgrind's callgrind (`run`: more arguments
    of subprocess.run, such as env and cwd)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *command], check=True, capture_output=True, **run)
        text = out.read_text()
    match = re.search(r"^(?:summary|totals):\s+(\d+)", text, flags=re.MULTILINE)
    if match is None:
        raise RuntimeError("no instruction total in the callgrind output")
    return int(match.group(1))


def instructions(robot: str, envs: int, steps: int, binary: Path = BINARY) -> int:
    return callgrind_instructions([str(binary), robot, str(envs), str(steps), "1"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, nargs=2, default=(20, 220), metavar=("SHORT", "LONG"))
    parser.add_argument("--baseline", type=Path, default=None, help="another build of batch_step to compare with")
    args = parser.parse_args()
    for binary in [BINARY, args.baseline]:
        if binary is not None and not binary.exists():
            raise SystemExit(f"{binary} is missing: run `cargo build --release -p cdpr --example batch_step` first")
    short, long = args.steps

    def per_step(name: str, binary: Path) -> float:
        extra = instructions(name, args.envs, long, binary) - instructions(name, args.envs, short, binary)
        return extra / (args.envs * (long - short))

    header = "| robot | cables | instructions / env-step | floor (flops / env-step) | ratio | noise draws / env-step |"
    if args.baseline:
        header += " baseline instructions / env-step | this / baseline |"
    print(header)
    print("|---" * header.count(" | ") + "|---|")
    for name in ["cdpr4", "cdpr8", "cdpr12"]:
        robot = marl.Robot(name)
        count = per_step(name, BINARY)
        floor = floor_flops(robot.n_cables, robot.substeps)
        draws = 6 * robot.n_cables + 4 * robot.dof + robot.n_cables
        line = f"| {name} | {robot.n_cables} | {count:,.0f} | {floor:,} | {count / floor:.1f}x | {draws} |"
        if args.baseline:
            reference = per_step(name, args.baseline)
            line += f" {reference:,.0f} | {count / reference:.3f} |"
        print(line)


if __name__ == "__main__":
    main()
