algo: ppo
preset: robust
robot: cdpr4
reward_mode: collaborative
policy: actuator
seed: 1
num_envs: 256
max_cycles: 1000
env_overrides:
  observation:
    layout: anticipation
  reward:
    termination_penalty: 200.0
    alpha:
    - 1.0
    - 0.0
    - 0.004
    - 0.05
  randomize:
    mass:
    - 0.5
    - 2.0
    anchor_error: 0.01
    observation_noise:
    - 0.0
    - 0.0001
    torque_constant_scale:
    - 0.98
    - 1.02
    speed_gain_scale:
    - 0.95
    - 1.05
  trajectories:
    random:
      max_acceleration: 10.0
      acceleration_std: 5.0
      max_speed: 3.0
    mixture:
      components:
      - kind: random
        weight: 0.45
      - kind: noisy_fixed
        weight: 0.35
      - kind: hold
        weight: 0.2
training_trajectory: mixture
frames_per_batch: 8192
total_frames: 2400000
collector: direct
workers: 1
hidden_units: 128
hidden_layers: 2
activation: relu
difference_gain: 100.0
residual_gain: 0.0
recurrent_units: 0
gamma: 0.95
actor_lr: 0.0003
critic_lr: 0.001
max_grad_norm: 1.0
tau: 0.005
buffer_size: 200000
batch_size: 256
updates_per_batch: 32
warmup_frames: 4096
exploration_std: 0.05
target_noise: 0.05
target_noise_clip: 0.1
policy_delay: 2
alpha: 0.01
fixed_alpha: true
gae_lambda: 0.95
clip_epsilon: 0.2
epochs: 4
minibatch_size: 2048
init_log_std: -2.0
fixed_log_std: null
entropy_coef: 0.0
centralised_critic: false
init_from: policies/cdpr4_actuator_anticipation.pt
critic_warmup_frames: 163840
validation_every: 10
validation_trajectory:
- spiral
- noisy_fixed
validation_j_max: 12
validation_fault: none
validation_current_weight: 0.0
checkpoint_every: 10
