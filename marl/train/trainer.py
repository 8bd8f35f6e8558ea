"""The training loop: collect with torchrl's ``Collector``, learn, validate, checkpoint.

A run lives in one folder (``runs/NAME``):

- ``config.yaml``: the resolved :class:`~marl.train.config.TrainConfig`;
- ``metrics.csv`` and ``tb/`` (TensorBoard): per iteration, frames, wall time, mean
  episode return of the episodes that ended, losses, and the validation error when run
  (every ``validation_every`` iterations and at the last one: the final policy's);
- ``best.pt``: the policy with the lowest validation error so far (mean tracking error
  on the validation trajectory; a policy that terminated early ranks behind every one
  that finished it; thesis 3.7.1 keeps the best network on the validation trajectory the
  same way);
- ``final.pt``: the policy at the end of training;
- ``resume/``: everything needed to continue after an interruption (networks, optimiser,
  target networks, replay buffer, counters and RNG states), saved every
  ``checkpoint_every`` iterations and when the run stops (Ctrl-C included).

Runs are repeatable: the same configuration and seed give the same metrics. A resumed
run continues from its last ``resume/`` state; it is not bit-identical to an
uninterrupted run (the environments restart their episodes).

Crash consistency: a save writes ``resume/iteration_N/`` in full (flushed to the disk,
after the metrics rows up to N), then replaces the one-line ``resume/latest`` that names
it, atomically; checkpoints are written the same way. A kill at any moment therefore
leaves the last complete save, and a resumed run drops the metrics rows (and TensorBoard
events) after it: it loses at most the iterations since that save, never repeats a row.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import math
import os
import random
import shutil
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import Composite, Unbounded
from torchrl.envs import InitTracker, RewardSum, TensorDictPrimer, TransformedEnv
from tqdm import tqdm

from marl._util import atomic_write_text, fsync_tree
from marl.robot import Robot
from marl.torchrl.env import GROUP, CDPREnv
from marl.train.algorithms import Algorithm, make_algorithm
from marl.train.checkpoint import compatibility_problems, git_commit, load_policy, policy_metadata, save_policy
from marl.train.config import TrainConfig

__all__ = ["TrainResult", "make_training_env", "train", "validate_controller", "validate_policy"]

_EPISODE_RETURN = (GROUP, "episode_reward")
#: Added to the validation score of a run that terminated early (errors are < 10 m).
_TERMINATION_RANK = 1000.0
_METRIC_FIELDS = (
    "iteration", "frames", "wall_s", "episodes", "episode_return", "loss_actor", "loss_critic",
    "val_error_mean_m", "val_error_median_m", "val_terminated", "val_current_mean_a",
)


@dataclass
class TrainResult:
    """What a finished run produced."""

    out: Path
    frames: int
    iterations: int
    wall_s: float
    best_validation_error_m: float
    #: Whether the best policy still ended its validation path early (then none finished it).
    best_validation_terminated: bool
    best_checkpoint: Path | None
    final_checkpoint: Path
    #: The final policy's validation (mean error, and whether it ended the path early).
    final_validation_error_m: float
    final_validation_terminated: bool


def make_training_env(config: TrainConfig, worker: bool = False) -> TransformedEnv:
    """The batched env of a run, summing each cable's episode return for the logs; with
    ``worker``, one process worker's share of it, stepped in that worker's thread (the
    processes are the parallelism; the collector seeds it)."""
    env = CDPREnv(
        config.robot,
        num_envs=config.num_envs // config.workers if worker else config.num_envs,
        reward_mode=config.reward_mode,
        trajectory=config.training_trajectory,
        max_cycles=config.max_cycles,
        seed=config.seed,
        num_threads=1 if worker else None,
        return_central_observation=config.policy == "central",
        **config.env_overrides,
    )
    transformed = TransformedEnv(env, RewardSum(in_keys=[(GROUP, "reward")], out_keys=[_EPISODE_RETURN]))
    if config.recurrent_units:
        # A recurrent policy's memory rides in the tensordict: zeros at every reset (the
        # primer), and the flag of each episode's first step (InitTracker) by which the
        # losses restart it inside a collected segment.
        n = env.n_cables
        state = Composite({GROUP: Composite({"recurrent_state": Unbounded((env.num_envs, n, config.recurrent_units))},
                                            shape=(env.num_envs, n))}, shape=(env.num_envs,))
        transformed.append_transform(InitTracker())
        transformed.append_transform(TensorDictPrimer(state, reset_key="_reset"))
    return transformed


def make_collector(
    config: TrainConfig, env: TransformedEnv, policy: Any, total_frames: int, init_random_frames: int | None,
    ray_address: str | None = None,
):
    """torchrl's collector for ``config.collector``: ``direct`` steps ``env``; ``process``
    starts ``config.workers`` processes and ``ray`` as many Ray actors (joining the cluster
    at ``ray_address``, else a local instance), each with its share of the envs, seeded
    from ``config.seed`` in worker order (a run is reproducible for a seed and worker
    count); both return their frames concatenated along the env dimension, in worker
    order."""
    common = dict(frames_per_batch=config.frames_per_batch, total_frames=total_frames)
    if config.collector == "direct":
        return Collector(env, policy, init_random_frames=init_random_frames, auto_register_policy_transforms=False, **common)
    worker_env = functools.partial(make_training_env, config, True)
    if config.collector == "process":
        collector = MultiSyncCollector(
            [worker_env] * config.workers, policy, cat_results=0, use_buffers=True, init_random_frames=init_random_frames,
            auto_register_policy_transforms=False,
            # torchrl leaves the learner (cores - workers) threads, one on 2 cores; but
            # the workers of a sync collector wait while it learns: it keeps its threads.
            num_threads=torch.get_num_threads(),
            **common,
        )
    else:
        from marl.train.ray_backend import init_options, worker_options
        from torchrl.collectors.distributed import RayCollector

        # The actors' batches arrive as read-only zero-copy tensors (ray_backend.
        # ZERO_COPY_TENSORS), about which torch warns once; nothing writes them.
        warnings.filterwarnings("ignore", message="The given NumPy array is not writable",
                                module="ray._private.tensor_serialization_utils")

        collector = RayCollector(
            [worker_env] * config.workers,
            policy,
            collector_class=_SeededCollector,
            collector_kwargs={"auto_register_policy_transforms": False},
            sync=True,  # one batch from every worker per iteration, in worker order
            ray_init_config=init_options(ray_address),
            remote_configs=worker_options(),
            init_random_frames=init_random_frames or 0,  # split over the workers by RayCollector
            postproc=_workers_to_envs,
            **common,
        )
        collector.update_policy_weights_()  # connects the weight sync: the actors start from these weights
    collector.set_seed(config.seed)
    return collector


class _SeededCollector(Collector):
    """torchrl's single-process collector, whose ``set_seed`` does what a worker process of
    ``MultiSyncCollector`` does when seeded: it also seeds torch and numpy (a Ray actor's
    exploration noise then depends on the run's seed only, not on what its process ran
    before) and resets its envs, so that they start from this seed (RayCollector does not
    reset them; each worker's envs would otherwise start from the run's seed, all alike)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        # In an actor, Ray's zero-copy tensors (ray_backend.ZERO_COPY_TENSORS) warn once that
        # the receiver must not write them: the learner does not (see there).
        warnings.filterwarnings("ignore", message="Zero-copy tensor serialization is enabled")
        super().__init__(*args, **kwargs)

    def set_seed(self, seed: int, static_seed: bool = False) -> int:
        out = super().set_seed(seed, static_seed=static_seed)
        torch.manual_seed(seed)
        np.random.seed(seed % 2**32)
        self.reset()
        return out

    def __repr__(self) -> str:
        # Ray prefixes an actor's log lines with its repr: torchrl's spans dozens of lines.
        return f"collection worker {self.worker_idx}"


def _workers_to_envs(batch: Any) -> Any:
    """RayCollector stacks its workers' [envs, time] batches; the learner takes [envs, time]."""
    return batch.flatten(0, 1)


def validate_policy(module: torch.nn.Module, config: TrainConfig) -> dict[str, Any]:
    """Run ``module`` on the validation trajectory of the training robot (the evaluation
    harness, seed 0) and return its error statistics."""
    from marl.eval import ActuatorPolicy, CentralPolicy

    if config.policy == "central":
        robot = Robot(config.robot, **config.validation_overrides())
        controller = CentralPolicy(module, n_cables=robot.n_cables, dof=robot.dof, name="validation")
    else:
        controller = ActuatorPolicy(module, name="validation")
    return validate_controller(controller, config)


def validate_controller(controller: Any, config: TrainConfig) -> dict[str, Any]:
    """Any :class:`marl.eval.Controller` (the PID too) on a run's validation paths, one run
    per ``validation_trajectory`` and ``validation_fault`` condition: the mean over those
    runs of their mean and median errors and mean current, whether any ended early, and the
    score that ranks policies."""
    from marl.eval import run_evaluation

    evaluation = run_evaluation(
        controller,
        robots=config.robot,
        trajectories=config.validation_trajectories(),
        j_max=config.validation_j_max,
        robot_overrides=config.validation_overrides(),
        faults=config.validation_faults(),
        progress=False,
    )
    rows = evaluation.summary
    terminated = bool(rows["terminated"].any())
    mean = float(rows["error_mean_m"].mean())
    current = float(rows["current_mean_a"].mean())
    return {
        "error_mean_m": mean,
        "error_median_m": float(rows["error_median_m"].mean()),
        "current_mean_a": current,
        "terminated": terminated,
        # An early termination ranks behind every policy that finished the path.
        "score": mean + config.validation_current_weight * current + (_TERMINATION_RANK if terminated else 0.0),
    }


class _Logs:
    """metrics.csv plus TensorBoard, appended to (so a resumed run keeps its history).
    ``resumed_at``: the iteration and frame count of the state a run resumes from; the
    rows and events after it (written after that save, before a crash) are dropped."""

    def __init__(self, out: Path, resumed_at: tuple[int, int] | None = None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        path = out / "metrics.csv"
        if resumed_at is not None and path.exists():
            _truncate_metrics(path, resumed_at[0])
        new = not path.exists()
        self._file = open(path, "a", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=_METRIC_FIELDS)
        if new:
            self._csv.writeheader()
        purge = None if resumed_at is None else resumed_at[1] + 1
        self._tb = SummaryWriter(log_dir=str(out / "tb"), purge_step=purge)

    def write(self, row: dict[str, Any]) -> None:
        self._csv.writerow({k: row.get(k, "") for k in _METRIC_FIELDS})
        self._file.flush()
        for key, value in row.items():
            if key not in ("iteration", "frames") and isinstance(value, (int, float)) and math.isfinite(value):
                self._tb.add_scalar(key, value, row["frames"])

    def sync(self) -> None:
        """Flush the rows written so far to the disk (before a resume state that counts them)."""
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()
        self._tb.close()


def _truncate_metrics(path: Path, iteration: int) -> None:
    """Keep the rows of ``metrics.csv`` up to ``iteration`` (atomically)."""
    with open(path, newline="") as f:
        rows = [row for row in csv.DictReader(f) if row["iteration"] and int(row["iteration"]) <= iteration]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=_METRIC_FIELDS, lineterminator="\r\n")
    writer.writeheader()
    writer.writerows({k: row.get(k, "") for k in _METRIC_FIELDS} for row in rows)
    atomic_write_text(path, text.getvalue())


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def _rng_state() -> dict[str, Any]:
    # Tensors, numbers and tuples only, so that the state loads with weights_only=True.
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    numpy_state = {"kind": kind, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                   "has_gauss": int(has_gauss), "gauss": float(gauss)}
    return {"torch": torch.get_rng_state(), "numpy": numpy_state, "python": random.getstate()}


def _set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state((n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
    random.setstate(state["python"])


def _episode_return(batch: Any) -> tuple[int, float]:
    """(number of episodes that ended in the batch, their mean per-cable return)."""
    done = batch.get(("next", "done")).squeeze(-1)
    if not bool(done.any()):
        return 0, float("nan")
    returns = batch.get(("next", *_EPISODE_RETURN))[done]
    return int(done.sum()), float(returns.mean())


def _losses_for_log(losses: dict[str, float]) -> dict[str, float]:
    actor = losses.get("loss_actor", losses.get("loss_objective"))
    critic = losses.get("loss_value", losses.get("loss_qvalue", losses.get("loss_critic")))
    return {"loss_actor": actor, "loss_critic": critic}


def _save_resume(out: Path, algorithm: Algorithm, counters: dict[str, Any]) -> None:
    """Save ``resume/iteration_N`` in full, then point ``resume/latest`` at it (see the
    module docs); earlier saves are removed after."""
    folder = out / "resume"
    folder.mkdir(parents=True, exist_ok=True)
    name = f"iteration_{counters['iteration']}"
    staging = folder / f"{name}.partial"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    state = {"algorithm": algorithm.state_dict(), "counters": dict(counters), "rng": _rng_state()}
    torch.save(state, staging / "state.pt")
    if algorithm.buffer is not None and len(algorithm.buffer):
        algorithm.buffer.dumps(staging / "buffer")
    fsync_tree(staging)
    target = folder / name
    shutil.rmtree(target, ignore_errors=True)
    os.replace(staging, target)
    fsync_tree(folder)
    atomic_write_text(folder / "latest", name + "\n")
    for old in folder.iterdir():
        if old.name not in (name, "latest"):
            shutil.rmtree(old) if old.is_dir() else old.unlink()


def _resume_state(out: Path) -> Path | None:
    """The folder of the last complete save of the run in ``out``, if any."""
    latest = out / "resume" / "latest"
    if not latest.is_file():
        return None
    folder = out / "resume" / latest.read_text().strip()
    return folder if (folder / "state.pt").is_file() else None


def _load_resume(folder: Path, algorithm: Algorithm) -> dict[str, Any]:
    state = _read_state(folder, algorithm)
    algorithm.load_state_dict(state["algorithm"])
    if algorithm.buffer is not None and (folder / "buffer").exists():
        algorithm.buffer.loads(folder / "buffer")
    _set_rng_state(state["rng"])
    return state["counters"]


#: The settings a run given as ``init_from`` must share with the new one: those that fix
#: the networks' shapes and what their inputs mean. The robot too where a network sees
#: every cable (the centralised policy or critic); the shared per-cable networks fit any
#: robot, so a policy trained on cdpr4 can be fine-tuned on cdpr8.
INIT_MATCH = ("algo", "policy", "hidden_units", "hidden_layers", "activation", "difference_gain", "residual_gain",
              "recurrent_units", "centralised_critic")


def _saved_config(run: Path) -> TrainConfig:
    """The resolved configuration a run folder was trained with (its config.yaml)."""
    return TrainConfig(**yaml.safe_load((run / "config.yaml").read_text()))


def _init_networks(config: TrainConfig, algorithm: Algorithm, robot: Robot) -> None:
    """Load the networks of ``config.init_from`` into ``algorithm``, which trains on
    ``robot``, after checking that they are interchangeable: all of them from a run folder
    (its last resume state), the actor alone from a policy checkpoint file. Either way the
    networks must read ``robot``'s observations and scale its actions as they were trained
    to (:func:`~marl.train.checkpoint.compatibility_problems`: the rule a policy is run
    under), so that a fine-tune never starts from features that mean something else."""
    source = Path(config.init_from)
    if source.is_file():
        _init_actor(source, algorithm, robot)
        return
    state_folder = _resume_state(source)
    if state_folder is None or not (source / "config.yaml").is_file():
        raise FileNotFoundError(f"init_from: {source} holds no run with a complete resume/ state (a `marl train --out` folder) and is no policy checkpoint")
    earlier = _saved_config(source)
    differ = [f"{name} ({getattr(earlier, name)!r} there, {getattr(config, name)!r} here)"
              for name in INIT_MATCH if getattr(earlier, name) != getattr(config, name)]
    if earlier.robot != config.robot and (config.policy == "central" or config.centralised_critic):
        differ.append(f"robot ({earlier.robot!r} there, {config.robot!r} here; its networks see every cable)")
    else:  # (a network that sees every cable, on another robot: the line above says why)
        trained_on = Robot(earlier.robot, **earlier.env_overrides)
        differ += compatibility_problems(policy_metadata(algorithm.policy_kind, trained_on, {}, {}, commit=""), robot)
    if differ:
        raise ValueError(f"init_from: the networks of {source} do not fit this run: {'; '.join(differ)}")
    algorithm.loss.load_state_dict(_read_state(state_folder, algorithm)["algorithm"]["loss"])


#: The network settings a policy checkpoint records that a run it starts must share.
ACTOR_MATCH = ("hidden_units", "hidden_layers", "activation", "difference_gain", "residual_gain", "recurrent_units", "outputs")


def _init_actor(path: Path, algorithm: Algorithm, robot: Robot) -> None:
    """Load the actor of the policy checkpoint ``path`` (``best.pt``, a shipped policy)
    into ``algorithm`` and its target actor; the critics stay fresh (a checkpoint holds no
    critic: ``critic_warmup_frames`` lets them learn before the actor moves), and PPO's
    log std is ``init_log_std`` or ``fixed_log_std``."""
    policy = load_policy(path)
    ours, theirs = algorithm.network_metadata(), policy.metadata["network"]
    differ = [f"{name} ({theirs.get(name, 0)!r} there, {ours[name]!r} here)" for name in ACTOR_MATCH
              if theirs.get(name, 0) != ours[name]]
    if policy.kind != algorithm.policy_kind:
        differ.append(f"policy ({policy.kind!r} there, {algorithm.policy_kind!r} here)")
    else:
        differ += compatibility_problems(policy, robot)
    if differ:
        raise ValueError(f"init_from: the policy {path} does not fit this run: {'; '.join(differ)}")
    algorithm.load_actor(policy.module)


def _read_state(folder: Path, algorithm: Algorithm) -> dict[str, Any]:
    """The resume state saved in ``folder``, refused if its loss entries are not those of
    ``algorithm``: torchrl's losses load a state with other parameter names without a word,
    keeping their own weights (a state written by another version of marl, e.g. before the
    shared network stopped being a ``MultiAgentMLP``, would otherwise resume or fine-tune
    from fresh networks)."""
    state = torch.load(folder / "state.pt", map_location="cpu", weights_only=True)
    saved, expected = set(state["algorithm"]["loss"]), set(algorithm.loss.state_dict())
    missing, unexpected = sorted(expected - saved), sorted(saved - expected)
    if missing or unexpected:
        raise ValueError(
            f"{folder}: the saved networks do not fit this version's (missing {missing[:2]}, unexpected "
            f"{unexpected[:2]}, {len(missing)} and {len(unexpected)} in all); it was written by another version of "
            "marl: start a new run, or continue it with the version that wrote it"
        )
    return state


def _best_score(path: Path) -> float:
    """The validation score recorded in a checkpoint (inf when it has none)."""
    validation = load_policy(path).metadata.get("training", {}).get("validation") or {}
    return float(validation.get("score", math.inf))


def train(
    config: TrainConfig, out: str | os.PathLike[str], *, resume: bool = False, progress: bool = True,
    ray_address: str | None = None,
) -> TrainResult:
    """Train ``config`` into the folder ``out`` (see the module docs for its contents);
    ``ray_address``: the Ray cluster of ``collector: ray`` (default: a local instance).

    Raises:
        FileExistsError: ``out`` already holds a run and ``resume`` is False.
        FileNotFoundError: ``resume`` is True but ``out`` has no resumable state.
    """
    config.validate()
    if ray_address is not None and config.collector != "ray":
        raise ValueError(f"ray_address: only collector: ray runs on a Ray cluster (collector is {config.collector!r})")
    if config.collector == "ray":
        from marl.train.ray_backend import require_ray

        require_ray("--collector ray")  # before anything is written
    out = Path(out)
    saved_state = _resume_state(out)
    if resume and saved_state is None:
        raise FileNotFoundError(f"{out} has no complete resume/ state to continue from; start the run without --resume")
    if not resume and (saved_state is not None or (out / "metrics.csv").exists()):
        raise FileExistsError(f"{out} already holds a run; pass resume=True (--resume) to continue it, or choose another folder")
    if resume:
        saved = _saved_config(out)
        changed = [
            f.name for f in dataclasses.fields(TrainConfig)
            if f.name != "total_frames" and getattr(saved, f.name) != getattr(config, f.name)
        ]
        if changed:
            raise ValueError(f"cannot resume {out} with a different configuration (changed: {changed}); only total_frames may grow")

    _seed_everything(config.seed)
    env = make_training_env(config)  # validates the robot and its overrides: nothing is written before
    algorithm = make_algorithm(config, env.base_env)
    if config.init_from is not None and not resume:
        _init_networks(config, algorithm, env.base_env.robot)
    if config.fixed_log_std is not None:
        algorithm.hold_log_std(config.fixed_log_std)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
    counters = {"iteration": 0, "frames": 0, "wall_s": 0.0, "best_score": math.inf, "best_error_m": math.inf}
    if resume:
        counters = _load_resume(saved_state, algorithm)

        if (out / "best.pt").exists():
            # best.pt may have been written after the save: never replace it by a worse one.
            counters["best_score"] = min(counters["best_score"], _best_score(out / "best.pt"))
    robot = Robot(config.robot, **config.env_overrides)
    training_meta = {"algo": config.algo, "preset": config.preset, "seed": config.seed, "config": config.to_dict()}
    commit = git_commit()  # the code that runs is the code at the start (a later commit is not)

    def checkpoint(path: Path, validation: dict[str, Any] | None) -> Path:
        meta = policy_metadata(
            algorithm.policy_kind, robot, algorithm.network_metadata(),
            {**training_meta, "frames": counters["frames"], "iteration": counters["iteration"], "validation": validation},
            commit=commit,
        )
        return save_policy(path, algorithm.deploy_module(), meta)

    remaining = config.total_frames - counters["frames"]
    logs = _Logs(out, resumed_at=(counters["iteration"], counters["frames"]) if resume else None)
    best_path = out / "best.pt" if (out / "best.pt").exists() else None
    collector = None
    final_validation: dict[str, Any] | None = None
    try:
        if remaining > 0:
            # A resumed off-policy run has its buffer back: no second warm-up.
            warmup = config.warmup_frames if algorithm.off_policy and counters["frames"] == 0 else 0
            # Whole batches (the collector would round up anyway, with a warning).
            collected = -(-remaining // config.frames_per_batch) * config.frames_per_batch
            collector = make_collector(config, env, algorithm.collection_policy, collected, warmup or None, ray_address)
            bar = tqdm(
                total=counters["frames"] + collected, initial=counters["frames"], unit="frame", unit_scale=True,
                desc=f"train {config.algo}", disable=not progress, file=sys.stderr,
            )
            start = time.perf_counter() - counters["wall_s"]
            end = counters["frames"] + collected
            for batch in collector:
                frames = batch.numel()
                counters["frames"] += frames
                counters["iteration"] += 1
                algorithm.actor_learns = counters["frames"] > config.critic_warmup_frames
                losses = algorithm.update(batch, learn=counters["frames"] > warmup)
                collector.update_policy_weights_()
                episodes, episode_return = _episode_return(batch)
                counters["wall_s"] = time.perf_counter() - start
                row = {"iteration": counters["iteration"], "frames": counters["frames"], "wall_s": round(counters["wall_s"], 3),
                       "episodes": episodes, "episode_return": episode_return, **_losses_for_log(losses)}
                last = counters["frames"] >= end
                if counters["iteration"] % config.validation_every == 0 or last:
                    # deploy_module() builds a network (drawing its initial weights from torch's
                    # RNG), so validation and checkpoints are part of a run's random stream:
                    # changing how often they call it changes every later iteration. The
                    # last iteration's validation is the final policy's, logged like the others.
                    validation = validate_policy(algorithm.deploy_module(), config)
                    if last:
                        final_validation = validation
                    row.update(val_error_mean_m=validation["error_mean_m"], val_error_median_m=validation["error_median_m"],
                               val_terminated=validation["terminated"], val_current_mean_a=validation["current_mean_a"])
                    if validation["score"] < counters["best_score"]:
                        counters["best_score"] = validation["score"]
                        counters["best_error_m"] = validation["error_mean_m"]
                        best_path = checkpoint(out / "best.pt", validation)
                logs.write(row)
                bar.set_postfix(ret=f"{episode_return:.2f}", val=f"{counters['best_error_m']:.4f}m", refresh=False)
                bar.update(frames)
                if counters["iteration"] % config.checkpoint_every == 0:
                    logs.sync()
                    _save_resume(out, algorithm, counters)
            bar.close()
        if final_validation is None:  # a resumed run with nothing left to train
            final_validation = validate_policy(algorithm.deploy_module(), config)
        final_path = checkpoint(out / "final.pt", final_validation)
        if final_validation["score"] < counters["best_score"]:
            counters["best_score"] = final_validation["score"]
            counters["best_error_m"] = final_validation["error_mean_m"]
            best_path = checkpoint(out / "best.pt", final_validation)
    finally:
        # Whatever stopped the loop (the end, Ctrl-C, an error), keep what was learned.
        logs.sync()
        _save_resume(out, algorithm, counters)
        logs.close()
        if collector is not None:
            collector.shutdown()
    return TrainResult(
        out=out,
        frames=counters["frames"],
        iterations=counters["iteration"],
        wall_s=counters["wall_s"],
        best_validation_error_m=counters["best_error_m"],
        best_validation_terminated=counters["best_score"] >= _TERMINATION_RANK,
        best_checkpoint=best_path,
        final_checkpoint=final_path,
        final_validation_error_m=final_validation["error_mean_m"],
        final_validation_terminated=final_validation["terminated"],
    )
