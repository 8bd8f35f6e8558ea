# TD3 for the shared actuator-level policy (marl train --algo td3): DDPG with twin critics,
# smoothed target actions and a delayed actor.
# common: applies to every preset; a preset overrides it; `--set key=value` overrides both.
# thesis: DDPG's table 4.2 settings (the thesis has no TD3 agent), buffer 4x larger for the 4 samples per step.
# fast: tuned for a 2-core machine (docs/results.md shows the runs behind it).
# smoke: a few thousand frames, for tests and CI.
algo: td3
common:
  hidden_layers: 2
  hidden_units: 128
  activation: relu
  difference_gain: 100.0
  gamma: 0.99
  max_grad_norm: 1.0
  validation_trajectory: spiral
presets:
  thesis:
    num_envs: 1                   # one robot, one 1000-step episode per iteration
    frames_per_batch: 1000
    total_frames: 10_000_000      # 10,000 episodes (table 4.2: 10,000-30,000)
    actor_lr: 2.0e-5
    critic_lr: 4.0e-5
    tau: 5.0e-4                   # update rate for target networks
    buffer_size: 50_000           # robot-steps, each with one sample per cable (4 x 50,000)
    batch_size: 128
    exploration_std: 0.033
    updates_per_batch: 1000       # one gradient step per environment step
    warmup_frames: 1000
    difference_gain: 0.0          # the thesis's raw observation vector
    validation_every: 50          # table 3.2: validation frequency
    checkpoint_every: 50
  fast:
    # The off-policy recipe of docs/training.md ("Why DDPG and SAC did not learn"): Q
    # critics that see every cable (centralised_critic), a smooth error term and no
    # saturation-gap term in the training reward, a small termination penalty, and
    # eight sampled robot-steps per collected one.
    num_envs: 64
    frames_per_batch: 2048
    total_frames: 600_000
    actor_lr: 1.0e-4
    critic_lr: 1.0e-3
    tau: 5.0e-3
    buffer_size: 1_000_000
    batch_size: 256
    exploration_std: 0.05
    updates_per_batch: 64
    warmup_frames: 4096
    gamma: 0.95
    centralised_critic: true
    env_overrides:                # the training env of the off-policy fast presets (docs/training.md)
      # The anticipation layout (L_target,t-1 appended): with it the off-policy family
      # reaches the PID's validation error (docs/results.md); --observation thesis to compare.
      observation: {layout: anticipation}
      reward: {termination_penalty: 10.0, alpha: [1.0, 0.0, 0.001, 0.0], error_smoothing: 0.005}
      trajectories: {random: {max_acceleration: 10.0, acceleration_std: 5.0, max_speed: 3.0}}
    validation_j_max: 12
    validation_every: 20
    checkpoint_every: 20
  smoke:
    num_envs: 16
    frames_per_batch: 256
    total_frames: 2048
    actor_lr: 1.0e-4
    critic_lr: 1.0e-3
    tau: 5.0e-3
    buffer_size: 10_000
    batch_size: 64
    exploration_std: 0.05
    updates_per_batch: 4
    warmup_frames: 512
    hidden_units: 32
    validation_every: 4
    validation_j_max: 2
    checkpoint_every: 2
