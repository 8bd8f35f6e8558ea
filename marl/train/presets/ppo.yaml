# PPO for the shared actuator-level policy (marl train --algo ppo).
# thesis: table 4.3 (the thesis collected 10 episodes per epoch and trained 4 iterations).
# fast: tuned for a 2-core machine (docs/results.md shows the runs behind it), on the
#   anticipation layout.
# robust: fast, three times as long, with domain randomisation
#   and a training-trajectory mix (docs/robustness.md, thesis table 5.1).
# robust_narrow: robust's randomisation with narrower ranges, 2.4 M frames, for fine-tuning
#   the nominal policy with --init-from (the recipe of policies/cdpr4_actuator_robust.pt).
# faults: fast on cdpr8 with random cable breaks (one cable in half the episodes), for
#   fine-tuning a nominal run with --init-from (docs/faults.md, "Training with failures").
# smoke: a few thousand frames, for tests and CI.
algo: ppo
common:
  hidden_layers: 2
  hidden_units: 128
  activation: relu
  difference_gain: 100.0
  gamma: 0.99
  gae_lambda: 0.95
  clip_epsilon: 0.2
  max_grad_norm: 1.0
  validation_trajectory: spiral
presets:
  thesis:
    num_envs: 10                  # 10 episodes per epoch
    frames_per_batch: 10_000
    total_frames: 40_000_000      # 40,000 episodes (table 4.3: 40,000-80,000)
    actor_lr: 2.0e-5
    critic_lr: 1.0e-5
    minibatch_size: 50            # batch size 50
    epochs: 4                     # training iterations
    init_log_std: -1.3
    difference_gain: 0.0          # the thesis's raw observation vector
    validation_every: 5
    checkpoint_every: 5
  fast:
    num_envs: 256
    frames_per_batch: 8192        # 32 steps of 256 robots = 32,768 cable samples
    total_frames: 2_400_000
    actor_lr: 3.0e-4
    critic_lr: 1.0e-3
    minibatch_size: 2048
    epochs: 4
    init_log_std: -2.0
    gamma: 0.95
    env_overrides:                # the training env of the fast presets (docs/training.md)
      # The anticipation layout (L_target,t-1 appended), as in every fast preset: PPO
      # reaches 0.5-1.2 cm on validation with it against 1.6-2.3 cm on the thesis layout
      # (docs/results.md); --observation thesis trains the thesis-layout policy.
      observation: {layout: anticipation}
      reward: {termination_penalty: 200.0, alpha: [1.0, 0.0, 0.001, 0.05]}
      trajectories: {random: {max_acceleration: 10.0, acceleration_std: 5.0, max_speed: 3.0}}
    validation_j_max: 12
    validation_every: 10
    checkpoint_every: 10
  robust:
    num_envs: 256
    frames_per_batch: 8192
    total_frames: 7_200_000       # 12 M measured no better (docs/robustness.md)
    actor_lr: 3.0e-4
    critic_lr: 1.0e-3
    minibatch_size: 2048
    epochs: 4
    init_log_std: -2.0
    gamma: 0.95
    training_trajectory: mixture
    env_overrides:
      observation: {layout: anticipation}
      reward: {termination_penalty: 200.0, alpha: [1.0, 0.0, 0.001, 0.05]}
      # Each episode draws a robot (docs/model.md §9): table 5.1's masses and more, anchors
      # off by up to 1 cm per coordinate, motor constants within 10 %, sensor noise.
      randomize:
        mass: [0.4, 2.2]
        anchor_error: 0.01
        observation_noise: [0.0, 1.0e-4]
        torque_constant_scale: [0.95, 1.05]
        speed_gain_scale: [0.9, 1.1]
      # ... and a kind of target: moving (random), jumping (noisy fixed) or still (hold).
      trajectories:
        random: {max_acceleration: 10.0, acceleration_std: 5.0, max_speed: 3.0}
        mixture:
          components:
            - {kind: random, weight: 0.45}
            - {kind: noisy_fixed, weight: 0.35}   # 0.2 measured: fails the noisy fixed target
            - {kind: hold, weight: 0.2}
    validation_j_max: 12
    validation_every: 10
    checkpoint_every: 10
  robust_narrow:                  # fine-tuning a nominal policy: --init-from policies/cdpr4_actuator_anticipation.pt
    num_envs: 256
    frames_per_batch: 8192
    total_frames: 2_400_000
    critic_warmup_frames: 163_840 # 20 iterations: a policy file brings no critic
    actor_lr: 3.0e-4
    critic_lr: 1.0e-3
    minibatch_size: 2048
    epochs: 4
    init_log_std: -2.0
    gamma: 0.95
    training_trajectory: mixture
    env_overrides:
      observation: {layout: anticipation}
      reward: {termination_penalty: 200.0, alpha: [1.0, 0.0, 0.001, 0.05]}
      # robust's draws with narrower ranges: table 5.1's masses, motor constants within
      # 2 % and 5 % (wider ranges cost nominal accuracy: docs/results.md, "Robust training").
      randomize:
        mass: [0.5, 2.0]
        anchor_error: 0.01
        observation_noise: [0.0, 1.0e-4]
        torque_constant_scale: [0.98, 1.02]
        speed_gain_scale: [0.95, 1.05]
      trajectories:
        random: {max_acceleration: 10.0, acceleration_std: 5.0, max_speed: 3.0}
        mixture:
          components:
            - {kind: random, weight: 0.45}
            - {kind: noisy_fixed, weight: 0.35}
            - {kind: hold, weight: 0.2}
    validation_trajectory: [spiral, noisy_fixed]   # best.pt must also hold a jumping target
    validation_j_max: 12
    validation_every: 10
    checkpoint_every: 10
  faults:
    robot: cdpr8                  # redundant: seven cables can still hold most poses
    num_envs: 256
    frames_per_batch: 8192
    total_frames: 1_200_000       # fine-tuning length (--init-from a fast run)
    actor_lr: 3.0e-4
    critic_lr: 1.0e-3
    minibatch_size: 2048
    epochs: 4
    init_log_std: -2.0
    gamma: 0.95
    env_overrides:
      observation: {layout: anticipation}
      reward: {termination_penalty: 200.0, alpha: [1.0, 0.0, 0.001, 0.05]}
      trajectories: {random: {max_acceleration: 10.0, acceleration_std: 5.0, max_speed: 3.0}}
      # Half the episodes lose one cable, drawn uniformly, at a time drawn in [1, 6] s;
      # validation runs on the intact robot.
      faults: {random: {probability: 0.5, time: [1.0, 6.0], kind: break}}
    validation_j_max: 12
    validation_every: 10
    checkpoint_every: 10
  smoke:
    num_envs: 16
    frames_per_batch: 512
    total_frames: 2048
    actor_lr: 3.0e-4
    critic_lr: 1.0e-3
    minibatch_size: 256
    epochs: 2
    init_log_std: -2.0
    hidden_units: 32
    validation_every: 2
    validation_j_max: 2
    checkpoint_every: 2
