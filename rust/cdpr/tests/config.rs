//! Config schema and validation (configs/robots/*.yaml, model.md §1): every error names
//! the field at fault; overrides and aliases apply.

mod common;

use cdpr::{ConfigError, Robot, RobotConfig};
use common::robot_with;

fn yaml(name: &str) -> &'static str {
    cdpr::shipped::yaml(name).unwrap()
}

fn overrides(text: &str) -> serde_norway::Value {
    serde_norway::from_str(text).unwrap()
}

/// Load `name` with `from` replaced by `to` in its YAML text (exactly once).
fn edited(name: &str, from: &str, to: &str) -> Result<RobotConfig, ConfigError> {
    let text = yaml(name);
    assert_eq!(text.matches(from).count(), 1, "{from:?} must occur once in {name}.yaml");
    RobotConfig::from_yaml_str(&text.replacen(from, to, 1), None)
}

fn with_overrides(name: &str, o: &str) -> Result<RobotConfig, ConfigError> {
    cdpr::shipped::load(name, Some(&overrides(o)))
}

#[track_caller]
fn assert_field(result: Result<RobotConfig, ConfigError>, field: &str) -> ConfigError {
    match result {
        Err(e) => {
            assert_eq!(e.field, field, "wrong field for error: {e}");
            assert!(e.to_string().contains(field), "the message names the field: {e}");
            e
        }
        Ok(_) => panic!("expected an error naming `{field}`"),
    }
}

/// The shipped robots match the table of model.md §1 and the thesis parameters.
#[test]
fn shipped_robots_load_with_the_documented_parameters() {
    assert_eq!(cdpr::shipped::names(), vec!["cdpr4", "cdpr8", "cdpr8_crossed", "cdpr12"]);
    for (name, dof, cables) in [("cdpr4", 2, 4), ("cdpr8", 3, 8), ("cdpr8_crossed", 3, 8), ("cdpr12", 3, 12)] {
        let cfg = cdpr::shipped::load(name, None).unwrap();
        assert_eq!((cfg.name.as_str(), cfg.dof, cfg.cables.len()), (name, dof, cables));
        let m = &cfg.motor;
        assert_eq!((m.torque_constant, m.speed_gain, m.drum_radius), (0.123, 1.0, 0.0178));
        assert_eq!((m.current_limits, m.speed_limit), ([0.3, 6.0], 50.0));
        assert_eq!((cfg.mass, cfg.dt, cfg.substeps), (1.0, 0.01, 10));
        assert_eq!((cfg.reward.alpha, cfg.reward.scale), ([1.0, 0.0, 0.001, 0.5], 20.0));
        // The policy's normalisation constants are shared by every shipped robot.
        assert_eq!((cfg.observation.length_scale, cfg.observation.current_range), (8.0, [0.3, 6.0]));
        let robot = Robot::new(cfg).unwrap();
        assert!(robot.workspace.contains(&robot.start));
        assert_eq!(robot.weight, cdpr::Vec3::new(0.0, 0.0, -9.81));
    }
    let cdpr4 = cdpr::shipped::load("cdpr4", None).unwrap();
    assert_eq!((cdpr4.workspace.min.clone(), cdpr4.workspace.max.clone()), (vec![0.0, 0.0], vec![6.8289, 2.623]));
    let err = cdpr::shipped::load("cdpr5", None).unwrap_err();
    assert_eq!(err.field, "robot");
}

#[test]
fn unknown_keys_are_rejected_with_their_path() {
    let e = assert_field(edited("cdpr4", "dof: 2\n", "dof: 2\nfoo: 1\n"), "foo");
    assert!(e.message.contains("unknown field"), "{e}");
    assert_field(edited("cdpr4", "speed_limit: 50.0", "speed_limit: 50.0\n  foo: 1"), "motor.foo");
    assert_field(edited("cdpr8", "  spiral:\n", "  spiral:\n    turns: 3\n"), "trajectories.spiral.turns");
    assert_field(
        edited(
            "cdpr4",
            "{anchor: [6.8289, 0.0], attachment: [0.0, 0.0]}",
            "{anchor: [6.8289, 0.0], attachment: [0.0, 0.0], pulley: 1}",
        ),
        "cables[2].pulley",
    );
    // As overrides: an unknown top-level key lists the valid ones; nested ones as above.
    let e = assert_field(with_overrides("cdpr4", "mas: 2.0"), "mas");
    assert!(e.message.contains("mass") && e.message.contains("obs_noise"), "{e}");
    assert_field(with_overrides("cdpr4", "motor: {gain: 2.0}"), "motor.gain");
    assert_field(with_overrides("cdpr12", "reward: {scale: 10, beta: 1}"), "reward.beta");
}

#[test]
fn missing_keys_are_named() {
    assert_field(edited("cdpr4", "mass: 1.0   ", "   "), "mass");
    assert_field(edited("cdpr4", "  speed_gain: 1.0                  # K_motor, A/rps\n", ""), "motor.speed_gain");
}

#[test]
fn too_few_cables_is_an_error() {
    // A planar robot needs dof + 1 = 3 cables: 2 is an error, 3 is allowed.
    let two =
        "cables: [{anchor: [0.0, 2.623], attachment: [0.0, 0.0]}, {anchor: [6.8289, 2.623], attachment: [0.0, 0.0]}]";
    let e = assert_field(with_overrides("cdpr4", two), "cables");
    assert!(e.message.contains("at least 3"), "{e}");
    let three = "cables: [{anchor: [0.0, 2.623], attachment: [0.0, 0.0]}, {anchor: [6.8289, 2.623], attachment: [0.0, 0.0]}, {anchor: [3.4, 0.0], attachment: [0.0, 0.0]}]";
    assert!(with_overrides("cdpr4", three).is_ok());
    // A spatial robot needs 4.
    let e = assert_field(
        with_overrides("cdpr8", "cables: [{anchor: [0, 0, 2.623], attachment: [0, 0, 0]}, {anchor: [6, 0, 2.623], attachment: [0, 0, 0]}, {anchor: [3, 3, 0], attachment: [0, 0, 0]}]"),
        "cables",
    );
    assert!(e.message.contains("at least 4"), "{e}");
}

#[test]
fn coincident_anchors_are_an_error() {
    let e = assert_field(
        edited(
            "cdpr4",
            "{anchor: [6.8289, 0.0], attachment: [0.0, 0.0]}",
            "{anchor: [6.8289, 2.623], attachment: [0.0, 0.0]}",
        ),
        "cables[2].anchor",
    );
    assert!(e.message.contains("cables[1].anchor"), "the message names the other cable: {e}");
}

#[test]
fn non_positive_or_non_finite_mass_is_an_error() {
    for bad in ["0.0", "-1.0", ".nan", ".inf", "-.inf"] {
        assert_field(with_overrides("cdpr4", &format!("mass: {bad}")), "mass");
        assert_field(edited("cdpr8", "mass: 1.0 ", &format!("mass: {bad} ")), "mass");
    }
    assert_field(with_overrides("cdpr4", "mass: heavy"), "mass");
}

#[test]
fn nan_values_name_their_field() {
    assert_field(
        edited(
            "cdpr8",
            "{anchor: [6.8289, 0, 0.0], attachment: [0.1, -0.1, -0.1]}",
            "{anchor: [6.8289, .nan, 0.0], attachment: [0.1, -0.1, -0.1]}",
        ),
        "cables[5].anchor[1]",
    );
    assert_field(with_overrides("cdpr4", "gravity: .nan"), "gravity");
    assert_field(with_overrides("cdpr4", "motor: {drum_radius: .nan}"), "motor.drum_radius");
    assert_field(with_overrides("cdpr4", "current_limits: [0.3, .nan]"), "motor.current_limits");
    assert_field(with_overrides("cdpr4", "obs_noise: .nan"), "observation.noise_std");
    assert_field(with_overrides("cdpr4", "observation: {integral_scale: 0.0}"), "observation.integral_scale");
    assert_field(with_overrides("cdpr4", "observation: {layout: integrl}"), "observation.layout");
    assert_field(with_overrides("cdpr4", "start: [.nan, 1.0]"), "start[0]");
    assert_field(
        with_overrides("cdpr12", "workspace: {min: [0.1, 0.1, .nan], max: [6.7, 2.9, 2.5]}"),
        "workspace.min[2]",
    );
}

#[test]
fn start_outside_the_workspace_is_an_error() {
    assert_field(with_overrides("cdpr4", "start: [7.0, 1.0]"), "start");
    assert_field(with_overrides("cdpr12", "start: [3.4, 1.5, 0.05]"), "start");
    // Wrong number of coordinates is named too.
    let e = assert_field(with_overrides("cdpr4", "start: [3.4, 0.0, 1.3]"), "start");
    assert!(e.message.contains("(x, z)"), "{e}");
}

#[test]
fn broken_parallelogram_is_an_error() {
    // Shift cable 1's anchor by 5 cm: the pair (0, 1) no longer has equal lengths.
    let e = assert_field(
        edited(
            "cdpr12",
            "{anchor: [0.2, 0, 2.623], attachment: [0.1, -0.1, 0.1]}",
            "{anchor: [0.25, 0, 2.623], attachment: [0.1, -0.1, 0.1]}",
        ),
        "parallelogram_pairs[0]",
    );
    assert!(e.message.contains("parallelogram"), "{e}");
    assert_field(with_overrides("cdpr12", "parallelogram_pairs: [[0, 1], [2, 2]]"), "parallelogram_pairs[1]");
    assert_field(with_overrides("cdpr12", "parallelogram_pairs: [[0, 12]]"), "parallelogram_pairs[0]");
}

#[test]
fn other_invalid_values_name_their_field() {
    assert_field(with_overrides("cdpr4", "dof: 4"), "dof");
    assert_field(with_overrides("cdpr4", "current_limits: [6.0, 0.3]"), "motor.current_limits");
    assert_field(with_overrides("cdpr4", "current_limits: [-0.1, 6.0]"), "motor.current_limits");
    assert_field(with_overrides("cdpr4", "substeps: 0"), "substeps");
    assert_field(with_overrides("cdpr4", "dt: 0.0"), "dt");
    assert_field(with_overrides("cdpr4", "target_box: {min: [0.4, 0.3], max: [7.0, 1.9]}"), "target_box");
    assert_field(with_overrides("cdpr4", "alpha: [0, 0, 0, 0]"), "reward.alpha");
    assert_field(with_overrides("cdpr4", "alpha: [1, -1, 0, 0]"), "reward.alpha[1]");
    assert_field(
        with_overrides("cdpr8", "end_effector: {half_extents: [0.1, -0.1, 0.1]}"),
        "end_effector.half_extents[1]",
    );
    assert_field(with_overrides("cdpr4", "dynamics: springy"), "dynamics");
    // Not YAML, not a mapping.
    assert_eq!(RobotConfig::from_yaml_str("dof: [", None).unwrap_err().field, "<yaml>");
    assert_eq!(cdpr::shipped::load("cdpr4", Some(&overrides("[1, 2]"))).unwrap_err().field, "<overrides>");
}

#[test]
fn overrides_apply() {
    let robot = robot_with("cdpr4", Some("mass: 2.0"));
    assert_eq!(robot.mass(), 2.0);
    assert_eq!(robot.weight.z, -2.0 * 9.81);
    // The alias for observation.noise_std.
    let cfg = with_overrides("cdpr8", "obs_noise: 0.0").unwrap();
    assert_eq!(cfg.observation.noise_std, 0.0);
    assert_eq!(cfg.observation.noise_truncation, 5e-4, "the rest of `observation` is kept");
    // Nested mappings merge key by key.
    let cfg = with_overrides("cdpr12", "reward: {scale: 10}").unwrap();
    assert_eq!((cfg.reward.scale, cfg.reward.alpha), (10.0, [1.0, 0.0, 0.001, 0.5]));
    let cfg = with_overrides("cdpr4", "trajectories: {spiral: {j_max: 12}}").unwrap();
    assert_eq!((cfg.trajectories.spiral.j_max, cfg.trajectories.spiral.radius), (12, 0.5));
    // The other aliases.
    let cfg = with_overrides(
        "cdpr4",
        "{reward_scale: 5, alpha: [1, 0.5, 0, 0], length_scale: 10, current_limits: [0.5, 5.0], speed_limit: 40}",
    )
    .unwrap();
    assert_eq!((cfg.reward.scale, cfg.reward.alpha), (5.0, [1.0, 0.5, 0.0, 0.0]));
    assert_eq!(cfg.observation.length_scale, 10.0);
    assert_eq!((cfg.motor.current_limits, cfg.motor.speed_limit), ([0.5, 5.0], 40.0));
    // Overrides are validated like the file.
    assert_field(with_overrides("cdpr4", "reward: {scale: -1}"), "reward.scale");
    // Without overrides nothing changes; a YAML file round-trips through serde.
    let cfg = cdpr::shipped::load("cdpr12", None).unwrap();
    let text = serde_norway::to_string(&cfg).unwrap();
    assert_eq!(RobotConfig::from_yaml_str(&text, None).unwrap(), cfg);
}

/// The end-effector cube must fit in the frame wherever its centre may go.
#[test]
fn end_effector_body_must_fit_in_the_frame() {
    let e = assert_field(
        edited(
            "cdpr8",
            "end_effector: {half_extents: [0.1, 0.1, 0.1]}",
            "end_effector: {half_extents: [0.1, 0.2, 0.1]}",
        ),
        "workspace",
    );
    assert!(e.message.contains("half-extents"), "{e}");
}

/// Values that once aborted, hung or poisoned an env (allocation of a 2^31-turn spiral,
/// 10^9 sub-steps, dt = 1e300) are refused by validation, before anything is allocated,
/// with the field and the allowed range in the message.
#[test]
fn unbounded_values_are_refused_with_their_range() {
    let cases = [
        ("dt: 1.0e300", "dt"),
        ("dt: 1.0e-9", "dt"),
        ("substeps: 1000000000", "substeps"),
        ("mass: 1.0e9", "mass"),
        ("gravity: 1.0e9", "gravity"),
        ("trajectories: {spiral: {j_max: 2147483648}}", "trajectories.spiral.j_max"),
        ("trajectories: {spiral: {period: 1.0e12}}", "trajectories.spiral.period"),
        ("trajectories: {cardioid: {duration: 1.0e12}}", "trajectories.cardioid.duration"),
        ("trajectories: {noisy_fixed: {hold_steps: 4294967295}}", "trajectories.noisy_fixed.hold_steps"),
        ("motor: {speed_limit: 1.0e300}", "motor.speed_limit"),
        ("observation: {noise_std: 1.0e6}", "observation.noise_std"),
        ("observation: {integral_scale: 1.0e6}", "observation.integral_scale"),
        ("reward: {scale: 1.0e300}", "reward.scale"),
        ("elastic: {cable_stiffness: 1.0e300}", "elastic.cable_stiffness"),
        ("start: [1.0e300, 1.0]", "start[0]"),
        ("randomize: {mass: [1.0, 1.0e9]}", "randomize.mass"),
        ("randomize: {anchor_error: 1.0e6}", "randomize.anchor_error"),
    ];
    for (o, field) in cases {
        let e = assert_field(with_overrides("cdpr4", o), field);
        assert!(e.message.contains("must lie in"), "{o}: {e}");
    }
}

/// A path longer than the cap (here 10^4 turns of a 10 s period at 100 Hz) is refused
/// before its points are allocated; so is an elastic model whose stiffness would need
/// more sub-steps than the cap.
#[test]
fn paths_and_sub_steps_are_capped_before_allocation() {
    use cdpr::{Env, EnvOptions, RewardMode, TrajectoryKind};
    use std::sync::Arc;
    let robot = Arc::new(
        cdpr::Robot::new(with_overrides("cdpr4", "trajectories: {spiral: {j_max: 10000, period: 10.0}}").unwrap())
            .unwrap(),
    );
    let options =
        |trajectory| EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles: 10, seed: 0 };
    let err = Env::new(robot, options(TrajectoryKind::Spiral), None).unwrap_err();
    assert!(err.to_string().contains("trajectories.spiral") && err.to_string().contains("at most"), "{err}");
    let stiff =
        with_overrides("cdpr4", "{dynamics: elastic, elastic: {cable_stiffness: 1.0e9, motor_inertia: 1.0e-9}}")
            .unwrap();
    let err = Env::new(Arc::new(cdpr::Robot::new(stiff).unwrap()), options(TrajectoryKind::Random), None).unwrap_err();
    assert!(err.to_string().contains("elastic.cable_stiffness") && err.to_string().contains("sub-steps"), "{err}");
    let err = Env::new(
        Arc::new(cdpr::Robot::new(with_overrides("cdpr4", "{}").unwrap()).unwrap()),
        EnvOptions { max_cycles: usize::MAX, ..options(TrajectoryKind::Random) },
        None,
    )
    .unwrap_err();
    assert!(err.to_string().contains("max_cycles"), "{err}");
}

#[test]
fn a_robot_source_is_a_shipped_name_or_a_yaml_file() {
    use cdpr::shipped::{is_path, load_source};
    assert!(!is_path("cdpr8") && is_path("my_robot.yaml") && is_path("robots/cdpr8"));
    let (shipped, folder) = load_source("cdpr8", None).unwrap();
    assert_eq!((shipped.name.as_str(), folder), ("cdpr8", None));
    let dir = std::env::temp_dir().join(format!("cdpr_source_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("mine.yaml");
    std::fs::write(&file, cdpr::shipped::yaml("cdpr4").unwrap()).unwrap();
    let (config, folder) = load_source(file.to_str().unwrap(), None).unwrap();
    assert_eq!((config.name.as_str(), folder.as_deref()), ("cdpr4", Some(dir.as_path())));
    let unknown = load_source("cdpr5", None).unwrap_err().to_string();
    assert!(unknown.starts_with("robot \"cdpr5\": ") && unknown.contains("unknown robot"), "{unknown}");
    let missing = load_source("no/such.yaml", None).unwrap_err().to_string();
    assert!(missing.starts_with("`robot`: cannot read no/such.yaml"), "{missing}");
    std::fs::remove_dir_all(&dir).unwrap();
}
