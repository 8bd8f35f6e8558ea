"""What an off-policy learner's critic tells its actor: trains ALGO's fast preset (with
JSON overrides) for 40 iterations and every 4 prints, over a replay-buffer sample, the
mean critic Q, the mean actor command, the mean dQ/da at the actor's command for cables
that are too long (L > L_target: reeling in helps) and too short, and the correlation of
the actor's command with the length error (a tracking law has it positive).

    # the earlier DDPG fast preset with a termination penalty of 10:
    python scripts/critic_probe.py ddpg '{"centralised_critic": false, "num_envs": 256, "frames_per_batch": 8192, "updates_per_batch": 32, "batch_size": 1024, "warmup_frames": 16384, "env_overrides": {"reward": {"termination_penalty": 10.0, "alpha": [1, 0, 0.001, 0.05], "error_smoothing": 0.0}}}'

(docs/training.md, "Why DDPG and SAC did not learn", quotes the results.)
"""

from __future__ import annotations

import json
import sys

import numpy as np
import torch
from torchrl.collectors import Collector

from marl.train.algorithms import ACTION, GROUP, OBS, make_algorithm
from marl.train.config import load_config
from marl.train.trainer import make_training_env

ITERATIONS = 40


def critic_values(algorithm, td):
    loss = algorithm.loss
    if hasattr(loss, "value_network"):  # DDPG: one critic
        return loss.value_network(td)[(GROUP, "state_action_value")]
    with loss.qvalue_network_params[0].to_module(loss.qvalue_network):  # TD3, SAC: the first critic
        return loss.qvalue_network(td)[(GROUP, "state_action_value")]


def main() -> None:
    algo, overrides = sys.argv[1], json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    torch.manual_seed(0)
    config = load_config(algo, "fast", overrides)
    env = make_training_env(config)
    algorithm = make_algorithm(config, env.base_env)
    collector = Collector(env, algorithm.collection_policy, frames_per_batch=config.frames_per_batch,
                          total_frames=ITERATIONS * config.frames_per_batch, init_random_frames=config.warmup_frames or None)
    for iteration, batch in enumerate(collector):
        algorithm.update(batch, learn=(iteration + 1) * config.frames_per_batch > config.warmup_frames)
        if iteration % 4 != 3:
            continue
        td = algorithm.buffer.sample().clone()
        with torch.no_grad():
            algorithm.actor(td)
        action = td[ACTION].detach().requires_grad_(True)
        td.set(ACTION, action)
        q = critic_values(algorithm, td)
        (slope,) = torch.autograd.grad(q.sum(), action)
        error = (td[OBS][..., 3] - td[OBS][..., 4]).unsqueeze(-1)
        long, short = error > 5e-4, error < -5e-4
        corr = np.corrcoef(action.detach().flatten(), error.flatten())[0, 1]
        print(f"iteration {iteration + 1}: Q {q.mean():.3f}, command {action.mean():+.3f}, "
              f"dQ/da too long {slope[long].mean():+.4f}, too short {slope[short].mean():+.4f}, "
              f"corr(command, error) {corr:+.3f}", flush=True)
    collector.shutdown()


if __name__ == "__main__":
    main()
