name: cdpr4
description: Planar point-mass CDPR, 4 cables from the corners of the x-z frame (thesis fig. 2.5)
dof: 2
frame:
  min:
  - 0.0
  - 0.0
  max:
  - 6.8289
  - 2.623
workspace:
  min:
  - 0.0
  - 0.0
  max:
  - 6.8289
  - 2.623
target_box:
  min:
  - 0.4
  - 0.3
  max:
  - 6.4289
  - 1.9
start:
- 3.41445
- 1.3115
mass: 1.0
end_effector:
  half_extents:
  - 0.0
  - 0.0
cable_radius: 0.002
cables:
- anchor:
  - 0.0
  - 2.623
  attachment:
  - 0.0
  - 0.0
- anchor:
  - 6.8289
  - 2.623
  attachment:
  - 0.0
  - 0.0
- anchor:
  - 6.8289
  - 0.0
  attachment:
  - 0.0
  - 0.0
- anchor:
  - 0.0
  - 0.0
  attachment:
  - 0.0
  - 0.0
parallelogram_pairs: []
motor:
  torque_constant: 0.123
  speed_gain: 1.0
  drum_radius: 0.0178
  current_limits:
  - 0.3
  - 6.0
  speed_limit: 50.0
gravity: 9.81
dt: 0.01
substeps: 10
dynamics: ideal
elastic:
  cable_stiffness: 20000.0
  cable_damping: 20.0
  motor_inertia: 0.00005
obstacles: []
checks:
  collisions: true
  wrench_feasibility: true
  required_wrench: null
  terminate_on:
  - workspace
  - interference
  - ee_collision
  - obstacle_collision
randomize:
  mass: null
  observation_noise: null
  pose_error: null
  anchor_error: null
  attachment_error: null
  torque_constant_scale: null
  speed_gain_scale: null
  cable_stiffness_scale: null
  cable_damping_scale: null
  motor_inertia_scale: null
faults:
  scheduled: []
  random: null
  infeasible_grace_s: 0.5
observation:
  layout: thesis
  length_scale: 8.0
  current_range:
  - 0.3
  - 6.0
  noise_std: 0.00005
  noise_truncation: 0.0005
  integral_scale: 0.01
reward:
  alpha:
  - 1.0
  - 0.0
  - 0.001
  - 0.5
  scale: 20.0
  termination_penalty: 0.0
  error_smoothing: 0.0
  gap_smoothing: 0.0
  action_change: 0.0
  pretension: 0.0
trajectories:
  random:
    max_acceleration: 35.0
    acceleration_std: 17.5
    max_speed: 4.0
  spiral:
    j_max: 24
    radius: 0.5
    period: 0.8
    centre: null
    y_amplitude: 0.0
    y_period: 6.0
  cardioid:
    size: 0.22
    period_range:
    - 2.5
    - 5.0
    duration: 10.0
    centre: null
  insect:
    track: shipped
    placement: absolute
  recorded:
    track: /work/main/configs/trajectories/lissajous.csv
    placement: centre
  noisy_fixed:
    base:
    - 3.4
    - 1.3115
    amplitude: 0.1
    hold_steps: 10
  hold:
    offset: 0.05
  mixture:
    components: []
