//! Statics (model.md §8 "wrench feasibility"): the tension distribution that holds the
//! end effector, and the ideal dynamics keeping it still with the matching set speeds.

mod common;

use cdpr::dynamics::{integrate_ideal, net_force, EeState};
use cdpr::kinematics::cable_direction;
use cdpr::statics::{least_total_tension, path_current_floor, tension_distribution, FloorTensions};
use cdpr::Vec3;
use common::{hold_speeds, random_point, rng, robot, ROBOTS};
use rand::Rng;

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

/// The least-sum tensions produce the required force within the limits, and no other
/// tensions that do so sum to less: not the minimum-norm ones, and none along cdpr4's
/// null space (internal tension) around them.
#[test]
fn least_total_tension_is_the_smallest_sum() {
    let mut rng = rng(9);
    for name in ROBOTS {
        let robot = robot(name);
        let [t_min, t_max] = robot.tension_limits();
        let mut checked = 0;
        for _ in 0..20 {
            let x = random_point(&mut rng, &robot.target_box);
            // Planar robots (cdpr4) act in x-z only.
            let required = Vec3::new(1.0, 0.0, 1.5);
            let (Ok(least), Ok(norm)) =
                (least_total_tension(&robot, &x, &required), tension_distribution(&robot, &x, &required))
            else {
                continue;
            };
            checked += 1;
            assert!(least.iter().all(|t| (t_min..=t_max).contains(t)), "{name} at {x:?}: {least:?}");
            let f = net_force(&robot, &x, &least);
            assert!((f - required).norm() < 1e-6, "{name} at {x:?}: force {f:?} vs {required:?}");
            let sum: f64 = least.iter().sum();
            let norm_sum: f64 = norm.iter().sum();
            assert!(sum <= norm_sum + 1e-6, "{name} at {x:?}: least sum {sum} > minimum-norm sum {norm_sum}");
            // Tensions that differ by a null-space vector z (sum_k z_k n_k = 0) produce the
            // same force; step along random ones from the minimum-norm tensions.
            let n = robot.n_cables();
            let dirs = nalgebra::DMatrix::from_fn(3, n, |r, k| cable_direction(&robot.pivots[k], &x).0[r]);
            let projector = nalgebra::DMatrix::identity(n, n) - dirs.clone().pseudo_inverse(1e-12).unwrap() * &dirs;
            for _ in 0..20 {
                let z = &projector * nalgebra::DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
                assert!((&dirs * &z).norm() < 1e-9);
                for step in -40..=40 {
                    let other: Vec<f64> = (0..n).map(|k| norm[k] + step as f64 * 0.5 * z[k]).collect();
                    if other.iter().all(|t| (t_min..=t_max).contains(t)) {
                        let other_sum: f64 = other.iter().sum();
                        assert!(sum <= other_sum + 1e-6, "{name} at {x:?}: {other:?} sums to {other_sum} < {sum}");
                    }
                }
            }
        }
        assert!(checked >= 15, "{name}: only {checked} of 20 poses produce the force");
    }
}

/// A path that stands still costs the static floor at every point; one that accelerates
/// upwards costs more in its middle; a pose no tensions within the limits can hold has no
/// floor within them; without the limits the floor is lower (slack cables may carry 0).
#[test]
fn path_current_floor_follows_the_acceleration() {
    use FloorTensions::{NonNegative, WithinLimits};
    let robot = robot("cdpr4");
    let dt = robot.config.dt;
    let per_cable = 1.0 / (robot.tension_per_amp * 4.0);
    let centre = robot.workspace.centre();
    let still = path_current_floor(&robot, &[centre; 5], dt, WithinLimits);
    let hold: f64 = least_total_tension(&robot, &centre, &Vec3::zeros()).unwrap().iter().sum::<f64>() * per_cable;
    assert!(still.iter().all(|c| (c - hold).abs() < 1e-9), "{still:?} vs {hold}");
    let free = path_current_floor(&robot, &[centre; 3], dt, NonNegative);
    let [i_min, _] = robot.config.motor.current_limits;
    assert!(free[1] < hold - 0.5 * i_min && free[1] > 0.0, "{free:?} vs {hold}");
    // x_i = centre + a/2 (i dt)^2 e_z: the second difference is a = 5 m/s^2 upwards.
    let up: Vec<Vec3> = (0..5).map(|i| centre + Vec3::z() * 2.5 * (i as f64 * dt).powi(2)).collect();
    let floor = path_current_floor(&robot, &up, dt, WithinLimits);
    let pulled: f64 =
        least_total_tension(&robot, &up[2], &Vec3::new(0.0, 0.0, 5.0 * robot.mass())).unwrap().iter().sum::<f64>()
            * per_cable;
    assert!((floor[2] - pulled).abs() < 1e-6 && floor[2] > hold + 0.1, "{floor:?}: {pulled} vs the hold's {hold}");
    let top = Vec3::new(centre.x, 0.0, 2.6);
    assert!(path_current_floor(&robot, &[top; 3], dt, WithinLimits).iter().all(|c| c.is_nan()));
    assert!(path_current_floor(&robot, &[top; 3], dt, NonNegative).iter().all(|c| c.is_finite()));
}
