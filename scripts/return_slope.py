"""The slope of one cable's discounted return in its own command, measured by simulation:
512 cdpr4 robots follow the fast presets' random targets under a per-cable proportional
law on the length error (a = 80 (L - L_target), normalised units) for 150 steps; then
cable 0's command is moved by -0.1, 0 or +0.1 for one step and the law runs on for 60
steps. The finite differences of cable 0's discounted return (gamma 0.95, individual
reward) are the one-sided slopes dQ/da a critic should learn, averaged over the robots
whose cable 0 is too long (L > L_target, it must reel in) or too short.

    python scripts/return_slope.py --saturation-weight 0 --error-smoothing 0
    python scripts/return_slope.py --saturation-weight 0.05 --error-smoothing 0
    python scripts/return_slope.py --saturation-weight 0 --error-smoothing 0.02

(docs/training.md, "Why DDPG and SAC did not learn", quotes the results.)
"""

from __future__ import annotations

import argparse

import numpy as np

import marl

ROBOTS, WARMUP, HORIZON, GAMMA, STEP = 512, 150, 60, 0.95, 0.1


def proportional(observation: np.ndarray) -> np.ndarray:
    return np.clip(80 * (observation[..., 3] - observation[..., 4]), -1, 1).astype(np.float32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--saturation-weight", type=float, default=0.0, help="reward alpha_4 (default 0)")
    parser.add_argument("--error-smoothing", type=float, default=0.0, help="reward.error_smoothing, m (default 0)")
    args = parser.parse_args()
    settings = dict(
        robot="cdpr4", num_envs=ROBOTS, seed=0, reward_mode="individual",
        reward={"termination_penalty": 10.0, "alpha": [1.0, 0.0, 0.001, args.saturation_weight],
                "error_smoothing": args.error_smoothing},
        trajectories={"random": {"max_acceleration": 10.0, "acceleration_std": 5.0, "max_speed": 3.0}},
    )
    returns, error = {}, None
    for delta in (-STEP, 0.0, STEP):
        batch = marl.make_batch(**settings)  # the same seed: identical robots until the perturbation
        observation, _ = batch.reset()
        for _ in range(WARMUP):
            observation, *_ = batch.step(proportional(observation))
        error = 100 * (observation[:, 0, 3] - observation[:, 0, 4])
        actions = proportional(observation)
        actions[:, 0] += delta
        total, discount = np.zeros(ROBOTS), 1.0
        for step in range(HORIZON + 1):
            observation, reward, *_ = batch.step(actions)
            total += discount * reward[:, 0]
            discount *= GAMMA
            actions = proportional(observation)
        returns[delta] = total
    up = (returns[STEP] - returns[0.0]) / STEP
    down = (returns[0.0] - returns[-STEP]) / STEP
    print(f"alpha_4 = {args.saturation_weight}, error_smoothing = {args.error_smoothing} m")
    for name, rows in (("L > L_target (reel in)", error > 0.05), ("L < L_target (pay out)", error < -0.05)):
        print(f"{name}: {rows.sum()} robots, slope above the law's command {up[rows].mean():+.3f}, below {down[rows].mean():+.3f}")


if __name__ == "__main__":
    main()
