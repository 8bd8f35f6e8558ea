//! The batch (docs/architecture.md): the same physics as the single env, env by env;
//! reproducibility across thread counts; auto-reset; errors that step no env.

mod common;

use std::sync::Arc;

use cdpr::batch::env_seed;
use cdpr::{
    Batch, BatchError, BatchOptions, Env, EnvError, EnvOptions, ObservationLayout, OutputsRef, RewardMode, Robot,
    TrajectoryKind,
};
use common::{arc_robot, rng};
use rand::Rng;

fn options(reward_mode: RewardMode, trajectory: TrajectoryKind, max_cycles: usize, seed: u64) -> EnvOptions {
    EnvOptions { reward_mode, trajectory, max_cycles, seed }
}

fn batch(robot: &Arc<Robot>, options: EnvOptions, num_envs: usize, auto_reset: bool, threads: Option<usize>) -> Batch {
    Batch::new(robot.clone(), options, BatchOptions { num_envs, auto_reset, num_threads: threads }, None).unwrap()
}

/// Near-hold actions with noise, so that episodes run and differ between envs.
fn actions(robot: &Robot, out: OutputsRef<'_>, noise: &mut impl Rng) -> Vec<f64> {
    out.set_speed.iter().map(|u| u / robot.config.motor.speed_limit + noise.random_range(-0.05..0.05)).collect()
}

/// Env i of a batch seeded s steps exactly as a single env seeded env_seed(s, i) given the
/// same actions, across auto-resets (short episodes, observation noise on, both reward
/// modes, a random and a fixed trajectory, both dynamics models; the per-step checks'
/// results are part of the outputs compared).
#[test]
fn each_env_of_a_batch_matches_a_single_env() {
    let cases = [
        ("cdpr4", None, RewardMode::Collaborative, TrajectoryKind::Random, 40),
        ("cdpr12", None, RewardMode::Individual, TrajectoryKind::NoisyFixed, 25),
        ("cdpr8", None, RewardMode::Collaborative, TrajectoryKind::Spiral, 30),
        ("cdpr8_crossed", Some("dynamics: elastic"), RewardMode::Collaborative, TrajectoryKind::Random, 30),
    ];
    for (name, overrides, mode, trajectory, max_cycles) in cases {
        let robot = arc_robot(name, overrides);
        let n = robot.n_cables();
        let num_envs = 20; // above the serial threshold: stepped in parallel
        let seed = 11;
        let mut b = batch(&robot, options(mode, trajectory, max_cycles, seed), num_envs, true, None);
        let mut singles: Vec<Env> = (0..num_envs)
            .map(|i| Env::new(robot.clone(), options(mode, trajectory, max_cycles, env_seed(seed, i)), None).unwrap())
            .collect();
        b.reset(None).unwrap();
        for (i, single) in singles.iter_mut().enumerate() {
            assert_eq!(b.outputs().env(i), single.reset(None).unwrap(), "{name}: reset of env {i}");
        }
        let mut noise = rng(5);
        let mut ends = 0;
        for step in 0..100 {
            let flat: Vec<f32> =
                singles.iter().flat_map(|e| actions(&robot, e.outputs(), &mut noise)).map(|a| a as f32).collect();
            b.step(&flat).unwrap();
            for (i, single) in singles.iter_mut().enumerate() {
                single.step(&flat[i * n..(i + 1) * n].iter().map(|&a| a as f64).collect::<Vec<_>>()).unwrap();
                let stepped = single.buffers().clone();
                let expected = stepped.env(0);
                let got = b.outputs().env(i);
                if expected.terminated || expected.truncated {
                    ends += 1;
                    let last = b.final_outputs().unwrap().env(i);
                    assert_eq!(last, expected, "{name}: final outputs of env {i} at step {step}");
                    // The main rows hold the new episode, with this step's reward and flags.
                    let mut fresh = single.reset(None).unwrap();
                    fresh.reward = expected.reward;
                    (fresh.terminated, fresh.truncated) = (expected.terminated, expected.truncated);
                    assert_eq!(got, fresh, "{name}: env {i} after its auto-reset at step {step}");
                } else {
                    assert_eq!(got, expected, "{name}: env {i} at step {step}");
                }
            }
        }
        assert!(ends >= num_envs, "{name}: every env should have ended at least one episode, {ends} ends");
        println!("{name}: {num_envs} envs x 100 steps identical to single envs, {ends} auto-resets");
    }
}

/// The same batch seed gives bit-identical outputs whatever the number of threads.
#[test]
fn a_batch_is_reproducible_across_thread_counts() {
    let robot = arc_robot("cdpr8", None);
    let n = robot.n_cables();
    let num_envs = 64;
    let run = |threads: Option<usize>| {
        let mut b =
            batch(&robot, options(RewardMode::Collaborative, TrajectoryKind::Random, 30, 3), num_envs, true, threads);
        b.reset(Some(99)).unwrap();
        let mut noise = rng(2);
        let mut record = vec![b.outputs().clone()];
        for _ in 0..60 {
            let flat: Vec<f32> = (0..num_envs * n).map(|_| noise.random_range(-0.3..0.3)).collect();
            b.step(&flat).unwrap();
            record.push(b.outputs().clone());
            record.push(b.final_outputs().unwrap().clone());
        }
        record
    };
    let serial = run(Some(1));
    assert_eq!(serial, run(None));
    assert_eq!(serial, run(Some(3)));
    // Different envs of one batch follow different random targets.
    let last = serial.last().unwrap();
    let (a, b) = (last.env(0), last.env(1));
    assert_ne!(a.target_position, b.target_position);
}

#[test]
fn env_seeds_are_distinct_and_stable() {
    let seeds: Vec<u64> = (0..1000).map(|i| env_seed(0, i)).collect();
    let mut unique = seeds.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), seeds.len());
    // Neighbouring batch seeds share no env seed.
    assert!((0..1000).all(|i| !seeds.contains(&env_seed(1, i))));
    // SplitMix64's first output for state 0 (published reference value).
    assert_eq!(env_seed(0, 0), 0xE220_A839_7B1D_CDAF);
}

/// Bad calls are errors naming the env, and step no env.
#[test]
fn invalid_calls_step_no_env() {
    let robot = arc_robot("cdpr4", None);
    let mut b = batch(&robot, options(RewardMode::Collaborative, TrajectoryKind::Random, 3, 0), 20, false, None);
    assert_eq!(b.step(&[0.0f32; 80]).unwrap_err(), BatchError::env(0, EnvError::NotReset));
    b.reset(None).unwrap();
    assert_eq!(b.step(&[0.0f32; 79]).unwrap_err(), BatchError::batch(EnvError::ActionCount { expected: 80, got: 79 }));
    let before = b.outputs().clone();
    let mut bad = vec![0.1f32; 80];
    bad[4 * 7 + 2] = f32::NAN;
    match b.step(&bad) {
        Err(BatchError { env: Some(7), source: EnvError::NonFiniteAction { cable: 2, value } }) => {
            assert!(value.is_nan())
        }
        other => panic!("NaN action gave {other:?}"),
    }
    bad[4 * 7 + 2] = f32::INFINITY;
    assert!(matches!(b.step(&bad), Err(BatchError { env: Some(7), .. })));
    assert_eq!(b.outputs(), &before, "a rejected step must not move any env");
    assert!(b.envs().iter().all(|e| e.steps() == 0));
    // Zero envs, zero threads, a mask of the wrong length.
    let new = |num_envs, num_threads| {
        Batch::new(
            robot.clone(),
            options(RewardMode::Collaborative, TrajectoryKind::Random, 3, 0),
            BatchOptions { num_envs, auto_reset: true, num_threads },
            None,
        )
    };
    assert!(matches!(new(0, None), Err(EnvError::Config(c)) if c.field == "num_envs"));
    assert!(matches!(new(2, Some(0)), Err(EnvError::Config(c)) if c.field == "num_threads"));
    assert!(b.reset_envs(&[true; 3], None).is_err());
    let msg = BatchError::env(7, EnvError::EpisodeOver).to_string();
    assert!(msg.starts_with("env 7: "), "{msg}");
}

/// Without auto-reset an ended env waits: stepping it is an error until `reset_envs`
/// resets it, and a partial reset leaves the other envs alone.
#[test]
fn without_auto_reset_ended_envs_wait_for_a_partial_reset() {
    let robot = arc_robot("cdpr4", None);
    let num_envs = 4;
    let mut b = batch(&robot, options(RewardMode::Collaborative, TrajectoryKind::Random, 5, 1), num_envs, false, None);
    assert!(b.final_outputs().is_none());
    b.reset(None).unwrap();
    let hold: Vec<f32> = (0..num_envs).flat_map(|i| b.outputs().env(i).set_speed).map(|u| (u / 50.0) as f32).collect();
    for _ in 0..5 {
        b.step(&hold).unwrap();
    }
    assert!(b.outputs().truncated().iter().all(|&t| t));
    assert_eq!(b.step(&hold).unwrap_err(), BatchError::env(0, EnvError::EpisodeOver));
    let kept = b.outputs().clone();
    let mask = [true, false, true, true];
    b.reset_envs(&mask, None).unwrap();
    assert_eq!(b.outputs().env(1), kept.env(1), "an env outside the mask keeps its outputs");
    assert_eq!(b.step(&hold).unwrap_err(), BatchError::env(1, EnvError::EpisodeOver));
    b.reset_envs(&[false, true, false, false], None).unwrap();
    b.step(&hold).unwrap();
    assert!(b.envs().iter().all(|e| e.steps() == 1));
    // A seeded partial reset reseeds env i with env_seed(seed, i), as a single env would be.
    b.reset_envs(&[false, false, true, false], Some(42)).unwrap();
    let mut single =
        Env::new(robot.clone(), options(RewardMode::Collaborative, TrajectoryKind::Random, 5, 0), None).unwrap();
    assert_eq!(b.outputs().env(2), single.reset(Some(env_seed(42, 2))).unwrap());
    assert_eq!(b.outputs().observation().len(), num_envs * 4 * ObservationLayout::Thesis.dim());
}
