//! What the per-step checks (collisions, wrench feasibility) cost, on cdpr12.
//!
//! cargo run --release -p cdpr --example checks_cost
//!
//! Measures the env's control step with every check off, with every check on (the
//! shipped cdpr12 has no obstacles), and with every check on plus three obstacles (a box,
//! a sphere, a convex hull) placed where cables pass; then each check alone. Termination
//! is by the workspace only in every variant, so that all run the same episodes; random
//! actions in [-0.1, 0.1], episodes reset when they end. Variants alternate inside each
//! of 15 repeats of 20,000 steps; printed (one JSON object per line) are the median step
//! time and the median over repeats of the ratio to "all checks off" in the same repeat
//! (the paired ratio is what machine noise disturbs least).

use std::sync::Arc;
use std::time::Instant;

use cdpr::collision::CollisionModel;
use cdpr::feasibility::WrenchModel;
use cdpr::{shipped, Env, EnvOptions, RewardMode, Robot, TrajectoryKind};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

const STEPS: usize = 20_000;
const REPEATS: usize = 15;

const OFF: &str = "checks: {collisions: false, wrench_feasibility: false, terminate_on: [workspace]}";
const ON: &str = "checks: {terminate_on: [workspace]}";
const OBSTACLES: &str = "obstacles: [{shape: box, min: [0.5, 0.5, 2.3], max: [0.9, 0.9, 2.5]}, \
    {shape: sphere, centre: [5.5, 2.2, 0.5], radius: 0.25}, \
    {shape: convex, points: [[1.0, 2.0, 0.2], [1.4, 2.0, 0.2], [1.2, 2.4, 0.2], [1.2, 2.2, 0.6]]}]";

fn robot(overrides: &str) -> Arc<Robot> {
    let value: serde_norway::Value = serde_norway::from_str(overrides).expect("override YAML");
    Arc::new(Robot::new(shipped::load("cdpr12", Some(&value)).expect("config")).expect("robot"))
}

fn median(mut s: Vec<f64>) -> f64 {
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Mean wall time of one env step over `STEPS` steps, s.
fn time_steps(robot: &Arc<Robot>, actions: &[Vec<f64>]) -> f64 {
    let options = EnvOptions {
        reward_mode: RewardMode::Collaborative,
        trajectory: TrajectoryKind::Random,
        max_cycles: 1000,
        seed: 0,
    };
    let mut env = Env::new(Arc::clone(robot), options, None).expect("env");
    env.reset(Some(0)).expect("reset");
    let start = Instant::now();
    for s in 0..STEPS {
        let out = env.step(&actions[s % actions.len()]).expect("step");
        if out.terminated || out.truncated {
            env.reset(None).expect("reset");
        }
    }
    start.elapsed().as_secs_f64() / STEPS as f64
}

fn main() {
    let variants = [
        ("all checks off", robot(OFF)),
        ("all checks on", robot(ON)),
        ("all checks on, 3 obstacles", robot(&format!("{ON}\n{OBSTACLES}"))),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let actions: Vec<Vec<f64>> = (0..1000).map(|_| (0..12).map(|_| rng.random_range(-0.1..0.1)).collect()).collect();
    let mut samples = vec![Vec::new(); variants.len()];
    for _ in 0..REPEATS {
        for (i, (_, robot)) in variants.iter().enumerate() {
            samples[i].push(time_steps(robot, &actions));
        }
    }
    let off = samples[0].clone();
    for ((name, _), s) in variants.iter().zip(samples) {
        let (lo, hi) = (s.iter().copied().fold(f64::INFINITY, f64::min), s.iter().copied().fold(0.0, f64::max));
        let ratios: Vec<f64> = s.iter().zip(&off).map(|(a, b)| a / b).collect();
        println!(
            "{{\"robot\": \"cdpr12\", \"variant\": \"{name}\", \"step_us_median\": {:.3}, \"step_us_min\": {:.3}, \"step_us_max\": {:.3}, \"vs_off_paired_median\": {:.3}}}",
            median(s.clone()) * 1e6,
            lo * 1e6,
            hi * 1e6,
            median(ratios)
        );
    }

    // Each check alone, at poses along a random walk through the workspace.
    let with_obstacles = &variants[2].1;
    let mut poses = Vec::with_capacity(10_000);
    let mut x = with_obstacles.start;
    for _ in 0..10_000 {
        for axis in 0..3 {
            x[axis] = (x[axis] + rng.random_range(-0.05..0.05))
                .clamp(with_obstacles.target_box.min[axis], with_obstacles.target_box.max[axis]);
        }
        poses.push(x);
    }
    let time_check = |name: &str, robot: &Arc<Robot>, check: &mut dyn FnMut(&cdpr::Vec3) -> bool| {
        let mut s = Vec::new();
        let mut hits = 0;
        for _ in 0..REPEATS {
            let start = Instant::now();
            for p in &poses {
                hits += usize::from(check(p));
            }
            s.push(start.elapsed().as_secs_f64() / poses.len() as f64);
        }
        println!(
            "{{\"robot\": \"{}\", \"check\": \"{name}\", \"ns_median\": {:.0}, \"hits\": {}}}",
            robot.config.name,
            median(s) * 1e9,
            hits / REPEATS
        );
    };
    let plain = &variants[1].1;
    let mut collision = CollisionModel::new(plain).expect("model");
    time_check("collisions (no obstacles)", plain, &mut |p| collision.check(p).any());
    let mut collision = CollisionModel::new(with_obstacles).expect("model");
    time_check("collisions (3 obstacles)", with_obstacles, &mut |p| collision.check(p).any());
    let mut wrench = WrenchModel::new(plain);
    time_check("wrench feasibility (hyperplane shifting)", plain, &mut |p| wrench.check(p).feasible);
}
