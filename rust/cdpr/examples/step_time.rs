//! Single-env step time of the core, per shipped robot (no Python involved).
//!
//! cargo run --release -p cdpr --example step_time
//!
//! Prints one JSON object per robot: the median over 7 repeats of the mean wall time of
//! one control step (10 integration sub-steps, the per-step checks as configured,
//! observation, reward), with random actions in [-0.1, 0.1] and episodes reset when they
//! end.

mod common;

use std::sync::Arc;

use cdpr::{shipped, Robot};
use common::{mean_step_time, random_actions, spread};

const REPEATS: usize = 7;

fn main() {
    let robots: Vec<_> = shipped::names()
        .into_iter()
        .map(|name| {
            let robot = Robot::new(shipped::load(name, None).expect("shipped config")).expect("valid robot");
            (name, Arc::new(robot))
        })
        .collect();
    let mut samples: Vec<Vec<f64>> = vec![Vec::new(); robots.len()];
    // Interleave robots inside each repeat so machine noise affects all alike.
    for _ in 0..REPEATS {
        for (i, (_, robot)) in robots.iter().enumerate() {
            samples[i].push(mean_step_time(robot, &random_actions(robot.n_cables())));
        }
    }
    for ((name, robot), s) in robots.iter().zip(samples) {
        let (median, min, max) = spread(&s);
        println!(
            "{{\"robot\": \"{name}\", \"cables\": {}, \"substeps\": {}, \"step_us_median\": {:.3}, \"step_us_min\": {:.3}, \"step_us_max\": {:.3}}}",
            robot.n_cables(),
            robot.config.substeps,
            median * 1e6,
            min * 1e6,
            max * 1e6
        );
    }
}
