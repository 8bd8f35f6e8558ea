# PID baseline controller (thesis 2.5, fig. 2.7); schema and law: rust/cdpr/src/control.rs.
# Placeholder gains: run scripts/tune_pid.py.
# ---
kp: 20.0                  # 1/s: end-effector speed command per metre of position error
ki: 100.0                 # 1/s^2
kd: 0.0                   # dimensionless
feedforward: 0.0          # share of the target's finite-difference velocity added (thesis: PID on the error only)
integral_limit: 2.0       # m/s: bound on |ki * integral| (anti-windup)
max_speed: 6.0            # m/s: bound on the speed command (the robot reaches 3.6 m/s, thesis 2.1)
current_margin: 1.0e-6    # A: the QP keeps commanded currents this far inside [i_min, i_max]
force_weight: 1.0e4       # QP weight of a change of the net cable force (vs. |correction|^2, rps^2)
pose_noise_std: 0.0       # m: Gaussian error of the pose estimate, per axis (robustness tests)
pose_bias: null           # m: constant error of the pose estimate (dof coordinates), or null
