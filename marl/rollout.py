"""Roll out a per-cable controller on a robot and summarise how well it tracks.

The controller used by default, :class:`CableLengthController`, is a deliberately naive
actuator-level law (a proportional controller on each cable's own length error, using
only that cable's observation). It exists to exercise the env end to end and to show
that one per-cable function drives robots with any number of cables; it is *not* the
PID baseline of the thesis (that one estimates the pose and uses the Jacobian).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from marl.envs.cdpr import CDPRParallelEnv

__all__ = ["CableLengthController", "RolloutResult", "rollout", "summarize"]


@dataclass(frozen=True)
class CableLengthController:
    """a_k = clip(gain * (L_t - L_target,t)) on normalised observations: reel in when the
    cable is longer than its target length, pay out when shorter."""

    gain: float = 80.0

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return np.clip(self.gain * (observation[..., 3:4] - observation[..., 4:5]), -1.0, 1.0).astype(np.float32)


@dataclass
class RolloutResult:
    """Per-step records of one episode."""

    robot: str
    trajectory: str
    tracking_error: np.ndarray  # (steps,) m
    ee_position: np.ndarray  # (steps, dof) m
    target_position: np.ndarray  # (steps, dof) m
    current: np.ndarray  # (steps, n) A
    saturated: np.ndarray  # (steps, n) bool
    terminated: bool
    picture: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def rollout(
    env: CDPRParallelEnv,
    controller: Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    seed: int = 0,
    picture: str | Path | None = None,
    progress: Any = None,
) -> RolloutResult:
    """Run one episode of ``env`` with ``controller`` (a function of one agent's
    observation returning its action; default :class:`CableLengthController`).

    With ``picture``, the env must have ``render_mode="rgb_array"``; the last frame
    (robot, cables coloured by tension, traces) is written there as PNG. ``progress`` is
    an optional tqdm-like bar updated once per step.
    """
    if picture is not None and env.render_mode != "rgb_array":
        raise ValueError(f"writing a picture needs render_mode='rgb_array', the env has {env.render_mode!r}")
    controller = controller or CableLengthController()
    obs, infos = env.reset(seed=seed)
    errors, positions, targets, currents, saturated = [], [], [], [], []
    terminated = False
    while env.agents:
        actions = {agent: controller(obs[agent]) for agent in env.agents}
        obs, _, terminations, _, infos = env.step(actions)
        first = infos[env.possible_agents[0]]
        errors.append(first["tracking_error"])
        positions.append(first["ee_position"])
        targets.append(first["target_position"])
        currents.append([infos[a]["current"] for a in env.possible_agents])
        saturated.append([infos[a]["saturated"] for a in env.possible_agents])
        terminated = terminated or any(terminations.values())
        if progress is not None:
            progress.update(1)
    written = None
    if picture is not None:
        from matplotlib.image import imsave

        written = Path(picture)
        written.parent.mkdir(parents=True, exist_ok=True)
        imsave(written, env.render())
    return RolloutResult(
        robot=env.robot.name,
        trajectory=env.trajectory,
        tracking_error=np.asarray(errors),
        ee_position=np.asarray(positions),
        target_position=np.asarray(targets),
        current=np.asarray(currents),
        saturated=np.asarray(saturated, dtype=bool),
        terminated=terminated,
        picture=written,
    )


def summarize(result: RolloutResult) -> dict[str, Any]:
    """Tracking statistics of a rollout: error mean/median/p95/max (m), mean |current|
    (A), share of saturated commands, steps and whether the episode ended early."""
    e = result.tracking_error
    return {
        "robot": result.robot,
        "trajectory": result.trajectory,
        "steps": int(e.size),
        "error_mean_m": float(e.mean()),
        "error_median_m": float(np.median(e)),
        "error_p95_m": float(np.percentile(e, 95)),
        "error_max_m": float(e.max()),
        "current_mean_a": float(np.abs(result.current).mean()),
        "saturated_share": float(result.saturated.mean()),
        "terminated": result.terminated,
    }
