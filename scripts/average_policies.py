"""The weight average of policy checkpoints of one network, written as a checkpoint of its
own (a "model soup": fine-tunes of one starting policy tend to stay in one basin of the
loss, where their average can track better than each of them; Wortsman et al., "Model
soups", ICML 2022). The inputs must share the policy kind, network, observation and action
settings and the robot they were trained on; the output's metadata is the first input's,
but its ``training`` section keeps only the shared algorithm and preset and names the
inputs (no seed, frames or validation score: the average never trained or validated).

    python scripts/average_policies.py OUT.pt A.pt B.pt [C.pt ...]
"""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

import torch

from marl.train import load_policy, save_policy
from marl.train.checkpoint import git_commit

#: Metadata sections the averaged checkpoints must share: what fixes the network's shape
#: and what its inputs and outputs mean.
SHARED = ("kind", "network", "observation", "action")


def average(paths: list[Path]) -> tuple[torch.nn.Module, dict]:
    """The module whose every weight is the mean of the inputs' and its metadata."""
    if len(paths) < 2:
        raise SystemExit("average_policies.py: give at least two checkpoints to average")
    policies = [load_policy(path) for path in paths]
    first = policies[0]
    for path, policy in zip(paths[1:], policies[1:]):
        for key in SHARED:
            if policy.metadata[key] != first.metadata[key]:
                raise SystemExit(f"average_policies.py: {path} differs from {paths[0]} in its {key!r} settings")
        if policy.metadata["robot"]["name"] != first.metadata["robot"]["name"]:
            raise SystemExit(f"average_policies.py: {path} was trained on another robot than {paths[0]}")
    states = [policy.module.state_dict() for policy in policies]
    first.module.load_state_dict({key: torch.stack([state[key] for state in states]).mean(dim=0) for key in states[0]})
    # What the inputs share (their algorithm and preset); not one input's seed, frames or score.
    training = {key: value for key, value in first.metadata.get("training", {}).items() if key in ("algo", "preset")}
    metadata = {
        **first.metadata,
        "training": {**training, "average_of": [str(path) for path in paths]},
        "provenance": {
            **first.metadata["provenance"],
            "commit": git_commit(),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        },
    }
    return first.module, metadata


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the checkpoint to write")
    parser.add_argument("checkpoints", nargs="+", type=Path, help="the checkpoints to average")
    args = parser.parse_args()
    module, metadata = average(args.checkpoints)
    print(save_policy(args.out, module, metadata))


if __name__ == "__main__":
    main()
