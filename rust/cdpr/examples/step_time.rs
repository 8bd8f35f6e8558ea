//! Single-env step time of the core, per shipped robot (no Python involved).
//!
//! cargo run --release -p cdpr --example step_time
//!
//! Prints one JSON object per robot: the median over 7 repeats of the mean wall time of
//! one control step (10 integration sub-steps, observation, reward), with random
//! actions in [-0.1, 0.1] and episodes reset when they end.

use std::sync::Arc;
use std::time::Instant;

use cdpr::{shipped, Env, EnvOptions, RewardMode, Robot, TrajectoryKind};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

const STEPS: usize = 20_000;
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
            let options = EnvOptions {
                reward_mode: RewardMode::Collaborative,
                trajectory: TrajectoryKind::Random,
                max_cycles: 1000,
                seed: 0,
            };
            let mut env = Env::new(Arc::clone(robot), options, None).expect("env");
            env.reset(Some(0)).expect("reset");
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let actions: Vec<Vec<f64>> =
                (0..1000).map(|_| (0..robot.n_cables()).map(|_| rng.random_range(-0.1..0.1)).collect()).collect();
            let start = Instant::now();
            for s in 0..STEPS {
                let out = env.step(&actions[s % actions.len()]).expect("step");
                if out.terminated || out.truncated {
                    env.reset(None).expect("reset");
                }
            }
            samples[i].push(start.elapsed().as_secs_f64() / STEPS as f64);
        }
    }
    for ((name, robot), mut s) in robots.iter().zip(samples) {
        s.sort_by(f64::total_cmp);
        let median = s[s.len() / 2];
        println!(
            "{{\"robot\": \"{name}\", \"cables\": {}, \"substeps\": {}, \"step_us_median\": {:.3}, \"step_us_min\": {:.3}, \"step_us_max\": {:.3}}}",
            robot.n_cables(),
            robot.config.substeps,
            median * 1e6,
            s[0] * 1e6,
            s[s.len() - 1] * 1e6
        );
    }
}
