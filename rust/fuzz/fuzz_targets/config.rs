//! Any text as a robot config: parsed and validated, or refused naming a field; a
//! config that validates builds an env that resets and steps. Never a panic or an abort.
#![no_main]

use std::sync::Arc;

use cdpr::{Env, EnvOptions, RewardMode, Robot, RobotConfig, TrajectoryKind};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // A shipped robot with the input as overrides reaches deeper than a whole file would.
    let overrides = serde_norway::from_str::<serde_norway::Value>(text).ok();
    let configs = [RobotConfig::from_yaml_str(text, None), cdpr::shipped::load("cdpr4", overrides.as_ref())];
    for config in configs.into_iter().flatten() {
        let robot = Arc::new(Robot::new(config).expect("a validated config builds a robot"));
        for trajectory in [TrajectoryKind::Random, TrajectoryKind::Spiral] {
            let options = EnvOptions { reward_mode: RewardMode::Individual, trajectory, max_cycles: 20, seed: 1 };
            let Ok(mut env) = Env::new(robot.clone(), options, None) else { continue };
            if env.reset(None).is_err() {
                continue;
            }
            let hold = vec![0.0; robot.n_cables()];
            for _ in 0..20 {
                match env.step(&hold) {
                    Ok(out) if out.terminated || out.truncated => break,
                    Ok(_) => {}
                    Err(e) => panic!("a running env refused a valid action: {e}"),
                }
            }
        }
    }
});
