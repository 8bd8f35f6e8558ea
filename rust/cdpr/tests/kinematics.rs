//! Kinematics (model.md §2): IK, Jacobian and forward kinematics on every shipped robot.

mod common;

use cdpr::kinematics::{cable_lengths, forward_kinematics, jacobian, FkError};
use cdpr::Vec3;
use common::{lengths, random_point, rng, robot, ROBOTS};
use rand::Rng;

/// IK is the distance from each anchor to the attachment point X + B_k.
#[test]
fn ik_is_the_anchor_to_attachment_distance() {
    let mut rng = rng(1);
    for name in ROBOTS {
        let robot = robot(name);
        for _ in 0..20 {
            let x = random_point(&mut rng, &robot.target_box);
            let l = lengths(&robot, &x);
            for (k, (a, b)) in robot.anchors.iter().zip(&robot.attachments).enumerate() {
                let expected = (a - (x + b)).norm();
                assert!((l[k] - expected).abs() < 1e-12, "{name} cable {k}");
            }
        }
    }
}

/// FK(IK(X)) = X to 1e-9 m (the contract) at random poses of every robot's target box.
#[test]
fn fk_inverts_ik_to_1e9_m() {
    let mut rng = rng(2);
    for name in ROBOTS {
        let robot = robot(name);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let x = random_point(&mut rng, &robot.target_box);
            let fk = forward_kinematics(&robot, &lengths(&robot, &x)).unwrap();
            let err = (fk - x).norm();
            worst = worst.max(err);
            assert!(err < 1e-9, "{name}: FK(IK({x:?})) = {fk:?}, error {err:e} m");
            if robot.dof == 2 {
                assert_eq!(fk.y, 0.0, "{name}: planar FK left the x-z plane");
            }
        }
        println!("{name}: worst |FK(IK(X)) - X| = {worst:.2e} m");
    }
}

/// Also over the whole workspace (not only the target box), away from the anchors.
#[test]
fn fk_inverts_ik_over_the_workspace() {
    let mut rng = rng(3);
    for name in ROBOTS {
        let robot = robot(name);
        for _ in 0..100 {
            let x = random_point(&mut rng, &robot.workspace);
            let l = lengths(&robot, &x);
            // Within 5 cm of a pivot the cable direction is ill-conditioned; skip those.
            if l.iter().any(|&l| l < 0.05) {
                continue;
            }
            let fk = forward_kinematics(&robot, &l).unwrap();
            assert!((fk - x).norm() < 1e-9, "{name}: FK(IK({x:?})) = {fk:?}");
        }
    }
}

/// With +-1 mm uniform noise on every length FK returns a finite pose near X. The bound
/// is the least-squares error propagation |dX| <= |dL| / sigma_min(J) (|dL| <= 1 mm *
/// sqrt(n)), with a factor 1.5 for the nonlinearity; in practice the error is a few mm.
#[test]
fn fk_degrades_gracefully_with_noisy_lengths() {
    let mut rng = rng(4);
    for name in ROBOTS {
        let robot = robot(name);
        let n = robot.n_cables();
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let x = random_point(&mut rng, &robot.target_box);
            let noisy: Vec<f64> = lengths(&robot, &x).iter().map(|l| l + rng.random_range(-1e-3..1e-3)).collect();
            let fk = forward_kinematics(&robot, &noisy).unwrap();
            assert!(fk.iter().all(|c| c.is_finite()), "{name}: FK returned {fk:?}");
            let sigma_min = jacobian(&robot, &x).singular_values().min();
            let bound = 1.5 * 1e-3 * (n as f64).sqrt() / sigma_min;
            let err = (fk - x).norm();
            worst = worst.max(err);
            assert!(err < bound, "{name}: noisy FK error {err} m > bound {bound} m at {x:?}");
        }
        println!("{name}: worst FK error with +-1 mm noise = {:.2} mm", worst * 1e3);
    }
}

/// Grossly inconsistent lengths (all cables 10 cm, or all 100 m) still give a finite pose.
#[test]
fn fk_never_returns_nan() {
    for name in ROBOTS {
        let robot = robot(name);
        let n = robot.n_cables();
        for l in [0.0, 0.1, 100.0] {
            let fk = forward_kinematics(&robot, &vec![l; n]).unwrap();
            assert!(fk.iter().all(|c| c.is_finite()), "{name}: FK of lengths {l} gave {fk:?}");
        }
    }
}

#[test]
fn fk_rejects_bad_input() {
    for name in ROBOTS {
        let robot = robot(name);
        let n = robot.n_cables();
        let good = lengths(&robot, &robot.start);
        assert_eq!(forward_kinematics(&robot, &good[..n - 1]), Err(FkError::WrongCount { expected: n, got: n - 1 }));
        let mut longer = good.clone();
        longer.push(1.0);
        assert_eq!(forward_kinematics(&robot, &longer), Err(FkError::WrongCount { expected: n, got: n + 1 }));
        for (cable, bad) in [(0, f64::NAN), (n - 1, f64::INFINITY), (1, -0.5)] {
            let mut l = good.clone();
            l[cable] = bad;
            match forward_kinematics(&robot, &l) {
                Err(FkError::BadLength { cable: c, value }) => {
                    assert_eq!(c, cable);
                    assert!(value.is_nan() && bad.is_nan() || value == bad);
                }
                other => panic!("{name}: length {bad} on cable {cable} gave {other:?}"),
            }
        }
    }
}

/// Rows of J are dL_k/dX: compare with central differences of IK. With step 1e-6 m the
/// truncation error is ~h^2 / L ~ 1e-12 and the rounding error ~eps L / h ~ 1e-9, so
/// 1e-7 is a safe tolerance on entries of size <= 1.
#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = rng(5);
    let h = 1e-6;
    for name in ROBOTS {
        let robot = robot(name);
        let n = robot.n_cables();
        let axes: &[usize] = if robot.dof == 2 { &[0, 2] } else { &[0, 1, 2] };
        for _ in 0..50 {
            let x = random_point(&mut rng, &robot.target_box);
            let j = jacobian(&robot, &x);
            assert_eq!(j.shape(), (n, robot.dof));
            for (c, &axis) in axes.iter().enumerate() {
                let mut dx = Vec3::zeros();
                dx[axis] = h;
                let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
                cable_lengths(&robot, &(x + dx), &mut plus);
                cable_lengths(&robot, &(x - dx), &mut minus);
                for k in 0..n {
                    let fd = (plus[k] - minus[k]) / (2.0 * h);
                    assert!((j[(k, c)] - fd).abs() < 1e-7, "{name} at {x:?}: J[{k},{c}] = {} vs FD {fd}", j[(k, c)]);
                }
            }
        }
    }
}

/// The planar robot's Jacobian rows are unit vectors in the x-z plane; for the spatial
/// ones the cables span all three directions (J has full rank) everywhere in the box.
#[test]
fn jacobian_has_full_rank_in_the_target_box() {
    let mut rng = rng(6);
    for name in ROBOTS {
        let robot = robot(name);
        for _ in 0..50 {
            let x = random_point(&mut rng, &robot.target_box);
            let j = jacobian(&robot, &x);
            for k in 0..robot.n_cables() {
                assert!((j.row(k).norm() - 1.0).abs() < 1e-12, "{name}: row {k} is not a unit vector");
            }
            let sigma_min = j.singular_values().min();
            assert!(sigma_min > 0.1, "{name} at {x:?}: J is near singular (sigma_min {sigma_min})");
        }
    }
}

/// cdpr12's parallelogram pairs have equal lengths for every translation (model.md §1).
#[test]
fn parallelogram_pairs_have_equal_lengths() {
    let robot = robot("cdpr12");
    assert_eq!(robot.config.parallelogram_pairs.len(), 4);
    let mut rng = rng(7);
    for _ in 0..50 {
        let x = random_point(&mut rng, &robot.workspace);
        let l = lengths(&robot, &x);
        for [a, b] in &robot.config.parallelogram_pairs {
            assert!((l[*a] - l[*b]).abs() < 1e-12, "pair ({a}, {b}) at {x:?}: {} vs {}", l[*a], l[*b]);
        }
    }
}
