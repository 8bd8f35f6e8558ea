//! Helpers shared by the integration tests (each test file includes this module).
#![allow(dead_code)]

use std::sync::Arc;

use cdpr::actuator::saturate;
use cdpr::dynamics::EeState;
use cdpr::robot::Aabb;
use cdpr::statics::tension_distribution;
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

/// Control steps in the 1 s of the integrators' convergence contract (dt = 0.01 s).
pub const STEPS: usize = 100;

/// A 1 s window of a path (the j_max = 24 spiral in the tests) starting at path index
/// `first`, and the state the end effector starts in: on the path with the path's
/// velocity (central difference), so that a controller tracks from the first step.
pub struct Window {
    pub targets: Vec<Vec3>,
    pub start: EeState,
    /// The path's acceleration at the start (central second difference), m/s^2.
    pub acceleration: Vec3,
}

pub fn window(path: &[Vec3], first: usize, dt: f64) -> Window {
    let targets = path[first..=first + STEPS].to_vec();
    let (velocity, acceleration) = if first == 0 {
        (Vec3::zeros(), Vec3::zeros()) // the env starts the spiral at rest, so do we
    } else {
        let (a, b, c) = (path[first - 1], path[first], path[first + 1]);
        ((c - a) / (2.0 * dt), (c - 2.0 * b + a) / (dt * dt))
    };
    Window { start: EeState { position: targets[0], velocity }, acceleration, targets }
}

/// Tensions that produce m a(start) at the window's start pose (or, where the winches
/// cannot supply it, as for cdpr4 at 2 kg, that hold it), and whether that fallback was used.
pub fn feed_forward(robot: &Robot, w: &Window) -> (Vec<f64>, bool) {
    let required = w.acceleration * robot.mass();
    match tension_distribution(robot, &w.start.position, &required) {
        Ok(t) => (t, false),
        Err(_) => {
            (tension_distribution(robot, &w.start.position, &Vec3::zeros()).expect("the start can be held"), true)
        }
    }
}

/// The test controller of the integrator contracts, per cable:
/// u = u_ff + beta (L - L_target) / tau - beta dL_target/dt, with beta = 1 / (2 pi r),
/// tau = 0.05 s and u_ff feed-forward set speeds; then the env's current saturation
/// (eq. 3.4-3.6) with the measured winding speed `winding`, so every command is one the
/// real winch could receive. Returns the applied set speeds and how many were saturated.
pub fn cable_length_command(
    robot: &Robot,
    u_ff: &[f64],
    position: &Vec3,
    now: Vec3,
    next: Vec3,
    winding: &[f64],
) -> (Vec<f64>, usize) {
    let motor = &robot.config.motor;
    let (dt, beta, tau) = (robot.config.dt, robot.rps_per_mps, 0.05);
    let (l, l_now, l_next) = (lengths(robot, position), lengths(robot, &now), lengths(robot, &next));
    let mut saturated = 0;
    let u = (0..robot.n_cables())
        .map(|k| {
            let wanted = u_ff[k] + beta * (l[k] - l_next[k]) / tau - beta * (l_next[k] - l_now[k]) / dt;
            let sat = saturate(motor, (wanted / motor.speed_limit).clamp(-1.0, 1.0), winding[k]);
            saturated += usize::from(sat.saturated);
            sat.applied
        })
        .collect();
    (u, saturated)
}

/// Largest distance between corresponding points of two trajectories, m.
pub fn max_difference(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

/// The hold set speeds of `tension` modulated by +-20 % sinusoids (0.5 s period, a
/// different phase per cable) over `STEPS` control steps: an input that moves the end
/// effector by millimetres and keeps every cable taut.
pub fn taut_input(robot: &Robot, tension: &[f64]) -> Vec<Vec<f64>> {
    let hold = hold_speeds(robot, tension);
    let n = robot.n_cables();
    (0..STEPS)
        .map(|s| {
            (0..n)
                .map(|k| {
                    let phase = 2.0 * std::f64::consts::PI * (s as f64 / 50.0 + k as f64 / n as f64);
                    hold[k] * (1.0 + 0.2 * phase.sin())
                })
                .collect()
        })
        .collect()
}
