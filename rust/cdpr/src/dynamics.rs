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

use serde::{Deserialize, Serialize};

use crate::faults::CableCondition;
use crate::kinematics::{cable_direction, MIN_CABLE_LENGTH};
use crate::robot::{Robot, Vec3};

/// Position and velocity of the end-effector centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
///
/// The hot loop of every env step: per sub-step and cable one square root, one division
/// and a few dozen multiply-adds; sum n_k n_k^T is accumulated as its upper triangle and
/// scaled once, and the symmetric positive definite 3x3 system is solved in closed form
/// ([`solve_spd3`]).
pub fn integrate_ideal(robot: &Robot, state: &mut EeState, set_speed: &[f64], h: f64, substeps: usize) {
    integrate_ideal_with(robot, state, set_speed, &[], h, substeps)
}

/// [`integrate_ideal`] with failed cables (docs/model.md §10; `condition` per cable, or
/// empty when every cable works): a broken cable pulls no more; a stuck one is the elastic
/// model's cable (`elastic.cable_stiffness` c, `cable_damping` d) at a fixed rest length l,
/// T = max(0, c (L - l) - d n.X'), its damping taken implicitly like the speed loop's.
pub fn integrate_ideal_with(
    robot: &Robot,
    state: &mut EeState,
    set_speed: &[f64],
    condition: &[CableCondition],
    h: f64,
    substeps: usize,
) {
    // Two compiled loops: the stuck-cable terms cost the plain path ~8 % of a step (measured).
    if condition.is_empty() {
        integrate_ideal_loop::<false>(robot, state, set_speed, condition, h, substeps)
    } else {
        integrate_ideal_loop::<true>(robot, state, set_speed, condition, h, substeps)
    }
}

/// [`integrate_ideal_with`]'s loop; `FAILED`: `condition` holds one entry per cable.
fn integrate_ideal_loop<const FAILED: bool>(
    robot: &Robot,
    state: &mut EeState,
    set_speed: &[f64],
    condition: &[CableCondition],
    h: f64,
    substeps: usize,
) {
    let motor = &robot.config.motor;
    let elastic = &robot.config.elastic;
    // Over the sub-step the stretch changes by -h/2 n.V(avg): T(avg) = c s0 - (c h/2 + d) n.V(avg).
    let stuck_gain = elastic.cable_stiffness * h / 2.0 + elastic.cable_damping;
    let c = robot.tension_per_amp * motor.speed_gain; // N per rps of speed error
    let beta = robot.rps_per_mps;
    let m = robot.mass();
    // (h/2) D = (h/2) c beta sum n n^T over taut cables.
    let half_d_scale = 0.5 * h * c * beta;
    for _ in 0..substeps {
        let (x, v) = (state.position, state.velocity);
        let midpoint = x + v * (0.5 * h);
        let mut pull = Vec3::zeros(); // sum u_k n_k over taut cables
        let mut nn = [0.0; 6]; // sum n n^T: xx, xy, xz, yy, yz, zz
        let mut stuck_pull = Vec3::zeros(); // sum c s0_k n_k over taut stuck cables
        let mut stuck_nn = [0.0; 6];
        for (k, (pivot, &u)) in robot.pivots.iter().zip(set_speed).enumerate() {
            let l = pivot - midpoint;
            let length = l.norm();
            // As `cable_direction`, with one division: a degenerate cable has no direction.
            let n = if length > MIN_CABLE_LENGTH { l * (1.0 / length) } else { Vec3::zeros() };
            if !FAILED {
                // A cable only pulls: it contributes while its speed-loop current is positive.
                if u - beta * n.dot(&v) > 0.0 {
                    pull += n * u;
                    add_outer(&mut nn, &n);
                }
                continue;
            }
            match condition.get(k) {
                Some(CableCondition::Broken) => {}
                Some(CableCondition::Stuck { rest_length }) => {
                    let stretch = (pivot - x).norm() - rest_length;
                    let spring = elastic.cable_stiffness * stretch;
                    if spring - elastic.cable_damping * n.dot(&v) > 0.0 {
                        stuck_pull += n * spring;
                        add_outer(&mut stuck_nn, &n);
                    }
                }
                // A cable only pulls: it contributes while its speed-loop current is positive.
                _ => {
                    if u - beta * n.dot(&v) > 0.0 {
                        pull += n * u;
                        add_outer(&mut nn, &n);
                    }
                }
            }
        }
        let mut b = robot.weight + pull * c;
        let mut half = nn.map(|e| e * half_d_scale);
        if FAILED {
            b += stuck_pull;
            for (e, s) in half.iter_mut().zip(stuck_nn) {
                *e += s * 0.5 * h * stuck_gain;
            }
        }
        let half_v = Vec3::new(
            half[0] * v.x + half[1] * v.y + half[2] * v.z,
            half[1] * v.x + half[3] * v.y + half[4] * v.z,
            half[2] * v.x + half[4] * v.y + half[5] * v.z,
        );
        let rhs = v * m - half_v + b * h;
        let lhs = [half[0] + m, half[1], half[2], half[3] + m, half[4], half[5] + m];
        // lhs is symmetric positive definite (m > 0, D positive semi-definite).
        let v_new = solve_spd3(&lhs, &rhs).unwrap_or(rhs / m);
        state.position = x + (v + v_new) * (0.5 * h);
        state.velocity = v_new;
    }
}

/// Add n n^T to the upper triangle `nn` (xx, xy, xz, yy, yz, zz).
#[inline]
fn add_outer(nn: &mut [f64; 6], n: &Vec3) {
    nn[0] += n.x * n.x;
    nn[1] += n.x * n.y;
    nn[2] += n.x * n.z;
    nn[3] += n.y * n.y;
    nn[4] += n.y * n.z;
    nn[5] += n.z * n.z;
}

/// Solve A x = b for a symmetric positive definite 3x3 A given by its upper triangle
/// (a11, a12, a13, a22, a23, a33), by the LDL^T factorisation; `None` if a pivot is not
/// positive (A not positive definite, or not finite).
#[inline]
pub fn solve_spd3(a: &[f64; 6], b: &Vec3) -> Option<Vec3> {
    let [a11, a12, a13, a22, a23, a33] = *a;
    // A pivot must be positive (NaN is not).
    let pivot = |d: f64| (d > 0.0).then_some(d);
    let d1 = pivot(a11)?;
    let (l21, l31) = (a12 / d1, a13 / d1);
    let d2 = pivot(a22 - l21 * a12)?;
    let l32 = (a23 - l31 * a12) / d2;
    let d3 = pivot(a33 - l31 * a13 - l32 * l32 * d2)?;
    // L y = b, then D z = y, then L^T x = z.
    let y1 = b.x;
    let y2 = b.y - l21 * y1;
    let y3 = b.z - l31 * y1 - l32 * y2;
    let x3 = y3 / d3;
    let x2 = y2 / d2 - l32 * x3;
    let x1 = y1 / d1 - l21 * x2 - l31 * x3;
    Some(Vec3::new(x1, x2, x3))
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
