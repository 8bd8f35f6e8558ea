//! End-effector dynamics (model.md §3, thesis "simulation 1", eq. 2.7 and 2.16).
//!
//! m X'' = sum_k T_k n_k + m g, T_k = (K_c / r) max(0, K_motor (u_k - v_k)),
//! v_k = (n_k . X') / (2 pi r).
//!
//! For fixed geometry the cable force is affine in the velocity, F = b - D X', with
//! b = c sum u_k n_k + m g and D = c beta sum n_k n_k^T over taut cables (c = K_c K_motor
//! / r, beta = 1 / (2 pi r)). D is what makes the system stiff: about 62 N s/m per cable,
//! so explicit Euler at 100 Hz diverges. Each sub-step therefore uses a *linearly
//! implicit trapezoidal* rule: the geometry (n_k) is taken at the predicted midpoint
//! X + h/2 X', and the velocity update solves
//! (m I + h/2 D) V' = (m I - h/2 D) V + h b, then X' = X + h (V + V') / 2.
//! That is A-stable in the stiff damping term and second-order accurate, with one pass
//! over the cables and one 3x3 solve per sub-step (the convergence test in
//! `tests/dynamics.rs` measures its error).

use nalgebra::Matrix3;

use crate::kinematics::cable_direction;
use crate::robot::{Robot, Vec3};

/// Position and velocity of the end-effector centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeState {
    pub position: Vec3,
    pub velocity: Vec3,
}

impl EeState {
    pub fn at_rest(position: Vec3) -> Self {
        Self { position, velocity: Vec3::zeros() }
    }
}

/// Advance `state` by `substeps` sub-steps of length `h`, with set speeds `set_speed`
/// (rps, one per cable) held constant.
pub fn integrate_ideal(robot: &Robot, state: &mut EeState, set_speed: &[f64], h: f64, substeps: usize) {
    let motor = &robot.config.motor;
    let c = robot.tension_per_amp * motor.speed_gain; // N per rps of speed error
    let beta = robot.rps_per_mps;
    let m = robot.mass();
    for _ in 0..substeps {
        let (x, v) = (state.position, state.velocity);
        let midpoint = x + v * (0.5 * h);
        let mut b = robot.weight;
        let mut d = Matrix3::zeros();
        for (pivot, &u) in robot.pivots.iter().zip(set_speed) {
            let (n, _) = cable_direction(pivot, &midpoint);
            // A cable only pulls: it contributes while its speed-loop current is positive.
            if u - beta * n.dot(&v) > 0.0 {
                b += n * (c * u);
                d += n * n.transpose() * (c * beta);
            }
        }
        let half = d * (0.5 * h);
        let lhs = Matrix3::identity() * m + half;
        let rhs = v * m - half * v + b * h;
        // lhs is symmetric positive definite (m > 0, D positive semi-definite).
        let v_new = match lhs.cholesky() {
            Some(chol) => chol.solve(&rhs),
            None => rhs / m,
        };
        state.position = x + (v + v_new) * (0.5 * h);
        state.velocity = v_new;
    }
}

/// Winding speed of each cable at `state`, rps (positive when reeling in).
#[inline]
pub fn winding_speeds(robot: &Robot, state: &EeState, out: &mut [f64]) {
    for (o, pivot) in out.iter_mut().zip(&robot.pivots) {
        let (n, _) = cable_direction(pivot, &state.position);
        *o = robot.rps_per_mps * n.dot(&state.velocity);
    }
}

/// Net force on the end effector for cable tensions `tension` at position `x`, N.
pub fn net_force(robot: &Robot, x: &Vec3, tension: &[f64]) -> Vec3 {
    let mut f = robot.weight;
    for (pivot, t) in robot.pivots.iter().zip(tension) {
        let (n, _) = cable_direction(pivot, x);
        f += n * *t;
    }
    f
}
