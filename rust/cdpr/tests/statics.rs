//! Statics (model.md §8 "wrench feasibility"): the tension distribution that holds the
//! end effector, and the ideal dynamics keeping it still with the matching set speeds.

mod common;

use cdpr::dynamics::{integrate_ideal, net_force, EeState};
use cdpr::statics::tension_distribution;
use cdpr::Vec3;
use common::{hold_speeds, random_point, rng, robot, ROBOTS};

/// Control steps in 1 s (dt = 0.01 s).
const STEPS: usize = 100;

/// At random feasible poses the tension distribution respects the limits, balances
/// gravity, and its hold set speeds keep the end effector still for 1 s.
#[test]
fn static_hold_is_an_equilibrium() {
    let mut rng = rng(7);
    let mut worst_force: f64 = 0.0;
    let mut worst_drift: f64 = 0.0;
    for name in ROBOTS {
        let robot = robot(name);
        let [t_min, t_max] = robot.tension_limits();
        let mut held = 0;
        for _ in 0..30 {
            let x = random_point(&mut rng, &robot.target_box);
            let Ok(tension) = tension_distribution(&robot, &x, &Vec3::zeros()) else {
                continue;
            };
            held += 1;
            for (k, t) in tension.iter().enumerate() {
                assert!(*t >= t_min && *t <= t_max, "{name} at {x:?}: T[{k}] = {t} outside [{t_min}, {t_max}]");
            }
            // Clarabel's default feasibility tolerance is 1e-8 (relative to the data, ~40 N):
            // 1e-6 N leaves room for that and for the clamp to the limits.
            let f = net_force(&robot, &x, &tension).norm();
            assert!(f < 1e-6, "{name} at {x:?}: net force {f} N");
            worst_force = worst_force.max(f);

            // With v = 0 the speed loop gives i = K_motor u, T = (K_c / r) i. (Integrating
            // 1 s costs ~0.1 s in a debug build: do it for the first 5 poses.)
            if held > 5 {
                continue;
            }
            let u = hold_speeds(&robot, &tension);
            let mut state = EeState::at_rest(x);
            let dt = robot.config.dt;
            let substeps = robot.config.substeps;
            let mut drift: f64 = 0.0;
            for _ in 0..STEPS {
                integrate_ideal(&robot, &mut state, &u, dt / substeps as f64, substeps);
                drift = drift.max((state.position - x).norm());
            }
            worst_drift = worst_drift.max(drift);
            // A residual force f against the cables' damping D (~62 N s/m per cable) moves
            // the EE by about f / D * 1 s < 1e-8 m; the geometric stiffness (T / L, a few
            // N/m) acts on a time scale of tens of seconds. 1e-7 m is therefore generous
            // and still 1000x below anything a tracking test could notice.
            assert!(drift < 1e-7, "{name} at {x:?}: the hold drifted {drift} m in 1 s");
        }
        // The target box is meant to be wrench-feasible; most random poses must hold.
        assert!(held >= 25, "{name}: only {held} of 30 random target-box poses can be held");
    }
    println!("static hold: worst |net force| {worst_force:.3e} N, worst drift over 1 s {worst_drift:.3e} m");
}

/// Just under the top edge of cdpr4 the top cables are almost horizontal: holding the
/// mass needs more tension than the current limit allows.
#[test]
fn pose_under_the_top_edge_of_cdpr4_is_infeasible() {
    let robot = robot("cdpr4");
    let x = Vec3::new(robot.workspace.centre().x, 0.0, 2.6);
    assert!(tension_distribution(&robot, &x, &Vec3::zeros()).is_err());
    // ... while the workspace centre is feasible (the check is not vacuous).
    assert!(tension_distribution(&robot, &robot.workspace.centre(), &Vec3::zeros()).is_ok());
}

/// A required force (an acceleration of the end effector) is produced exactly.
#[test]
fn tension_distribution_produces_the_required_force() {
    let mut rng = rng(8);
    for name in ROBOTS {
        let robot = robot(name);
        for _ in 0..10 {
            let x = random_point(&mut rng, &robot.target_box);
            // 2 m/s^2 sideways and up on a 1 kg end effector.
            let required = Vec3::new(2.0, 0.0, 2.0);
            let Ok(tension) = tension_distribution(&robot, &x, &required) else { continue };
            let f = net_force(&robot, &x, &tension);
            assert!((f - required).norm() < 1e-6, "{name} at {x:?}: force {f:?} vs {required:?}");
        }
    }
}
