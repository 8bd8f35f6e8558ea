"""Cable-failure results side by side from `marl evaluate --fault` result folders: per
robot and controller, the runs that finished out of all; of the runs whose remaining path
stays wrench feasible (`path_unholdable_after_fault_share` 0: the remaining cables can
hold every point of it, the env's own check), how many finished and how many of those kept their
median error after the failure within 2x the one before; the median over runs of each
run's median tracking error before and after its failure (cm), the worst run's median
after it (cm), and the largest current of any run (A); the table of docs/results.md.

    python scripts/fault_table.py docs/results/evaluations/faults/cdpr8 docs/results/evaluations/faults/cdpr12
"""

from __future__ import annotations

import argparse

import pandas as pd

from marl.eval.artifacts import markdown_table
from marl.eval.faults import NO_FAULT
from marl.eval.report import load_results


def fault_table(folders: list[str]) -> str:
    """The markdown table of the module docs for the failure runs of ``folders``."""
    results = load_results(folders)
    runs = results[results["fault"] != NO_FAULT]
    rows = []
    for (robot, controller), group in runs.groupby(["robot", "controller"], sort=False):
        finished = group["status"] == "completed"
        holdable = group["path_unholdable_after_fault_share"] == 0
        kept = group["error_after_fault_median_m"] <= 2 * group["error_before_fault_median_m"]
        rows.append(
            {
                "robot": robot,
                "controller": controller,
                "finished": f"{int(finished.sum())} of {len(group)}",
                "feasible paths finished": f"{int((finished & holdable).sum())} of {int(holdable.sum())}",
                "of those, after <= 2x before": f"{int((finished & holdable & kept).sum())}",
                "median before cm": round(100 * group["error_before_fault_median_m"].median(), 2),
                "median after cm": round(100 * group["error_after_fault_median_m"].median(), 2),
                "worst after cm": round(100 * group["error_after_fault_median_m"].max(), 2),
                "peak current A": round(group["current_peak_a"].max(), 2),
            }
        )
    return markdown_table(pd.DataFrame(rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", help="folders written by marl evaluate --fault")
    print(fault_table(parser.parse_args().folders))


if __name__ == "__main__":
    main()
