//! Elastic dynamics (model.md §3b, elastic.rs): equilibrium, free fall of slack cables,
//! convergence to the ideal model as the cables stiffen and the winches lighten, and the
//! sub-step convergence contract at the model's stiffer time scale.

mod common;

use cdpr::dynamics::{integrate_ideal, EeState};
use cdpr::elastic::{self, integrate_elastic, WinchState};
use cdpr::statics::tension_distribution;
use cdpr::trajectory::{Trajectory, TrajectoryKind};
use cdpr::{Robot, Vec3};
use common::{
    cable_length_command, feed_forward, hold_speeds, max_difference, robot, robot_with, taut_input, window, Window,
    ROBOTS,
};

fn elastic_robot(name: &str, extra: &str) -> Robot {
    robot_with(name, Some(&format!("dynamics: elastic\n{extra}")))
}

/// Winches that hold `tension` while the end effector moves with `ee.velocity`: every
/// drum reels in at the cable's speed, so the stretch stays T / c.
fn winch_moving_with(robot: &Robot, ee: &EeState, tension: &[f64]) -> WinchState {
    let mut winch = WinchState::holding(robot, &ee.position, tension);
    for (k, pivot) in robot.pivots.iter().enumerate() {
        let n = (pivot - ee.position).normalize();
        winch.angular_speed[k] = n.dot(&ee.velocity) / robot.config.motor.drum_radius;
    }
    winch
}

/// One control step of the elastic model with `substeps` sub-steps.
fn step(robot: &Robot, ee: &mut EeState, winch: &mut WinchState, u: &[f64], substeps: usize) {
    integrate_elastic(robot, ee, winch, u, robot.config.dt / substeps as f64, substeps);
}

#[test]
fn holding_set_speeds_keep_the_end_effector_still() {
    for name in ROBOTS {
        let robot = elastic_robot(name, "");
        let start = EeState::at_rest(robot.start);
        let tension = tension_distribution(&robot, &start.position, &Vec3::zeros()).unwrap();
        let u = hold_speeds(&robot, &tension);
        let (mut ee, mut winch) = (start, WinchState::holding(&robot, &start.position, &tension));
        let n = elastic::substeps(&robot);
        for _ in 0..100 {
            step(&robot, &mut ee, &mut winch, &u, n);
        }
        let mut raw = vec![0.0; robot.n_cables()];
        winch.raw_tensions(&robot, &ee, &mut raw);
        let drift = (ee.position - start.position).norm();
        let tension_error = raw.iter().zip(&tension).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        println!("ELASTIC-HOLD {name:<13} 1 s drift {drift:.2e} m, tension error {tension_error:.2e} N, {n} sub-steps");
        assert!(drift < 1e-9 && tension_error < 1e-6, "{name}: {drift} m, {tension_error} N");
    }
}

#[test]
fn slack_cables_give_free_fall() {
    for name in ROBOTS {
        let robot = elastic_robot(name, "");
        let start = robot.workspace.centre() + Vec3::new(0.0, 0.0, 0.5);
        let mut ee = EeState::at_rest(start);
        // Cables with no stretch and drums paying out fast: every cable is slack at once.
        let mut winch = WinchState::holding(&robot, &start, &vec![0.0; robot.n_cables()]);
        winch.angular_speed.fill(-1e3);
        integrate_elastic(&robot, &mut ee, &mut winch, &vec![-1e3; robot.n_cables()], 1e-3, 300);
        let mut raw = vec![0.0; robot.n_cables()];
        winch.raw_tensions(&robot, &ee, &mut raw);
        assert!(raw.iter().all(|t| *t < 0.0), "{name}: every cable slack");
        let g = robot.config.gravity;
        let expected = start - Vec3::new(0.0, 0.0, 0.5 * g * 0.09);
        assert!((ee.position - expected).norm() < 1e-12, "{name}: {:?} vs {expected:?}", ee.position);
    }
}

/// The last second of the j_max = 24 spiral (the demanding window of tests/dynamics.rs).
fn spiral_window(robot: &Robot) -> Window {
    let spiral = Trajectory::new(robot, TrajectoryKind::Spiral, None).unwrap();
    let path = spiral.path().unwrap();
    window(path, path.len() - 1 - common::STEPS, robot.config.dt)
}

/// Positions after every control step of `sequence` on the elastic model from `start`
/// (winches moving with the end effector, holding `tension`), and the lowest cable
/// tension seen, N.
fn elastic_run(robot: &Robot, start: &EeState, tension: &[f64], sequence: &[Vec<f64>]) -> (Vec<Vec3>, f64) {
    let (mut ee, mut winch) = (*start, winch_moving_with(robot, start, tension));
    let n = elastic::substeps(robot);
    let mut raw = vec![0.0; robot.n_cables()];
    let mut lowest = f64::INFINITY;
    let positions = sequence
        .iter()
        .map(|u| {
            step(robot, &mut ee, &mut winch, u, n);
            winch.raw_tensions(robot, &ee, &mut raw);
            lowest = raw.iter().copied().fold(lowest, f64::min);
            ee.position
        })
        .collect();
    (positions, lowest)
}

/// The stiffness settings of the convergence test: c x 10 and J_motor / 10 at each step.
const TOWARDS_IDEAL: [(f64, f64); 4] = [(1e4, 5e-5), (1e5, 5e-6), (1e6, 5e-7), (1e7, 5e-8)];

/// The same set speeds on the elastic model tend to the ideal model's motion as the
/// cables stiffen (c) and the winches lighten (J_motor): the two limits the ideal model
/// assumes (inextensible cables, K_c i = r T). On an input that keeps every cable taut
/// (`common::taut_input`),
/// each tenfold step must shrink the largest position difference over 1 s roughly tenfold
/// (at least 5x), down to 1e-5 m at c = 1e7 N/m.
#[test]
fn elastic_model_converges_to_the_ideal_one() {
    for name in ROBOTS {
        let ideal = robot(name);
        let start = EeState::at_rest(ideal.start);
        let tension = tension_distribution(&ideal, &start.position, &Vec3::zeros()).unwrap();
        let sequence = taut_input(&ideal, &tension);
        let mut ee = start;
        let ideal_positions: Vec<Vec3> = sequence
            .iter()
            .map(|u| {
                integrate_ideal(&ideal, &mut ee, u, ideal.config.dt / 40.0, 40);
                ee.position
            })
            .collect();
        let mut previous = f64::INFINITY;
        let mut line = format!("ELASTIC->IDEAL taut  {name:<13}");
        for (c, j) in TOWARDS_IDEAL {
            let robot = elastic_robot(name, &format!("elastic: {{cable_stiffness: {c}, motor_inertia: {j}}}"));
            let (positions, lowest) = elastic_run(&robot, &start, &tension, &sequence);
            assert!(lowest > 0.0, "{name} c {c}: a cable went slack ({lowest} N); the input is not taut");
            let d = max_difference(&positions, &ideal_positions);
            line += &format!("  c {c:.0e}: {d:.2e} m");
            assert!(d < previous / 5.0, "{name}: c = {c} did not get closer to the ideal model ({d} vs {previous})");
            previous = d;
        }
        println!("{line}");
        assert!(previous < 1e-5, "{name}: {previous} m from the ideal model at the stiffest setting");
    }
}

/// Where cables go slack the two models differ in kind, not by a vanishing error: a slack
/// elastic cable keeps its paid-out length and must be reeled back in before it pulls
/// again, while the ideal model's cable is taut again the moment its current is positive.
/// On the demanding spiral (cables slack within steps) the difference therefore shrinks
/// with stiffness but levels off; printed, with only a bound asserted.
#[test]
fn with_slack_cables_the_models_differ_by_the_slack_memory() {
    for name in ROBOTS {
        let ideal = robot(name);
        let w = spiral_window(&ideal);
        let u_ff = hold_speeds(&ideal, &feed_forward(&ideal, &w).0);
        let (mut ee, mut winding) = (w.start, vec![0.0; ideal.n_cables()]);
        let (mut sequence, mut ideal_positions) = (Vec::new(), Vec::new());
        for pair in w.targets.windows(2) {
            cdpr::dynamics::winding_speeds(&ideal, &ee, &mut winding);
            let (u, _) = cable_length_command(&ideal, &u_ff, &ee.position, pair[0], pair[1], &winding);
            integrate_ideal(&ideal, &mut ee, &u, ideal.config.dt / 40.0, 40);
            sequence.push(u);
            ideal_positions.push(ee.position);
        }
        let mut line = format!("ELASTIC->IDEAL spiral {name:<13}");
        let mut last = f64::INFINITY;
        for (c, j) in TOWARDS_IDEAL {
            let robot = elastic_robot(name, &format!("elastic: {{cable_stiffness: {c}, motor_inertia: {j}}}"));
            let (positions, lowest) = elastic_run(&robot, &w.start, &feed_forward(&robot, &w).0, &sequence);
            last = max_difference(&positions, &ideal_positions);
            line += &format!("  c {c:.0e}: {last:.2e} m (lowest raw tension {lowest:.1} N)");
        }
        println!("{line}");
        assert!(last < 0.01, "{name}: {last} m");
    }
}

/// The sub-step contract of model.md §3 at the elastic model's time scale: on the
/// demanding spiral window, recorded closed-loop at 4 N sub-steps (N = `elastic::substeps`,
/// chosen from the stiffness), replaying at N and 2 N must differ by less than 1e-4 m, for
/// masses 0.5, 1 and 2 kg and two stiffnesses (the default and 10x).
#[test]
fn elastic_substeps_converge_at_the_stiffer_time_scale() {
    let mut failures = Vec::new();
    for name in ROBOTS {
        for (stiffness, mass) in [(2e4, 0.5), (2e4, 1.0), (2e4, 2.0), (2e5, 1.0)] {
            let robot = elastic_robot(name, &format!("mass: {mass}\nelastic: {{cable_stiffness: {stiffness}}}"));
            let w = spiral_window(&robot);
            let n = elastic::substeps(&robot);
            let tension = feed_forward(&robot, &w).0;
            let u_ff = hold_speeds(&robot, &tension);
            let start = (w.start, winch_moving_with(&robot, &w.start, &tension));
            // Record closed-loop at 4 N sub-steps.
            let (mut ee, mut winch) = start.clone();
            let (mut winding, mut raw) = (vec![0.0; robot.n_cables()], vec![0.0; robot.n_cables()]);
            let (mut sequence, mut x4, mut slack) = (Vec::new(), Vec::new(), 0);
            for pair in w.targets.windows(2) {
                winch.winding_speeds(&mut winding);
                let (u, _) = cable_length_command(&robot, &u_ff, &ee.position, pair[0], pair[1], &winding);
                step(&robot, &mut ee, &mut winch, &u, 4 * n);
                winch.raw_tensions(&robot, &ee, &mut raw);
                slack += raw.iter().filter(|t| **t <= 0.0).count();
                sequence.push(u);
                x4.push(ee.position);
            }
            let replay = |substeps: usize| -> Vec<Vec3> {
                let (mut ee, mut winch) = start.clone();
                sequence
                    .iter()
                    .map(|u| {
                        step(&robot, &mut ee, &mut winch, u, substeps);
                        ee.position
                    })
                    .collect()
            };
            let (x1, x2) = (replay(n), replay(2 * n));
            let (d12, d24) = (max_difference(&x1, &x2), max_difference(&x2, &x4));
            let tracking = max_difference(&x4, &w.targets[1..]);
            println!(
                "ELASTIC-CONVERGENCE {name:<13} c {stiffness:.0e} mass {mass:>3} N {n:>3}  max|xN-x2N| {d12:.3e} m  \
                 max|x2N-x4N| {d24:.3e} m  ratio {:5.2}  tracking <= {tracking:.3} m  slack (step, cable) {slack}",
                d12 / d24
            );
            assert!(x4.iter().all(|p| (p - robot.workspace.centre()).norm() < 10.0), "{name}: runaway");
            if d12.is_nan() || d12 >= 1e-4 {
                failures.push(format!("{name} c {stiffness} mass {mass}: {d12:.3e} m"));
            }
        }
    }
    assert!(failures.is_empty(), "ELASTIC SUB-STEP CONTRACT VIOLATED (limit 1e-4 m): {failures:?}");
}
