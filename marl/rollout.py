"""Roll out a per-cable controller on robots and draw where each run ended.

The controller used by default, :class:`CableLengthController`, is a deliberately naive
actuator-level law (a proportional controller on each cable's own length error, using
only that cable's observation). It exists to exercise the env end to end and to show
that one per-cable function drives robots with any number of cables; it is *not* the
PID baseline of the thesis (that one estimates the pose and uses the Jacobian).

A rollout is an evaluation (:func:`marl.eval.run_evaluation`) of that one controller,
one run per robot: the same episodes, records and metrics (``marl.eval.metrics``) as
``marl evaluate``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from marl.robot import Robot

if TYPE_CHECKING:  # marl.eval (pandas, scipy) is imported on first use, as everywhere
    from marl.eval import Evaluation, Run

__all__ = ["CableLengthController", "draw_last_frame", "rollout"]


@dataclass(frozen=True)
class CableLengthController:
    """a_k = clip(gain * (L_t - L_target,t)) on normalised observations: reel in when the
    cable is longer than its target length, pay out when shorter."""

    gain: float = 80.0

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return np.clip(self.gain * (observation[..., 3:4] - observation[..., 4:5]), -1.0, 1.0).astype(np.float32)


def rollout(
    robots: str | Sequence[str],
    trajectory: str = "spiral",
    controller: Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    j_max: int | None = 12,
    steps: int = 1000,
    seed: int = 0,
    progress: bool = False,
) -> Evaluation:
    """One episode of ``controller`` (a function of the per-cable observations (B, n, d)
    returning one action per cable; default :class:`CableLengthController`) on each
    robot, at most ``steps`` control steps, through the evaluation harness: one run per
    robot, in order, and their summary (``.summary``)."""
    from marl.eval import CallableController, run_evaluation

    law = CallableController(controller or CableLengthController(), per_cable=True, name="cable_length")
    return run_evaluation(law, robots, trajectory, j_max=j_max, max_cycles=steps, seeds=seed, progress=progress)


def draw_last_frame(run: Run, robot: Robot, path: str | Path) -> Path:
    """Write the last step of ``run`` (on ``robot``) as a PNG: the robot, its cables
    coloured by tension, the recent end-effector and target traces."""
    from matplotlib.image import imsave

    from marl.render import Renderer

    renderer = Renderer(robot, "rgb_array")
    renderer.reset(first_step=1)  # a run records the state after each step
    for ee, target, tension in zip(run.ee_position, run.target_position, run.tension):
        renderer.record(ee, target, tension)  # the renderer keeps the recent ones
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    imsave(path, renderer.render())
    renderer.close()
    return path
