//! The full PID suite of docs/results.md (cdpr4, cdpr8, cdpr12 x 4 masses x spiral,
//! cardioid, insect, noisy_fixed: 48 runs) in the core alone, run by run (a single env and
//! a single PID, the harness before batching) and as one `BatchGroup` (every run a row,
//! `run_pid_episodes`), alternately.
//!
//! cargo run --release -p cdpr --example pid_suite [REPEATS]
//!
//! The group runs on rayon's global pool: set RAYON_NUM_THREADS to compare thread counts.
//! Prints one JSON object per repeat (seconds of each variant and their control steps) and
//! checks that both give the same tracking errors.

use std::sync::Arc;
use std::time::Instant;

use cdpr::group::BatchGroup;
use cdpr::outputs::FieldData;
use cdpr::{
    shipped, Batch, BatchOptions, Env, EnvOptions, PidBatch, PidConfig, PidController, RewardMode, Robot,
    TrajectoryKind,
};

const ROBOTS: [&str; 3] = ["cdpr4", "cdpr8", "cdpr12"];
const MASSES: [f64; 4] = [0.5, 1.0, 1.45, 2.0];
const TRAJECTORIES: [TrajectoryKind; 4] =
    [TrajectoryKind::Spiral, TrajectoryKind::Cardioid, TrajectoryKind::Insect, TrajectoryKind::NoisyFixed];

/// The suite's runs: robot, options (a path's whole length, 1000 steps otherwise).
fn runs() -> Vec<(Arc<Robot>, EnvOptions)> {
    let mut runs = Vec::new();
    for name in ROBOTS {
        for mass in MASSES {
            let overrides: serde_norway::Value = serde_norway::from_str(&format!("mass: {mass}")).expect("override");
            let robot = Arc::new(Robot::new(shipped::load(name, Some(&overrides)).expect("config")).expect("robot"));
            for trajectory in TRAJECTORIES {
                let options =
                    EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles: 1000, seed: 0 };
                let probe = Env::new(Arc::clone(&robot), options.clone(), None).expect("env");
                let max_cycles = probe.trajectory().path().map_or(1000, |p| p.len() - 1);
                runs.push((Arc::clone(&robot), EnvOptions { max_cycles, ..options }));
            }
        }
    }
    runs
}

fn pid(robot: &Arc<Robot>) -> PidController {
    PidController::new(Arc::clone(robot), PidConfig::shipped(None).expect("pid config"), 0).expect("pid")
}

/// Run by run; returns each run's tracking errors.
fn one_by_one(runs: &[(Arc<Robot>, EnvOptions)]) -> Vec<Vec<f64>> {
    runs.iter()
        .map(|(robot, options)| {
            let mut env = Env::new(Arc::clone(robot), options.clone(), None).expect("env");
            let mut pid = pid(robot);
            let mut actions = vec![0.0; robot.n_cables()];
            env.reset(Some(0)).expect("reset");
            let mut errors = Vec::new();
            loop {
                let out = env.outputs();
                pid.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).expect("act");
                let out = env.step(&actions).expect("step");
                errors.push(out.tracking_error);
                if out.terminated || out.truncated {
                    return errors;
                }
            }
        })
        .collect()
}

/// All runs as rows of one group; returns each run's tracking errors.
fn grouped(runs: &[(Arc<Robot>, EnvOptions)]) -> Vec<Vec<f64>> {
    let mut group = BatchGroup::new(&["tracking_error"]).expect("group");
    for (robot, options) in runs {
        let batch_options = BatchOptions { num_envs: 1, auto_reset: false, num_threads: Some(1) };
        let batch = Batch::new(Arc::clone(robot), options.clone(), batch_options, None).expect("batch");
        group.push(batch, Some(PidBatch::new(vec![pid(robot)]).expect("pids"))).expect("push");
    }
    group.reset(&vec![&[0_u64][..]; runs.len()]).expect("reset");
    group.run_pid_episodes().expect("run");
    (0..runs.len())
        .map(|k| match group.histories(k)[0].fields().next() {
            Some((_, FieldData::F64(errors))) => errors.to_vec(),
            _ => unreachable!("tracking_error is recorded, as f64"),
        })
        .collect()
}

fn main() {
    let repeats: usize = std::env::args().nth(1).map_or(3, |r| r.parse().expect("REPEATS: a number"));
    let runs = runs();
    for _ in 0..repeats {
        let start = Instant::now();
        let alone = one_by_one(&runs);
        let alone_s = start.elapsed().as_secs_f64();
        let start = Instant::now();
        let together = grouped(&runs);
        let group_s = start.elapsed().as_secs_f64();
        assert_eq!(alone, together, "the group's runs differ from the single runs");
        let steps: usize = alone.iter().map(Vec::len).sum();
        println!(
            "{{\"runs\": {}, \"steps\": {steps}, \"one_by_one_s\": {alone_s:.3}, \"group_s\": {group_s:.3}}}",
            runs.len()
        );
    }
}
