//! Batches stepped together (group.rs): each row, PID-driven or given its actions, equals a
//! single env (and a single PID) with the same seeds, bit for bit, across rows that end
//! early, stepped together or run to their ends (`run_pid_episodes`); each row's history
//! holds its episode; bad setups and calls are refused.

mod common;

use std::sync::Arc;

use cdpr::env::Phase;
use cdpr::group::{BatchGroup, GroupError};
use cdpr::outputs::FieldData;
use cdpr::{
    Batch, BatchOptions, Env, EnvError, EnvOptions, PidBatch, PidConfig, PidController, RewardMode, Robot,
    TrajectoryKind,
};
use common::arc_robot;

const RECORD: [&str; 4] = ["tracking_error", "ee_position", "action", "terminated"];
const RECORDED_IN_TABLE_ORDER: [&str; 4] = ["ee_position", "tracking_error", "action", "terminated"];

fn options(trajectory: TrajectoryKind, max_cycles: usize) -> EnvOptions {
    EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles, seed: 0 }
}

fn batch(robot: &Arc<Robot>, options: EnvOptions, num_envs: usize, auto_reset: bool) -> Batch {
    Batch::new(Arc::clone(robot), options, BatchOptions { num_envs, auto_reset, num_threads: None }, None).unwrap()
}

fn pid(robot: &Arc<Robot>, pose_noise_std: f64, seed: u64) -> PidController {
    let overrides: serde_norway::Value = serde_norway::from_str(&format!("pose_noise_std: {pose_noise_std}")).unwrap();
    PidController::new(Arc::clone(robot), PidConfig::shipped(Some(&overrides)).unwrap(), seed).unwrap()
}

/// Deterministic actions near the hold for a given-actions row, from its step and row.
fn given_action(step: usize, row: usize, cable: usize) -> f64 {
    0.3 * ((step * 7 + row * 13 + cable * 3) as f64 * 0.37).sin()
}

/// Per step: (tracking error, ee position, actions, terminated) of one single env.
type Steps = Vec<(f64, [f64; 3], Vec<f64>, bool)>;

/// One episode of a single env reset with `seed`, driven by `pid` or by `given_action`.
fn single(robot: &Arc<Robot>, options: EnvOptions, seed: u64, mut pid: Option<PidController>, row: usize) -> Steps {
    let mut env = Env::new(Arc::clone(robot), options, None).unwrap();
    env.reset(Some(seed)).unwrap();
    let mut actions = vec![0.0; robot.n_cables()];
    let mut steps = Vec::new();
    loop {
        match &mut pid {
            Some(pid) => {
                let out = env.outputs();
                pid.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).unwrap();
            }
            None => {
                for (k, a) in actions.iter_mut().enumerate() {
                    *a = given_action(steps.len(), row, k);
                }
            }
        }
        let out = env.step(&actions).unwrap();
        let p = out.ee_position;
        steps.push((out.tracking_error, [p[0], p[1], p[2]], out.action.to_vec(), out.terminated));
        if out.terminated || out.truncated {
            return steps;
        }
    }
}

fn f64s(data: FieldData<'_>) -> &[f64] {
    match data {
        FieldData::F64(d) => d,
        _ => panic!("expected f64"),
    }
}

/// Each row of member `member`'s history, as a single env's steps.
fn recorded(group: &BatchGroup, member: usize) -> Vec<Steps> {
    let n = group.batch(member).robot().n_cables();
    group
        .histories(member)
        .iter()
        .map(|history| {
            let fields: Vec<_> = history.fields().collect();
            // In table order, whatever the order asked for.
            assert_eq!(fields.iter().map(|(f, _)| f.name).collect::<Vec<_>>(), RECORDED_IN_TABLE_ORDER);
            let (ee, error, action) = (f64s(fields[0].1), f64s(fields[1].1), f64s(fields[2].1));
            let FieldData::Bool(terminated) = fields[3].1 else { panic!("terminated is bool") };
            (0..history.steps())
                .map(|t| {
                    let p = &ee[3 * t..3 * t + 3];
                    (error[t], [p[0], p[1], p[2]], action[n * t..n * (t + 1)].to_vec(), terminated[t])
                })
                .collect()
        })
        .collect()
}

#[test]
fn every_row_equals_a_single_env_and_pid_with_the_same_seeds() {
    // cdpr4 at 2 kg terminates early on the spiral (docs/results.md) while the light one
    // runs its 3-turn spiral to the end, so rows end at different steps; cdpr8's noisy_fixed runs to max_cycles with given actions.
    let heavy = arc_robot("cdpr4", Some("mass: 2.0"));
    let light = arc_robot("cdpr4", Some("{trajectories: {spiral: {j_max: 3}}}"));
    let eight = arc_robot("cdpr8", None);
    let spiral = options(TrajectoryKind::Spiral, 10_000);
    let fixed = options(TrajectoryKind::NoisyFixed, 150);
    let pid_rows = [(0.0, 0_u64), (0.003, 5)];
    let mut group = BatchGroup::new(&RECORD).unwrap();
    for robot in [&heavy, &light] {
        let pids = PidBatch::new(pid_rows.iter().map(|&(noise, seed)| pid(robot, noise, seed)).collect()).unwrap();
        group.push(batch(robot, spiral.clone(), 2, false), Some(pids)).unwrap();
    }
    group.push(batch(&eight, fixed.clone(), 3, false), None).unwrap();
    let seeds: [&[u64]; 3] = [&[0, 5], &[0, 5], &[2, 9, 4]];
    group.reset(&seeds).unwrap();

    // A few steps together, then the PID rows to their ends in one call, then the rest.
    let given =
        |step: usize| -> Vec<f64> { (0..3).flat_map(|row| (0..8).map(move |k| given_action(step, row, k))).collect() };
    for step in 0..5 {
        assert_eq!(group.step(&[None, None, Some(&given(step))]).unwrap(), 7);
    }
    group.run_pid_episodes().unwrap();
    assert!(group.batch(0).envs().iter().chain(group.batch(1).envs()).all(|env| env.phase() == Phase::Over));
    assert_eq!(group.batch(2).envs()[0].steps(), 5, "run_pid_episodes moves no row without a PID");
    let mut step = 5;
    while group.step(&[None, None, Some(&given(step))]).unwrap() > 0 {
        step += 1;
    }

    let mut episodes = Vec::new();
    for (member, robot) in [&heavy, &light].into_iter().enumerate() {
        for (row, ((noise, seed), steps)) in pid_rows.iter().zip(recorded(&group, member)).enumerate() {
            let alone = single(robot, spiral.clone(), seeds[member][row], Some(pid(robot, *noise, *seed)), row);
            assert_eq!(steps, alone, "batch {member}, row {row}");
            episodes.push(steps);
        }
    }
    for (row, steps) in recorded(&group, 2).into_iter().enumerate() {
        assert_eq!(steps, single(&eight, fixed.clone(), seeds[2][row], None, row), "batch 2, row {row}");
        assert_eq!(steps.len(), 150);
    }
    let length = |robot: &Arc<Robot>| Env::new(Arc::clone(robot), spiral.clone(), None).unwrap().episode_length();
    for heavy_row in &episodes[..2] {
        assert!(heavy_row.len() < length(&heavy) && heavy_row.last().unwrap().3, "the heavy robot's rows terminate");
    }
    assert!(episodes[2..].iter().all(|row| row.len() == length(&light) && !row.last().unwrap().3));
    assert_ne!(episodes[0], episodes[1], "the pose noise and seed change a PID row");
    assert_eq!(group.histories(0)[1].steps(), episodes[1].len());
}

#[test]
fn bad_setups_and_calls_are_refused_and_name_the_batch() {
    let robot = arc_robot("cdpr4", None);
    let spiral = options(TrajectoryKind::Spiral, 20);
    let mut group = BatchGroup::new(&["tracking_error"]).unwrap();
    let auto = group.push(batch(&robot, spiral.clone(), 1, true), None).unwrap_err();
    assert!(matches!(&auto, GroupError::Config(e) if e.field == "auto_reset"), "{auto}");
    let pids = PidBatch::new(vec![pid(&robot, 0.0, 0)]).unwrap();
    let count = group.push(batch(&robot, spiral.clone(), 2, false), Some(pids)).unwrap_err();
    assert!(count.to_string().contains("1 PIDs") && count.to_string().contains("2 envs"), "{count}");
    let unknown = BatchGroup::new(&["tracking_eror"]).unwrap_err();
    assert!(unknown.to_string().contains("unknown output `tracking_eror`"), "{unknown}");

    let pids = PidBatch::new(vec![pid(&robot, 0.0, 0)]).unwrap();
    group.push(batch(&robot, spiral.clone(), 1, false), Some(pids)).unwrap();
    group.push(batch(&robot, spiral, 1, false), None).unwrap();
    let not_reset = group.step(&[None, Some(&[0.0; 4])]).unwrap_err();
    assert!(matches!(not_reset, GroupError::Batch { member: 0, ref source } if source.source == EnvError::NotReset));
    let not_reset = group.run_pid_episodes().unwrap_err();
    assert!(matches!(not_reset, GroupError::Batch { member: 0, ref source } if source.source == EnvError::NotReset));
    group.reset(&[&[0], &[0]]).unwrap();
    let given_to_pid = group.step(&[Some(&[0.0; 4]), Some(&[0.0; 4])]).unwrap_err();
    assert!(given_to_pid.to_string().contains("batch 0 is driven by its PID"), "{given_to_pid}");
    let missing = group.step(&[None, None]).unwrap_err();
    assert!(missing.to_string().contains("batch 1 has no PID"), "{missing}");
    let nan = group.step(&[None, Some(&[0.0, f64::NAN, 0.0, 0.0])]).unwrap_err();
    assert!(matches!(nan, GroupError::Batch { member: 1, ref source } if source.env == Some(0)), "{nan}");
    let short = group.step(&[None, Some(&[0.0; 3])]).unwrap_err();
    assert!(short.to_string().contains("expected 4 actions"), "{short}");
    // Nothing moved.
    assert!(group.histories(0)[0].steps() == 0 && group.batch(0).envs()[0].steps() == 0);
    assert_eq!(group.step(&[None, Some(&[0.0; 4])]).unwrap(), 2);
}

/// `add` builds the member a caller would push (a batch without auto_reset, stepped in
/// the calling thread, with its PIDs): the same episodes, and errors that name the batch.
#[test]
fn an_added_member_equals_a_pushed_one() {
    let robot = arc_robot("cdpr4", None);
    let spiral = options(TrajectoryKind::Spiral, 30);
    let pids = || vec![pid(&robot, 0.003, 1), pid(&robot, 0.0, 2)];
    let mut pushed = BatchGroup::new(&RECORD).unwrap();
    pushed.push(batch(&robot, spiral.clone(), 2, false), Some(PidBatch::new(pids()).unwrap())).unwrap();
    let mut added = BatchGroup::new(&RECORD).unwrap();
    assert_eq!(added.add(Arc::clone(&robot), spiral.clone(), 2, Some(pids()), None).unwrap(), 0);
    assert_eq!(*added.batch(0).batch_options(), BatchOptions { num_envs: 2, auto_reset: false, num_threads: Some(1) });
    for group in [&mut pushed, &mut added] {
        group.reset(&[&[3, 4]]).unwrap();
        group.run_pid_episodes().unwrap();
    }
    assert_eq!(recorded(&added, 0), recorded(&pushed, 0));

    let empty = added.add(Arc::clone(&robot), spiral.clone(), 0, None, None).unwrap_err();
    assert!(matches!(&empty, GroupError::Batch { member: 1, .. }), "{empty}");
    assert!(empty.to_string().contains("`num_envs`"), "{empty}");
    let count = added.add(Arc::clone(&robot), spiral, 2, Some(vec![pid(&robot, 0.0, 0)]), None).unwrap_err();
    assert!(count.to_string().contains("1 PIDs") && count.to_string().contains("2 envs"), "{count}");
    let none = added.add(Arc::clone(&robot), options(TrajectoryKind::Spiral, 30), 1, Some(Vec::new()), None);
    assert!(matches!(none, Err(GroupError::Config(ref e)) if e.field == "controllers"), "{none:?}");
    assert_eq!(added.len(), 1, "a refused member is not added");
    let out_of_range = added.member(1).unwrap_err().to_string();
    assert!(out_of_range.contains("batch 1 out of range: the group has 1"), "{out_of_range}");
    assert_eq!(added.member(0).unwrap().episode_length(), 30);
    let whole_spiral = batch(&robot, options(TrajectoryKind::Spiral, 5000), 2, false);
    let single = Env::new(Arc::clone(&robot), options(TrajectoryKind::Spiral, 5000), None).unwrap();
    assert_eq!(whole_spiral.episode_length(), single.episode_length());
}
