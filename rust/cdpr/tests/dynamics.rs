//! Ideal dynamics (model.md §3): static holds and the integrator's convergence contract
//! ("halving the sub-step changes a 1 s trajectory by less than 1e-4 m").

mod common;

use cdpr::dynamics::{integrate_ideal, winding_speeds, EeState};
use cdpr::statics::tension_distribution;
use cdpr::trajectory::{Trajectory, TrajectoryKind};
use cdpr::{Robot, Vec3};
use common::{
    cable_length_command, feed_forward, hold_speeds, max_difference, rng, robot, robot_with, taut_input, window,
    Window, ROBOTS, STEPS,
};

/// A recorded run: the applied set speeds of every control step, the positions after
/// every control step, and diagnostics.
struct Recording {
    sequence: Vec<Vec<f64>>,
    positions: Vec<Vec3>,
    /// Commands the current saturation changed.
    saturated: usize,
    /// (sub-step, cable) pairs whose speed-loop current was <= 0 (slack) after a sub-step.
    slack: usize,
    /// Lowest speed-loop current seen after any sub-step, A.
    min_current: f64,
}

/// Integrate `u` over one control step one sub-step at a time (the same arithmetic as
/// `integrate_ideal(.., substeps)`), tracking slack cables and the lowest current.
fn control_step(robot: &Robot, state: &mut EeState, u: &[f64], substeps: usize, rec: &mut Recording) {
    let h = robot.config.dt / substeps as f64;
    let mut winding = vec![0.0; u.len()];
    for _ in 0..substeps {
        integrate_ideal(robot, state, u, h, 1);
        winding_speeds(robot, state, &mut winding);
        for (uk, vk) in u.iter().zip(&winding) {
            let i = robot.config.motor.speed_gain * (uk - vk);
            rec.min_current = rec.min_current.min(i);
            rec.slack += usize::from(i <= 0.0);
        }
    }
}

/// Run the closed-loop cable-length controller of `common::cable_length_command` along
/// `w` with `substeps` sub-steps per control step, recording the applied (saturated) set
/// speeds.
fn record_closed_loop(robot: &Robot, w: &Window, substeps: usize) -> Recording {
    let (tension, _) = feed_forward(robot, w);
    let u_ff = hold_speeds(robot, &tension);
    let mut state = w.start;
    let mut winding = vec![0.0; robot.n_cables()];
    let mut rec =
        Recording { sequence: Vec::new(), positions: Vec::new(), saturated: 0, slack: 0, min_current: f64::INFINITY };
    for pair in w.targets.windows(2) {
        winding_speeds(robot, &state, &mut winding);
        let (u, saturated) = cable_length_command(robot, &u_ff, &state.position, pair[0], pair[1], &winding);
        rec.saturated += saturated;
        control_step(robot, &mut state, &u, substeps, &mut rec);
        rec.sequence.push(u);
        rec.positions.push(state.position);
    }
    rec
}

/// Replay `sequence` open-loop from `start` with `substeps` sub-steps per control step;
/// the positions after every control step.
fn replay(robot: &Robot, start: EeState, sequence: &[Vec<f64>], substeps: usize) -> Vec<Vec3> {
    let dt = robot.config.dt;
    let mut state = start;
    sequence
        .iter()
        .map(|u| {
            integrate_ideal(robot, &mut state, u, dt / substeps as f64, substeps);
            assert!(state.position.iter().all(|x| x.is_finite()), "{} diverged", robot.config.name);
            state.position
        })
        .collect()
}

/// The contract of model.md §3 for one robot and masses 0.5, 1 and 2 kg, on the last 1 s
/// of the j_max = 24 spiral (radius 0.5 m, 3.9 m/s, 31 m/s^2 centripetal), entered on the
/// path at the path's speed: the demanding case, with saturated currents, cables going
/// slack within a control step, and for the heavier masses more force than the winches
/// can give. (The spiral's gentle first second, from rest, changes by < 4e-6 m.)
///
/// Recorded closed-loop at 40 sub-steps, replayed open-loop at 10 (the default, 1 ms) and
/// 20; positions compared after every control step over the whole second. The limit is
/// the contract's 1e-4 m, not loosened.
fn convergence(name: &str) {
    let mut failures = Vec::new();
    for mass in [0.5, 1.0, 2.0] {
        let robot = robot_with(name, Some(&format!("mass: {mass}")));
        let spiral = Trajectory::new(&robot, TrajectoryKind::Spiral, None).unwrap();
        let path = spiral.path().unwrap();
        {
            let (label, first) = ("last", path.len() - 1 - STEPS);
            let w = window(path, first, robot.config.dt);
            let rec = record_closed_loop(&robot, &w, 40);
            let x10 = replay(&robot, w.start, &rec.sequence, 10);
            let x20 = replay(&robot, w.start, &rec.sequence, 20);
            // Open-loop replay at the recording's sub-step reproduces it bit for bit.
            assert_eq!(replay(&robot, w.start, &rec.sequence[..5], 40), rec.positions[..5]);
            let x40 = &rec.positions;
            let d10_20 = max_difference(&x10, &x20);
            let d20_40 = max_difference(&x20, x40);
            let tracking = max_difference(x40, &w.targets[1..]);
            println!(
                "CONVERGENCE {name:<13} mass {mass:>3} {label:<5} max|x10-x20| {d10_20:.3e} m  max|x20-x40| {d20_40:.3e} m  \
                 ratio {:5.2}  tracking <= {tracking:.3} m  saturated {}/{}  slack {}  min current {:.2} A",
                d10_20 / d20_40,
                rec.saturated,
                rec.sequence.len() * robot.n_cables(),
                rec.slack,
                rec.min_current
            );
            // The run must be a bounded motion; where the winches can supply the force
            // (mass 0.5 kg on every robot) it must also track to a few cm and stay in the
            // workspace. The heavier cases the winches cannot hold on this turn (cdpr4 at
            // 2 kg falls out of the workspace) are still valid, saturated inputs to the ODE.
            for x in [&x10, &x20, x40] {
                assert!(x.iter().all(|p| (p - robot.workspace.centre()).norm() < 10.0), "{name} mass {mass}: runaway");
            }
            let inside = x40.iter().all(|p| robot.workspace.contains(p));
            println!("            (stays in the workspace: {inside})");
            if mass == 0.5 {
                assert!(inside, "{name} mass {mass} {label}: left the workspace");
                assert!(tracking < 0.2, "{name} mass {mass} {label}: the controller lost the target ({tracking} m)");
            }
            if d10_20.is_nan() || d10_20 >= 1e-4 {
                failures.push(format!("{name} mass {mass} {label}: {d10_20:.3e} m"));
            }
        }
    }
    assert!(failures.is_empty(), "INTEGRATOR CONVERGENCE CONTRACT VIOLATED (limit 1e-4 m): {failures:?}");
}

#[test]
fn convergence_cdpr4() {
    convergence("cdpr4");
}

#[test]
fn convergence_cdpr8() {
    convergence("cdpr8");
}

#[test]
fn convergence_cdpr8_crossed() {
    convergence("cdpr8_crossed");
}

#[test]
fn convergence_cdpr12() {
    convergence("cdpr12");
}

/// Order of the integrator: on an input that keeps every cable taut (the hold set speeds
/// modulated by +-20 % sinusoids, 0.5 s period, a different phase per cable) the change
/// from halving the sub-step must shrink by about 4 (2nd order): we require 3.5..4.5,
/// which a 1st-order method (2) cannot meet. Cables going slack (the max(0, .) switch)
/// would reduce the order locally, so the test checks that none does.
#[test]
fn integrator_is_second_order_while_cables_are_taut() {
    for name in ROBOTS {
        let robot = robot(name);
        let start = EeState::at_rest(robot.start);
        let tension = tension_distribution(&robot, &start.position, &Vec3::zeros()).unwrap();
        let sequence = taut_input(&robot, &tension);
        let mut rec = Recording {
            sequence: Vec::new(),
            positions: Vec::new(),
            saturated: 0,
            slack: 0,
            min_current: f64::INFINITY,
        };
        let mut state = start;
        for u in &sequence {
            control_step(&robot, &mut state, u, 40, &mut rec);
            rec.positions.push(state.position);
        }
        assert!(
            rec.min_current > 0.05,
            "{name}: a cable came near slack ({} A); the input is not smooth",
            rec.min_current
        );
        let x10 = replay(&robot, start, &sequence, 10);
        let x20 = replay(&robot, start, &sequence, 20);
        let (d10_20, d20_40) = (max_difference(&x10, &x20), max_difference(&x20, &rec.positions));
        let ratio = d10_20 / d20_40;
        let travel = max_difference(&rec.positions, &vec![robot.start; STEPS]);
        println!(
            "ORDER {name:<13} max|x10-x20| {d10_20:.3e} m  max|x20-x40| {d20_40:.3e} m  ratio {ratio:.2}  (travel {travel:.3} m, min current {:.2} A)",
            rec.min_current
        );
        assert!((3.5..4.5).contains(&ratio), "{name}: halving the sub-step changed the error by {ratio:.2}x, not ~4x");
    }
}

/// Without cable tension the end effector falls freely: one second of integration gives
/// z = z0 - g t^2 / 2 (the trapezoidal rule is exact for constant acceleration).
#[test]
fn slack_cables_give_free_fall() {
    for name in ROBOTS {
        let robot = robot(name);
        let n = robot.n_cables();
        let start = robot.workspace.centre() + Vec3::new(0.0, 0.0, 0.5);
        let mut state = EeState::at_rest(start);
        // Set speeds far below the winding speed: every speed-loop current is negative.
        integrate_ideal(&robot, &mut state, &vec![-1e6; n], 1e-3, 300);
        let t: f64 = 0.3;
        let g = robot.config.gravity;
        let expected = start - Vec3::new(0.0, 0.0, 0.5 * g * t * t);
        assert!((state.position - expected).norm() < 1e-12, "{name}: {:?} vs {expected:?}", state.position);
        assert!((state.velocity.z + g * t).abs() < 1e-12);
    }
}

/// The planar robot never leaves the y = 0 plane, whatever the set speeds.
#[test]
fn planar_robot_stays_in_its_plane() {
    let robot = robot("cdpr4");
    let mut rng = rng(3);
    let mut state = EeState::at_rest(robot.start);
    for _ in 0..50 {
        let u: Vec<f64> = (0..4).map(|_| rand::Rng::random_range(&mut rng, 0.0..5.0)).collect();
        integrate_ideal(&robot, &mut state, &u, 1e-3, 10);
        assert_eq!(state.position.y, 0.0);
        assert_eq!(state.velocity.y, 0.0);
    }
}

/// The closed-form 3x3 solve of the integrator agrees with nalgebra's Cholesky solve on
/// random symmetric positive definite systems (well and badly conditioned), and refuses
/// matrices that are not positive definite.
#[test]
fn closed_form_spd_solve_matches_cholesky() {
    use cdpr::dynamics::solve_spd3;
    use nalgebra::Matrix3;
    use rand::Rng;
    let mut r = rng(17);
    let mut worst: f64 = 0.0;
    for trial in 0..2000 {
        let g = Matrix3::from_fn(|_, _| r.random_range(-1.0..1.0));
        // m I + (h/2) D as in the integrator: mass 0.5-2 kg, damping up to ~1e3 relative.
        let stiffness = if trial % 2 == 0 { 1.0 } else { 1e3 };
        let a = Matrix3::identity() * r.random_range(0.5..2.0) + g * g.transpose() * stiffness;
        let b = Vec3::from_fn(|_, _| r.random_range(-10.0..10.0));
        let upper = [a[(0, 0)], a[(0, 1)], a[(0, 2)], a[(1, 1)], a[(1, 2)], a[(2, 2)]];
        let x = solve_spd3(&upper, &b).expect("positive definite");
        let reference = a.cholesky().unwrap().solve(&b);
        worst = worst.max((x - reference).norm() / reference.norm().max(1e-12));
        assert!((a * x - b).norm() <= 1e-9 * b.norm().max(1.0), "residual {}", (a * x - b).norm());
    }
    assert!(worst < 1e-10, "relative difference to Cholesky {worst:e}");
    println!("closed-form SPD solve: worst relative difference to Cholesky {worst:.1e}");
    // Indefinite, singular and NaN matrices are refused.
    assert!(solve_spd3(&[1.0, 2.0, 0.0, 1.0, 0.0, 1.0], &Vec3::x()).is_none());
    assert!(solve_spd3(&[0.0, 0.0, 0.0, 1.0, 0.0, 1.0], &Vec3::x()).is_none());
    assert!(solve_spd3(&[f64::NAN, 0.0, 0.0, 1.0, 0.0, 1.0], &Vec3::x()).is_none());
}
