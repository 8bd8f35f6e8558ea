"""Tune the PID baseline's gains and write them to configs/controllers/pid.yaml.

    .venv/bin/python scripts/tune_pid.py            # the procedure behind the shipped gains

Procedure (repeatable: the trajectories are fixed paths and the env seed is fixed):

1. objective(kp, ki, kd) = the mean over the tuning trajectories (default: the
   real-robot-safe spiral, j_max 12, and the cardioid, on cdpr4 at its own mass) of each
   run's mean tracking error, m, plus 1 m for a run that ends early, plus 1 m unless the
   gains pass a stability check with a gain margin of 2 (6 dB): holding a fixed target
   after a 10 cm step of the pose estimate (a pose bias; 10 cm is the noisy_fixed
   amplitude), the end effector must settle on target - bias (within 1 mm over the last
   second of 6 s), with the gains and with all three gains doubled. Without the check the
   search drives kp to ~150 1/s (kp dt = 1.5), gains that track smooth paths well but
   oscillate after any step larger than a few cm; without the margin it stops exactly on
   the edge of the stable region. Every run goes through the evaluation harness
   (marl.eval.run_evaluation), as every comparison does;
2. a coarse grid over kp x ki x kd (log-spaced, below);
3. Nelder-Mead (scipy.optimize.minimize) from the best grid point, over
   (log10 kp, log10 ki, log10 kd) within the grid's bounds;
4. the best evaluated gains, rounded to 3 significant digits, are evaluated once more
   (the optimum lies on the stability boundary, so rounding may cross it: then the next
   best evaluated gains are tried) and written, with this command and the objective
   values, to the output file.

The other settings (feed-forward 0, integral and speed limits, QP weights) keep the values
already in the file. The file is compiled into the core: rebuild (`maturin develop
--release` or `pip install -e .`) for the new gains to become the default.
"""

from __future__ import annotations

import argparse
import itertools
import math
import re
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from marl import Robot, _core
from marl.eval import PIDController, run_evaluation

ROOT = Path(__file__).resolve().parents[1]
GRID = {
    "kp": (5.0, 10.0, 20.0, 40.0, 80.0),
    "ki": (10.0, 50.0, 200.0, 1000.0),
    "kd": (0.001, 0.05, 0.2),
}
BOUNDS = {"kp": (1.0, 300.0), "ki": (1.0, 3000.0), "kd": (1e-3, 1.0)}
TERMINATION_PENALTY_M = 1.0
UNSTABLE_PENALTY_M = 1.0


STEP_M = 0.1
SETTLED_M = 1e-3
GAIN_MARGIN = 2.0


def settles(gains: dict[str, float], args: argparse.Namespace, fixed_target_robot: str) -> bool:
    """Whether the end effector settles on target - bias after a pose-estimate step."""
    bias = [STEP_M] + [0.0] * (Robot(args.robot).dof - 1)
    evaluation = run_evaluation(
        PIDController(**gains, pose_bias=bias), fixed_target_robot, "noisy_fixed", seeds=args.seed, max_cycles=600, progress=False
    )
    (run,) = evaluation.runs
    offset = run.ee_position - (run.target_position - np.asarray(bias))
    return not run.terminated and float(np.linalg.norm(offset[-100:], axis=1).max()) < SETTLED_M


def objective(gains: dict[str, float], args: argparse.Namespace) -> tuple[float, dict[str, float]]:
    """Mean over the trajectories of each run's mean tracking error (m) plus the
    penalties, and the errors per trajectory (plus `unstable`, 0 or 1 m)."""
    evaluation = run_evaluation(
        PIDController(**gains),
        args.robot,
        args.trajectory,
        seeds=args.seed,
        j_max=args.j_max,
        progress=False,
    )
    per_trajectory = {}
    for run in evaluation.runs:
        error = float(run.tracking_error.mean())
        per_trajectory[run.trajectory] = error + (TERMINATION_PENALTY_M if run.terminated else 0.0)
    stable = all(
        settles({k: v * factor for k, v in gains.items()}, args, args.fixed_target_robot) for factor in (1.0, GAIN_MARGIN)
    )
    penalty = 0.0 if stable else UNSTABLE_PENALTY_M
    return float(np.mean(list(per_trajectory.values()))) + penalty, per_trajectory | {"unstable": penalty}


def _round(x: float) -> float:
    return float(f"{x:.3g}")


def write_gains(path: Path, gains: dict[str, float], lines: list[str]) -> None:
    """Replace the gain lines and the tuning header of the settings file."""
    text = path.read_text()
    body = text.split("\n# ---\n", 1)[1] if "\n# ---\n" in text else text
    for key, value in gains.items():
        # Keep the comment column: pad the new `key: value` to the old one's width.
        def replace(match: re.Match, key: str = key, value: float = value) -> str:
            new = f"{key}: {value}"
            return new + " " * max(1, len(match.group(0)) - len(new))

        body, count = re.subn(rf"(?m)^{key}:\s*[^\s#]+\s*", replace, body)
        if count != 1:
            raise SystemExit(f"{path}: expected one `{key}:` line, found {count}")
    header = "\n".join(f"# {line}" if line else "#" for line in lines)
    path.write_text(header + "\n# ---\n" + body)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="cdpr4")
    parser.add_argument("--trajectory", nargs="+", default=["spiral", "cardioid"])
    parser.add_argument("--j-max", type=int, default=12, help="spiral turns (default 12, the real-robot-safe spiral)")
    parser.add_argument("--seed", type=int, default=0, help="env seed (default 0)")
    parser.add_argument("--maxiter", type=int, default=120, help="Nelder-Mead iterations (default 120)")
    parser.add_argument("--out", default=str(ROOT / "configs" / "controllers" / "pid.yaml"))
    parser.add_argument("--dry-run", action="store_true", help="print the result, write nothing")
    args = parser.parse_args()
    if Path(args.out).read_text() != _core.default_pid_yaml():
        print(f"warning: {args.out} differs from the settings compiled into the core; rebuild first so that "
              "the settings other than the gains are the file's", file=sys.stderr)
    # The stability check holds the noisy_fixed base without noise: a robot file for it.
    fixed = Robot(args.robot, trajectories={"noisy_fixed": {"amplitude": 0.0}})
    workdir = tempfile.TemporaryDirectory()
    args.fixed_target_robot = str(Path(workdir.name) / f"{fixed.name}.yaml")
    Path(args.fixed_target_robot).write_text(fixed.to_yaml())
    started = time.perf_counter()

    names = list(GRID)
    grid_results = []
    for values in itertools.product(*GRID.values()):
        gains = dict(zip(names, values))
        value, _ = objective(gains, args)
        grid_results.append((value, gains))
        print(f"grid {gains} -> {value:.5f} m", flush=True)
    best_value, best_gains = min(grid_results, key=lambda r: r[0])
    print(f"best grid point {best_gains}: {best_value:.5f} m")

    lower = np.log10([BOUNDS[k][0] for k in names])
    upper = np.log10([BOUNDS[k][1] for k in names])

    def to_gains(z: np.ndarray) -> dict[str, float]:
        return {k: float(10 ** np.clip(v, lo, hi)) for k, v, lo, hi in zip(names, z, lower, upper)}

    history = list(grid_results)

    def f(z: np.ndarray) -> float:
        gains = to_gains(z)
        value = objective(gains, args)[0]
        history.append((value, gains))
        return value

    start = np.log10([best_gains[k] for k in names])
    result = minimize(f, start, method="Nelder-Mead", bounds=list(zip(lower, upper)), options={"maxiter": args.maxiter, "xatol": 1e-3, "fatol": 1e-6})
    print(f"Nelder-Mead: {result.message} after {result.nit} iterations, {len(history) - len(grid_results)} evaluations")
    for _, gains in sorted(history, key=lambda r: r[0]):
        tuned = {k: _round(v) for k, v in gains.items()}
        final, per_trajectory = objective(tuned, args)
        if final < min(TERMINATION_PENALTY_M, UNSTABLE_PENALTY_M):
            break
        print(f"rounded gains {tuned} fail a check ({per_trajectory}); trying the next best")
    elapsed = time.perf_counter() - started
    print(f"tuned gains {tuned}: objective {final:.5f} m {per_trajectory} ({elapsed:.0f} s)")

    command = "python scripts/tune_pid.py " + shlex.join(sys.argv[1:])
    lines = [
        "PID baseline controller (thesis 2.5, fig. 2.7); schema and law: rust/cdpr/src/control.rs.",
        "",
        "kp, ki, kd were tuned on " + f"{args.robot} (its own mass) by: {command.strip()}",
        f"(grid {len(grid_results)} points, then Nelder-Mead {result.nit} iterations; env seed {args.seed}).",
        "Objective: mean over " + ", ".join(f"{t}" + (f" (j_max {args.j_max})" if t == 'spiral' else "") for t in args.trajectory)
        + " of each run's mean tracking error,",
        f"+{TERMINATION_PENALTY_M:g} m per early termination, +{UNSTABLE_PENALTY_M:g} m unless the end effector settles",
        f"(< {SETTLED_M * 1e3:g} mm) after a {STEP_M * 100:g} cm pose-estimate step on a fixed target, with these gains and",
        f"with all three multiplied by {GAIN_MARGIN:g} (gain margin). At these gains: {final:.4f} m",
        "(" + ", ".join(f"{t} {e:.4f} m" for t, e in per_trajectory.items()) + ").",
        "The other settings are chosen by hand and documented in docs/results.md.",
    ]
    if args.dry_run:
        print("\n".join(lines))
        return 0
    write_gains(Path(args.out), tuned, lines)
    print(f"wrote {args.out}; rebuild the core (maturin develop --release) to make them the default")
    return 0 if math.isfinite(final) else 1


if __name__ == "__main__":
    sys.exit(main())
