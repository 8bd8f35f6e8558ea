"""Policy checkpoints: weights plus everything needed to run them correctly.

A checkpoint is a plain dict of tensors and JSON-like values written with ``torch.save``
and read with ``torch.load(weights_only=True)`` (no code is unpickled). Besides the
weights it records the observation layout and normalisation the policy was trained with
(model.md §5: these belong to the *policy*), the action scaling, the network shape, the
robot and configuration trained on, the seed, and the code version. :func:`load_policy`
refuses a file of another format, and :func:`check_compatible` refuses a robot whose
observations would mean something else to the policy, naming the setting that differs.
"""

from __future__ import annotations

import datetime
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from marl._util import fsync_tree
from marl.robot import Robot
from marl.train.config import OBSERVATION_LAYOUTS
from marl.train.networks import ActuatorPolicyNet, CentralPolicyNet, RecurrentActuatorPolicyNet, layout_name

__all__ = [
    "FORMAT", "LoadedPolicy", "PolicyMismatchError", "check_compatible", "compatibility_problems", "env_overrides", "load_policy",
    "save_policy",
]

FORMAT = "marl-policy-v1"


class PolicyMismatchError(ValueError):
    """A policy asked to run on a robot or file it does not fit."""


@dataclass
class LoadedPolicy:
    """A policy read from a checkpoint: the module (in eval mode) and its metadata."""

    module: torch.nn.Module
    metadata: dict[str, Any]
    #: The file it was read from (None for a policy built in memory).
    path: Path | None = None

    @property
    def kind(self) -> str:
        return self.metadata["kind"]

    @property
    def default_name(self) -> str:
        """The name reports give it: the file name, but for the trainer's
        ``best.pt``/``final.pt`` (whose folder is often a generic ``runs/main``) the
        algorithm and preset it was trained with, its kind and observation layout where not
        the defaults, and ``final``: ``runs/main/best.pt`` -> ``ppo_fast``,
        ``policies/cdpr4_actuator.pt`` -> ``cdpr4_actuator``."""
        training = self.metadata.get("training", {})
        if self.path is None:
            return self.metadata.get("name", self.kind)
        if self.path.stem not in ("best", "final") or "algo" not in training:
            return self.path.stem
        parts = [training["algo"], training.get("preset", "")]
        if self.kind != "actuator":
            parts.append(self.kind)
        elif (layout := layout_name(self.metadata["observation"]["layout"])) != "thesis":
            parts.append(layout)
        if self.path.stem == "final":
            parts.append("final")
        return "_".join(p for p in parts if p)

    def controller(self, name: str | None = None):
        """This policy as a :class:`marl.eval.Controller` for the evaluation harness
        (named ``name``, else :attr:`default_name`)."""
        from marl.eval import ActuatorPolicy, CentralPolicy

        label = name or self.default_name
        if self.kind == "actuator":
            return ActuatorPolicy(self.module, name=label, observation_layout=layout_name(self.metadata["observation"]["layout"]))
        central = self.metadata["central"]
        return CentralPolicy(self.module, n_cables=central["n_cables"], dof=central["dof"], name=label)


def git_commit() -> str | None:
    """The commit of the checkout the code runs from, with ``+dirty`` when the working
    tree has uncommitted changes to tracked files; None outside a git checkout."""
    here = Path(__file__).parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5, check=True)
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=here, capture_output=True, text=True, timeout=5, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    commit = head.stdout.strip()
    return (commit + "+dirty" if status.stdout.strip() else commit) or None


def policy_metadata(
    kind: str, robot: Robot, network: dict[str, Any], training: dict[str, Any], commit: str | None = None
) -> dict[str, Any]:
    """Metadata of a policy of ``kind`` trained on ``robot`` by the code at ``commit``
    (default: the checkout's commit now)."""
    import marl

    observation = robot.config["observation"]
    metadata: dict[str, Any] = {
        "format": FORMAT,
        "kind": kind,
        "observation": {
            "layout": list(robot.observation_entries) if kind == "actuator" else "central eq. 5.1 (X_t, X_t-1, e_t, e_t-1, I_t)",
            "dim": len(robot.observation_entries) if kind == "actuator" else 4 * robot.dof + robot.n_cables,
            "length_scale": float(observation["length_scale"]),
            "current_range": [float(x) for x in observation["current_range"]],
            "noise_std": float(observation["noise_std"]),
            "noise_truncation": float(observation["noise_truncation"]),
            "integral_scale": float(observation["integral_scale"]),
        },
        "action": {"meaning": "set speed / speed_limit, in [-1, 1]", "speed_limit": robot.speed_limit},
        "network": network,
        "robot": {"name": robot.name, "config_yaml": robot.to_yaml()},
        "training": training,
        "provenance": {
            "commit": commit if commit is not None else git_commit(),
            "marl_version": marl.__version__,
            "torch_version": str(torch.__version__),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        },
    }
    if kind == "central":
        metadata["central"] = {
            "n_cables": robot.n_cables, "dof": robot.dof, "in_features": 4 * robot.dof + robot.n_cables,
            # The fixed CentralFeatures map with the network's difference_gain (absent: none).
            "features": True,
        }
    return metadata


def save_policy(path: str | os.PathLike[str], module: torch.nn.Module, metadata: dict[str, Any]) -> Path:
    """Write a policy checkpoint (atomically: a crash never leaves half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({"format": FORMAT, "metadata": metadata, "state_dict": state}, tmp)
    fsync_tree(tmp)
    os.replace(tmp, path)
    return path


def build_module(metadata: dict[str, Any]) -> torch.nn.Module:
    """An untrained module of the shape a checkpoint describes."""
    net = metadata["network"]
    shape = dict(hidden_units=net["hidden_units"], hidden_layers=net["hidden_layers"], activation=net["activation"])
    if metadata["kind"] == "actuator":
        layout = layout_name(metadata["observation"]["layout"])
        if net.get("recurrent_units", 0):
            return RecurrentActuatorPolicyNet(
                difference_gain=net["difference_gain"], outputs=net["outputs"], layout=layout,
                recurrent_units=net["recurrent_units"], **shape,
            )
        return ActuatorPolicyNet(
            difference_gain=net["difference_gain"], outputs=net["outputs"], layout=layout,
            residual_gain=net.get("residual_gain", 0.0), **shape,
        )
    central = metadata["central"]
    gain = net["difference_gain"] if central.get("features", False) else 0.0
    return CentralPolicyNet(central["in_features"], central["n_cables"], outputs_per_cable=net["outputs"], feature_gain=gain, **shape)


def load_policy(path: str | os.PathLike[str]) -> LoadedPolicy:
    """Read a checkpoint written by :func:`save_policy` (``weights_only``: no code runs)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no policy checkpoint at {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001 - any unreadable file gets the same clear message
        # torch's own message may suggest weights_only=False, which would run the file's code.
        raise PolicyMismatchError(
            f"{path} is not a marl policy checkpoint (torch cannot read it as one: {error.__class__.__name__})"
        ) from error
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        found = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise PolicyMismatchError(f"{path} is not a {FORMAT} checkpoint (found format {found!r})")
    metadata = blob["metadata"]
    layout = metadata["observation"]["layout"]
    if metadata["kind"] == "actuator" and tuple(layout) not in OBSERVATION_LAYOUTS.values():
        raise PolicyMismatchError(
            f"{path}: the policy expects observations {layout}, which is none of this version's layouts "
            f"({', '.join(f'{name}: {list(entries)}' for name, entries in OBSERVATION_LAYOUTS.items())})"
        )
    module = build_module(metadata)
    try:
        module.load_state_dict(blob["state_dict"])
    except RuntimeError as error:
        raise PolicyMismatchError(f"{path}: the weights do not fit the network the metadata describes: {error}") from error
    module.eval()
    return LoadedPolicy(module=module, metadata=metadata, path=path)


def env_overrides(policy: LoadedPolicy | dict[str, Any]) -> dict[str, Any]:
    """Robot-config overrides that make an env observe and act as the policy was trained:
    ``marl.parallel_env(robot="cdpr12", **env_overrides(policy))``."""
    metadata = policy.metadata if isinstance(policy, LoadedPolicy) else policy
    obs = metadata["observation"]
    observation = {"layout": layout_name(obs["layout"])} if metadata["kind"] == "actuator" else {}
    return {
        "observation": {
            **observation,
            "length_scale": obs["length_scale"],
            "current_range": obs["current_range"],
            "noise_std": obs["noise_std"],
            "noise_truncation": obs["noise_truncation"],
            # Recorded since the integral layout (whose E_t it normalises); older files lack it.
            **({"integral_scale": obs["integral_scale"]} if "integral_scale" in obs else {}),
        },
        "speed_limit": metadata["action"]["speed_limit"],
    }


def compatibility_problems(policy: LoadedPolicy | dict[str, Any], robot: Robot) -> list[str]:
    """What about ``robot``'s observations or actions would mean something else to the
    policy than it did in training (normalisation, action scale, and for a centralised
    policy the number of cables and DOF), one entry per setting naming both values; empty
    when the policy fits."""
    metadata = policy.metadata if isinstance(policy, LoadedPolicy) else policy
    trained = metadata["observation"]
    here = robot.config["observation"]
    problems = []
    if metadata["kind"] == "actuator" and tuple(robot.observation_entries) != tuple(trained["layout"]):
        problems.append(
            f"observation layout {robot.observation_layout!r} {list(robot.observation_entries)} "
            f"(the policy reads {layout_name(trained['layout'])!r} {list(trained['layout'])})"
        )
    if float(here["length_scale"]) != trained["length_scale"]:
        problems.append(f"length_scale {here['length_scale']} m (trained with {trained['length_scale']} m)")
    if [float(x) for x in here["current_range"]] != trained["current_range"]:
        problems.append(f"current_range {here['current_range']} A (trained with {trained['current_range']} A)")
    if "E_t" in trained["layout"] and float(here["integral_scale"]) != trained["integral_scale"]:
        problems.append(f"integral_scale {here['integral_scale']} m s (trained with {trained['integral_scale']} m s)")
    if robot.speed_limit != metadata["action"]["speed_limit"]:
        problems.append(f"speed_limit {robot.speed_limit} rps (trained with {metadata['action']['speed_limit']} rps)")
    if metadata["kind"] == "central":
        central = metadata["central"]
        if (robot.n_cables, robot.dof) != (central["n_cables"], central["dof"]):
            problems.append(
                f"{robot.n_cables} cables and {robot.dof} DOF (the centralised policy was built for "
                f"{central['n_cables']} cables and {central['dof']} DOF and cannot run on another robot)"
            )
    return problems


def check_compatible(policy: LoadedPolicy | dict[str, Any], robot: Robot) -> None:
    """Raise :class:`PolicyMismatchError` naming every :func:`compatibility_problems`
    entry if the policy does not fit ``robot``."""
    metadata = policy.metadata if isinstance(policy, LoadedPolicy) else policy
    problems = compatibility_problems(metadata, robot)
    if problems:
        raise PolicyMismatchError(
            f"the policy trained on {metadata['robot']['name']!r} does not fit robot {robot.name!r}: "
            + "; ".join(problems)
            + ". Build the robot with marl.train.env_overrides(policy) to use the policy's normalisation."
        )
