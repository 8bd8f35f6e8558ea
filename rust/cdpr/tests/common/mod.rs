//! Helpers shared by the integration tests (each test file includes this module).
#![allow(dead_code)]

use std::sync::Arc;

use cdpr::robot::Aabb;
use cdpr::{Robot, Vec3};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Every shipped robot.
pub const ROBOTS: [&str; 4] = ["cdpr4", "cdpr8", "cdpr8_crossed", "cdpr12"];

/// Load a shipped robot, optionally with overrides written as YAML (e.g. "mass: 2.0").
pub fn robot_with(name: &str, overrides: Option<&str>) -> Robot {
    let value: Option<serde_norway::Value> = overrides.map(|o| serde_norway::from_str(o).expect("override YAML"));
    let cfg = cdpr::shipped::load(name, value.as_ref()).unwrap_or_else(|e| panic!("{name}: {e}"));
    Robot::new(cfg).unwrap_or_else(|e| panic!("{name}: {e}"))
}

pub fn robot(name: &str) -> Robot {
    robot_with(name, None)
}

pub fn arc_robot(name: &str, overrides: Option<&str>) -> Arc<Robot> {
    Arc::new(robot_with(name, overrides))
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A uniform random point of `b` (for planar robots the y extent is the single value 0).
pub fn random_point<R: Rng>(rng: &mut R, b: &Aabb) -> Vec3 {
    Vec3::from_fn(|i, _| if b.max[i] > b.min[i] { rng.random_range(b.min[i]..b.max[i]) } else { b.min[i] })
}

/// Cable lengths at `x` as a new vector.
pub fn lengths(robot: &Robot, x: &Vec3) -> Vec<f64> {
    let mut out = vec![0.0; robot.n_cables()];
    cdpr::kinematics::cable_lengths(robot, x, &mut out);
    out
}

/// Set speeds that hold the end effector at rest with cable tensions `tension`:
/// T = (K_c / r) K_motor (u - v) with v = 0, so u = T / tension_per_amp / speed_gain.
pub fn hold_speeds(robot: &Robot, tension: &[f64]) -> Vec<f64> {
    tension.iter().map(|t| t / robot.tension_per_amp / robot.config.motor.speed_gain).collect()
}
