//! Domain randomisation and the `mixture` trajectory (model.md §6, §9): seeded draws,
//! reported in the outputs, reproducible in the batch, off = today's outputs, weights
//! followed, bad ranges rejected with the field named.

mod common;

use std::sync::Arc;

use cdpr::batch::env_seed;
use cdpr::randomize::{parameter_names, SCALAR_PARAMETERS, TRAJECTORY_COMPONENT};
use cdpr::{Batch, BatchOptions, Env, EnvOptions, RewardMode, Robot, TrajectoryKind};
use common::{arc_robot, robot_with};

const RANDOMIZE: &str = "randomize: {mass: [0.5, 2.0], observation_noise: [0.0, 1.0e-4], pose_error: [0.0, 0.01], \
    anchor_error: 0.01, torque_constant_scale: [0.9, 1.1], speed_gain_scale: [0.8, 1.2]}";

fn options(trajectory: TrajectoryKind, seed: u64) -> EnvOptions {
    EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles: 200, seed }
}

fn env(robot: &Arc<Robot>, trajectory: TrajectoryKind, seed: u64) -> Env {
    Env::new(robot.clone(), options(trajectory, seed), None).unwrap()
}

fn parameter(env: &Env, name: &str) -> f64 {
    let robot = env.robot();
    let names = parameter_names(robot.n_cables(), robot.dof);
    env.outputs().episode_parameters[names.iter().position(|n| n == name).unwrap()]
}

/// Run an episode of hold actions; returns the tracking errors.
fn errors(env: &mut Env, steps: usize) -> Vec<f64> {
    let hold: Vec<f64> = env.outputs().set_speed.iter().map(|u| u / env.robot().config.motor.speed_limit).collect();
    (0..steps).map(|_| env.step(&hold).unwrap().tracking_error).collect()
}

#[test]
fn draws_are_seeded_reported_and_within_their_ranges() {
    let robot = arc_robot("cdpr4", Some(RANDOMIZE));
    let mut masses = Vec::new();
    for seed in 0..20 {
        let mut a = env(&robot, TrajectoryKind::Random, seed);
        let mut b = env(&robot, TrajectoryKind::Random, seed);
        assert_eq!(a.reset(None).unwrap(), b.reset(None).unwrap(), "seed {seed}");
        let mass = parameter(&a, "mass");
        assert!((0.5..=2.0).contains(&mass), "mass {mass}");
        let noise = parameter(&a, "observation_noise");
        assert!((0.0..=1.0e-4).contains(&noise));
        let kc = parameter(&a, "torque_constant") / robot.config.motor.torque_constant;
        assert!((0.9..=1.1).contains(&kc));
        let offset = parameter(&a, "anchor_offset[2].z");
        assert!(offset.abs() <= 0.01 && offset != 0.0);
        assert_eq!(parameter(&a, "attachment_offset[0].x"), 0.0);
        assert_eq!(parameter(&a, "trajectory_component"), -1.0);
        // Same seed, same actions: same episode; the parameters stay over the episode.
        assert_eq!(errors(&mut a, 50), errors(&mut b, 50));
        assert_eq!(parameter(&a, "mass"), mass);
        masses.push(mass);
        // A new episode without a seed draws again.
        a.reset(None).unwrap();
        assert_ne!(parameter(&a, "mass"), mass);
    }
    masses.sort_by(f64::total_cmp);
    assert!(masses[0] < 0.8 && masses[19] > 1.7, "draws spread over the range: {masses:?}");
}

#[test]
fn the_drawn_mass_is_the_simulated_one() {
    // Holding the nominal set speeds, a heavier drawn mass sinks and a lighter one rises.
    let robot = arc_robot("cdpr4", Some("randomize: {mass: [2.0, 2.0]}"));
    let nominal = arc_robot("cdpr4", None);
    let (mut heavy, mut plain) = (env(&robot, TrajectoryKind::Random, 3), env(&nominal, TrajectoryKind::Random, 3));
    heavy.reset(None).unwrap();
    plain.reset(None).unwrap();
    assert_eq!(parameter(&heavy, "mass"), 2.0);
    assert_eq!(parameter(&plain, "mass"), 1.0);
    // The hold currents hold the drawn mass: larger than the nominal robot's.
    let current = |e: &Env| e.outputs().current.iter().sum::<f64>();
    assert!(current(&heavy) > 1.5 * current(&plain));
    // The nominal robot's hold speeds cannot hold 2 kg.
    let hold: Vec<f64> = plain.outputs().set_speed.iter().map(|u| u / nominal.config.motor.speed_limit).collect();
    for _ in 0..20 {
        heavy.step(&hold).unwrap();
    }
    assert!(heavy.outputs().ee_position[2] < nominal.start[2] - 1e-3);
}

#[test]
fn randomisation_off_changes_nothing() {
    // An empty section and the ranges' degenerate "nominal" draws leave the episode as it was.
    let base = arc_robot("cdpr8", None);
    let empty = arc_robot("cdpr8", Some("randomize: {}"));
    for kind in [TrajectoryKind::Random, TrajectoryKind::Spiral] {
        let (mut a, mut b) = (env(&base, kind, 7), env(&empty, kind, 7));
        assert_eq!(a.reset(None).unwrap(), b.reset(None).unwrap());
        assert_eq!(errors(&mut a, 100), errors(&mut b, 100));
        assert_eq!(a.outputs(), b.outputs());
    }
    // Randomising only the observation noise leaves targets and physics unchanged.
    let noisy = arc_robot("cdpr8", Some("randomize: {observation_noise: [1.0e-4, 2.0e-4]}"));
    let (mut a, mut b) = (env(&base, TrajectoryKind::Random, 7), env(&noisy, TrajectoryKind::Random, 7));
    a.reset(None).unwrap();
    b.reset(None).unwrap();
    assert_eq!(errors(&mut a, 100), errors(&mut b, 100));
    assert_ne!(a.outputs().observation, b.outputs().observation);
}

#[test]
fn pose_error_reaches_the_centralised_observation_only() {
    let base = arc_robot("cdpr4", Some("observation: {noise_std: 0.0}"));
    let posed = arc_robot("cdpr4", Some("observation: {noise_std: 0.0}\nrandomize: {pose_error: [0.01, 0.01]}"));
    let (mut a, mut b) = (env(&base, TrajectoryKind::Random, 1), env(&posed, TrajectoryKind::Random, 1));
    a.reset(None).unwrap();
    b.reset(None).unwrap();
    assert_eq!(errors(&mut a, 30), errors(&mut b, 30));
    let (oa, ob) = (a.outputs(), b.outputs());
    assert_eq!(oa.observation, ob.observation);
    assert_eq!(oa.state, ob.state);
    assert_ne!(oa.central_observation, ob.central_observation);
    assert_eq!(parameter(&b, "pose_error"), 0.01);
}

#[test]
fn each_batch_env_matches_a_single_env_under_env_seed() {
    for name in ["cdpr4", "cdpr12"] {
        let robot = arc_robot(name, Some(RANDOMIZE));
        let mut batch = Batch::new(
            robot.clone(),
            options(TrajectoryKind::Random, 0),
            BatchOptions { num_envs: 4, auto_reset: true, num_threads: Some(1) },
            None,
        )
        .unwrap();
        batch.reset(Some(11)).unwrap();
        let dim = cdpr::outputs::Shape::EpisodeParameters.width(&batch.outputs().dims());
        for i in 0..4 {
            let mut single = env(&robot, TrajectoryKind::Random, 0);
            single.reset(Some(env_seed(11, i))).unwrap();
            assert_eq!(
                &batch.outputs().episode_parameters()[i * dim..(i + 1) * dim],
                single.outputs().episode_parameters
            );
            assert_eq!(batch.outputs().env(i), single.outputs(), "{name} env {i}");
        }
        assert_eq!(dim, SCALAR_PARAMETERS.len() + 2 * robot.n_cables() * robot.dof);
    }
}

#[test]
fn mixture_draws_follow_their_weights() {
    let overrides = "trajectories: {mixture: {components: [\
        {kind: random, weight: 0.5}, {kind: hold, weight: 0.3, settings: {offset: 0.02}}, \
        {kind: noisy_fixed, weight: 0.2, settings: {amplitude: 0.05}}, {kind: cardioid, weight: 0.0}]}}";
    let robot = arc_robot("cdpr4", Some(overrides));
    let mut env = env(&robot, TrajectoryKind::Mixture, 5);
    let mut counts = [0usize; 4];
    let episodes = 4000;
    for _ in 0..episodes {
        env.reset(None).unwrap();
        let component = env.outputs().episode_parameters[TRAJECTORY_COMPONENT] as usize;
        counts[component] += 1;
        let target = env.outputs().target_position;
        match component {
            // A hold stays within its own offset of the start, and does not move.
            1 => {
                let start = env.outputs().ee_position;
                assert!((target - start).abs().max() <= 0.02 + 1e-12);
                env.step(&[0.0; 4]).unwrap();
                assert_eq!(env.outputs().target_position, target);
            }
            // The component's own amplitude, not the robot config's 0.1 m.
            2 => assert!((target.x - 3.4).abs() <= 0.05 + 1e-12),
            _ => {}
        }
    }
    assert_eq!(counts[3], 0, "a zero weight is never drawn");
    for (i, w) in [0.5, 0.3, 0.2].iter().enumerate() {
        let share = counts[i] as f64 / episodes as f64;
        // 4000 draws: the share's standard deviation is below 0.008.
        assert!((share - w).abs() < 0.03, "component {i}: share {share} vs weight {w}");
    }
    // Seeded: the same seed draws the same components.
    let draw = |seed| {
        let mut e = Env::new(robot.clone(), options(TrajectoryKind::Mixture, seed), None).unwrap();
        (0..20).map(|_| e.reset(None).unwrap().episode_parameters[TRAJECTORY_COMPONENT]).collect::<Vec<f64>>()
    };
    assert_eq!(draw(9), draw(9));
    assert_ne!(draw(9), draw(10));
}

#[test]
fn bad_ranges_and_weights_name_the_field() {
    let cases = [
        ("randomize: {mass: [2.0, 0.5]}", "randomize.mass"),
        ("randomize: {mass: [0.0, 1.0]}", "randomize.mass"),
        ("randomize: {observation_noise: [-1.0, 1.0]}", "randomize.observation_noise"),
        ("randomize: {anchor_error: -0.01}", "randomize.anchor_error"),
        ("randomize: {torque_constant_scale: [0.9, .nan]}", "randomize.torque_constant_scale"),
        ("randomize: {masses: [1.0, 2.0]}", "randomize"),
        (
            "trajectories: {mixture: {components: [{kind: random, weight: -1.0}]}}",
            "trajectories.mixture.components[0].weight",
        ),
        ("trajectories: {mixture: {components: [{kind: random, weight: 0.0}]}}", "trajectories.mixture.components"),
        (
            "trajectories: {mixture: {components: [{kind: mixture, weight: 1.0}]}}",
            "trajectories.mixture.components[0].kind",
        ),
        (
            "trajectories: {mixture: {components: [{kind: walk, weight: 1.0}]}}",
            "trajectories.mixture.components[0].kind",
        ),
        (
            "trajectories: {mixture: {components: [{kind: noisy_fixed, weight: 1.0, settings: {amplitude: -1.0}}]}}",
            "trajectories.mixture.components[0].settings.amplitude",
        ),
        (
            "trajectories: {mixture: {components: [{kind: hold, weight: 1.0, settings: {offsett: 1.0}}]}}",
            "trajectories.mixture.components[0].settings",
        ),
        ("trajectories: {hold: {offset: -0.1}}", "trajectories.hold.offset"),
    ];
    for (overrides, field) in cases {
        let value: serde_norway::Value = serde_norway::from_str(overrides).unwrap();
        let err = cdpr::shipped::load("cdpr4", Some(&value)).expect_err(overrides);
        assert!(err.field.starts_with(field), "{overrides}: got field {:?} ({})", err.field, err.message);
    }
    // A mixture with no components cannot be used.
    let robot = arc_robot("cdpr4", None);
    let err = Env::new(robot, options(TrajectoryKind::Mixture, 0), None).unwrap_err();
    assert!(err.to_string().contains("trajectories.mixture.components"), "{err}");
    // A mixture component's path must fit the target box like the kind's own.
    let robot = robot_with(
        "cdpr4",
        Some("trajectories: {mixture: {components: [{kind: cardioid, weight: 1.0, settings: {size: 5.0}}]}}"),
    );
    let err = Env::new(Arc::new(robot), options(TrajectoryKind::Mixture, 0), None).unwrap_err();
    assert!(err.to_string().contains("trajectories.mixture.components[0]"), "{err}");
}
