# Five seeds of PPO's fast preset on cdpr4, collaborative reward: the seed spread of
# docs/results.md's PPO rows. Run: marl sweep configs/sweeps/seeds.yaml
# (format: marl/train/sweep.py; on a cluster add --ray-address auto, docs/scaling.md).
description: PPO fast preset, seeds 0-4
algo: ppo
preset: fast
set:
  robot: cdpr4
  reward_mode: collaborative
grid:
  seed: [0, 1, 2, 3, 4]
resources: {cpu: 1, gpu: 0}
