# cdpr4: planar 2-DOF point-mass robot with four cables (thesis fig. 2.5).
#
# Coordinates are (x, z), gravity along -z. Values from thesis table 2.1 (motor and
# robot), table 3.1 (target generation) and table 3.2 (environment). Choices the thesis
# leaves open are marked "choice" and explained.
name: cdpr4
description: Planar point-mass CDPR, 4 cables from the corners of the x-z frame (thesis fig. 2.5)
dof: 2

# Frame and workspace: table 3.2 position limits x in [0, 6.8289] m, z in [0, 2.623] m.
frame: {min: [0.0, 0.0], max: [6.8289, 2.623]}
workspace: {min: [0.0, 0.0], max: [6.8289, 2.623]}
# choice: targets stay 0.4 m inside the sides and above 0.3 m / below 1.9 m. Near the top
# edge the top cables become horizontal and no tension within the current limits holds
# the mass (see docs/model.md, "wrench-feasible region").
target_box: {min: [0.4, 0.3], max: [6.4289, 1.9]}
start: [3.41445, 1.3115]          # workspace centre, at rest

mass: 1.0                          # kg, table 2.1
end_effector: {half_extents: [0.0, 0.0]}   # point mass
cable_radius: 0.002                # m, choice (used by interference checks)

# Anchors at the four frame corners, in order around the frame (successive cables are
# neighbours: forward kinematics intersects their circles). Attachments are zero for a
# point mass.
cables:
  - {anchor: [0.0, 2.623], attachment: [0.0, 0.0]}     # cable_0: top left
  - {anchor: [6.8289, 2.623], attachment: [0.0, 0.0]}  # cable_1: top right
  - {anchor: [6.8289, 0.0], attachment: [0.0, 0.0]}    # cable_2: bottom right
  - {anchor: [0.0, 0.0], attachment: [0.0, 0.0]}       # cable_3: bottom left

motor:
  torque_constant: 0.123           # K_c, N m/A
  speed_gain: 1.0                  # K_motor, A/rps
  drum_radius: 0.0178              # r, m
  current_limits: [0.3, 6.0]       # [i_min, i_max], A (table 3.2)
  speed_limit: 50.0                # rps (table 3.2)

gravity: 9.81
dt: 0.01                           # s, 100 Hz control (table 2.1)
substeps: 10                       # 1 ms integration sub-steps (docs/model.md, integrator)
dynamics: ideal                    # thesis "simulation 1"

observation:
  length_scale: 8.0                # m, shared by all shipped robots (policy setting)
  current_range: [0.3, 6.0]        # A, shared by all shipped robots (policy setting)
  noise_std: 5.0e-5                # normalised units (table 3.2)
  noise_truncation: 5.0e-4         # normalised units (table 3.2)

reward:
  alpha: [1.0, 0.0, 0.001, 0.5]    # thesis 4.2.4
  scale: 20.0                      # table 3.2
  termination_penalty: 0.0        # not in the thesis; see docs/model.md (training presets set it)

trajectories:
  random:                          # table 3.1
    max_acceleration: 35.0         # m/s^2 per axis
    acceleration_std: 17.5         # m/s^2, choice: half of a_max before clipping
    max_speed: 4.0                 # m/s per axis
  spiral:                          # eq. 3.16-3.17
    j_max: 24
    radius: 0.5
    period: 0.8
    centre: null                   # workspace centre
    y_amplitude: 0.0               # planar: unused
    y_period: 6.0
  cardioid:                        # choice: the thesis gives no formula
    size: 0.22                     # a, m: the loop spans 4.5a x 5.2a
    period_range: [2.5, 5.0]       # s: period sweeps 5 s -> 2.5 s -> 5 s
    duration: 10.0                 # s
    centre: null
  insect:
    track: shipped                 # configs/trajectories/insect.csv, (x, z) projection
    placement: absolute
  recorded:
    track: null                    # set a CSV path (t, x, y, z) to use `recorded`
    placement: absolute
  noisy_fixed:                     # thesis 4.4.8
    base: [3.4, 1.3115]
    amplitude: 0.1
    hold_steps: 10
