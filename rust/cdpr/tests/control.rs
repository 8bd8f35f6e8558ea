//! The PID baseline (control.rs): tracking, current limits, the tension QP, the pose
//! error options, and its errors.

mod common;

use std::sync::Arc;

use cdpr::control::ControlError;
use cdpr::kinematics::jacobian;
use cdpr::robot::axes;
use cdpr::{Env, EnvOptions, PidConfig, PidController, RewardMode, Robot, TrajectoryKind, Vec3};
use common::{arc_robot, ROBOTS};

/// Mean tracking error of the shipped PID on cdpr4's spiral with j_max 12 is below this
/// (measured: 0.0161 m with the shipped gains, configs/controllers/pid.yaml).
const SPIRAL12_MEAN_ERROR_BOUND_M: f64 = 0.018;

fn pid(robot: &Arc<Robot>, overrides: Option<&str>) -> PidController {
    let value: Option<serde_norway::Value> = overrides.map(|o| serde_norway::from_str(o).expect("override YAML"));
    let config = PidConfig::shipped(value.as_ref()).expect("pid config");
    PidController::new(Arc::clone(robot), config, 7).expect("pid")
}

fn env(robot: &Arc<Robot>, trajectory: TrajectoryKind) -> Env {
    let options = EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles: 1000, seed: 0 };
    Env::new(Arc::clone(robot), options, None).expect("env")
}

/// Per-step tracking errors of one episode; checks on every step that the commanded
/// currents lie within the limits and that the env did not have to saturate them.
fn episode(robot: &Arc<Robot>, controller: &mut PidController, trajectory: TrajectoryKind) -> Vec<f64> {
    let mut env = env(robot, trajectory);
    env.reset(Some(0)).expect("reset");
    controller.reset(Some(0));
    let [i_min, i_max] = robot.config.motor.current_limits;
    let mut actions = vec![0.0; robot.n_cables()];
    let mut errors = Vec::new();
    loop {
        let out = env.outputs();
        controller.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).expect("act");
        for (k, i) in controller.commanded_current().iter().enumerate() {
            assert!((i_min..=i_max).contains(i), "step {}: cable {k} commanded {i} A", errors.len());
        }
        let out = env.step(&actions).expect("step");
        assert!(out.saturated.iter().all(|s| !s), "step {}: the env saturated a PID command", errors.len());
        assert!(!out.terminated, "{}: the end effector left the workspace", robot.config.name);
        errors.push(out.tracking_error);
        if out.truncated {
            return errors;
        }
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn tracks_the_real_robot_safe_spiral_on_cdpr4_within_the_current_limits() {
    let robot = arc_robot("cdpr4", Some("trajectories: {spiral: {j_max: 12}}"));
    let mut controller = pid(&robot, None);
    let errors = episode(&robot, &mut controller, TrajectoryKind::Spiral);
    let mean_error = mean(&errors);
    println!("cdpr4 spiral j_max 12: mean tracking error {mean_error:.5} m over {} steps", errors.len());
    assert_eq!(errors.len(), 960);
    assert!(mean_error < SPIRAL12_MEAN_ERROR_BOUND_M, "mean error {mean_error} m");
    assert_eq!(controller.qp_fallbacks(), 0);
}

#[test]
fn holds_a_fixed_target_on_every_shipped_robot_without_code_changes() {
    for name in ROBOTS {
        let robot = arc_robot(name, Some("trajectories: {noisy_fixed: {amplitude: 0.0}}"));
        let mut controller = pid(&robot, None);
        let errors = episode(&robot, &mut controller, TrajectoryKind::NoisyFixed);
        let settled = mean(&errors[500..]);
        println!("{name}: mean error over the last 5 s {settled:.2e} m");
        assert!(settled < 1e-3, "{name}: {settled} m");
    }
}

#[test]
fn a_pose_bias_moves_the_end_effector_by_minus_the_bias() {
    let robot = arc_robot("cdpr4", Some("trajectories: {noisy_fixed: {amplitude: 0.0}}"));
    let mut controller = pid(&robot, Some("pose_bias: [0.02, -0.01]"));
    let mut env = env(&robot, TrajectoryKind::NoisyFixed);
    env.reset(Some(0)).expect("reset");
    let mut actions = vec![0.0; 4];
    for _ in 0..800 {
        let out = env.outputs();
        controller.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).expect("act");
        env.step(&actions).expect("step");
    }
    let out = env.outputs();
    // The PID drives its (biased) estimate onto the target: X + bias = target.
    let offset = out.ee_position - out.target_position;
    assert!((offset - Vec3::new(-0.02, 0.0, 0.01)).norm() < 1e-3, "offset {offset:?}");
    assert!((controller.pose_estimate() - out.ee_position - Vec3::new(0.02, 0.0, -0.01)).norm() < 1e-9);
}

#[test]
fn pose_noise_is_seeded_and_reaches_the_estimate() {
    let robot = arc_robot("cdpr8", None);
    let env = env(&robot, TrajectoryKind::Cardioid);
    let mut env = env;
    env.reset(Some(0)).expect("reset");
    let out = env.outputs();
    let mut estimates = Vec::new();
    for seed in [1, 1, 2] {
        let mut controller = pid(&robot, Some("pose_noise_std: 0.01"));
        controller.reset(Some(seed));
        let mut actions = vec![0.0; 8];
        controller.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).expect("act");
        estimates.push(controller.pose_estimate());
    }
    assert_eq!(estimates[0], estimates[1], "same seed, same noise");
    assert_ne!(estimates[0], estimates[2], "another seed, other noise");
    let deviation = (estimates[0] - out.ee_position).norm();
    assert!(deviation > 1e-4 && deviation < 0.1, "noise of 1 cm per axis moved the estimate by {deviation} m");
}

#[test]
fn at_rest_the_qp_adds_internal_tension_only() {
    // On target and at rest the PID asks for no motion; the currents must still reach
    // i_min, and the correction must not push the end effector: sum_k i_k n_k = 0, up to
    // the force term being a penalty (weight 1e4) rather than a hard constraint.
    for name in ROBOTS {
        let robot = arc_robot(name, None);
        let mut controller = pid(&robot, None);
        let x = robot.start;
        let mut lengths = vec![0.0; robot.n_cables()];
        cdpr::kinematics::cable_lengths(&robot, &x, &mut lengths);
        let mut actions = vec![0.0; robot.n_cables()];
        controller.act(&lengths, &vec![0.0; robot.n_cables()], &x, &mut actions).expect("act");
        let currents = controller.commanded_current();
        let [i_min, _] = robot.config.motor.current_limits;
        assert!(currents.iter().all(|i| *i >= i_min), "{name}: {currents:?}");
        let j = jacobian(&robot, &x);
        for c in 0..axes(robot.dof).len() {
            let force: f64 = (0..robot.n_cables()).map(|k| j[(k, c)] * currents[k]).sum();
            assert!(force.abs() < 1e-3, "{name}: the correction pushes along axis {c}: {force} A");
        }
    }
}

#[test]
fn bad_settings_name_the_field() {
    let robot = arc_robot("cdpr4", None);
    let cases = [
        ("kq: 1.0", "kq"),
        ("kp: -1.0", "kp"),
        ("max_speed: 0.0", "max_speed"),
        ("ki: .nan", "ki"),
        ("pose_bias: [0.1, 0.2, 0.3]", "pose_bias"),
        ("current_margin: 3.0", "current_margin"),
    ];
    for (overrides, field) in cases {
        let value: serde_norway::Value = serde_norway::from_str(overrides).expect("yaml");
        let result = PidConfig::shipped(Some(&value)).and_then(|c| PidController::new(Arc::clone(&robot), c, 0));
        let error = result.expect_err(overrides).to_string();
        assert!(error.contains(field), "{overrides}: {error}");
    }
}

#[test]
fn bad_measurements_are_errors_not_panics() {
    let robot = arc_robot("cdpr4", None);
    let mut controller = pid(&robot, None);
    let x = robot.start;
    let mut actions = vec![0.0; 4];
    let lengths = [3.0, 3.0, 3.0, 3.0];
    let cases: [(&[f64], &[f64], Vec3); 4] = [
        (&lengths[..3], &[0.0; 4], x),
        (&lengths, &[0.0; 3], x),
        (&[3.0, f64::NAN, 3.0, 3.0], &[0.0; 4], x),
        (&lengths, &[0.0, 0.0, f64::INFINITY, 0.0], x),
    ];
    for (lengths, speeds, target) in cases {
        let error = controller.act(lengths, speeds, &target, &mut actions).expect_err("bad measurement");
        assert!(matches!(error, ControlError::Measurement(_)), "{error}");
    }
    let error = controller.act(&lengths, &[0.0; 4], &Vec3::new(f64::NAN, 0.0, 1.0), &mut actions).expect_err("nan");
    assert!(error.to_string().contains("target"), "{error}");
}
