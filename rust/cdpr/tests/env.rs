//! The environment (model.md §4-6, §8): determinism, errors, clipping, episode ends.

mod common;

use std::sync::Arc;

use cdpr::{Env, EnvError, EnvOptions, ObservationLayout, OutputsRef, RewardMode, Robot, TrajectoryKind};
use common::{arc_robot, rng, ROBOTS};
use rand::Rng;

fn options(trajectory: TrajectoryKind, max_cycles: usize, seed: u64) -> EnvOptions {
    EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles, seed }
}

fn env(robot: &Arc<Robot>, trajectory: TrajectoryKind, max_cycles: usize, seed: u64) -> Env {
    Env::new(robot.clone(), options(trajectory, max_cycles, seed), None).unwrap()
}

/// A proportional cable-length controller on the env's outputs (what a PID baseline
/// sees): u = u_hold + beta (L - L_target) / tau - beta dL_target / dt, tau = 0.05 s.
struct Controller {
    hold: Vec<f64>,
    previous_target: Vec<f64>,
}

impl Controller {
    fn new(reset: OutputsRef<'_>) -> Self {
        Self { hold: reset.set_speed.to_vec(), previous_target: reset.target_length.to_vec() }
    }

    fn actions(&mut self, robot: &Robot, out: OutputsRef<'_>) -> Vec<f64> {
        let beta = robot.rps_per_mps;
        let dt = robot.config.dt;
        let a: Vec<f64> = (0..robot.n_cables())
            .map(|k| {
                let u = self.hold[k] + beta * (out.cable_length[k] - out.target_length[k]) / 0.05
                    - beta * (out.target_length[k] - self.previous_target[k]) / dt;
                u / robot.config.motor.speed_limit
            })
            .collect();
        self.previous_target.copy_from_slice(out.target_length);
        a
    }
}

/// Same seed and same actions give bit-identical outputs over 600 steps (observation
/// noise on, episodes reset on end), and the controller keeps episodes running.
#[test]
fn same_seed_and_actions_give_identical_outputs() {
    for (name, steps) in [("cdpr4", 600), ("cdpr8", 150)] {
        let robot = arc_robot(name, None);
        assert!(robot.config.observation.noise_std > 0.0);
        let (mut a, mut b) =
            (env(&robot, TrajectoryKind::Random, 1000, 42), env(&robot, TrajectoryKind::Random, 1000, 42));
        assert_eq!(a.reset(None).unwrap(), b.reset(None).unwrap());
        let mut controller = Controller::new(a.outputs());
        let mut perturbation = rng(1);
        let mut ends = 0;
        for step in 0..steps {
            let mut actions = controller.actions(&robot, a.outputs());
            for x in &mut actions {
                *x += perturbation.random_range(-0.02..0.02);
            }
            let oa = a.step(&actions).unwrap();
            let ob = b.step(&actions).unwrap();
            assert_eq!(oa, ob, "{name}: outputs differ at step {step}");
            if oa.terminated || oa.truncated {
                ends += 1;
                assert_eq!(a.reset(None).unwrap(), b.reset(None).unwrap());
                controller = Controller::new(a.outputs());
            }
        }
        assert_eq!(ends, 0, "{name}: the tracking controller should not lose the random target");
        println!("{name}: {steps} identical steps, final tracking error {:.3} m", a.outputs().tracking_error);
    }
}

/// reset(Some(seed)) restarts the same episode.
#[test]
fn reset_with_the_same_seed_replays_the_episode() {
    let robot = arc_robot("cdpr4", None);
    let mut e = env(&robot, TrajectoryKind::Random, 1000, 0);
    let run = |e: &mut Env| -> Vec<cdpr::BatchOutputs> {
        let mut controller = Controller::new(e.reset(Some(7)).unwrap());
        (0..100)
            .map(|_| {
                let actions = controller.actions(&robot, e.outputs());
                e.step(&actions).unwrap();
                e.buffers().clone()
            })
            .collect()
    };
    let first = run(&mut e);
    assert_eq!(first, run(&mut e));
}

/// Different seeds give different random targets (and identical ones for a fixed path).
#[test]
fn different_seeds_differ_on_random() {
    let robot = arc_robot("cdpr4", Some("obs_noise: 0.0"));
    let hold = |e: &mut Env| e.outputs().set_speed.iter().map(|u| u / 50.0).collect::<Vec<_>>();
    let targets = |kind, seed| -> Vec<cdpr::Vec3> {
        let mut e = env(&robot, kind, 1000, seed);
        e.reset(None).unwrap();
        let a = hold(&mut e);
        (0..20).map(|_| e.step(&a).unwrap().target_position).collect()
    };
    let (t1, t2) = (targets(TrajectoryKind::Random, 1), targets(TrajectoryKind::Random, 2));
    assert!(t1.iter().zip(&t2).all(|(a, b)| a != b), "random targets must differ between seeds");
    assert_eq!(targets(TrajectoryKind::Spiral, 1), targets(TrajectoryKind::Spiral, 2));
}

/// Observation noise draws from its own stream: switching it off changes the observations
/// by at most the truncation (5e-4 normalised) and leaves targets and dynamics unchanged.
#[test]
fn observation_noise_is_bounded_and_separate() {
    let noisy = arc_robot("cdpr4", None);
    let clean = arc_robot("cdpr4", Some("obs_noise: 0.0"));
    assert_eq!(clean.config.observation.noise_std, 0.0);
    let trunc = noisy.config.observation.noise_truncation;
    let (mut a, mut b) = (env(&noisy, TrajectoryKind::Random, 1000, 3), env(&clean, TrajectoryKind::Random, 1000, 3));
    a.reset(None).unwrap();
    b.reset(None).unwrap();
    let mut controller = Controller::new(b.outputs());
    let mut differs = false;
    for _ in 0..100 {
        let actions = controller.actions(&clean, b.outputs());
        let oa = a.step(&actions).unwrap();
        let ob = b.step(&actions).unwrap();
        assert_eq!(oa.target_position, ob.target_position);
        assert_eq!(oa.ee_position, ob.ee_position);
        for (x, y) in oa.observation.iter().zip(ob.observation) {
            // f32 storage adds ~6e-8 of rounding on values of size <= 1.
            assert!((x - y).abs() as f64 <= trunc + 1e-6, "noise {} beyond truncation {trunc}", x - y);
            differs |= x != y;
        }
    }
    assert!(differs, "observation noise is configured but never applied");
}

/// Step an env of `first` and one of `second` (the spiral, seed 3) side by side with the
/// same actions, those of the [`Controller`] on the first; `check` sees both outputs at
/// reset and after every step, `steps` times.
fn side_by_side(
    first: &Arc<Robot>,
    second: &Arc<Robot>,
    steps: usize,
    mut check: impl FnMut(usize, OutputsRef<'_>, OutputsRef<'_>),
) {
    let (mut a, mut b) = (env(first, TrajectoryKind::Spiral, 1000, 3), env(second, TrajectoryKind::Spiral, 1000, 3));
    let (mut out_a, mut out_b) = (a.reset(None).unwrap(), b.reset(None).unwrap());
    let mut controller = Controller::new(out_a);
    for step in 0..steps {
        check(step, out_a, out_b);
        let actions = controller.actions(first, out_a);
        out_a = a.step(&actions).unwrap();
        out_b = b.step(&actions).unwrap();
    }
}

/// The anticipation layout is the thesis's observation followed by the previous target
/// length: without noise its first six entries equal the thesis layout's bit for bit, and
/// its seventh is the fifth entry of the step before (the target at rest at reset).
#[test]
fn anticipation_layout_appends_the_previous_target_length() {
    for name in ROBOTS {
        let thesis = arc_robot(name, Some("observation: {noise_std: 0.0}"));
        let anticipation = arc_robot(name, Some("observation: {noise_std: 0.0, layout: anticipation}"));
        assert_eq!(anticipation.config.observation.layout.dim(), 7);
        let n = thesis.n_cables();
        let mut previous_target: Option<Vec<f32>> = None;
        side_by_side(&thesis, &anticipation, 200, |step, out_a, out_b| {
            assert_eq!(out_b.observation.len(), n * 7);
            let target: Vec<f32> = (0..n).map(|k| out_b.observation[k * 7 + 4]).collect();
            let previous = previous_target.as_ref().unwrap_or(&target);
            for (k, previous) in previous.iter().enumerate() {
                let (row_a, row_b) = (&out_a.observation[k * 6..(k + 1) * 6], &out_b.observation[k * 7..(k + 1) * 7]);
                assert_eq!(row_a, &row_b[..6], "{name} step {step} cable {k}");
                assert_eq!(row_b[6], *previous, "{name} step {step} cable {k}");
            }
            previous_target = Some(target);
        });
    }
}

/// The incremental layout is the anticipation layout followed by the set speed the winch
/// applied over the last step over the speed limit: its first seven entries equal the
/// anticipation layout's bit for bit, noise included (the command itself carries none),
/// and its eighth is the reported set speed (the hold speed at reset).
#[test]
fn incremental_layout_appends_the_applied_set_speed() {
    for name in ROBOTS {
        let anticipation = arc_robot(name, Some("observation: {layout: anticipation}"));
        let incremental = arc_robot(name, Some("observation: {layout: incremental}"));
        assert_eq!(incremental.config.observation.layout.entries()[7], "u_t-1");
        let (n, limit) = (incremental.n_cables(), incremental.config.motor.speed_limit);
        let mut moved = false;
        side_by_side(&anticipation, &incremental, 200, |step, out_a, out_b| {
            assert_eq!(out_b.observation.len(), n * 8);
            for k in 0..n {
                let (row_a, row_b) = (&out_a.observation[k * 7..(k + 1) * 7], &out_b.observation[k * 8..(k + 1) * 8]);
                assert_eq!(row_a, &row_b[..7], "{name} step {step} cable {k}");
                let u = (out_b.set_speed[k] / limit).clamp(-1.0, 1.0) as f32;
                assert_eq!(row_b[7], u, "{name} step {step} cable {k}");
                moved |= u.abs() > 0.05;
            }
        });
        assert!(moved, "{name}: the set speeds never left the hold");
    }
}

/// The integral layout is the anticipation layout followed by E_t, the integral of each
/// cable's length error (L - L_target) dt over integral_scale, held within +-1: zero at
/// reset, the running sum of the reported errors while unclamped, its first seven entries
/// those of the anticipation layout, noise included.
#[test]
fn integral_layout_appends_the_integral_of_the_length_error() {
    for name in ROBOTS {
        let anticipation = arc_robot(name, Some("observation: {layout: anticipation}"));
        let integral = arc_robot(name, Some("observation: {layout: integral, integral_scale: 0.02}"));
        assert_eq!(integral.config.observation.layout.entries()[7], "E_t");
        let (n, dt, scale) = (integral.n_cables(), integral.config.dt, 0.02);
        let mut sums = vec![0.0f64; n];
        let mut grew = false;
        side_by_side(&anticipation, &integral, 300, |step, out_a, out_b| {
            if step > 0 {
                // The errors of the step just taken join the sum (none at reset).
                for (k, sum) in sums.iter_mut().enumerate() {
                    *sum = (*sum + (out_b.cable_length[k] - out_b.target_length[k]) * dt).clamp(-scale, scale);
                }
            }
            assert_eq!(out_b.observation.len(), n * 8);
            for k in 0..n {
                let (row_a, row_b) = (&out_a.observation[k * 7..(k + 1) * 7], &out_b.observation[k * 8..(k + 1) * 8]);
                assert_eq!(row_a, &row_b[..7], "{name} step {step} cable {k}");
                assert!((-1.0..=1.0).contains(&row_b[7]), "{name} step {step} cable {k}: {}", row_b[7]);
                if sums[k].abs() < scale {
                    let expected = (sums[k] / scale) as f32;
                    assert!(
                        (row_b[7] - expected).abs() <= 1e-4,
                        "{name} step {step} cable {k}: {} vs {expected}",
                        row_b[7]
                    );
                }
                grew |= row_b[7].abs() > 0.01;
            }
        });
        assert!(grew, "{name}: the integral never moved");
    }
}

/// Shapes and ranges of one step's outputs.
#[test]
fn outputs_have_the_documented_shapes_and_ranges() {
    for name in ROBOTS {
        let robot = arc_robot(name, None);
        let n = robot.n_cables();
        let dof = robot.dof;
        let mut e = env(&robot, TrajectoryKind::Spiral, 1000, 0);
        let out = e.reset(None).unwrap();
        let obs_dim = ObservationLayout::Thesis.dim();
        assert_eq!(robot.config.observation.layout, ObservationLayout::Thesis, "{name}: the default layout");
        assert_eq!(out.observation.len(), n * obs_dim);
        assert_eq!(out.central_observation.len(), cdpr::outputs::central_observation_dim(n, dof));
        assert_eq!(out.state.len(), cdpr::outputs::state_dim(n, dof));
        // At reset the length history is the current length, repeated.
        for k in 0..n {
            let row = &out.observation[k * obs_dim..(k + 1) * obs_dim];
            assert!(row[..4].iter().all(|x| (x - row[0]).abs() <= 2e-3), "{name}: history {row:?}");
        }
        // The env starts at rest in the static hold, currents within the limits.
        let [i_min, i_max] = robot.config.motor.current_limits;
        assert!(out.current.iter().all(|i| *i >= i_min - 1e-9 && *i <= i_max + 1e-9), "{name}: {:?}", out.current);
        assert!(out.reward.iter().all(|r| *r == 0.0));
        let mut controller = Controller::new(out);
        for _ in 0..20 {
            let actions = controller.actions(&robot, e.outputs());
            let out = e.step(&actions).unwrap();
            for v in out.observation.iter().chain(out.central_observation).chain(out.state) {
                assert!((-1.0..=1.0).contains(v), "{name}: observation entry {v}");
            }
            assert_eq!(out.reward.len(), n);
        }
    }
}

/// Holding the reset's set speeds keeps the end effector where it started.
#[test]
fn env_starts_in_equilibrium() {
    let robot = arc_robot("cdpr4", None);
    let mut e = env(&robot, TrajectoryKind::Random, 1000, 0);
    let out = e.reset(None).unwrap();
    let start = out.ee_position;
    let hold: Vec<f64> = out.set_speed.iter().map(|u| u / robot.config.motor.speed_limit).collect();
    for _ in 0..100 {
        let out = e.step(&hold).unwrap();
        assert!(out.saturated.iter().all(|s| !s), "the hold is within the current limits");
        // Same bound as the static-hold test in dynamics.rs (drift 3e-11 m measured).
        assert!((out.ee_position - start).norm() < 1e-7, "drifted to {:?}", out.ee_position);
    }
}

#[test]
fn invalid_calls_are_errors() {
    let robot = arc_robot("cdpr4", None);
    let mut e = env(&robot, TrajectoryKind::Random, 3, 0);
    assert_eq!(e.step(&[0.0; 4]).unwrap_err(), EnvError::NotReset);
    e.reset(None).unwrap();
    assert_eq!(e.step(&[0.0; 3]).unwrap_err(), EnvError::ActionCount { expected: 4, got: 3 });
    assert_eq!(e.step(&[0.0; 5]).unwrap_err(), EnvError::ActionCount { expected: 4, got: 5 });
    match e.step(&[0.0, 0.0, f64::NAN, 0.0]) {
        Err(EnvError::NonFiniteAction { cable: 2, value }) => assert!(value.is_nan()),
        other => panic!("NaN action gave {other:?}"),
    }
    assert_eq!(
        e.step(&[f64::NEG_INFINITY, 0.0, 0.0, 0.0]).unwrap_err(),
        EnvError::NonFiniteAction { cable: 0, value: f64::NEG_INFINITY }
    );
    // Rejected calls do not advance the episode.
    assert_eq!(e.steps(), 0);
    let hold: Vec<f64> = e.outputs().set_speed.iter().map(|u| u / 50.0).collect();
    for _ in 0..3 {
        e.step(&hold).unwrap();
    }
    assert!(e.outputs().truncated);
    assert_eq!(e.step(&hold).unwrap_err(), EnvError::EpisodeOver);
    e.reset(None).unwrap();
    e.step(&hold).unwrap();
    // Bad options.
    assert!(matches!(
        Env::new(robot.clone(), options(TrajectoryKind::Random, 0, 0), None),
        Err(EnvError::Config(c)) if c.field == "max_cycles"
    ));
    assert!(e.set_max_cycles(0).is_err());
}

/// Actions outside [-1, 1] are clipped: the same step as with the clipped actions.
#[test]
fn out_of_range_actions_are_clipped() {
    let robot = arc_robot("cdpr8", None);
    let (mut a, mut b) = (env(&robot, TrajectoryKind::Random, 100, 9), env(&robot, TrajectoryKind::Random, 100, 9));
    a.reset(None).unwrap();
    b.reset(None).unwrap();
    let wild = [7.0, -3.0, 1.5, -1.0001, 0.3, -0.2, 1e9, -1e9];
    let clipped = [1.0, -1.0, 1.0, -1.0, 0.3, -0.2, 1.0, -1.0];
    for _ in 0..3 {
        let oa = a.step(&wild).unwrap();
        let ob = b.step(&clipped).unwrap();
        assert_eq!(oa, ob);
        assert_eq!(oa.action, clipped.to_vec());
    }
}

/// Truncation at max_cycles (not before), and the step after it is an error.
#[test]
fn truncates_at_max_cycles() {
    let robot = arc_robot("cdpr4", None);
    let mut e = env(&robot, TrajectoryKind::Random, 30, 4);
    let mut controller = Controller::new(e.reset(None).unwrap());
    assert_eq!(e.episode_length(), 30);
    for step in 1..=30 {
        let actions = controller.actions(&robot, e.outputs());
        let out = e.step(&actions).unwrap();
        assert!(!out.terminated);
        assert_eq!(out.truncated, step == 30, "step {step}");
    }
    assert_eq!(e.step(&[0.0; 4]).unwrap_err(), EnvError::EpisodeOver);
    // A random episode continues from where the last one ended (thesis 3.3) ...
    let end = e.outputs().ee_position;
    assert!(robot.target_box.contains(&end));
    assert_eq!(e.reset(None).unwrap().ee_position, end);
    // ... unless reseeded.
    assert_eq!(e.reset(Some(4)).unwrap().ee_position, robot.start);
}

/// A finite trajectory ends the episode with its path: a 0.4 s recorded track (a relative
/// CSV path resolved against the config folder) lasts 40 steps whatever max_cycles says.
#[test]
fn truncates_at_the_end_of_a_finite_trajectory() {
    let dir = std::env::temp_dir().join(format!("cdpr_env_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("short.csv"), "t,x,y,z\n0.0,3.4,0.0,1.3\n0.4,3.5,0.0,1.3\n").unwrap();
    let robot = arc_robot("cdpr4", Some("trajectories: {recorded: {track: short.csv}}"));
    let result = Env::new(robot.clone(), options(TrajectoryKind::Recorded, 1000, 0), Some(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
    let mut e = result.unwrap();
    assert_eq!(e.episode_length(), 40);
    let mut controller = Controller::new(e.reset(None).unwrap());
    for step in 1..=40 {
        let actions = controller.actions(&robot, e.outputs());
        let out = e.step(&actions).unwrap();
        assert!(!out.terminated);
        assert_eq!(out.truncated, step == 40, "step {step}");
    }
    assert!((e.outputs().target_position - cdpr::Vec3::new(3.5, 0.0, 1.3)).norm() < 1e-12);
    // The spiral lasts j_max * 80 steps; max_cycles still caps it.
    let spiral = env(&robot, TrajectoryKind::Spiral, 5000, 0);
    assert_eq!(spiral.episode_length(), 24 * 80);
    assert_eq!(env(&robot, TrajectoryKind::Spiral, 100, 0).episode_length(), 100);
    // Without the config folder the relative path does not resolve: an error naming it.
    let err = Env::new(robot.clone(), options(TrajectoryKind::Recorded, 1000, 0), None).unwrap_err();
    assert!(matches!(err, EnvError::Config(ref c) if c.field == "trajectories.recorded.track"), "{err:?}");
}

/// Driving every winch at -1 drops the end effector out of the workspace: the episode is
/// terminated (not truncated), and the next random episode starts at the configured start.
#[test]
fn terminates_when_the_end_effector_leaves_the_workspace() {
    for name in ROBOTS {
        let robot = arc_robot(name, None);
        let n = robot.n_cables();
        let mut e = env(&robot, TrajectoryKind::Random, 1000, 0);
        e.reset(None).unwrap();
        let mut steps = 0;
        while !e.outputs().terminated {
            let out = e.step(&vec![-1.0; n]).unwrap();
            steps += 1;
            assert!(!out.truncated);
            assert!(steps < 300, "{name}: still inside after {steps} steps at {:?}", out.ee_position);
        }
        let out = e.outputs();
        assert!(!robot.workspace.contains(&out.ee_position), "{name}: terminated inside the workspace");
        assert!(out.ee_position.z < robot.workspace.min.z, "{name}: expected it to fall out of the bottom");
        assert_eq!(e.step(&vec![0.0; n]).unwrap_err(), EnvError::EpisodeOver);
        assert_eq!(e.reset(None).unwrap().ee_position, robot.start);
        println!("{name}: left the workspace after {steps} steps");
    }
}

/// `reward.termination_penalty` is subtracted from every cable's reward on the step that
/// terminates, and nowhere else: the same run with and without it differs only there.
#[test]
fn termination_penalty_applies_once_on_the_terminating_step() {
    for mode in [RewardMode::Collaborative, RewardMode::Individual] {
        let plain = arc_robot("cdpr4", None);
        let penalised = arc_robot("cdpr4", Some("reward: {termination_penalty: 250.0}"));
        let opts = EnvOptions { reward_mode: mode, ..options(TrajectoryKind::Random, 1000, 3) };
        let mut a = Env::new(plain, opts.clone(), None).unwrap();
        let mut b = Env::new(penalised, opts, None).unwrap();
        a.reset(None).unwrap();
        b.reset(None).unwrap();
        let mut steps = 0;
        loop {
            let ra = a.step(&[-1.0; 4]).unwrap();
            let rb = b.step(&[-1.0; 4]).unwrap();
            steps += 1;
            assert_eq!(ra.terminated, rb.terminated);
            for (x, y) in ra.reward.iter().zip(rb.reward) {
                let expected = if ra.terminated { x - 250.0 } else { *x };
                assert_eq!(*y, expected, "{mode:?}, step {steps}");
            }
            if ra.terminated {
                break;
            }
            assert!(steps < 300);
        }
    }
}

/// A start pose that cannot be held (just under cdpr4's top edge) is refused up front.
#[test]
fn infeasible_start_is_refused() {
    let robot = arc_robot("cdpr4", Some("start: [3.41445, 2.6]"));
    match Env::new(robot, options(TrajectoryKind::Random, 100, 0), None) {
        Err(EnvError::Infeasible(msg)) => assert!(msg.contains("start"), "{msg}"),
        other => panic!("expected an infeasible start, got {:?}", other.map(|_| ())),
    }
}
