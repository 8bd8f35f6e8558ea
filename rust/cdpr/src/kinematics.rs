//! Inverse kinematics, Jacobian and forward kinematics (thesis 2.3-2.4, model.md §2).
//!
//! Cable vector l_k = A_k - (X + B_k) = pivot_k - X, length L_k = |l_k|, unit vector
//! n_k = l_k / L_k pointing from the end effector towards the winch.

use nalgebra::{DMatrix, Matrix3};

use crate::robot::{axes, Robot, Vec3};

/// Cable lengths shorter than this are treated as degenerate (no defined direction).
pub const MIN_CABLE_LENGTH: f64 = 1e-9;

/// Inverse kinematics IK(X): writes the n cable lengths for end-effector centre `x`.
#[inline]
pub fn cable_lengths(robot: &Robot, x: &Vec3, out: &mut [f64]) {
    for (o, p) in out.iter_mut().zip(&robot.pivots) {
        *o = (p - x).norm();
    }
}

/// Unit vector of cable k at `x` (zero for a degenerate cable), and its length.
#[inline]
pub fn cable_direction(pivot: &Vec3, x: &Vec3) -> (Vec3, f64) {
    let l = pivot - x;
    let length = l.norm();
    if length > MIN_CABLE_LENGTH {
        (l / length, length)
    } else {
        (Vec3::zeros(), length)
    }
}

/// Jacobian J (n x dof) with dL/dt = J dX/dt: row k is -n_k^T over the robot's axes.
pub fn jacobian(robot: &Robot, x: &Vec3) -> DMatrix<f64> {
    let axes = axes(robot.dof);
    let mut j = DMatrix::zeros(robot.n_cables(), robot.dof);
    for (k, pivot) in robot.pivots.iter().enumerate() {
        let (n, _) = cable_direction(pivot, x);
        for (c, &axis) in axes.iter().enumerate() {
            j[(k, c)] = -n[axis];
        }
    }
    j
}

/// Why forward kinematics could not produce a pose.
#[derive(Debug, Clone, PartialEq)]
pub enum FkError {
    WrongCount { expected: usize, got: usize },
    BadLength { cable: usize, value: f64 },
}

impl std::fmt::Display for FkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FkError::WrongCount { expected, got } => write!(f, "expected {expected} cable lengths, got {got}"),
            FkError::BadLength { cable, value } => {
                write!(f, "cable length {cable} must be a finite non-negative number, got {value}")
            }
        }
    }
}

/// Forward kinematics: the end-effector centre from measured cable lengths.
///
/// An initial estimate is the coordinate-wise median of the circle (planar) or sphere
/// (spatial) intersections of successive cables, keeping the root inside the workspace
/// (thesis 2.4); it is then refined by Levenberg-Marquardt on sum (|pivot_k - X| - L_k)^2.
/// Exact lengths are recovered to ~1e-12 m; inconsistent (noisy) lengths give the
/// least-squares pose, never NaN.
pub fn forward_kinematics(robot: &Robot, lengths: &[f64]) -> Result<Vec3, FkError> {
    let n = robot.n_cables();
    if lengths.len() != n {
        return Err(FkError::WrongCount { expected: n, got: lengths.len() });
    }
    for (k, &l) in lengths.iter().enumerate() {
        if !l.is_finite() || l < 0.0 {
            return Err(FkError::BadLength { cable: k, value: l });
        }
    }
    let guess = intersection_estimate(robot, lengths).unwrap_or_else(|| robot.workspace.centre());
    Ok(refine(robot, lengths, guess))
}

/// Median of pairwise (planar) or triple-wise (spatial) intersections of successive cables.
fn intersection_estimate(robot: &Robot, lengths: &[f64]) -> Option<Vec3> {
    let n = robot.n_cables();
    let mut candidates: Vec<Vec3> = Vec::with_capacity(n);
    for k in 0..n {
        let root = if robot.dof == 2 {
            circle_intersection(robot, k, (k + 1) % n, lengths)
        } else {
            sphere_intersection(robot, k, (k + 1) % n, (k + 2) % n, lengths)
        };
        if let Some(p) = root {
            candidates.push(p);
        }
    }
    if candidates.is_empty() {
        return None;
    }
    let mut median = Vec3::zeros();
    let mut values: Vec<f64> = Vec::with_capacity(candidates.len());
    for axis in 0..3 {
        values.clear();
        values.extend(candidates.iter().map(|c| c[axis]));
        values.sort_by(f64::total_cmp);
        let m = values.len();
        median[axis] = if m % 2 == 1 { values[m / 2] } else { 0.5 * (values[m / 2 - 1] + values[m / 2]) };
    }
    Some(median)
}

/// Of two roots, the one inside the workspace, or else the one nearer its centre.
fn pick_root(robot: &Robot, a: Vec3, b: Vec3) -> Vec3 {
    match (robot.workspace.contains(&a), robot.workspace.contains(&b)) {
        (true, false) => a,
        (false, true) => b,
        _ => {
            let c = robot.workspace.centre();
            if (a - c).norm() <= (b - c).norm() {
                a
            } else {
                b
            }
        }
    }
}

/// Intersection of the circles around pivots i and j in the x-z plane.
fn circle_intersection(robot: &Robot, i: usize, j: usize, lengths: &[f64]) -> Option<Vec3> {
    let (p, q) = (robot.pivots[i], robot.pivots[j]);
    let d_vec = q - p;
    let d = d_vec.norm();
    if d < MIN_CABLE_LENGTH {
        return None;
    }
    let (r1, r2) = (lengths[i], lengths[j]);
    // Distance from p along p->q to the chord, and half-chord length (0 when the
    // circles do not meet: then the closest point on the line is the best guess).
    let a = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let h = (r1 * r1 - a * a).max(0.0).sqrt();
    let e = d_vec / d;
    let perp = Vec3::new(-e.z, 0.0, e.x);
    let base = p + e * a;
    Some(pick_root(robot, base + perp * h, base - perp * h))
}

/// Trilateration of the spheres around pivots i, j, k.
fn sphere_intersection(robot: &Robot, i: usize, j: usize, k: usize, lengths: &[f64]) -> Option<Vec3> {
    let (p1, p2, p3) = (robot.pivots[i], robot.pivots[j], robot.pivots[k]);
    let ex_raw = p2 - p1;
    let d = ex_raw.norm();
    if d < MIN_CABLE_LENGTH {
        return None;
    }
    let ex = ex_raw / d;
    let t = p3 - p1;
    let ix = ex.dot(&t);
    let ey_raw = t - ex * ix;
    let ey_norm = ey_raw.norm();
    if ey_norm < 1e-9 {
        return None; // collinear pivots: no unique circle of intersection
    }
    let ey = ey_raw / ey_norm;
    let ez = ex.cross(&ey);
    let jy = ey.dot(&t);
    let (r1, r2, r3) = (lengths[i], lengths[j], lengths[k]);
    let x = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d);
    let y = (r1 * r1 - r3 * r3 + ix * ix + jy * jy) / (2.0 * jy) - (ix / jy) * x;
    let z = (r1 * r1 - x * x - y * y).max(0.0).sqrt();
    let base = p1 + ex * x + ey * y;
    Some(pick_root(robot, base + ez * z, base - ez * z))
}

/// Levenberg-Marquardt on the length residuals, starting from `x0`.
fn refine(robot: &Robot, lengths: &[f64], x0: Vec3) -> Vec3 {
    let axes = axes(robot.dof);
    let residual_sq =
        |x: &Vec3| -> f64 { robot.pivots.iter().zip(lengths).map(|(p, l)| ((p - x).norm() - l).powi(2)).sum() };
    let mut x = x0;
    let mut cost = residual_sq(&x);
    let mut lambda = 1e-6;
    for _ in 0..100 {
        // Normal equations over the robot's axes (the unused y axis of a planar robot
        // gets an identity row so the 3x3 system stays regular).
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vec3::zeros();
        for (p, l) in robot.pivots.iter().zip(lengths) {
            let (n, length) = cable_direction(p, &x);
            let r = length - l;
            // d r_k / d X = -n_k^T, so J^T J = sum n n^T and J^T r = -sum n r.
            jtj += n * n.transpose();
            jtr -= n * r;
        }
        for axis in 0..3 {
            if !axes.contains(&axis) {
                jtj[(axis, axis)] = 1.0;
                jtr[axis] = 0.0;
            }
        }
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj;
            for d in 0..3 {
                a[(d, d)] += lambda * (1.0 + jtj[(d, d)]);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&-jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = x + step;
            let new_cost = residual_sq(&candidate);
            if new_cost.is_finite() && new_cost <= cost {
                let converged = step.norm() < 1e-14 || cost - new_cost < 1e-30;
                x = candidate;
                cost = new_cost;
                lambda = (lambda * 0.1).max(1e-12);
                improved = !converged;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    x
}
