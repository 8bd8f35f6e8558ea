//! Property tests (proptest): config validation, kinematics round trips and step
//! invariants over generated inputs. Whatever the input, the core answers with a value or
//! an error naming a field, never a panic; a running env's outputs stay finite and in
//! their bounds. The generator's seed is fixed, so every run (CI's too) checks the same
//! cases; `PROPTEST_CASES=10000` checks more locally.

mod common;

use std::sync::Arc;

use cdpr::kinematics::forward_kinematics;
use cdpr::{Env, EnvOptions, RewardMode, RobotConfig, TrajectoryKind};
use common::{lengths, robot, ROBOTS};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// Keys of the cdpr4 config that overrides may set, with the shape of their value.
const NUMBER_KEYS: [&str; 14] = [
    "mass",
    "dt",
    "substeps",
    "gravity",
    "cable_radius",
    "obs_noise",
    "length_scale",
    "reward_scale",
    "speed_limit",
    "trajectories.spiral.j_max",
    "trajectories.spiral.period",
    "trajectories.cardioid.duration",
    "trajectories.noisy_fixed.hold_steps",
    "randomize.anchor_error",
];

/// Numbers that break naive code: zero, negatives, huge and tiny values, NaN and inf.
fn awkward_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-1.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1.0e300),
        Just(-1.0e300),
        Just(2.0_f64.powi(31)),
        Just(2.0_f64.powi(64)),
        Just(1.0e-300),
        -1.0e6..1.0e6_f64,
        0.0..10.0_f64,
    ]
}

/// `key` (dotted) = `value` as a YAML override mapping.
fn nested(key: &str, value: serde_norway::Value) -> serde_norway::Value {
    key.rsplit('.').fold(value, |inner, part| {
        let mut map = serde_norway::Mapping::new();
        map.insert(serde_norway::Value::from(part), inner);
        serde_norway::Value::Mapping(map)
    })
}

fn options(trajectory: TrajectoryKind) -> EnvOptions {
    EnvOptions { reward_mode: RewardMode::Individual, trajectory, max_cycles: 30, seed: 3 }
}

proptest! {
    #![proptest_config(Config {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(256),
        rng_seed: RngSeed::Fixed(20261215),
        failure_persistence: None,
        ..Config::default()
    })]

    /// Any number for any numeric key: a config (then an env that builds or errors) or an
    /// error naming a field; never a panic, never an env that cannot step.
    #[test]
    fn any_number_in_any_field_validates_or_names_the_field(key in 0..NUMBER_KEYS.len(), x in awkward_number()) {
        let key = NUMBER_KEYS[key];
        let value = if x.fract() == 0.0 && x.abs() < 1.0e18 && !key.ends_with("anchor_error") {
            serde_norway::Value::from(x as i64)
        } else {
            serde_norway::Value::from(x)
        };
        match cdpr::shipped::load("cdpr4", Some(&nested(key, value))) {
            Err(e) => prop_assert!(!e.field.is_empty() && !e.message.is_empty()),
            Ok(config) => {
                let robot = Arc::new(cdpr::Robot::new(config).unwrap());
                for kind in [TrajectoryKind::Random, TrajectoryKind::Spiral] {
                    if let Ok(mut env) = Env::new(robot.clone(), options(kind), None) {
                        if env.reset(None).is_ok() {
                            let out = env.step(&[0.0; 4]).unwrap();
                            prop_assert!(out.observation.iter().all(|o| o.is_finite()));
                        }
                    }
                }
            }
        }
    }

    /// Arbitrary YAML text never panics the parser: it parses and validates, or names a field.
    #[test]
    fn any_text_is_parsed_or_refused(text in "\\PC{0,200}") {
        if let Err(e) = RobotConfig::from_yaml_str(&text, None) {
            prop_assert!(!e.field.is_empty());
        }
    }

    /// FK(IK(X)) = X at any pose of any robot's target box.
    #[test]
    fn forward_kinematics_inverts_inverse_kinematics(robot_index in 0..ROBOTS.len(), u in prop::array::uniform3(0.0..1.0_f64)) {
        let robot = robot(ROBOTS[robot_index]);
        let b = robot.target_box;
        let x = b.min + (b.max - b.min).component_mul(&cdpr::Vec3::from(u));
        let fk = forward_kinematics(&robot, &lengths(&robot, &x)).unwrap();
        prop_assert!((fk - x).norm() < 1e-8, "FK(IK({:?})) = {:?}", x, fk);
    }

    /// Whatever finite actions a controller sends (huge ones included), every output of a
    /// running env is finite, observations stay in [-1, 1], set speeds within their limit
    /// and tensions non-negative.
    #[test]
    fn stepping_with_any_actions_keeps_outputs_finite_and_bounded(
        robot_index in 0..ROBOTS.len(),
        actions in prop::collection::vec(prop_oneof![-2.0..2.0_f64, Just(1.0e300), Just(-1.0e300)], 30 * 12),
    ) {
        let robot = Arc::new(robot(ROBOTS[robot_index]));
        let n = robot.n_cables();
        let mut env = Env::new(robot.clone(), options(TrajectoryKind::Random), None).unwrap();
        env.reset(None).unwrap();
        for step in 0..30 {
            let out = env.step(&actions[step * 12..step * 12 + n]).unwrap();
            prop_assert!(out.observation.iter().all(|o| o.is_finite() && o.abs() <= 1.0));
            prop_assert!(out.reward.iter().all(|r| r.is_finite()));
            // Saturation holds the current within its limits at the speed of time t; the
            // current measured after the step (at the new speed) is only finite.
            prop_assert!(out.current.iter().all(|i| i.is_finite()));
            prop_assert!(out.set_speed.iter().all(|u| u.abs() <= robot.config.motor.speed_limit + 1e-9));
            prop_assert!(out.tension.iter().all(|t| t.is_finite() && *t >= 0.0));
            prop_assert!(out.action.iter().all(|a| a.abs() <= 1.0));
            prop_assert!(out.tracking_error.is_finite());
            if out.terminated || out.truncated {
                break;
            }
        }
    }
}
