# The current penalty alpha_3 of PPO's fast preset (issue 10's lever, docs/results.md:
# 0.001 shipped; 0.006 and 0.010 measured there on seed 0), on two seeds each: the reward
# weights alpha (docs/model.md) with only the third, the current weight, changed from the
# preset's. Run: marl sweep configs/sweeps/ppo_fast_alpha3.yaml
description: PPO fast preset, current weight alpha_3 x seeds
algo: ppo
preset: fast
set:
  robot: cdpr4
  reward_mode: collaborative
grid:
  env_overrides.reward.alpha:
    - [1.0, 0.0, 0.001, 0.05]
    - [1.0, 0.0, 0.003, 0.05]
    - [1.0, 0.0, 0.006, 0.05]
    - [1.0, 0.0, 0.010, 0.05]
  seed: [0, 1]
resources: {cpu: 1, gpu: 0}
