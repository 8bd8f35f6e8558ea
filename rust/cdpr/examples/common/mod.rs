//! Shared set-up of the single-env timing examples (`step_time`, `checks_cost`).

use std::sync::Arc;
use std::time::Instant;

use cdpr::{Env, EnvOptions, RewardMode, Robot, TrajectoryKind};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Control steps per timed sample.
pub const STEPS: usize = 20_000;

/// 1000 action vectors of `n_cables` random actions in [-0.1, 0.1] (seed 1).
pub fn random_actions(n_cables: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..1000).map(|_| (0..n_cables).map(|_| rng.random_range(-0.1..0.1)).collect()).collect()
}

/// Mean wall time of one `Env::step` over [`STEPS`] steps, s: random trajectory,
/// collaborative reward, episodes of 1000 steps reset (without a seed) when they end.
pub fn mean_step_time(robot: &Arc<Robot>, actions: &[Vec<f64>]) -> f64 {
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

/// Median of `samples` (the upper one of an even count).
pub fn median(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// (median, min, max) of `samples`.
pub fn spread(samples: &[f64]) -> (f64, f64, f64) {
    let min = samples.iter().copied().fold(f64::INFINITY, f64::min);
    let max = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (median(samples.to_vec()), min, max)
}
