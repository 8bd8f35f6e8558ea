"""Controllers side by side from `marl evaluate` result folders: per robot and path,
median, mean, p95 and largest tracking error (cm), the share of steps over 5 cm (%), the
Mann-Whitney mark against the PID (from the folder's ``mann_whitney.csv``; legend:
marl.eval.stats.MARK_LEGEND), mean current (A), the share of commands the current limits
changed (%), smoothness (rps) and the status (``terminated``: ended early), one row per
controller; the statistics docs/results.md compares on.

    python scripts/comparison_table.py results/issue10
    python scripts/comparison_table.py results/robustness_shipped/cables --pool-seeds

``--pool-seeds``: one row per robot, path and controller, each statistic the mean over
the seeds' runs, and the status the number of runs that ended early out of all (the
Mann-Whitney test pools the seeds' per-step errors already). ``--mass KG``: only the runs
at that end-effector mass; ``--controllers A B``: only those controllers. ``--by-mass``: instead, one row per robot, path and controller
with its mean error (cm) at each mass, ``(ended early)`` marking runs that did.

    python scripts/comparison_table.py results/pid --mass 1.0
    python scripts/comparison_table.py results/pid --by-mass

``--against pid``: instead, one row per other controller counting the robot-path pairs
where it finished every run and where its median error, its mean error (at most the
reference's) and its mean current (below the reference's) hold, each alone and all
together (statistics over seeds pooled as with ``--pool-seeds``): issue 10's "beats the
PID on accuracy while drawing less current" at a glance.

    python scripts/comparison_table.py results/issue10 --against pid

``--ratio-to CONTROLLER``: instead, one row per robot, path and other controller with
its median and mean error (cm) and each as a multiple of the reference's, and its mean
current as a multiple of the reference's (seeds pooled as with ``--pool-seeds``): issue
11's "no more than 20 % of the nominal policy's accuracy lost" at a glance.

    python scripts/comparison_table.py results/robustness/cables --robots cdpr4 --ratio-to cdpr4_actuator_anticipation

``--current-floor``: instead, one row per robot, path and controller with its median and
mean error, its mean current and the current floors of the path it took (model.md §8):
the least mean current that moves the end effector along it with tensions >= 0 (a bound
for every controller) and with the tensions of the current limits (the least of a
controller whose currents stay inside them), and how much it draws above the latter
(cables pulling against each other beyond what the lower current limit holds them at),
in A to the milliampere: how much current a controller that tracks as well could save.

    python scripts/comparison_table.py results/issue10 --current-floor
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from marl.eval.artifacts import markdown_table

COLUMNS = {
    "robot": "robot", "trajectory": "path", "controller": "controller", "status": "status",
    "error_median_cm": "median cm", "error_mean_cm": "mean cm", "error_p95_cm": "p95 cm", "error_max_cm": "max cm",
    "over_5cm_pct": "over 5 cm %", "mark": "vs PID", "current_mean_a": "current A", "saturation_pct": "saturated %", "smoothness_rps": "smoothness rps",
}


#: The columns of ``mann_whitney.csv`` that name one comparison (seeds pooled).
MARK_KEYS = ["robot", "trajectory", "j_max", "mass_kg", "dynamics", "pose_noise_m", "anchor_error_m", "controller"]


def _marks(folder: Path) -> pd.DataFrame:
    """The Mann-Whitney mark of every controller against the PID in ``folder``; the PID's
    own rows (and folders without the file) get an empty mark."""
    path = folder / "mann_whitney.csv"
    if not path.exists():
        return pd.DataFrame(columns=[*MARK_KEYS, "mark"])
    return pd.read_csv(path)[[*MARK_KEYS, "mark"]]


def parser() -> argparse.ArgumentParser:
    """The command line (scripts/regenerate_tables.py parses the page's commands with it)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", type=Path, help="folders holding summary.csv")
    parser.add_argument("--pool-seeds", action="store_true", help="one row per robot, path and controller (means over seeds)")
    parser.add_argument("--robots", nargs="+", default=None, help="only these robots")
    parser.add_argument("--controllers", nargs="+", default=None, help="only these controllers")
    parser.add_argument("--mass", type=float, default=None, help="only the runs at this end-effector mass (kg)")
    parser.add_argument("--by-mass", action="store_true", help="mean error (cm) per mass, one column each")
    parser.add_argument("--against", default=None, metavar="CONTROLLER", help="count the pairs where each controller beats this one (see above)")
    parser.add_argument("--ratio-to", default=None, metavar="CONTROLLER", help="errors and current as multiples of this controller's (see above)")
    parser.add_argument("--current-floor", action="store_true", help="current against the current floor of the paths (see above)")
    return parser


def table(args: argparse.Namespace) -> str:
    """The table the command line ``args`` asks for."""
    if args.by_mass:
        if args.mass is not None or args.pool_seeds:
            raise SystemExit("comparison_table.py: --by-mass has a column per mass and pools nothing: drop --mass / --pool-seeds")
        return mass_table(args.results, args.robots, args.controllers)
    for option, reference, make in (("--against", args.against, against_table), ("--ratio-to", args.ratio_to, ratio_table)):
        if reference is not None:
            if args.by_mass or args.pool_seeds:
                raise SystemExit(f"comparison_table.py: {option} pools the seeds itself and has no mass columns: drop --by-mass / --pool-seeds")
            return make(args.results, reference, args.robots, args.mass, args.controllers)
    if args.current_floor:
        if args.by_mass or args.pool_seeds:
            raise SystemExit("comparison_table.py: --current-floor has one row per run and no mass columns: drop --by-mass / --pool-seeds")
        return floor_table(args.results, args.robots, args.mass, args.controllers)
    return comparison_table(args.results, args.pool_seeds, args.robots, args.mass, args.controllers)


def _summaries(
    folders: list[Path], robots: list[str] | None, controllers: list[str] | None, mass: float | None = None
) -> pd.DataFrame:
    """The runs of ``folders``' summary.csv files with their Mann-Whitney marks, only
    ``robots``, ``controllers`` and the end-effector ``mass`` where given."""
    frames = []
    for folder in folders:
        frame = pd.read_csv(folder / "summary.csv")
        frame = frame.merge(_marks(folder), on=MARK_KEYS, how="left").fillna({"mark": ""})
        # A `recorded` track is named by its folder (scripts/evaluate_unseen_tracks.py).
        frame.loc[frame["trajectory"] == "recorded", "trajectory"] = folder.name
        frames.append(frame)
    summary = pd.concat(frames, ignore_index=True)
    summary = summary[summary["status"] != "incompatible"]
    if robots:
        summary = summary[summary["robot"].isin(robots)]
    if controllers:
        summary = summary[summary["controller"].isin(controllers)]
    if mass is not None:
        summary = summary[summary["mass_kg"] == mass]
    return summary.copy()


def _ordered(summary: pd.DataFrame) -> pd.DataFrame:
    """Rows by robot (in the order the folders list them), then path."""
    order = {name: i for i, name in enumerate(dict.fromkeys(summary["robot"]))}
    return summary.sort_values(["robot", "trajectory"], key=lambda c: c.map(order) if c.name == "robot" else c, kind="stable")


def mass_table(folders: list[Path], robots: list[str] | None = None, controllers: list[str] | None = None) -> str:
    """Mean tracking error (cm) of every robot, path and controller, one column per mass."""
    summary = _summaries(folders, robots, controllers)
    cells = (100 * summary["error_mean_m"]).map(lambda cm: f"{cm:.2f}") + summary["terminated"].map({True: " (ended early)", False: ""})
    wide = summary.assign(cell=cells).pivot_table(index=["robot", "trajectory", "controller"], columns="mass_kg", values="cell", aggfunc="first", sort=False)
    wide.columns = [f"m = {mass:g} kg" for mass in wide.columns]
    wide = _ordered(wide.reset_index()).rename(columns={"trajectory": "path"})
    return markdown_table(wide)


def _pooled_with_reference(
    folders: list[Path], reference: str, robots: list[str] | None, mass: float | None, option: str
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Median and mean error, mean current (seeds' means) and whether every run finished,
    per robot, path and controller; and the reference controller's rows."""
    summary = _summaries(folders, robots, None, mass)
    stats = ["error_median_m", "error_mean_m", "current_mean_a"]
    pooled = summary.groupby(["robot", "trajectory", "controller"], sort=False).agg(
        **{stat: (stat, "mean") for stat in stats}, finished=("terminated", lambda t: not t.any())
    )
    if reference not in pooled.index.get_level_values("controller"):
        raise SystemExit(f"comparison_table.py: {option} {reference}: no runs of that controller")
    return pooled, pooled.xs(reference, level="controller")


def ratio_table(
    folders: list[Path], reference: str, robots: list[str] | None = None, mass: float | None = None,
    controllers: list[str] | None = None,
) -> str:
    """Per robot, path and controller: errors and current against ``reference``'s (module docs)."""
    pooled, ref = _pooled_with_reference(folders, reference, robots, mass, "--ratio-to")
    rows = []
    for (robot, path, controller), own in pooled.iterrows():
        if controller == reference or (controllers and controller not in controllers) or (robot, path) not in ref.index:
            continue
        base = ref.loc[(robot, path)]
        rows.append({
            "robot": robot, "trajectory": path, "controller": controller, "finished": bool(own["finished"]),
            "median cm": round(100 * own["error_median_m"], 2),
            "median x ref": round(own["error_median_m"] / base["error_median_m"], 3),
            "mean cm": round(100 * own["error_mean_m"], 2),
            "mean x ref": round(own["error_mean_m"] / base["error_mean_m"], 3),
            "current x ref": round(own["current_mean_a"] / base["current_mean_a"], 3),
        })
    return markdown_table(_ordered(pd.DataFrame(rows)).rename(columns={"trajectory": "path"}))


def against_table(
    folders: list[Path], reference: str, robots: list[str] | None = None, mass: float | None = None,
    controllers: list[str] | None = None,
) -> str:
    """Per controller: the robot-path pairs where it beats ``reference`` (module docs)."""
    pooled, ref = _pooled_with_reference(folders, reference, robots, mass, "--against")
    rows = []
    for controller, own in pooled.groupby(level="controller", sort=False):
        if controller == reference or (controllers and controller not in controllers):
            continue
        own = own.droplevel("controller")
        base = ref.reindex(own.index)
        wins = {
            "finished": own["finished"],
            "median <= ref": own["error_median_m"] <= base["error_median_m"],
            "mean <= ref": own["error_mean_m"] <= base["error_mean_m"],
            "current < ref": own["current_mean_a"] < base["current_mean_a"],
        }
        every = pd.concat(wins, axis=1).all(axis=1)
        rows.append({"controller": controller, "pairs": len(own), **{k: int(v.sum()) for k, v in wins.items()}, "all four": int(every.sum())})
    return markdown_table(pd.DataFrame(rows))


def floor_table(
    folders: list[Path], robots: list[str] | None = None, mass: float | None = None, controllers: list[str] | None = None
) -> str:
    """Per robot, path and controller: errors, current and the current floors (module docs)."""
    summary = _summaries(folders, robots, controllers, mass)
    if "current_floor_a" not in summary or summary["current_floor_a"].isna().all():
        raise SystemExit("comparison_table.py: --current-floor: these folders have no current floors (evaluate again, with ideal cables)")
    summary = summary.assign(
        median_cm=(100 * summary["error_median_m"]).round(2),
        mean_cm=(100 * summary["error_mean_m"]).round(2),
        current=summary["current_mean_a"].round(3),
        floor=summary["current_floor_a"].round(3),
        floor_limits=summary["current_floor_within_limits_a"].round(3),
        above=(summary["current_mean_a"] - summary["current_floor_within_limits_a"]).round(3),
    )
    columns = {
        "robot": "robot", "trajectory": "path", "controller": "controller", "status": "status", "median_cm": "median cm",
        "mean_cm": "mean cm", "current": "current A", "floor": "floor A", "floor_limits": "floor within limits A",
        "above": "above it A",
    }
    return markdown_table(_ordered(summary)[list(columns)].rename(columns=columns))


def comparison_table(
    folders: list[Path], pool_seeds: bool = False, robots: list[str] | None = None, mass: float | None = None,
    controllers: list[str] | None = None,
) -> str:
    """The markdown table of ``folders`` (see the module docs)."""
    summary = _summaries(folders, robots, controllers, mass)
    if pool_seeds:
        keys = ["robot", "trajectory", "controller"]
        stats = ["error_median_m", "error_mean_m", "error_p95_m", "error_max_m", "error_over_5cm_share", "current_mean_a", "saturation_share", "smoothness_rps"]
        grouped = summary.groupby(keys, sort=False)
        pooled = grouped[stats].mean()
        ended = grouped["terminated"].agg(lambda t: f"{int(t.sum())}/{len(t)} ended early")
        # One mark per condition (the test pools the seeds); the seeds' rows repeat it.
        marks = grouped["mark"].first()
        summary = pooled.assign(status=ended, mark=marks).reset_index()
    for stat in ("median", "mean", "p95", "max"):
        summary[f"error_{stat}_cm"] = (100 * summary[f"error_{stat}_m"]).round(2)
    summary["over_5cm_pct"] = (100 * summary["error_over_5cm_share"]).round(1)
    summary["current_mean_a"] = summary["current_mean_a"].round(2)
    summary["saturation_pct"] = (100 * summary["saturation_share"]).round(1)
    summary["smoothness_rps"] = summary["smoothness_rps"].round(2)
    return markdown_table(_ordered(summary)[list(COLUMNS)].rename(columns=COLUMNS))


def main() -> None:
    args = parser().parse_args()
    print(table(args))


if __name__ == "__main__":
    main()
