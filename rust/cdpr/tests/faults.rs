//! Cable and winch failures (model.md §10): seeded and reproducible, a broken cable
//! carries no tension and leaves, a stuck winch keeps its cable's length, a weak one its
//! lowered current limit, the episode ends only when the rest cannot hold the pose, the
//! snapshot carries the failures, and bad specs are rejected with the field named.

mod common;

use std::sync::Arc;

use cdpr::batch::env_seed;
use cdpr::config::FaultKind;
use cdpr::{Batch, BatchOptions, Env, EnvOptions, RewardMode, Robot, TrajectoryKind};
use common::arc_robot;

fn options(trajectory: TrajectoryKind, seed: u64) -> EnvOptions {
    EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles: 300, seed }
}

fn env(robot: &Arc<Robot>, seed: u64) -> Env {
    let mut env = Env::new(robot.clone(), options(TrajectoryKind::NoisyFixed, seed), None).unwrap();
    env.reset(Some(seed)).unwrap();
    env
}

/// The normalised actions that hold the reset pose.
fn hold(env: &Env) -> Vec<f64> {
    let limit = env.robot().config.motor.speed_limit;
    env.outputs().set_speed.iter().map(|u| u / limit).collect()
}

#[test]
fn a_broken_cable_carries_no_tension_and_its_agent_leaves() {
    for dynamics in ["ideal", "elastic"] {
        let robot = arc_robot(
            "cdpr8",
            Some(&format!("dynamics: {dynamics}\nfaults: {{scheduled: [{{cable: 3, kind: break, time: 0.5}}]}}")),
        );
        let mut env = env(&robot, 1);
        let actions = hold(&env);
        let dim = robot.config.observation.layout.dim();
        assert!(env.outputs().alive.iter().all(|a| *a));
        assert!(env.outputs().fault_time.iter().all(|t| *t == -1.0));
        for step in 1..=100 {
            let out = env.step(&actions).unwrap();
            let failed = step > 50; // the failure acts at the step starting at 0.5 s
            assert_eq!(!out.alive[3], failed, "{dynamics} step {step}");
            assert!(out.alive.iter().enumerate().all(|(k, a)| *a || k == 3));
            if failed {
                assert_eq!(out.tension[3], 0.0);
                assert_eq!(out.current[3], 0.0);
                assert_eq!(out.reward[3], 0.0);
                assert_eq!(out.fault_kind[3], FaultKind::Break.code());
                assert_eq!(out.fault_time[3], 0.5);
                // Its final observation at the step it broke in, then zeros.
                assert_eq!(out.observation[3 * dim..4 * dim].iter().all(|o| *o == 0.0), step > 51);
                assert!(out.reward[0] < 0.0, "the other agents go on");
            } else {
                assert!(out.tension[3] > 0.0);
                assert_eq!(out.fault_kind[3], 0.0);
            }
            // cdpr8 holds its centre pose on seven cables: the failure ends nothing.
            assert!(!out.terminated, "{dynamics} step {step}");
        }
    }
}

#[test]
fn a_stuck_winch_keeps_its_cable_length() {
    for dynamics in ["ideal", "elastic"] {
        let overrides = format!("dynamics: {dynamics}");
        let stuck = format!("{overrides}\nfaults: {{scheduled: [{{cable: 2, kind: stuck, time: 0.1}}]}}");
        let change = |overrides: &str| {
            let robot = arc_robot("cdpr8", Some(overrides));
            let mut env = env(&robot, 2);
            let mut actions = hold(&env);
            for _ in 0..10 {
                env.step(&actions).unwrap();
            }
            let before = env.outputs().cable_length[2];
            // Wind for an end-effector speed of 0.2 m/s along x: a working cable 2 follows.
            let x = env.outputs().ee_position;
            let j = cdpr::kinematics::jacobian(&robot, &x);
            for (k, a) in actions.iter_mut().enumerate() {
                *a -= j[(k, 0)] * 0.2 * robot.rps_per_mps / robot.config.motor.speed_limit;
            }
            for _ in 0..30 {
                let out = env.step(&actions).unwrap();
                if overrides.contains("stuck") {
                    assert_eq!(out.winding_speed[2], 0.0);
                    assert_eq!(out.fault_kind[2], FaultKind::Stuck.code());
                    assert!(out.alive[2]);
                }
            }
            (env.outputs().cable_length[2] - before).abs()
        };
        let (working, locked) = (change(&overrides), change(&stuck));
        // What is left is the cable's stretch under a changing tension.
        assert!(locked < 0.05 * working, "{dynamics}: stuck {locked} m, working {working} m");
    }
}

#[test]
fn a_weak_winch_saturates_at_its_lowered_limit() {
    let robot = arc_robot("cdpr8", Some("faults: {scheduled: [{cable: 5, kind: weak, time: 0.0, factor: 0.4}]}"));
    let mut env = env(&robot, 3);
    let motor = &robot.config.motor;
    let mut actions = hold(&env);
    actions[5] = 1.0;
    for _ in 0..20 {
        let winding = env.outputs().winding_speed[5];
        let out = env.step(&actions).unwrap();
        assert_eq!(out.fault_kind[5], FaultKind::Weak.code());
        let commanded = motor.speed_gain * (out.set_speed[5] - winding);
        assert!(commanded <= 0.4 * motor.current_limits[1] + 1e-9, "{commanded} A");
        assert!(out.saturated[5]);
    }
}

const RANDOM: &str = "faults: {random: {probability: 0.5, time: [0.1, 0.4], kind: break}}";

#[test]
fn random_failures_are_seeded_and_the_batch_matches_single_envs() {
    let robot = arc_robot("cdpr12", Some(RANDOM));
    let run = |seed: u64| {
        let mut e = env(&robot, seed);
        let actions = hold(&e);
        (0..50).map(|_| e.step(&actions).unwrap().fault_time.to_vec()).last().unwrap()
    };
    let mut failed = 0;
    for seed in 0..20 {
        let times = run(seed);
        assert_eq!(
            times.iter().map(|t| t.to_bits()).collect::<Vec<_>>(),
            run(seed).iter().map(|t| t.to_bits()).collect::<Vec<_>>()
        );
        let broken: Vec<f64> = times.into_iter().filter(|t| *t >= 0.0).collect();
        assert!(broken.len() <= 1);
        if let Some(t) = broken.first() {
            assert!((0.1..=0.4 + 1e-9).contains(t), "{t}");
            failed += 1;
        }
    }
    assert!(failed > 0 && failed < 20, "{failed} of 20 episodes failed at probability 0.5");

    let mut batch = Batch::new(
        robot.clone(),
        options(TrajectoryKind::NoisyFixed, 0),
        BatchOptions { num_envs: 6, auto_reset: false, num_threads: Some(1) },
        None,
    )
    .unwrap();
    batch.reset(Some(7)).unwrap();
    let mut singles: Vec<Env> = (0..6).map(|i| env(&robot, env_seed(7, i))).collect();
    for _ in 0..50 {
        let actions: Vec<f64> = singles.iter().flat_map(hold).collect();
        for (single, a) in singles.iter_mut().zip(actions.chunks(robot.n_cables())) {
            single.step(a).unwrap();
        }
        batch.step(&actions).unwrap();
        for (i, single) in singles.iter().enumerate() {
            assert_eq!(format!("{:?}", batch.outputs().env(i)), format!("{:?}", single.outputs()), "env {i}");
        }
    }
}

#[test]
fn the_episode_ends_when_the_rest_cannot_hold_the_pose() {
    // cdpr4 without its top-left cable: the end effector swings away and nothing holds it.
    let grace = 0.2;
    let robot = arc_robot(
        "cdpr4",
        Some(&format!(
            "checks: {{terminate_on: []}}\nfaults: {{infeasible_grace_s: {grace}, scheduled: [{{cable: 0, kind: break, time: 0.3}}]}}"
        )),
    );
    let mut env = env(&robot, 4);
    let actions = hold(&env);
    let mut infeasible_run = 0;
    let mut ended = false;
    for step in 1..=300 {
        let out = env.step(&actions).unwrap();
        infeasible_run = if out.wrench_feasible || step <= 30 { 0 } else { infeasible_run + 1 };
        let expected = infeasible_run as f64 * robot.config.dt > grace;
        assert_eq!(out.terminated, expected, "step {step}, {infeasible_run} infeasible steps");
        if out.terminated {
            ended = true;
            break;
        }
    }
    assert!(ended, "cdpr4 cannot hold its pose on three cables");
}

#[test]
fn a_restored_snapshot_continues_with_its_failures() {
    let robot = arc_robot(
        "cdpr8",
        Some("faults: {scheduled: [{cable: 1, kind: stuck, time: 0.2}, {cable: 6, kind: break, time: 0.4}]}"),
    );
    let actions = hold(&env(&robot, 5));
    for save_at in [10, 30, 50] {
        let mut a = env(&robot, 5);
        for _ in 0..save_at {
            a.step(&actions).unwrap();
        }
        let mut b = env(&robot, 99);
        b.restore_state(&a.save_state().unwrap()).unwrap();
        for _ in 0..40 {
            let (x, y) = (format!("{:?}", a.step(&actions).unwrap()), format!("{:?}", b.step(&actions).unwrap()));
            assert_eq!(x, y, "saved at step {save_at}");
        }
    }
}

#[test]
fn bad_fault_specs_name_the_field() {
    let cases = [
        ("faults: {scheduled: [{cable: 8, kind: break, time: 1.0}]}", "faults.scheduled[0].cable"),
        ("faults: {scheduled: [{cable: 0, kind: break, time: -1.0}]}", "faults.scheduled[0].time"),
        ("faults: {scheduled: [{cable: 0, kind: explode, time: 1.0}]}", "faults.scheduled[0].kind"),
        ("faults: {scheduled: [{cable: 0, kind: weak, time: 1.0, factor: 0.0}]}", "faults.scheduled[0].factor"),
        (
            "faults: {scheduled: [{cable: 0, kind: break, time: 1.0}, {cable: 0, kind: stuck, time: 2.0}]}",
            "faults.scheduled[1].cable",
        ),
        ("faults: {random: {probability: 1.5, time: [0.0, 1.0]}}", "faults.random.probability"),
        ("faults: {random: {probability: -0.1, time: [0.0, 1.0]}}", "faults.random.probability"),
        ("faults: {random: {probability: 0.5, time: [2.0, 1.0]}}", "faults.random.time"),
        ("faults: {infeasible_grace_s: -1.0}", "faults.infeasible_grace_s"),
        ("faults: {sheduled: []}", "faults"),
        ("checks: {wrench_feasibility: false}\nfaults: {scheduled: [{cable: 0, kind: break, time: 1.0}]}", "faults"),
    ];
    for (overrides, field) in cases {
        let value: serde_norway::Value = serde_norway::from_str(overrides).unwrap();
        let err = cdpr::shipped::load("cdpr8", Some(&value)).expect_err(overrides);
        assert!(err.field.starts_with(field), "{overrides}: got field {:?} ({})", err.field, err.message);
    }
}

/// Mean tracking error of the shipped PID after cable `cable` of cdpr8 breaks at 0.5 s
/// on a held target (the error of the last pose counts for the rest of an ended episode).
fn pid_error_after_break(cable: usize, known: bool) -> f64 {
    let robot =
        arc_robot("cdpr8", Some(&format!("faults: {{scheduled: [{{cable: {cable}, kind: break, time: 0.5}}]}}")));
    let value: serde_norway::Value = serde_norway::from_str(&format!("known_faults: {known}")).unwrap();
    let config = cdpr::PidConfig::shipped(Some(&value)).unwrap();
    let mut pid = cdpr::PidController::new(robot.clone(), config, 0).unwrap();
    let mut env = Env::new(robot.clone(), options(TrajectoryKind::Hold, 0), None).unwrap();
    env.reset(Some(0)).unwrap();
    let mut actions = vec![0.0; robot.n_cables()];
    let (mut sum, steps) = (0.0, 250);
    for step in 0..steps {
        let out = env.outputs();
        pid.set_faults(out.fault_kind).unwrap();
        pid.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).unwrap();
        let out = env.step(&actions).unwrap();
        if step >= 50 {
            sum += out.tracking_error;
        }
        if out.terminated || out.truncated {
            sum += out.tracking_error * (steps - step - 1) as f64;
            break;
        }
    }
    sum / (steps - 50) as f64
}

#[test]
fn a_pid_that_knows_the_failure_holds_the_pose_better() {
    let (known, unknown): (Vec<f64>, Vec<f64>) =
        (0..8).map(|k| (pid_error_after_break(k, true), pid_error_after_break(k, false))).unzip();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!("mean error after a break, known {known:?}, unknown {unknown:?}");
    assert!(mean(&known) < mean(&unknown), "known {} m, unknown {} m", mean(&known), mean(&unknown));
}

#[test]
fn path_checks_leave_a_broken_cable_out_from_its_step() {
    use cdpr::feasibility::trajectory_feasibility;
    use cdpr::trajectory::Trajectory;
    // cdpr8's insect track without cable 0 (the evaluation's infeasible case) from 2 s.
    let intact = robot_with_faults("cdpr8", "");
    let broken = robot_with_faults("cdpr8", "faults: {scheduled: [{cable: 0, kind: break, time: 2.0}]}");
    let feasible = |robot: &Robot| {
        let track = Trajectory::named(robot, "insect", None).unwrap();
        trajectory_feasibility(robot, &track).unwrap()
    };
    let (before, after) = (feasible(&intact), feasible(&broken));
    let step = 200; // 2.0 s at dt = 0.01 s
    assert_eq!(before[..step], after[..step], "nothing changes before the failure");
    assert!(after[step..].iter().filter(|f| !**f).count() > before[step..].iter().filter(|f| !**f).count());
    // Holding (the env's check, no acceleration): the intact robot holds the whole track,
    // seven cables not all of it after the break (where the evaluation's episodes end).
    let holdable = |robot: &Robot| {
        let track = Trajectory::named(robot, "insect", None).unwrap();
        cdpr::feasibility::trajectory_holdability(robot, &track).unwrap()
    };
    let (intact_hold, broken_hold) = (holdable(&intact), holdable(&broken));
    assert!(intact_hold.iter().all(|h| *h) && broken_hold[..step].iter().all(|h| *h));
    assert!(broken_hold[step..].iter().any(|h| !*h));
}

#[test]
fn a_workspace_map_without_a_cable_holds_less() {
    use cdpr::workspace::{analyze, FeasibilityMethod, Grid};
    let map = |extra: &str| {
        let robot = robot_with_faults("cdpr8", extra);
        let grid = Grid::new(&robot, 0.1, None).unwrap();
        analyze(&robot, grid, FeasibilityMethod::HyperplaneShifting, &mut |_, _| true).unwrap().unwrap()
    };
    let (intact, without) = (map(""), map("faults: {scheduled: [{cable: 3, kind: break, time: 5.0}]}"));
    let held = |m: &cdpr::workspace::WorkspaceMap| m.wrench_feasible.iter().filter(|f| **f).count();
    assert!(held(&without) < held(&intact), "{} of {} poses", held(&without), held(&intact));
    // A cable less is a positive semi-definite term less: never stiffer (a cable's minimum
    // tension can make a pose feasible without it, so the held sets do not nest).
    assert!(without.stiffness.iter().zip(&intact.stiffness).all(|(w, i)| w <= i));
    // The LP models no failure: refused, naming the setting.
    let robot = robot_with_faults("cdpr8", "faults: {scheduled: [{cable: 3, kind: break, time: 0.0}]}");
    let error = FeasibilityMethod::parse_for("lp", &robot).unwrap_err();
    assert!(error.to_string().contains("method"), "{error}");
    assert!(FeasibilityMethod::parse_for("lp", &intact_robot()).is_ok());
}

fn robot_with_faults(name: &str, extra: &str) -> Robot {
    common::robot_with(name, (!extra.is_empty()).then_some(extra))
}

fn intact_robot() -> Robot {
    common::robot_with("cdpr8", None)
}
