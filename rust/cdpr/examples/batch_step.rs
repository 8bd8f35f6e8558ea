//! Step a batch of one shipped robot and report its speed (no Python involved).
//!
//! cargo run --release -p cdpr --example batch_step -- [robot] [num_envs] [steps] [threads]
//!
//! Defaults: cdpr4, 1024 envs, 200 steps, rayon's default thread count (`0` asks for it
//! explicitly; `1` steps in the calling thread). Random trajectory, collaborative reward,
//! observation noise on, episodes of 1000 steps auto-reset, actions near the static hold
//! with noise. Prints one JSON object. `benchmarks/core_instructions.py` runs this binary
//! under callgrind to count instructions per env-step.

use std::sync::Arc;
use std::time::Instant;

use cdpr::{shipped, Batch, BatchOptions, EnvOptions, RewardMode, Robot, TrajectoryKind};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let name = arg(0, "cdpr4");
    let num_envs: usize = arg(1, "1024").parse().expect("num_envs: a positive integer");
    let steps: usize = arg(2, "200").parse().expect("steps: a positive integer");
    let threads: usize = arg(3, "0").parse().expect("threads: 0 (default) or a positive integer");
    let robot = Arc::new(Robot::new(shipped::load(&name, None).expect("shipped robot")).expect("valid robot"));
    let options = EnvOptions {
        reward_mode: RewardMode::Collaborative,
        trajectory: TrajectoryKind::Random,
        max_cycles: 1000,
        seed: 0,
    };
    let batch_options = BatchOptions { num_envs, auto_reset: true, num_threads: (threads > 0).then_some(threads) };
    let mut batch = Batch::new(Arc::clone(&robot), options, batch_options, None).expect("batch");
    batch.reset(None).expect("reset");
    let n = robot.n_cables();
    let hold: Vec<f32> = batch.outputs().set_speed()[..n].iter().map(|u| (u / 50.0) as f32).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // A few distinct action arrays, prepared before timing.
    let actions: Vec<Vec<f32>> =
        (0..8).map(|_| (0..num_envs * n).map(|j| hold[j % n] + rng.random_range(-0.02..0.02)).collect()).collect();
    let start = Instant::now();
    for s in 0..steps {
        batch.step(&actions[s % actions.len()]).expect("step");
    }
    let seconds = start.elapsed().as_secs_f64();
    let env_steps = (num_envs * steps) as f64;
    println!(
        "{{\"robot\": \"{name}\", \"cables\": {n}, \"num_envs\": {num_envs}, \"steps\": {steps}, \"threads\": {threads}, \
         \"seconds\": {seconds:.6}, \"env_steps_per_s\": {:.1}, \"us_per_env_step\": {:.4}}}",
        env_steps / seconds,
        seconds * 1e6 / env_steps
    );
}
