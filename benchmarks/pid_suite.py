"""Wall time of the full PID suite: `marl evaluate` on 4 trajectories x 3 robots x 4 masses.

    .venv/bin/python benchmarks/pid_suite.py --repeats 3

Each repeat runs the command end to end in a fresh process (start-up, imports, episodes,
per-step CSV records, pictures, summaries), alternating with the same command without
pictures and records; it prints the median and range of each, and the harness's own
episodes-only time (timing.json).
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

SUITE = [
    "evaluate", "--controller", "pid", "--robot", "cdpr4", "cdpr8", "cdpr12",
    "--trajectory", "spiral", "cardioid", "insect", "noisy_fixed", "--mass", "0.5", "1.0", "1.45", "2.0", "--quiet",
]  # fmt: skip


def run(extra: list[str], out: Path) -> tuple[float, float]:
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "marl", *SUITE, "--out", str(out), *extra], check=True, capture_output=True)
    wall = time.perf_counter() - started
    return wall, json.loads((out / "timing.json").read_text())["elapsed_s"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    variants = {"full artefacts": [], "--no-plots --no-steps": ["--no-plots", "--no-steps"]}
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):
            for name, extra in variants.items():
                times[name].append(run(extra, Path(tmp) / f"{repeat}_{len(extra)}"))
    print("| variant | wall s (median, min-max) | episodes only s (median) |")
    print("|---|---|---|")
    for name, samples in times.items():
        wall = [w for w, _ in samples]
        episodes = [e for _, e in samples]
        print(f"| {name} | {statistics.median(wall):.1f} ({min(wall):.1f}-{max(wall):.1f}) | {statistics.median(episodes):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
