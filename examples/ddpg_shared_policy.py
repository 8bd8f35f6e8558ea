"""Shared-parameter DDPG on the native batched cable-robot env, with a checkpoint.

The thesis's main algorithm (thesis 4.2.1): a deterministic actor shared by every cable,
a shared per-cable Q critic, target networks updated by ``SoftUpdate``, Gaussian
exploration noise, and a replay buffer that the first ``warmup_frames`` fill with
random actions before any update. The trained actor is saved as a policy file that
records its observation settings, loaded back, and validated on the spiral.

Run::

    python examples/ddpg_shared_policy.py             # about 10 minutes on 2 cores
    python examples/ddpg_shared_policy.py --preset smoke --iterations 4
"""

import argparse
import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # idle torch threads must not spin

import torch
from torchrl.collectors import Collector

import marl
from marl.train import load_config, load_policy, make_algorithm, make_training_env, save_policy, validate_policy
from marl.train.checkpoint import policy_metadata


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="fast", help="marl/train/presets/ddpg.yaml preset")
    parser.add_argument("--iterations", type=int, default=300, help="collected batches")
    parser.add_argument("--out", default="ddpg_policy.pt", help="where to save the policy")
    args = parser.parse_args()

    config = load_config("ddpg", args.preset)
    torch.manual_seed(config.seed)
    env = make_training_env(config)
    ddpg = make_algorithm(config, env.base_env)  # DDPGLoss, SoftUpdate, replay buffer

    collector = Collector(
        env,
        ddpg.collection_policy,  # the actor followed by AdditiveGaussianModule
        frames_per_batch=config.frames_per_batch,
        total_frames=args.iterations * config.frames_per_batch,
        auto_register_policy_transforms=False,  # the env already carries what the policy reads
        init_random_frames=config.warmup_frames,
    )
    frames = 0
    for iteration, batch in enumerate(collector, start=1):
        frames += batch.numel()
        # Every batch goes into the replay buffer; updates start after the warm-up.
        losses = ddpg.update(batch, learn=frames > config.warmup_frames)
        collector.update_policy_weights_()
        if losses:
            print(f"iteration {iteration:4d}  frames {frames:8d}  actor {losses['loss_actor']:+.3f}  critic {losses['loss_value']:.4f}")
    collector.shutdown()

    robot = marl.Robot(config.robot, **config.env_overrides)
    metadata = policy_metadata("actuator", robot, ddpg.network_metadata(), {"algo": "ddpg", "seed": config.seed})
    save_policy(args.out, ddpg.deploy_module(), metadata)
    policy = load_policy(args.out)  # torch.load(weights_only=True) underneath
    print(f"saved {args.out}: trained on {policy.metadata['robot']['name']}")
    print("validation on the spiral:", validate_policy(policy.module, config))


if __name__ == "__main__":
    main()
