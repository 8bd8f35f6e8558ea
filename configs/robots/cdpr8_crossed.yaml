# cdpr8_crossed: 8 cables with the top cables crossed (thesis fig. 2.2, configuration 2)
#
# Spatial robot, coordinates (x, y, z), gravity along -z. The x-z extent of the frame is
# the thesis's (table 3.2); the y extent (3.0 m) and the end-effector cube (0.2 m, i.e.
# half-extent 0.1 m) are not given by the thesis: they are choices, kept configurable.
# Motor, control and reward values as cdpr4 (thesis tables 2.1, 3.1, 3.2).
# choice: the thesis shows configuration 2 only as a picture. Here each top cable goes to
# the top face of the cube on the far side in x (the top cables cross above the end
# effector); the bottom cables are as in cdpr8. The two cables that cross above one side
# cannot both end at the vertices of the same cube edge: their anchors and attachments
# would then lie on two parallel lines, so the cables would be coplanar and cut through
# each other at every pose. The cables from the x+ corners therefore end 0.05 m inboard
# (in y) of the far-x vertices; the crossing cables then pass each other, and touch only
# in the regions the workspace map shows (docs/workspace.md).
name: cdpr8_crossed
description: 8 cables with the top cables crossed (thesis fig. 2.2, configuration 2)
dof: 3

frame: {min: [0.0, 0.0, 0.0], max: [6.8289, 3.0, 2.623]}
# The end-effector cube must stay inside the frame: its centre stays h = 0.1 m inside.
workspace: {min: [0.1, 0.1, 0.1], max: [6.7289, 2.9, 2.523]}
# choice: as cdpr4, targets stay clear of the top edge where no tension holds the mass.
target_box: {min: [0.6, 0.5, 0.4], max: [6.2289, 2.5, 1.9]}
start: [3.41445, 1.5, 1.3115]      # workspace centre, at rest

mass: 1.0                          # kg
end_effector: {half_extents: [0.1, 0.1, 0.1]}
cable_radius: 0.002

cables:
  - {anchor: [0, 0, 2.623], attachment: [0.1, -0.1, 0.1]}   # cable_0: top x-, y-, crossed to the far-x vertex
  - {anchor: [6.8289, 0, 2.623], attachment: [-0.1, -0.05, 0.1]}   # cable_1: top x+, y-, crossed to the far-x side, 0.05 m inboard
  - {anchor: [6.8289, 3.0, 2.623], attachment: [-0.1, 0.05, 0.1]}   # cable_2: top x+, y+, crossed to the far-x side, 0.05 m inboard
  - {anchor: [0, 3.0, 2.623], attachment: [0.1, 0.1, 0.1]}   # cable_3: top x-, y+, crossed to the far-x vertex
  - {anchor: [0, 0, 0.0], attachment: [-0.1, -0.1, -0.1]}   # cable_4: bottom x-, y-
  - {anchor: [6.8289, 0, 0.0], attachment: [0.1, -0.1, -0.1]}   # cable_5: bottom x+, y-
  - {anchor: [6.8289, 3.0, 0.0], attachment: [0.1, 0.1, -0.1]}   # cable_6: bottom x+, y+
  - {anchor: [0, 3.0, 0.0], attachment: [-0.1, 0.1, -0.1]}   # cable_7: bottom x-, y+

motor:
  torque_constant: 0.123           # K_c, N m/A (table 2.1)
  speed_gain: 1.0                  # K_motor, A/rps
  drum_radius: 0.0178              # r, m
  current_limits: [0.3, 6.0]       # [i_min, i_max], A
  speed_limit: 50.0                # rps

gravity: 9.81
dt: 0.01                           # s, 100 Hz control
substeps: 10                       # 1 ms integration sub-steps
dynamics: ideal

observation:                       # the same policy settings as every shipped robot
  length_scale: 8.0                # m
  current_range: [0.3, 6.0]        # A
  noise_std: 5.0e-5
  noise_truncation: 5.0e-4

reward:
  alpha: [1.0, 0.0, 0.001, 0.5]
  scale: 20.0
  termination_penalty: 0.0        # not in the thesis; see docs/model.md (training presets set it)

trajectories:
  random:
    max_acceleration: 35.0
    acceleration_std: 17.5
    max_speed: 4.0
  spiral:
    j_max: 24
    radius: 0.5
    period: 0.8
    centre: null                   # workspace centre
    y_amplitude: 0.3               # choice: slow y sinusoid for spatial robots (thesis 5.6.1)
    y_period: 6.0
  cardioid:
    size: 0.22
    period_range: [2.5, 5.0]
    duration: 10.0
    centre: null
  insect:
    track: shipped                 # used unprojected (thesis 5.6.1)
    placement: absolute
  recorded:
    track: null
    placement: absolute
  noisy_fixed:
    base: [3.4, 1.5, 1.3115]
    amplitude: 0.1
    hold_steps: 10
