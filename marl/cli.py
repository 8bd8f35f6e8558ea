"""The ``marl`` command line (also ``python -m marl``).

    marl rollout [--robots cdpr4 cdpr8 ...] [--trajectory spiral] [--out out/rollout]

runs the naive per-cable controller (:class:`marl.rollout.CableLengthController`) on
each robot, prints tracking statistics and writes one rendered picture per robot plus a
``summary.csv``.

    marl evaluate --controller pid [NAME=actuator:PATH ...] --robot cdpr4 cdpr8 cdpr12
        --trajectory spiral cardioid insect noisy_fixed [--mass 0.5 1.45 2.0]
        [--dynamics elastic] [--pose-noise 0.01] [--seed 0 1] --out results/

runs every controller on every combination and writes the artefacts of
:mod:`marl.eval.artifacts`;

    marl report --results results/ [more/ ...] --out report.md

builds the robustness table (thesis table 5.1) from them;

    marl workspace [--robot cdpr8_crossed ...] [--resolution 0.05] [--out maps/]

maps the wrench-feasible, interference-free and collision-free workspace, the capacity
margin and the stiffness of each robot (:mod:`marl.workspace`) and writes
``<robot>.png`` (slices for spatial robots) and ``<robot>.npz`` per robot;

    marl train --algo ddpg|td3|sac|ppo --robot cdpr4 --reward-mode collaborative|individual
        --preset fast|thesis|robust|robust_narrow|faults|smoke --seed N --out runs/NAME [--set KEY=VALUE ...] [--resume]

trains a policy with torchrl (:mod:`marl.train`), and

    marl transfer --policy runs/NAME/best.pt --robots cdpr4 cdpr8 cdpr8_crossed cdpr12 --out transfer/

runs it unchanged on other robots next to the PID and writes the transfer report;

    marl sweep configs/sweeps/seeds.yaml [--out sweeps/NAME] [--set KEY=VALUE ...]
        [--ray-address auto|ray://HOST:PORT] [--resume]

trains a grid or a search of runs with Ray Tune (:mod:`marl.train.sweep`, the ``ray`` extra).
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import sys
from pathlib import Path

import marl
from marl.rollout import CableLengthController, draw_last_frame, rollout
from marl.train.ray_backend import MissingExtraError

__all__ = ["main"]


def _rollout_command(args: argparse.Namespace) -> int:
    evaluation = rollout(
        args.robots, args.trajectory, CableLengthController(gain=args.gain), j_max=args.j_max, steps=args.steps,
        seed=args.seed, progress=not args.quiet,
    )  # fmt: skip
    out = Path(args.out)  # written once every robot and setting is known to be valid
    # The harness's metric names (marl.eval.metrics.METRIC_COLUMNS).
    columns = ["robot", "trajectory", "steps", "error_mean_m", "error_median_m", "error_p95_m", "error_max_m"]
    columns += ["current_mean_a", "saturation_share", "terminated"]
    rows = []
    for robot, run, summary in zip(args.robots, evaluation.runs, evaluation.summary.to_dict("records")):
        picture = draw_last_frame(run, marl.Robot(robot), out / f"rollout_{run.robot}.png")
        rows.append({c: summary[c] for c in columns} | {"picture": str(picture)})
    header = f"{'robot':<14}{'steps':>6}{'mean':>9}{'median':>9}{'p95':>9}{'max':>9}{'|I| A':>8}{'sat.':>7}  ended early"
    print(f"\nTracking error (m) of the naive cable-length controller (gain {args.gain}) on '{args.trajectory}':")
    print(header)
    for r in rows:
        print(
            f"{r['robot']:<14}{r['steps']:>6}{r['error_mean_m']:>9.4f}{r['error_median_m']:>9.4f}"
            f"{r['error_p95_m']:>9.4f}{r['error_max_m']:>9.4f}{r['current_mean_a']:>8.2f}"
            f"{r['saturation_share']:>7.2f}  {'yes' if r['terminated'] else 'no'}"
        )
    with open(out / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"\nPictures and summary.csv written to {out}/")
    return 0


def _evaluate_command(args: argparse.Namespace) -> int:
    from marl.eval import controller_from_spec, run_evaluation
    from marl.eval.faults import NO_FAULT

    controllers = [controller_from_spec(spec, trust_pickle=args.trust_pickle) for spec in args.controller]
    evaluation = run_evaluation(
        controllers,
        args.robot,
        args.trajectory,
        masses=args.mass,
        dynamics=args.dynamics,
        pose_noise=args.pose_noise,
        faults=args.fault or NO_FAULT,
        seeds=args.seed,
        j_max=args.j_max,
        max_cycles=args.max_cycles,
        progress=not args.quiet,
        on_incompatible="record",
    )
    evaluation.config["command"] = "marl " + shlex.join(args.argv)
    out = evaluation.write(args.out, plots=not args.no_plots, step_records=not args.no_steps)
    summary = evaluation.summary
    print(f"\n{len(evaluation.runs)} runs in {evaluation.elapsed_s:.1f} s (episodes only)")
    columns = ["controller", "robot", "trajectory", "mass_kg", "status", "error_mean_m", "error_p95_m", "current_mean_a", "saturation_share"]
    print(summary[columns].to_string(index=False, float_format=lambda x: f"{x:.4f}"))
    for run in evaluation.runs:
        if run.status == "incompatible":
            print(f"warning: {run.controller} on {run.robot}: {run.message}", file=sys.stderr)
    written = ["summary.md", "summary.csv", "mann_whitney.csv"] + ["steps/"] * (not args.no_steps) + ["plots/"] * (not args.no_plots)
    print(f"\nArtefacts written to {out}/ ({', '.join(written)})")
    return 0


def _report_command(args: argparse.Namespace) -> int:
    from marl.eval.report import write_report

    path = write_report(
        args.results,
        args.out,
        trained_robot=args.trained_robot,
        error_bound=args.error_bound,
        command="marl " + shlex.join(args.argv),
        runs_table=not args.no_runs,
    )
    print(path.read_text().split("## The numbers behind every mark")[0].rstrip())
    print(f"\nReport written to {path}")
    return 0


def _torch_quiet_threads() -> None:
    """Before torch is imported: idle OpenMP threads must not spin on the cores the
    batched env steps on (benchmarks/RESULTS.md measures the difference)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def _train_command(args: argparse.Namespace) -> int:
    _torch_quiet_threads()
    from marl._util import deep_merge
    from marl.train import load_config, parse_overrides, train

    overrides = parse_overrides(args.set)
    # A flag given wins over the preset and --set; one left out leaves them (a preset may
    # name its robot: ppo's faults preset trains on cdpr8).
    flags = {"robot": args.robot, "reward_mode": args.reward_mode, "seed": args.seed, "policy": args.policy}
    overrides.update({key: value for key, value in flags.items() if value is not None})
    if args.collector is not None:
        default_workers = 1 if args.collector == "direct" else 2
        overrides.update(collector=args.collector, workers=default_workers if args.workers is None else args.workers)
    elif args.workers is not None:
        overrides.update(collector="process", workers=args.workers)
    if args.observation is not None:
        overrides = deep_merge(overrides, {"env_overrides": {"observation": {"layout": args.observation}}})
    if args.init_from is not None:
        overrides.update(init_from=args.init_from)
    config = load_config(args.algo, args.preset, overrides)
    out = Path(args.out or f"runs/{config.algo}_{config.preset}_{config.policy}_{config.robot}_{config.reward_mode}_s{config.seed}")
    result = train(config, out, resume=args.resume, progress=not args.quiet, ray_address=args.ray_address)
    best = f"{result.best_validation_error_m:.4f} m"
    if result.best_validation_terminated:
        best += " (every validation ended the path early)"
    print(
        f"\n{result.frames} frames in {result.wall_s:.0f} s ({result.iterations} iterations); "
        f"best validation mean error: {best}\nRun written to {out}/ (best.pt, final.pt, metrics.csv, tb/)"
    )
    return 0


def _sweep_command(args: argparse.Namespace) -> int:
    _torch_quiet_threads()
    from marl.train.config import parse_pairs
    from marl.train.sweep import load_sweep, run_sweep

    sweep = load_sweep(args.file, dict(parse_pairs(args.set)))
    out = Path(args.out or f"sweeps/{Path(args.file).stem}")
    result = run_sweep(sweep, out, resume=args.resume, ray_address=args.ray_address, verbose=0 if args.quiet else 1)
    print(result.table_md.read_text())
    print(f"{len(result.rows)} trials; table written to {result.table_csv} and {result.table_md}, runs under {out}/runs/")
    unfinished = [row["trial"] for row in result.rows if row["status"] != "done"]
    if unfinished:
        print(f"marl sweep: trials {', '.join(unfinished)} did not finish; rerun with --resume to continue them", file=sys.stderr)
        return 1
    return 0


def _transfer_command(args: argparse.Namespace) -> int:
    _torch_quiet_threads()
    from marl.train import transfer

    result = transfer(
        args.policy,
        args.robots,
        args.out,
        central=args.central,
        trajectories=args.trajectory,
        masses=args.mass,
        pose_noise=args.pose_noise,
        anchor_error=args.anchor_error,
        seeds=args.seed,
        j_max=args.j_max,
        robustness_robots=args.robustness_robots,
        plots=not args.no_plots,
        progress=not args.quiet,
        command="marl " + shlex.join(args.argv),
    )
    print(result["transfer"].read_text())
    print(f"Report written to {result['report']} and {result['transfer']}")
    return 0


def _add_train_parsers(commands) -> None:
    from marl.train.config import (
        ALGORITHMS,
        COLLECTORS,
        OBSERVATION_LAYOUTS,
        POLICIES,
        PRESETS,
        TRACKING_TRAJECTORIES,
        TRANSFER_MASSES,
        TRANSFER_ROBOTS,
    )

    tr = commands.add_parser("train", help="train the shared actuator policy (or the centralised baseline) with torchrl")
    tr.add_argument("--algo", choices=ALGORITHMS, default="ppo", help="default ppo (the algorithm whose fast preset learns; docs/results.md)")
    tr.add_argument("--robot", default=None, help="robot to train on (default: the preset's, else cdpr4)")
    tr.add_argument("--reward-mode", choices=marl.reward_modes(), default=None, help="reward of every cable: the end-effector error (collaborative, eq. 3.11) or its own length error (individual, eq. 5.11); default: the preset's, else collaborative")
    tr.add_argument("--preset", choices=PRESETS, default="fast", help="marl/train/presets/<algo>.yaml preset (default fast)")
    tr.add_argument("--policy", choices=POLICIES, default=None, help="actuator: shared per-cable policy; central: the conventional policy (default: the preset's, else actuator)")
    tr.add_argument(
        "--observation", choices=list(OBSERVATION_LAYOUTS), default=None,
        help="per-cable observation layout: thesis (eq. 5.2), anticipation (eq. 5.2 and the previous target "
        "length), incremental (anticipation and the winch's last set speed) or integral (anticipation and the "
        "integral of the length error); default: the preset's (thesis unless it sets env_overrides.observation.layout)",
    )
    tr.add_argument("--seed", type=int, default=None, help="seed of the networks, the exploration and the training envs (default: the preset's, else 0)")
    tr.add_argument(
        "--collector", choices=COLLECTORS, default=None,
        help="direct: the env batch stepped in this process; process: --workers processes, each with its share of "
        "num_envs; ray: --workers Ray actors, the same way (needs the ray extra; default: the preset's, direct)",
    )
    tr.add_argument("--workers", type=int, default=None, help="collection processes or actors of --collector process|ray (default 2 with them, else 1)")
    tr.add_argument(
        "--ray-address", default=None, metavar="auto|ray://HOST:PORT",
        help="Ray cluster of --collector ray: auto joins the one `ray start` runs on this machine, ray://HOST:PORT a "
        "remote head (default: a local Ray instance with this machine's cores)",
    )
    tr.add_argument("--out", default=None, help="run folder (default runs/<algo>_<preset>_<policy>_<robot>_<reward>_s<seed>)")
    # extend: a repeated --set adds to the earlier ones instead of replacing them.
    tr.add_argument("--set", nargs="*", action="extend", default=[], metavar="KEY=VALUE", help="override any training setting, e.g. actor_lr=1e-4 env_overrides.mass=1.45; may be repeated (default: none)")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint (default: a new run)")
    tr.add_argument("--init-from", default=None, metavar="PATH", help="start from the networks of the run folder PATH (its last resume/ state; not its optimiser or counters), or from the actor of a policy checkpoint file (best.pt, policies/*.pt; the critics start fresh: see critic_warmup_frames): fine-tuning, e.g. with another reward (default: new networks from --seed)")
    tr.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    tr.set_defaults(run=_train_command)

    sw = commands.add_parser("sweep", help="train a grid or a search of runs with Ray Tune (needs the ray extra)")
    sw.add_argument("file", help="sweep file, e.g. configs/sweeps/seeds.yaml (format: marl/train/sweep.py)")
    sw.add_argument("--out", default=None, help="sweep folder: runs/, results.csv, results.md, tune/ (default sweeps/<file name>)")
    sw.add_argument("--set", nargs="*", action="extend", default=[], metavar="KEY=VALUE", help="fixed overrides added to the file's set:, as marl train --set (default: none)")
    sw.add_argument(
        "--ray-address", default=None, metavar="auto|ray://HOST:PORT",
        help="Ray cluster to run the trials on (default: a local Ray instance with this machine's cores)",
    )
    sw.add_argument("--resume", action="store_true", help="continue the interrupted sweep in --out (default: a new sweep)")
    sw.add_argument("--quiet", action="store_true", help="Tune's output at its lowest verbosity (default: its progress tables)")
    sw.set_defaults(run=_sweep_command)

    tf = commands.add_parser("transfer", help="run a trained policy unchanged on other robots, next to the PID, and write the report")
    tf.add_argument("--policy", "--policies", nargs="+", required=True, metavar="CHECKPOINT", help="one or more checkpoints written by marl train (best.pt), trained on the same robot; NAME=PATH labels one NAME in the tables and pictures (default: the file name, or the algorithm and preset for best.pt/final.pt)")
    tf.add_argument("--robots", nargs="+", default=list(TRANSFER_ROBOTS), metavar="ROBOT", help=f"robots to run the policy on, zero shot (default: {' '.join(TRANSFER_ROBOTS)})")
    tf.add_argument("--central", default=None, help="a centralised policy checkpoint to show next to it (default: none)")
    tf.add_argument("--trajectory", "--trajectories", nargs="+", default=list(TRACKING_TRAJECTORIES), metavar="NAME", help=f"test paths (default: {' '.join(TRACKING_TRAJECTORIES)})")
    tf.add_argument("--mass", nargs="+", type=float, default=list(TRANSFER_MASSES), metavar="KG", help=f"other masses for the mass row (default: {' '.join(f'{m:g}' for m in TRANSFER_MASSES)})")
    tf.add_argument("--pose-noise", type=float, default=0.01, help="pose-estimation noise of the PID's row, m (default 0.01)")
    tf.add_argument("--anchor-error", type=float, default=0.01, help="parameter-error row: anchors off by up to this per coordinate, m (default 0.01)")
    tf.add_argument("--robustness-robots", nargs="+", default=None, metavar="ROBOT", help="also run the robustness rows on these robots, zero shot (a table each in report.md; default: the training robot only)")
    tf.add_argument("--seed", "--seeds", nargs="+", type=int, default=[0], help="env seeds: noise draws and noisy_fixed targets (default 0)")
    tf.add_argument("--j-max", type=int, default=None, help="spiral turns (default 24)")
    tf.add_argument("--out", default="transfer", help="output folder (default transfer/)")
    tf.add_argument("--no-plots", action="store_true", help="skip the pictures (default: draw them)")
    tf.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    tf.set_defaults(run=_transfer_command)


def _add_evaluate_parsers(commands) -> None:
    from marl.eval.controllers import CONTROLLER_KINDS
    from marl.eval.harness import DEFAULT_TRAJECTORIES
    from marl.eval.report import DEFAULT_ERROR_BOUND_M

    ev = commands.add_parser("evaluate", help="evaluate controllers on every combination of robot, trajectory, mass, ...")
    ev.add_argument("--controller", "--controllers", nargs="+", default=["pid"], metavar="SPEC", help=f"[NAME=]KIND with KIND one of {', '.join(CONTROLLER_KINDS)} (default: pid)")
    ev.add_argument("--trust-pickle", action="store_true", help="let actuator:/central: load a pickled torch module (torch.save(module)); unpickling runs the code inside the file, so only for files you trust (default: off; checkpoints and .pt2 archives need no trust)")
    ev.add_argument("--robot", "--robots", nargs="+", default=["cdpr4"], metavar="ROBOT", help="robot names or YAML paths (default: cdpr4)")
    ev.add_argument("--trajectory", "--trajectories", nargs="+", default=list(DEFAULT_TRAJECTORIES), metavar="NAME", help="trajectories (default: spiral cardioid insect noisy_fixed)")
    ev.add_argument("--mass", nargs="+", type=float, default=None, metavar="KG", help="end-effector masses (default: each robot's own)")
    ev.add_argument("--dynamics", nargs="+", default=None, metavar="MODEL", help="dynamics models, passed to the robot config (default: the robot's)")
    ev.add_argument("--pose-noise", nargs="+", type=float, default=[0.0], metavar="M", help="std of the PID's pose-estimation error, m (default 0)")
    ev.add_argument("--fault", action="append", default=None, metavar="SPEC", help="a cable-failure condition cable_K:KIND@TIME (KIND break, stuck, weak or weak=FACTOR; several failures joined by ','; 'none': no failure); repeat for more conditions (default: none; docs/faults.md)")
    ev.add_argument("--seed", "--seeds", nargs="+", type=int, default=[0], help="env seeds (default 0)")
    ev.add_argument("--j-max", type=int, default=None, help="spiral turns (default: the robot config's, 24)")
    ev.add_argument("--max-cycles", type=int, default=None, help="episode length cap in steps (default: paths run to their end, noisy_fixed 1000 steps)")
    ev.add_argument("--out", default="results", help="output folder (default results/)")
    ev.add_argument("--no-plots", action="store_true", help="skip the pictures (default: draw them)")
    ev.add_argument("--no-steps", action="store_true", help="skip the per-step CSV records (default: write them)")
    ev.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    ev.set_defaults(run=_evaluate_command)

    rep = commands.add_parser("report", help="robustness table (thesis table 5.1) from evaluation results")
    rep.add_argument("--results", nargs="+", default=["results"], metavar="DIR", help="folders written by `marl evaluate` (default results/)")
    rep.add_argument("--out", default="report.md", help="markdown file to write (default report.md)")
    rep.add_argument("--trained-robot", "--robots", nargs="+", default=["cdpr4"], metavar="ROBOT", help="the configuration(s) the tables are about: the robot the controllers were designed for, and others for zero-shot tables (default cdpr4)")
    rep.add_argument("--no-runs", action="store_true", help="leave out the table of every run (default: include it)")
    rep.add_argument("--error-bound", type=float, default=DEFAULT_ERROR_BOUND_M, help=f"largest mean tracking error of a passing run, m (default {DEFAULT_ERROR_BOUND_M})")
    rep.set_defaults(run=_report_command)


def _workspace_command(args: argparse.Namespace) -> int:
    import marl.workspace

    # Every input is checked (robots by building them, resolution, plane and method by the
    # first map) before anything is written.
    from marl.eval.faults import fault_id, fault_overrides

    failure = fault_overrides(args.fault)
    robots = [marl.Robot(robot, **failure) for robot in args.robot]
    maps = [
        marl.workspace.analyze(robot, args.resolution, plane=args.plane, method=args.method, progress=not args.quiet)
        for robot in robots
    ]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if failure:
        print(f"After {args.fault} (the time does not matter in a map):")
    print(f"{'robot':<14}{'poses':>9}{'feasible':>10}{'no interf.':>12}{'no coll.':>10}{'usable':>8}{'stiffness kN/m (min-median)':>30}")
    for workspace_map in maps:
        stem = out / (Path(workspace_map.robot).name + fault_id(args.fault))
        workspace_map.save(stem.with_suffix(".npz"))
        figure = marl.workspace.plot(workspace_map)
        figure.savefig(stem.with_suffix(".png"), dpi=args.dpi)
        s = workspace_map.summary()
        print(
            f"{workspace_map.robot:<14}{int(s['points']):>9}{100 * s['wrench_feasible']:>9.1f}%"
            f"{100 * s['interference_free']:>11.1f}%{100 * s['collision_free']:>9.1f}%{100 * s['usable']:>7.1f}%"
            f"{s['stiffness_min_n_per_m'] / 1000:>18.1f} - {s['stiffness_median_n_per_m'] / 1000:.1f}"
        )
    print(f"\nMaps (.png) and arrays (.npz) written to {out}/")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="marl", description="Cable-driven parallel robot environments and tools.")
    parser.add_argument("--version", action="version", version=f"marl {marl.__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error (default: one line)")
    commands = parser.add_subparsers(dest="command", required=True)

    ro = commands.add_parser("rollout", help="roll out the naive per-cable controller and report tracking statistics")
    ro.add_argument("--robots", nargs="+", default=marl.shipped_robots(), metavar="ROBOT", help="robot names or YAML paths (default: all shipped)")
    ro.add_argument("--trajectory", default="spiral", choices=marl.trajectory_names(), help="target trajectory (default: spiral)")
    ro.add_argument("--j-max", type=int, default=12, help="spiral turns (default 12, the real-robot-safe spiral)")
    ro.add_argument("--steps", type=int, default=1000, help="episode length cap in control steps (default 1000)")
    ro.add_argument("--gain", type=float, default=CableLengthController.gain, help=f"controller gain on normalised length errors (default {CableLengthController.gain:g})")
    ro.add_argument("--seed", type=int, default=0, help="env seed (default 0)")
    ro.add_argument("--out", default="out/rollout", help="output folder (default out/rollout)")
    ro.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    ro.set_defaults(run=_rollout_command)
    _add_evaluate_parsers(commands)

    ws = commands.add_parser("workspace", help="map the wrench-feasible and collision-free workspace of robots")
    ws.add_argument("--robot", nargs="+", default=marl.shipped_robots(), metavar="ROBOT", help="robot names or YAML paths (default: all shipped)")
    ws.add_argument("--resolution", type=float, default=0.05, help="grid spacing in m (default 0.05)")
    ws.add_argument("--plane", default=None, metavar="AXIS=VALUE", help="map one plane of a spatial robot, e.g. y=1.5 (default: the whole box)")
    ws.add_argument("--method", default="hyperplane", choices=["hyperplane", "lp"], help="wrench feasibility by the closed form or by one LP per pose (default hyperplane)")
    ws.add_argument("--fault", default="none", metavar="CABLE_K:KIND@TIME", help="map each robot after this failure, e.g. cable_3:break@0 (the time does not matter; docs/faults.md; default none)")
    ws.add_argument("--dpi", type=int, default=100, help="resolution of the PNG pictures (default 100)")
    ws.add_argument("--out", default="maps", help="output folder (default maps)")
    ws.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    ws.set_defaults(run=_workspace_command)
    _add_train_parsers(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    args.argv = sys.argv[1:] if argv is None else list(argv)
    try:
        return args.run(args)
    # User errors: bad settings or values, missing, unreadable or foreign files, an
    # existing run folder, a missing optional extra. One line naming the culprit; --debug shows the traceback.
    except (marl.ConfigError, marl.EnvStateError, ValueError, OSError, MissingExtraError) as error:
        if args.debug:
            raise
        print(f"marl {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
