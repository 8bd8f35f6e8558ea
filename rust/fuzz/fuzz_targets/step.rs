//! Any sequence of actions (raw f64 bit patterns: NaN, inf, huge, subnormal) on every
//! shipped robot: non-finite actions are refused, finite ones step, and every output of
//! a running env stays finite with observations in [-1, 1].
#![no_main]

use std::sync::Arc;

use cdpr::{Env, EnvOptions, RewardMode, Robot, TrajectoryKind};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else { return };
    let names = cdpr::shipped::names();
    let name = names[which as usize % names.len()];
    let robot = Arc::new(Robot::new(cdpr::shipped::load(name, None).unwrap()).unwrap());
    let options = EnvOptions { reward_mode: RewardMode::Collaborative, trajectory: TrajectoryKind::Random, max_cycles: 200, seed: which as u64 };
    let mut env = Env::new(robot.clone(), options, None).unwrap();
    env.reset(None).unwrap();
    let n = robot.n_cables();
    let values: Vec<f64> = rest.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    for actions in values.chunks_exact(n) {
        match env.step(actions) {
            Err(_) => assert!(actions.iter().any(|a| !a.is_finite()), "finite actions refused"),
            Ok(out) => {
                assert!(out.observation.iter().all(|o| o.is_finite() && o.abs() <= 1.0));
                assert!(out.reward.iter().all(|r| r.is_finite()) && out.tracking_error.is_finite());
                if out.terminated || out.truncated {
                    env.reset(None).unwrap();
                }
            }
        }
    }
});
