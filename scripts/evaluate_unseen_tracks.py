"""Controllers on the tracks of `scripts/make_unseen_tracks.py`, every robot, 1 kg: one
`marl.eval` evaluation per track (by default the test tracks, neither trained nor
validated on; `--tracks lissajous` the selection track), written as `OUT/<track>/`
(summary.csv, summary.md, mann_whitney.csv), for `scripts/comparison_table.py`.

    python scripts/evaluate_unseen_tracks.py --out results/unseen pid pid_ff NAME=actuator:PATH ...
"""

from __future__ import annotations

import argparse
from pathlib import Path

from marl.eval import controller_from_spec, run_evaluation
from marl.eval.artifacts import write_artifacts
from marl.train.config import TRANSFER_ROBOTS

from make_unseen_tracks import OUT as TRACK_FOLDER
from make_unseen_tracks import ALL_TRACKS, TRACKS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("controllers", nargs="+", help="controller specs, as for marl evaluate --controller")
    parser.add_argument("--robots", nargs="+", default=list(TRANSFER_ROBOTS))
    parser.add_argument("--tracks", nargs="+", choices=list(ALL_TRACKS), default=list(TRACKS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], help="env seeds (default 0)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    controllers = [controller_from_spec(spec) for spec in args.controllers]
    for track in args.tracks:
        overrides = {"trajectories": {"recorded": {"track": str(TRACK_FOLDER / f"{track}.csv"), "placement": "centre"}}}
        evaluation = run_evaluation(
            controllers, robots=args.robots, trajectories="recorded", robot_overrides=overrides, seeds=args.seeds,
            progress=False, on_incompatible="record",
        )
        write_artifacts(evaluation, args.out / track, plots=False, step_records=False)
        print(f"{track}: {args.out / track}")


if __name__ == "__main__":
    main()
