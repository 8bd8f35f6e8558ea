"""Shared-parameter PPO on the native batched cable-robot env.

One small network drives every winch of the robot: one MLP applied to every cable of
the ``"cable"`` group, each cable seeing only its own observation (thesis eq. 5.2). Collection is torchrl's ``Collector`` on
``marl.torchrl.CDPREnv`` (256 robots stepped in one call into Rust); the update is
``ClipPPOLoss`` with GAE. Because nothing in the policy depends on the number of cables,
the trained network then runs unchanged on the 12-cable robot.

Run::

    python examples/ppo_shared_policy.py              # about 5 minutes on 2 cores
    python examples/ppo_shared_policy.py --preset smoke --iterations 2

The pieces are those of ``marl train`` (marl.train); that command adds validation,
checkpoints, logs and resume around the same loop.
"""

import argparse
import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # idle torch threads must not spin

import torch
from torchrl.collectors import Collector

from marl.eval import ActuatorPolicy, evaluate
from marl.train import load_config, make_algorithm, make_training_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="fast", help="marl/train/presets/ppo.yaml preset")
    parser.add_argument("--iterations", type=int, default=200, help="collected batches")
    args = parser.parse_args()

    config = load_config("ppo", args.preset, {"reward_mode": "individual"})
    torch.manual_seed(config.seed)
    env = make_training_env(config)  # CDPREnv(cdpr4) with a RewardSum of each cable's return
    ppo = make_algorithm(config, env.base_env)  # shared actor and critic, ClipPPOLoss, Adam
    print(ppo.actor_mlp)

    collector = Collector(
        env,
        ppo.collection_policy,
        frames_per_batch=config.frames_per_batch,
        total_frames=args.iterations * config.frames_per_batch,
        auto_register_policy_transforms=False,  # the env already carries what the policy reads
    )
    for iteration, batch in enumerate(collector, start=1):
        losses = ppo.update(batch)  # advantages by GAE, then epochs of minibatch steps
        collector.update_policy_weights_()
        done = batch["next", "done"].squeeze(-1)
        if done.any():
            episode_return = batch["next", "cable", "episode_reward"][done].mean().item()
            print(f"iteration {iteration:4d}  mean cable return {episode_return:9.2f}  actor loss {losses['loss_objective']:+.4f}")
    collector.shutdown()

    # The deployable network maps [..., 6] -> [..., 1]: the same weights on 4 and 12 cables.
    policy = ActuatorPolicy(ppo.deploy_module(), name="ppo")
    summary = evaluate([policy, "pid"], ["cdpr4", "cdpr12"], "cardioid", progress=False)
    print(summary[["controller", "robot", "error_median_m", "smoothness_rps", "terminated"]].to_string(index=False))


if __name__ == "__main__":
    main()
