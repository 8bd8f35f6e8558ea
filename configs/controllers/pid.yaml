# PID baseline controller (thesis 2.5, fig. 2.7); schema and law: rust/cdpr/src/control.rs.
#
# kp, ki, kd were tuned on cdpr4 (its own mass) by: python scripts/tune_pid.py
# (grid 60 points, then Nelder-Mead 57 iterations; env seed 0).
# Objective: mean over spiral (j_max 12), cardioid of each run's mean tracking error,
# +1 m per early termination, +1 m unless the end effector settles
# (< 1 mm) after a 10 cm pose-estimate step on a fixed target, with these gains and
# with all three multiplied by 2 (gain margin). At these gains: 0.0111 m
# (spiral 0.0161 m, cardioid 0.0060 m, unstable 0.0000 m).
# The other settings are chosen by hand and documented in docs/results.md.
# ---
kp: 37.4                  # 1/s: end-effector speed command per metre of position error
ki: 531.0                 # 1/s^2
kd: 0.269                 # dimensionless
feedforward: 0.0          # share of the target's finite-difference velocity added (thesis: PID on the error only)
integral_limit: 2.0       # m/s: bound on |ki * integral| (anti-windup)
max_speed: 6.0            # m/s: bound on the speed command (the robot reaches 3.6 m/s, thesis 2.1)
current_margin: 1.0e-6    # A: the QP keeps commanded currents this far inside [i_min, i_max]
force_weight: 1.0e4       # QP weight of a change of the net cable force (vs. |correction|^2, rps^2)
pose_noise_std: 0.0       # m: Gaussian error of the pose estimate, per axis (robustness tests)
pose_bias: null           # m: constant error of the pose estimate (dof coordinates), or null
known_faults: false       # drop broken and stuck cables (the env's fault_kind) from the Jacobian and the QP
