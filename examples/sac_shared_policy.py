"""Shared-parameter SAC on the native batched cable-robot env, individual rewards.

SAC (thesis 4.2.3) with a tanh-Gaussian actor and two Q critics, all shared by every
cable. Here each cable is rewarded on its own length error and current (the thesis's
individual reward, eq. 5.11) instead of the end effector's position error. After
training, the same network runs zero-shot on the 8- and 12-cable robots.

Run::

    python examples/sac_shared_policy.py              # about 10 minutes on 2 cores
    python examples/sac_shared_policy.py --preset smoke --iterations 4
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
    parser.add_argument("--preset", default="fast", help="marl/train/presets/sac.yaml preset")
    parser.add_argument("--iterations", type=int, default=300, help="collected batches")
    args = parser.parse_args()

    config = load_config("sac", args.preset, {"reward_mode": "individual"})
    torch.manual_seed(config.seed)
    env = make_training_env(config)
    sac = make_algorithm(config, env.base_env)
    print(sac.loss)  # torchrl's SACLoss: actor, two Q networks, their targets, alpha

    collector = Collector(
        env,
        sac.collection_policy,  # samples from the tanh-Gaussian: SAC explores by itself
        frames_per_batch=config.frames_per_batch,
        total_frames=args.iterations * config.frames_per_batch,
        auto_register_policy_transforms=False,  # the env already carries what the policy reads
        init_random_frames=config.warmup_frames,
    )
    for iteration, batch in enumerate(collector, start=1):
        learn = iteration * config.frames_per_batch > config.warmup_frames
        losses = sac.update(batch, learn=learn)
        collector.update_policy_weights_()
        if losses and iteration % 10 == 0:
            print(f"iteration {iteration:4d}  actor {losses['loss_actor']:+.3f}  q {losses['loss_qvalue']:.4f}")
    collector.shutdown()

    policy = ActuatorPolicy(sac.deploy_module(), name="sac")
    summary = evaluate(policy, ["cdpr4", "cdpr8", "cdpr12"], "insect", progress=False)
    print(summary[["robot", "error_median_m", "smoothness_rps", "terminated"]].to_string(index=False))


if __name__ == "__main__":
    main()
