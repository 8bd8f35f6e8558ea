"""Cable-failure results side by side from `marl evaluate --fault` result folders.

Per robot and controller: the runs that finished out of all; of the runs whose remaining
path stays wrench feasible (`path_unholdable_after_fault_share` 0: the remaining cables
can hold every point of it, the env's own check), how many finished and how many of those
kept their median error after the failure within 2x the one before; the median over runs
of each run's median tracking error before and after its failure (cm), the worst run's
median after it (cm), the median over runs of the mean current and the largest current of any
run (A).

The error after a failure mixes two things: the failure, and the rest of the path, which
may be harder than its first seconds (the spiral speeds up). A folder holding the
``--reference`` condition, a failure that changes nothing (default `cable_0:weak=1.0@2.0`:
a weak winch that keeps its whole current, so the run is split at the same time), gives
each controller's error over the same steps with every cable working; the column
"after / intact" is the median over runs of a run's median error after its failure over
that of the reference run on the same path (1: the failure cost nothing), and "after <= 2x
intact" counts the feasible, finished runs whose ratio is at most 2 (the 2x rule with the
intact run's error over the same steps in place of the error before the failure). The table of
docs/results.md, "Cable failures":

    python scripts/fault_table.py docs/results/evaluations/faults/cdpr8 docs/results/evaluations/faults/cdpr12

With ``--unholdable``: the failures after which the remaining cables cannot hold every
point of the rest of the path, and the share they cannot hold. With ``--intact``: the
reference runs alone, per robot and path, each controller's median error after the split
over its median error before it (what the rest of the path costs with every cable working).
"""

from __future__ import annotations

import argparse

import pandas as pd

from marl.eval.artifacts import markdown_table
from marl.eval.faults import NO_FAULT, parse_fault
from marl.eval.report import load_results

#: A failure that changes no physics: the intact robot's run, split at 2 s.
REFERENCE = "cable_0:weak=1.0@2.0"


def fault_table(folders: list[str], reference: str = REFERENCE) -> str:
    """The markdown table of the module docs for the failure runs of ``folders``."""
    parse_fault(reference)  # a clear error for a malformed condition
    results = load_results(folders)
    intact = results[results["fault"] == reference].set_index(["robot", "controller", "trajectory"])
    runs = results[~results["fault"].isin([NO_FAULT, reference])]
    if runs.empty:
        raise SystemExit(f"no failure runs in {', '.join(folders)} (conditions other than {NO_FAULT!r} and {reference!r})")
    rows = []
    for (robot, controller), group in runs.groupby(["robot", "controller"], sort=False):
        finished = group["status"] == "completed"
        holdable = group["path_unholdable_after_fault_share"] == 0
        kept = group["error_after_fault_median_m"] <= 2 * group["error_before_fault_median_m"]
        row = {
            "robot": robot,
            "controller": controller,
            "finished": f"{int(finished.sum())} of {len(group)}",
            "feasible paths finished": f"{int((finished & holdable).sum())} of {int(holdable.sum())}",
            "of those, after <= 2x before": f"{int((finished & holdable & kept).sum())}",
            "median before cm": round(100 * group["error_before_fault_median_m"].median(), 2),
            "median after cm": round(100 * group["error_after_fault_median_m"].median(), 2),
            "worst after cm": round(100 * group["error_after_fault_median_m"].max(), 2),
        }
        if not intact.empty:
            keys = list(zip(group["robot"], group["controller"], group["trajectory"]))
            same_steps = intact.reindex(keys)["error_after_fault_median_m"].to_numpy()
            ratio = group["error_after_fault_median_m"].to_numpy() / same_steps
            row["of those, after <= 2x intact"] = f"{int((finished & holdable & (ratio <= 2)).sum())}"
            row["after / intact"] = round(float(pd.Series(ratio).median()), 2)
            row["worst after / intact"] = round(float(pd.Series(ratio).max()), 2)
        row["mean current A"] = round(group["current_mean_a"].median(), 2)
        row["peak current A"] = round(group["current_peak_a"].max(), 2)
        rows.append(row)
    return markdown_table(pd.DataFrame(rows))


def unholdable_table(folders: list[str]) -> str:
    """The failure conditions whose remaining path the remaining cables cannot hold
    everywhere (the same for every controller: it is the path's), with the share of its
    points from the failure on that they cannot hold."""
    results = load_results(folders)
    runs = results[results["path_unholdable_after_fault_share"] > 0]
    rows = (
        runs.groupby(["robot", "trajectory", "fault"], sort=False)["path_unholdable_after_fault_share"].first()
        .mul(100).round(1).rename("unholdable after the failure %").reset_index()
    )
    return markdown_table(rows)


def intact_table(folders: list[str], reference: str = REFERENCE) -> str:
    """Per robot and path (rows) and controller (columns): the ``reference`` run's median
    error after its split over its median error before it."""
    parse_fault(reference)
    results = load_results(folders)
    intact = results[results["fault"] == reference]
    if intact.empty:
        raise SystemExit(f"no {reference!r} runs in {', '.join(folders)}")
    ratio = intact.assign(ratio=intact["error_after_fault_median_m"] / intact["error_before_fault_median_m"])
    table = ratio.pivot_table(index=["robot", "trajectory"], columns="controller", values="ratio", sort=False)
    return markdown_table(table[list(intact["controller"].unique())].round(2).reset_index())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", help="folders written by marl evaluate --fault")
    parser.add_argument("--reference", default=REFERENCE, help=f"the condition that changes nothing (default {REFERENCE})")
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument("--unholdable", action="store_true", help="list the failures whose remaining path cannot be held everywhere instead")
    kind.add_argument("--intact", action="store_true", help="the reference runs' error after the split over before it instead")
    args = parser.parse_args()
    if args.unholdable:
        print(unholdable_table(args.folders))
    elif args.intact:
        print(intact_table(args.folders, args.reference))
    else:
        print(fault_table(args.folders, args.reference))


if __name__ == "__main__":
    main()
