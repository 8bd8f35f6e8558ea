//! State snapshots (cdpr::snapshot): an env or batch restored from a snapshot taken
//! mid-episode steps bit-identically to the original, through resets with and without a
//! seed; snapshots of another format version, damaged ones and ones of another env are
//! refused and leave the env unchanged.

mod common;

use std::sync::Arc;

use cdpr::outputs::FieldData;
use cdpr::snapshot::{FORMAT_VERSION, MAGIC};
use cdpr::{
    Batch, BatchOptions, BatchOutputs, Env, EnvOptions, PidConfig, PidController, RewardMode, Robot, SnapshotError,
    TrajectoryKind,
};
use common::{arc_robot, rng};
use rand::Rng;

/// Every RNG stream in use: physical and sensor draws per episode, observation noise,
/// pose-estimate error, and a random target.
const RANDOMIZE: &str = "observation: {noise_std: 0.002, noise_truncation: 0.004}\n\
    randomize: {mass: [0.8, 1.2], observation_noise: [0.001, 0.003], pose_error: [0.0, 0.005], \
    anchor_error: 0.005, attachment_error: 0.002, torque_constant_scale: [0.9, 1.1]}";

fn options(trajectory: TrajectoryKind, max_cycles: usize, seed: u64) -> EnvOptions {
    EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles, seed }
}

/// Every output value as bits (so that NaN compares equal to itself and -0 differs from 0).
fn bits(outputs: &BatchOutputs) -> Vec<(&'static str, Vec<u64>)> {
    outputs
        .fields()
        .map(|(field, data)| {
            let values = match data {
                FieldData::F32(d) => d.iter().map(|x| u64::from(x.to_bits())).collect(),
                FieldData::F64(d) => d.iter().map(|x| x.to_bits()).collect(),
                FieldData::Bool(d) => d.iter().map(|&b| u64::from(b)).collect(),
            };
            (field.name, values)
        })
        .collect()
}

/// Near-hold actions with noise (as the batch tests), the same for both envs compared.
fn actions(robot: &Robot, set_speed: &[f64], noise: &mut impl Rng) -> Vec<f64> {
    set_speed.iter().map(|u| u / robot.config.motor.speed_limit + noise.random_range(-0.2..0.2)).collect()
}

/// Step `a` (and `b`, with the same actions) for `steps` steps, resetting when an episode
/// ends (alternately with and without a seed), and check that every output of `b`
/// equals `a`'s each step.
fn run(a: &mut Env, mut b: Option<&mut Env>, steps: usize, seed: u64) {
    let mut noise = rng(seed);
    for step in 0..steps {
        if a.outputs().terminated || a.outputs().truncated {
            let reseed = (step % 2 == 0).then_some(seed + step as u64);
            a.reset(reseed).unwrap();
            if let Some(b) = &mut b {
                b.reset(reseed).unwrap();
            }
        } else {
            let act = actions(a.robot(), a.outputs().set_speed, &mut noise);
            a.step(&act).unwrap();
            if let Some(b) = &mut b {
                b.step(&act).unwrap();
            }
        }
        if let Some(b) = &b {
            assert_eq!(bits(a.buffers()), bits(b.buffers()), "step {step}");
            assert_eq!(a.steps(), b.steps());
        }
    }
}

#[test]
fn a_restored_env_continues_bit_identically() {
    let mixture = "trajectories: {mixture: {components: [{kind: random, weight: 0.5}, \
        {kind: hold, weight: 0.3, settings: {offset: 0.02}}, {kind: spiral, weight: 0.2}]}}";
    let cases = [
        ("cdpr4", RANDOMIZE.to_string(), TrajectoryKind::Random),
        ("cdpr8", format!("{RANDOMIZE}\ndynamics: elastic"), TrajectoryKind::Random),
        ("cdpr12", RANDOMIZE.to_string(), TrajectoryKind::NoisyFixed),
        ("cdpr8_crossed", format!("{RANDOMIZE}\n{mixture}"), TrajectoryKind::Mixture),
        ("cdpr4", RANDOMIZE.to_string(), TrajectoryKind::Spiral),
    ];
    for (case, (name, overrides, trajectory)) in cases.into_iter().enumerate() {
        let robot = arc_robot(name, Some(&overrides));
        let mut original = Env::new(robot.clone(), options(trajectory, 30, 7 + case as u64), None).unwrap();
        original.reset(None).unwrap();
        // Mid-episode of a later episode: the RNGs, the draw and the histories have moved.
        run(&mut original, None, 41 + rng(case as u64).random_range(0..10), 100);
        if original.steps() == 0 {
            run(&mut original, None, 1, 100); // mid-episode, not at its first observation
        }

        let saved = original.save_state().unwrap();
        // Another seed and max_cycles: the snapshot carries both.
        let mut restored = Env::new(robot.clone(), options(trajectory, 200, 999), None).unwrap();
        restored.restore_state(&saved).unwrap();
        assert_eq!(restored.options().max_cycles, 30);
        assert_eq!(bits(restored.buffers()), bits(original.buffers()), "{name}: outputs restored");
        run(&mut original, Some(&mut restored), 120, 200 + case as u64);
        // The restored env does not share state with the original.
        assert_eq!(restored.save_state().unwrap(), original.save_state().unwrap());
    }
}

#[test]
fn a_restored_batch_continues_bit_identically() {
    let robot = arc_robot("cdpr4", Some(RANDOMIZE));
    for auto_reset in [true, false] {
        let batch_options = BatchOptions { num_envs: 20, auto_reset, num_threads: None };
        let mut original =
            Batch::new(robot.clone(), options(TrajectoryKind::Random, 15, 3), batch_options, None).unwrap();
        original.reset(None).unwrap();
        let mut noise = rng(5);
        let n = robot.n_cables();
        let step = |batch: &mut Batch, actions: &[f32]| {
            if !auto_reset {
                let ended: Vec<bool> = batch
                    .outputs()
                    .terminated()
                    .iter()
                    .zip(batch.outputs().truncated())
                    .map(|(a, b)| *a || *b)
                    .collect();
                batch.reset_envs(&ended, None).unwrap();
            }
            batch.step(actions).unwrap();
        };
        let mut draw = || (0..20 * n).map(|_| noise.random_range(-0.3f32..0.3)).collect::<Vec<f32>>();
        for _ in 0..23 {
            step(&mut original, &draw());
        }
        let saved = original.save_state().unwrap();
        let mut restored =
            Batch::new(robot.clone(), options(TrajectoryKind::Random, 15, 77), batch_options, None).unwrap();
        restored.restore_state(&saved).unwrap();
        let finals = |b: &Batch| b.final_outputs().map(bits);
        assert_eq!(bits(restored.outputs()), bits(original.outputs()));
        assert_eq!(finals(&restored), finals(&original));
        for i in 0..40 {
            let actions = draw();
            step(&mut original, &actions);
            step(&mut restored, &actions);
            assert_eq!(bits(restored.outputs()), bits(original.outputs()), "auto_reset {auto_reset}, step {i}");
            assert_eq!(finals(&restored), finals(&original), "auto_reset {auto_reset}, step {i}");
        }
        original.reset(Some(11)).unwrap();
        restored.reset(Some(11)).unwrap();
        assert_eq!(bits(restored.outputs()), bits(original.outputs()));
    }
}

fn running_env(robot: &Arc<Robot>) -> Env {
    let mut env = Env::new(robot.clone(), options(TrajectoryKind::Random, 50, 2), None).unwrap();
    env.reset(None).unwrap();
    env.step(&vec![0.1; robot.n_cables()]).unwrap();
    env
}

/// A damaged, foreign or other-version snapshot is refused with its reason, and the env
/// it was meant for keeps its state.
#[test]
fn bad_snapshots_are_refused_and_change_nothing() {
    let robot = arc_robot("cdpr4", Some(RANDOMIZE));
    let saved = running_env(&robot).save_state().unwrap();
    let mut env = Env::new(robot.clone(), options(TrajectoryKind::Random, 50, 9), None).unwrap();
    env.reset(None).unwrap();
    let before = env.save_state().unwrap();

    let mut other_version = saved.clone();
    other_version[MAGIC.len()..MAGIC.len() + 4].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let mut flipped = saved.clone();
    let middle = saved.len() / 2;
    flipped[middle] ^= 0x10;
    type Case = (Vec<u8>, fn(&SnapshotError) -> bool);
    let cases: Vec<Case> = vec![
        (b"not a snapshot".to_vec(), |e| matches!(e, SnapshotError::NotASnapshot)),
        (vec![], |e| matches!(e, SnapshotError::NotASnapshot)),
        (saved[..10].to_vec(), |e| matches!(e, SnapshotError::Corrupted(_))),
        (saved[..saved.len() - 3].to_vec(), |e| matches!(e, SnapshotError::Corrupted(_))),
        (flipped, |e| matches!(e, SnapshotError::Corrupted(_))),
        ([saved.as_slice(), &[0]].concat(), |e| matches!(e, SnapshotError::Corrupted(_))),
        (other_version, |e| matches!(e, SnapshotError::Version { found, .. } if *found == FORMAT_VERSION + 1)),
    ];
    for (i, (bytes, expected)) in cases.into_iter().enumerate() {
        let error = env.restore_state(&bytes).unwrap_err();
        assert!(expected(&error), "case {i}: {error}");
        assert_eq!(env.save_state().unwrap(), before, "case {i} changed the env");
    }

    // Snapshots of other envs: another robot config, reward mode, trajectory, batch size.
    let lighter = arc_robot("cdpr4", Some(&format!("{RANDOMIZE}\nmass: 1.2")));
    let individual = EnvOptions { reward_mode: RewardMode::Individual, ..options(TrajectoryKind::Random, 50, 2) };
    let others = [
        running_env(&lighter).save_state().unwrap(),
        running_env(&arc_robot("cdpr8", None)).save_state().unwrap(),
        Env::new(robot.clone(), individual, None).unwrap().save_state().unwrap(),
        Env::new(robot.clone(), options(TrajectoryKind::Spiral, 50, 2), None).unwrap().save_state().unwrap(),
    ];
    for (i, bytes) in others.iter().enumerate() {
        let error = env.restore_state(bytes).unwrap_err();
        assert!(matches!(error, SnapshotError::Mismatch(_)), "other env {i}: {error}");
        assert_eq!(env.save_state().unwrap(), before, "other env {i} changed the env");
    }
    let batch_options = |num_envs| BatchOptions { num_envs, auto_reset: true, num_threads: None };
    let batch = Batch::new(robot.clone(), options(TrajectoryKind::Random, 50, 2), batch_options(3), None).unwrap();
    let mut larger = Batch::new(robot.clone(), options(TrajectoryKind::Random, 50, 2), batch_options(4), None).unwrap();
    let error = larger.restore_state(&batch.save_state().unwrap()).unwrap_err();
    assert!(error.to_string().contains("num_envs 3"), "{error}");
    // An env's snapshot is not a batch's.
    assert!(larger.restore_state(&saved).is_err());
}

/// The PID (with its tension QP's solver) restored from a snapshot, or cloned, acts
/// bit-identically to the original: Clarabel's results depend on the data its solver was
/// set up with, which the snapshot and the clone keep.
#[test]
fn a_restored_or_cloned_pid_acts_bit_identically() {
    let robot = arc_robot("cdpr8", None);
    let noisy: serde_norway::Value = serde_norway::from_str("pose_noise_std: 0.002").unwrap();
    let config = PidConfig::shipped(Some(&noisy)).unwrap();
    let mut env = Env::new(robot.clone(), options(TrajectoryKind::Spiral, 400, 0), None).unwrap();
    env.reset(Some(0)).unwrap();
    let mut pid = PidController::new(robot.clone(), config.clone(), 4).unwrap();
    let n = robot.n_cables();
    let act = |pid: &mut PidController, env: &Env| {
        let out = env.outputs();
        let mut actions = vec![0.0; n];
        pid.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).unwrap();
        actions
    };
    for _ in 0..60 {
        let actions = act(&mut pid, &env);
        env.step(&actions).unwrap();
    }
    // The QP's solver exists by now (its Debug says so): the copies must rebuild it.
    assert!(format!("{pid:?}").contains("built: true"));
    let mut restored = PidController::new(robot.clone(), config.clone(), 99).unwrap();
    restored.restore_state(&pid.save_state().unwrap()).unwrap();
    let mut cloned = pid.clone();
    for step in 0..200 {
        let actions = act(&mut pid, &env);
        let bits = |a: &[f64]| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&act(&mut restored, &env)), bits(&actions), "restored, step {step}");
        assert_eq!(bits(&act(&mut cloned, &env)), bits(&actions), "cloned, step {step}");
        env.step(&actions).unwrap();
    }
    assert_eq!(restored.save_state().unwrap(), pid.save_state().unwrap());

    // Other settings, or another robot: refused.
    let other = PidController::new(robot.clone(), PidConfig::shipped(None).unwrap(), 4).unwrap();
    let error = restored.restore_state(&other.save_state().unwrap()).unwrap_err();
    assert!(error.to_string().contains("other PID settings"), "{error}");
    let cdpr4 = PidController::new(arc_robot("cdpr4", None), config, 4).unwrap();
    assert!(matches!(restored.restore_state(&cdpr4.save_state().unwrap()), Err(SnapshotError::Mismatch(_))));
}
