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

mod common;

use std::sync::Arc;
use std::time::Instant;

use cdpr::collision::CollisionModel;
use cdpr::feasibility::WrenchModel;
use cdpr::{shipped, Robot};
use common::{mean_step_time, median, random_actions, spread};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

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

fn main() {
    let variants = [
        ("all checks off", robot(OFF)),
        ("all checks on", robot(ON)),
        ("all checks on, 3 obstacles", robot(&format!("{ON}\n{OBSTACLES}"))),
    ];
    let actions = random_actions(12);
    let mut samples = vec![Vec::new(); variants.len()];
    for _ in 0..REPEATS {
        for (i, (_, robot)) in variants.iter().enumerate() {
            samples[i].push(mean_step_time(robot, &actions));
        }
    }
    let off = samples[0].clone();
    for ((name, _), s) in variants.iter().zip(samples) {
        let (mid, lo, hi) = spread(&s);
        let ratios: Vec<f64> = s.iter().zip(&off).map(|(a, b)| a / b).collect();
        println!(
            "{{\"robot\": \"cdpr12\", \"variant\": \"{name}\", \"step_us_median\": {:.3}, \"step_us_min\": {:.3}, \"step_us_max\": {:.3}, \"vs_off_paired_median\": {:.3}}}",
            mid * 1e6,
            lo * 1e6,
            hi * 1e6,
            median(ratios)
        );
    }

    // Each check alone, at poses along a random walk through the workspace.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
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
