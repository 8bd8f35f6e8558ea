"""Training configuration: ``marl/train/presets/{ddpg,sac,ppo}.yaml`` presets plus overrides.

Each algorithm's file has a ``common`` section and ``presets`` (``thesis``: the thesis's
hyperparameters, tables 4.2-4.4; ``fast``: tuned for a 2-core machine; ``smoke``: a few
thousand frames for tests). A run's configuration is the dataclass defaults, then
``common``, then the preset, then the caller's overrides (``--set key=value`` on the
command line, dotted keys reach into ``env_overrides``). Unknown keys are errors that name
the key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from marl import _core
from marl._util import deep_merge

__all__ = ["ALGORITHMS", "COLLECTORS", "CONFIG_DIR", "PRESETS", "TrainConfig", "load_config", "nest_overrides", "parse_overrides", "parse_pairs"]

ALGORITHMS = ("ddpg", "td3", "sac", "ppo")
PRESETS = ("thesis", "fast", "robust", "robust_narrow", "faults", "smoke")
POLICIES = ("actuator", "central")
#: How frames are collected: ``direct``, the batch stepped in the training process;
#: ``process``, ``workers`` processes each stepping its share of the envs; ``ray``, the same
#: shares in ``workers`` Ray actors, on this machine or a cluster (docs/scaling.md).
COLLECTORS = ("direct", "process", "ray")
#: Defaults of `marl transfer` (kept here: importing them must not import torch).
TRANSFER_ROBOTS = ("cdpr4", "cdpr8", "cdpr8_crossed", "cdpr12")
TRANSFER_MASSES = (0.5, 1.45, 2.0)
TRACKING_TRAJECTORIES = ("spiral", "cardioid", "insect")
#: The per-cable observation of each ``observation.layout`` (docs/model.md §5), in order:
#: thesis eq. 5.2, and eq. 5.2 followed by the previous target length (from the core,
#: which writes them; ``marl.Robot(...).observation_entries`` gives one robot's).
OBSERVATION_LAYOUTS: dict[str, tuple[str, ...]] = {
    name: tuple(entries) for name, entries in _core.observation_layouts()
}
# Inside the package, so that a non-editable install finds them too.
CONFIG_DIR = Path(__file__).resolve().parent / "presets"


@dataclass
class TrainConfig:
    """Every setting of a training run (units: frames are robot-steps, i.e. one env of
    the batch advancing one control step; each holds one sample per cable)."""

    algo: str = "ppo"
    preset: str = "fast"
    robot: str = "cdpr4"
    reward_mode: str = "collaborative"
    #: ``actuator``: the shared per-cable policy; ``central``: the conventional policy
    #: on the centralised observation of eq. 5.1 (cannot transfer to another robot).
    policy: str = "actuator"
    seed: int = 0
    # -- environment --
    num_envs: int = 64
    max_cycles: int = 1000
    #: Robot-config overrides for the training env (e.g. gentler random targets, a
    #: ``randomize`` section, a ``faults`` section of random cable failures); validation
    #: uses them without ``randomize`` and ``faults`` (the nominal, intact robot).
    env_overrides: dict[str, Any] = field(default_factory=dict)
    #: Target trajectory of the training env: ``random`` (thesis 3.3) or ``mixture``
    #: (``env_overrides.trajectories.mixture``), or any other trajectory name.
    training_trajectory: str = "random"
    # -- collection --
    frames_per_batch: int = 2048
    total_frames: int = 1_000_000
    #: :data:`COLLECTORS`; ``process`` splits the ``num_envs`` envs over ``workers``
    #: processes (torchrl's MultiSyncCollector), each a batch of ``num_envs / workers``;
    #: ``ray`` over ``workers`` Ray actors (torchrl's RayCollector), the same way.
    collector: str = "direct"
    workers: int = 1
    # -- networks --
    hidden_units: int = 128
    hidden_layers: int = 2
    activation: str = "relu"
    #: Gain of the fixed length-difference features (0: the thesis's raw observation).
    difference_gain: float = 100.0
    #: > 0: a residual policy, the proportional law a = tanh(residual_gain x the length-error
    #: feature) plus the learned correction (networks.ResidualLaw); 0: a pure policy.
    residual_gain: float = 0.0
    #: > 0: a recurrent policy (PPO, actuator policy): a GRU cell of this many units per
    #: cable between the features and the MLP, whose state is the policy's own memory of
    #: its cable (networks.RecurrentCableNet); 0: the feed-forward policy.
    recurrent_units: int = 0
    # -- optimisation --
    gamma: float = 0.99
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    max_grad_norm: float = 1.0
    # -- off-policy (ddpg, sac) --
    tau: float = 0.005
    buffer_size: int = 200_000
    batch_size: int = 256
    updates_per_batch: int = 32
    warmup_frames: int = 4096
    exploration_std: float = 0.05
    #: TD3: std and clip of the noise on the target policy's action, critic steps per actor step.
    target_noise: float = 0.05
    target_noise_clip: float = 0.1
    policy_delay: int = 2
    alpha: float = 0.01
    fixed_alpha: bool = True
    # -- on-policy (ppo) --
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    epochs: int = 4
    minibatch_size: int = 4096
    init_log_std: float = -1.3
    #: PPO: hold the policy's log std at this value (after ``init_from``'s networks are
    #: loaded) instead of learning it from ``init_log_std``: exploration noise small enough
    #: for a fine-tuning run to resolve millimetres (docs/training.md). None: learned.
    fixed_log_std: float | None = None
    entropy_coef: float = 0.0
    centralised_critic: bool = False
    # -- start --
    #: A run folder whose last ``resume/`` state gives the initial networks (actor, critics,
    #: target networks; not the optimiser, the replay buffer or the counters): fine-tuning
    #: from an earlier run, e.g. with another reward. Its algorithm, policy kind, network
    #: shape and observation layout must match. Or a policy checkpoint file (``best.pt``,
    #: a shipped policy): its actor only, the critics fresh (``critic_warmup_frames``).
    #: None: networks drawn from ``seed``.
    init_from: str | None = None
    #: Frames at the start of a run in which only the critics learn (the actor is held):
    #: for fine-tuning (``init_from``) on another robot, reward or failures, where the
    #: earlier run's critic does not value the new task yet and its first advantages would
    #: steer the actor wrong. 0: the actor learns from the first update.
    critic_warmup_frames: int = 0
    # -- hygiene --
    validation_every: int = 10
    #: The validation path, or a list of them (one validation run each, ranked by their
    #: mean: e.g. ``[spiral, noisy_fixed]`` for a policy that must also hold a jumping target).
    validation_trajectory: str | list[str] = "spiral"
    validation_j_max: int | None = None
    #: Cable-failure conditions for validation (``cable_3:break@2.0``, the syntax of
    #: ``marl evaluate --fault``, docs/faults.md), one or a list: one validation run per
    #: condition, ranked by their mean (fault-trained policies ranked on the task they
    #: learn); ``none``: the intact robot.
    validation_fault: str | list[str] = "none"
    #: Metres of mean error one ampere of mean current is worth when validation ranks
    #: policies (score = mean error + weight x mean current): picks ``best.pt`` on
    #: accuracy and current together; 0: accuracy alone.
    validation_current_weight: float = 0.0
    checkpoint_every: int = 10

    def validate(self) -> None:
        """Raise ValueError naming the first setting that cannot work."""
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo: unknown algorithm {self.algo!r}; choose one of {', '.join(ALGORITHMS)}")
        if self.policy not in POLICIES:
            raise ValueError(f"policy: choose one of {', '.join(POLICIES)}, got {self.policy!r}")
        if self.policy == "central" and self.reward_mode != "collaborative":
            raise ValueError("reward_mode: the centralised policy is trained on the collaborative reward (one reward per robot)")
        from marl.train.networks import ACTIVATIONS

        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation: choose one of {', '.join(ACTIVATIONS)}, got {self.activation!r}")
        positive_ints = ("num_envs", "max_cycles", "frames_per_batch", "total_frames", "hidden_units", "hidden_layers",
                         "buffer_size", "batch_size", "updates_per_batch", "epochs", "minibatch_size",
                         "validation_every", "checkpoint_every", "policy_delay")
        for name in positive_ints:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be a positive integer, got {value!r}")
        positive = ("actor_lr", "critic_lr", "max_grad_norm", "tau", "clip_epsilon")
        for name in positive:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
                raise ValueError(f"{name}: must be a positive number, got {value!r}")
        for name in ("gamma", "gae_lambda"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
                raise ValueError(f"{name}: must lie in [0, 1], got {value!r}")
        if isinstance(self.critic_warmup_frames, bool) or not isinstance(self.critic_warmup_frames, int) or self.critic_warmup_frames < 0:
            raise ValueError(f"critic_warmup_frames: must be an integer >= 0, got {self.critic_warmup_frames!r}")
        for name in ("exploration_std", "alpha", "entropy_coef", "difference_gain", "warmup_frames", "target_noise",
                     "target_noise_clip", "validation_current_weight"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name}: must be >= 0, got {value!r}")
        if not isinstance(self.residual_gain, (int, float)) or isinstance(self.residual_gain, bool) or not self.residual_gain >= 0:
            raise ValueError(f"residual_gain: must be >= 0, got {self.residual_gain!r}")
        if self.residual_gain and (self.difference_gain == 0 or self.policy == "central"):
            raise ValueError(
                "residual_gain: a residual policy needs the actuator policy's length-error feature "
                "(policy: actuator, difference_gain > 0)"
            )
        if isinstance(self.recurrent_units, bool) or not isinstance(self.recurrent_units, int) or self.recurrent_units < 0:
            raise ValueError(f"recurrent_units: must be an integer >= 0, got {self.recurrent_units!r}")
        if self.recurrent_units and (self.algo != "ppo" or self.policy == "central" or self.residual_gain):
            raise ValueError(
                "recurrent_units: a recurrent policy is PPO's actuator policy without a residual law "
                f"(algo {self.algo!r}, policy {self.policy!r}, residual_gain {self.residual_gain!r})"
            )
        if self.collector not in COLLECTORS:
            raise ValueError(f"collector: choose one of {', '.join(COLLECTORS)}, got {self.collector!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"workers: must be a positive integer, got {self.workers!r}")
        if self.collector == "direct" and self.workers != 1:
            raise ValueError(f"workers: the direct collector runs in this process (workers 1), got {self.workers}; use collector: process or ray")
        if self.num_envs % self.workers:
            raise ValueError(f"num_envs ({self.num_envs}) must be a multiple of workers ({self.workers}): each worker steps an equal share")
        if self.frames_per_batch % self.num_envs:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of num_envs ({self.num_envs}): "
                "each iteration advances every env by the same number of steps"
            )
        if self.fixed_log_std is not None:
            if self.algo != "ppo":
                raise ValueError(f"fixed_log_std: only PPO's policy has a log std to hold (algo is {self.algo!r})")
            if isinstance(self.fixed_log_std, bool) or not isinstance(self.fixed_log_std, (int, float)) or not math.isfinite(self.fixed_log_std):
                raise ValueError(f"fixed_log_std: must be a finite number or null, got {self.fixed_log_std!r}")
        if self.init_from is not None and not isinstance(self.init_from, str):
            raise ValueError(f"init_from: must be the path of a run folder or a policy checkpoint, got {self.init_from!r}")
        if not isinstance(self.env_overrides, dict):
            raise ValueError(f"env_overrides: must be a mapping of robot-config keys, got {self.env_overrides!r}")
        from marl.eval.faults import parse_fault

        conditions = _one_or_list(self.validation_fault)
        if not conditions or not all(isinstance(c, str) for c in conditions):
            raise ValueError(f"validation_fault: one condition or a non-empty list of them, got {self.validation_fault!r}")
        for condition in conditions:
            try:
                parse_fault(condition)
            except ValueError as error:
                raise ValueError(f"validation_fault: {error}") from None
        known = _core.trajectory_names()
        paths = _one_or_list(self.validation_trajectory)
        if not paths:
            raise ValueError(f"validation_trajectory: one trajectory or a non-empty list of them, got {self.validation_trajectory!r}")
        for name, value in [("training_trajectory", self.training_trajectory), *(("validation_trajectory", p) for p in paths)]:
            if value not in known:
                raise ValueError(f"{name}: unknown trajectory {value!r}; choose one of {', '.join(known)}")

    @property
    def observation_layout(self) -> str:
        """The per-cable observation layout the run trains on (its env overrides; the
        thesis's by default)."""
        return (self.env_overrides.get("observation") or {}).get("layout", "thesis")

    @property
    def trains_with_faults(self) -> bool:
        """Whether the training env can lose cables (``env_overrides.faults`` schedules or
        draws failures): the losses then leave out the transitions of broken cables."""
        faults = self.env_overrides.get("faults") or {}
        return bool(faults.get("scheduled") or faults.get("random"))

    def validation_overrides(self) -> dict[str, Any]:
        """The training env's robot overrides for validation: the nominal, intact robot (no
        ``randomize``, no ``faults``), so that runs are ranked on one fixed robot."""
        return {key: value for key, value in self.env_overrides.items() if key not in ("randomize", "faults")}

    def validation_trajectories(self) -> list[str]:
        """``validation_trajectory`` as a list (one validation run each)."""
        return _one_or_list(self.validation_trajectory) or []

    def validation_faults(self) -> list[str]:
        """``validation_fault`` as a list of conditions (one validation run each)."""
        return _one_or_list(self.validation_fault) or []

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _one_or_list(value: Any) -> list | None:
    """A setting that takes one name or a list of them, as a list; None for anything else."""
    if isinstance(value, str):
        return [value]
    return list(value) if isinstance(value, (list, tuple)) else None


def _number_or_yaml(raw: str) -> Any:
    # PyYAML follows YAML 1.1, where "3e-4" (no dot) is a string; users mean a number.
    try:
        return int(raw)
    except ValueError:
        pass
    try:
        return float(raw)
    except ValueError:
        return yaml.safe_load(raw)


def parse_overrides(pairs: list[str]) -> dict[str, Any]:
    """``["actor_lr=1e-4", "env_overrides.reward.alpha=[1, 0, 0, 0]"]`` -> a nested dict;
    values are read as YAML (numbers, lists, booleans, null)."""
    return nest_overrides(parse_pairs(pairs))


def parse_pairs(pairs: list[str]) -> list[tuple[str, Any]]:
    """``["env_overrides.reward.alpha=[1, 0, 0, 0]"]`` -> ``[("env_overrides.reward.alpha", [1, 0, 0, 0])]``."""
    values: list[tuple[str, Any]] = []
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"override {pair!r} must look like key=value")
        try:
            values.append((key, _number_or_yaml(raw)))
        except yaml.YAMLError as error:
            raise ValueError(f"override {pair!r}: cannot read the value: {error}") from error
    return values


def nest_overrides(values: list[tuple[str, Any]]) -> dict[str, Any]:
    """``[("env_overrides.reward.alpha", [1, 0, 0, 0])]`` -> a nested dict: dotted keys
    reach into mappings, as with ``--set`` (``marl sweep`` files name their keys so)."""
    overrides: dict[str, Any] = {}
    for key, value in values:
        if not isinstance(key, str) or not key or "" in key.split("."):
            raise ValueError(f"override key {key!r} must be a setting name, dotted to reach into a mapping")
        target = overrides
        *parents, leaf = key.split(".")
        for part in parents:
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise ValueError(f"override {key}={value!r}: {part} is already set to a value")
        target[leaf] = value
    return overrides


def load_config(algo: str, preset: str = "fast", overrides: dict[str, Any] | None = None, config_dir: Path | None = None) -> TrainConfig:
    """The configuration of ``algo`` with ``preset`` and ``overrides`` applied and validated."""
    if algo not in ALGORITHMS:
        raise ValueError(f"algo: unknown algorithm {algo!r}; choose one of {', '.join(ALGORITHMS)}")
    path = (config_dir or CONFIG_DIR) / f"{algo}.yaml"
    document = yaml.safe_load(path.read_text())
    presets = document.get("presets", {})
    if preset not in presets:
        raise ValueError(f"preset: {path.name} has no preset {preset!r}; choose one of {', '.join(presets)}")
    values = deep_merge(deep_merge(document.get("common", {}), presets[preset] or {}), overrides or {})
    values.update(algo=algo, preset=preset)
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown training settings {unknown}; valid ones are: {', '.join(sorted(known))}")
    config = TrainConfig(**values)
    config.validate()
    return config
