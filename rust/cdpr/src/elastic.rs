//! Elastic dynamics, thesis "simulation 2" (`dynamics: elastic`, model.md §3b).
//!
//! Beyond the end effector's position X and velocity X', each winch k has a drum speed
//! omega_k (rad/s, positive when reeling in) and a rest length l_k: the unstretched length
//! of cable paid out between winch and end effector (l_k' = -r omega_k). With
//! L_k = |p_k - X| the geometric length:
//!
//! - stretch: dL_k = L_k - l_k, rate dL_k' = -n_k . X' + r omega_k (eq. 2.19 in our sign
//!   convention: the thesis's J(X) X' is -n_k . X');
//! - cable: T_k = max(0, c dL_k + d dL_k') (eq. 2.18, clamped: a cable goes slack instead
//!   of pushing);
//! - winch: J_motor omega_k' = K_c i_k - r T_k (eq. 2.14) with the speed loop
//!   i_k = K_motor (u_k - omega_k / 2 pi) (eq. 2.16-2.17);
//! - end effector: m X'' = sum_k T_k n_k + m g (eq. 2.7).
//!
//! As c grows and J_motor shrinks this becomes the ideal model (the cable speed equals the
//! drum speed and K_c i = r T); `tests/elastic.rs` measures that convergence.
//!
//! **Integration.** Each sub-step of length h is a linearly implicit trapezoidal step, as
//! in the ideal model: the cable directions are taken at the predicted midpoint
//! X + h/2 X', which cables are taut is decided from their tension at the start, and the
//! resulting linear system in the averages (V, omega) = ((V0 + V1)/2, (omega0 + omega1)/2)
//! is solved exactly. Eliminating each winch's speed leaves one 3x3 symmetric positive
//! definite system per sub-step: for a taut cable, with g = c h/2 + d,
//! D_k = 2 J + h beta + h r^2 g (beta = K_c K_motor / 2 pi) and
//! R_k = 2 J omega_k + h K_c K_motor u_k - h r c dL_k,
//!     T_k(avg) = T0_k - G_k n_k . V,   T0_k = c dL_k + g r R_k / D_k,   G_k = g (2 J + h beta) / D_k,
//!     (2 m I + h sum_k G_k n_k n_k^T) V = 2 m V0 + h (sum_k T0_k n_k + m g),
//! then omega_k(avg) = (R_k + h r g n_k . V) / D_k (slack: (2 J omega_k + h K_c K_motor u_k) /
//! (2 J + h beta)), X1 = X0 + h V, V1 = 2 V - V0, omega1 = 2 omega - omega0 and
//! l1 = l0 - h r omega. The method is A-stable, but its accuracy needs h small against the
//! model's fastest time scale, so the number of sub-steps follows from the stiffness:
//! [`substeps`].

use std::f64::consts::PI;

use nalgebra::Matrix3;

use crate::dynamics::EeState;
use crate::faults::CableCondition;
use crate::kinematics::cable_direction;
use crate::robot::{Robot, Vec3};

/// Sub-steps are chosen so that h times the fastest rate of the model (see [`fastest_rate`])
/// is at most this. The value comes from the convergence test in `tests/elastic.rs`:
/// halving the sub-step then changes a demanding 1 s trajectory by less than 1e-4 m.
pub const RATE_STEP: f64 = 0.25;

/// Upper bound of the fastest rate (1/s) of the linearised elastic model of `robot`:
/// the largest of the cable-drum-end-effector oscillation sqrt(c (r^2 / J + n / m)), the
/// speed loop's decay K_c K_motor / (2 pi J), the cable relaxing against the speed loop
/// c r^2 2 pi / (K_c K_motor) and the cable damping d (r^2 / J + n / m).
pub fn fastest_rate(robot: &Robot) -> f64 {
    let e = &robot.config.elastic;
    let motor = &robot.config.motor;
    let r2 = motor.drum_radius * motor.drum_radius;
    let beta = motor.torque_constant * motor.speed_gain / (2.0 * PI);
    let inverse_mass = r2 / e.motor_inertia + robot.n_cables() as f64 / robot.mass();
    [
        (e.cable_stiffness * inverse_mass).sqrt(),
        beta / e.motor_inertia,
        e.cable_stiffness * r2 / beta,
        e.cable_damping * inverse_mass,
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

/// Sub-steps per control step of the elastic model: the configured `substeps`, or more
/// where the stiffness needs them (h x [`fastest_rate`] <= [`RATE_STEP`]).
pub fn substeps(robot: &Robot) -> usize {
    let needed = (robot.config.dt * fastest_rate(robot) / RATE_STEP).ceil() as usize;
    robot.config.substeps.max(needed)
}

/// The winches' state: drum speeds and cable rest lengths, plus per-sub-step scratch.
#[derive(Debug, Clone, PartialEq)]
pub struct WinchState {
    /// omega_k, rad/s, positive when reeling in.
    pub angular_speed: Vec<f64>,
    /// l_k, m: unstretched cable length between winch and end effector.
    pub rest_length: Vec<f64>,
    /// Scratch of one sub-step: direction, R_k / D_k and h r g / D_k (zero when slack).
    directions: Vec<Vec3>,
    speed_free: Vec<f64>,
    speed_gain: Vec<f64>,
}

impl WinchState {
    /// Winches at rest holding the end effector at `x` with cable tensions `tension`:
    /// each cable is stretched by T_k / c.
    pub fn holding(robot: &Robot, x: &Vec3, tension: &[f64]) -> Self {
        let c = robot.config.elastic.cable_stiffness;
        let n = robot.n_cables();
        let rest_length = robot.pivots.iter().zip(tension).map(|(p, t)| (p - x).norm() - t / c).collect();
        Self {
            angular_speed: vec![0.0; n],
            rest_length,
            directions: vec![Vec3::zeros(); n],
            speed_free: vec![0.0; n],
            speed_gain: vec![0.0; n],
        }
    }

    /// Measured winding speeds omega_k / 2 pi, rps (what the speed loop sees).
    pub fn winding_speeds(&self, out: &mut [f64]) {
        for (o, w) in out.iter_mut().zip(&self.angular_speed) {
            *o = w / (2.0 * PI);
        }
    }

    /// Cable tensions c dL + d dL' at `ee` before clamping, N (negative: slack).
    pub fn raw_tensions(&self, robot: &Robot, ee: &EeState, out: &mut [f64]) {
        let e = &robot.config.elastic;
        let r = robot.config.motor.drum_radius;
        for (k, o) in out.iter_mut().enumerate() {
            let (n, length) = cable_direction(&robot.pivots[k], &ee.position);
            let stretch = length - self.rest_length[k];
            let rate = -n.dot(&ee.velocity) + r * self.angular_speed[k];
            *o = e.cable_stiffness * stretch + e.cable_damping * rate;
        }
    }
}

/// Advance `ee` and `winch` by `substeps` sub-steps of length `h` with set speeds
/// `set_speed` (rps, one per cable) held constant (see the module docs).
pub fn integrate_elastic(
    robot: &Robot,
    ee: &mut EeState,
    winch: &mut WinchState,
    set_speed: &[f64],
    h: f64,
    substeps: usize,
) {
    integrate_elastic_with(robot, ee, winch, set_speed, &[], h, substeps)
}

/// [`integrate_elastic`] with failed cables (docs/model.md §10; `condition` per cable, or
/// empty when every cable works): a broken cable pulls no more and its drum turns as a
/// slack one's; a stuck drum stands still (omega = 0, the rest length fixed), so its cable
/// pulls T = c dL - (c h/2 + d) n.V over a sub-step.
pub fn integrate_elastic_with(
    robot: &Robot,
    ee: &mut EeState,
    winch: &mut WinchState,
    set_speed: &[f64],
    condition: &[CableCondition],
    h: f64,
    substeps: usize,
) {
    let e = &robot.config.elastic;
    let motor = &robot.config.motor;
    let (c, d, j) = (e.cable_stiffness, e.cable_damping, e.motor_inertia);
    let r = motor.drum_radius;
    let gain = motor.torque_constant * motor.speed_gain; // N m per rps of speed error
    let beta = gain / (2.0 * PI); // N m per rad/s
    let m = robot.mass();
    let g = c * h / 2.0 + d;
    let taut_d = 2.0 * j + h * beta + h * r * r * g;
    let slack_d = 2.0 * j + h * beta;
    let tension_gain = g * slack_d / taut_d;
    for _ in 0..substeps {
        let (x, v) = (ee.position, ee.velocity);
        let midpoint = x + v * (0.5 * h);
        let mut lhs = Matrix3::identity() * (2.0 * m);
        let mut rhs = v * (2.0 * m) + robot.weight * h;
        for (k, (pivot, &u)) in robot.pivots.iter().zip(set_speed).enumerate() {
            let (n, _) = cable_direction(pivot, &midpoint);
            let stretch = (pivot - x).norm() - winch.rest_length[k];
            let omega = winch.angular_speed[k];
            let drive = 2.0 * j * omega + h * gain * u;
            winch.directions[k] = n;
            let taut = c * stretch + d * (-n.dot(&v) + r * omega) > 0.0;
            match condition.get(k) {
                Some(CableCondition::Broken) => {
                    winch.speed_free[k] = drive / slack_d;
                    winch.speed_gain[k] = 0.0;
                    continue;
                }
                Some(CableCondition::Stuck { .. }) => {
                    if taut {
                        lhs += n * n.transpose() * (h * g);
                        rhs += n * (h * c * stretch);
                    }
                    (winch.speed_free[k], winch.speed_gain[k]) = (0.0, 0.0);
                    continue;
                }
                _ => {}
            }
            // Taut or slack for the whole sub-step, from the tension at its start.
            if taut {
                let big_r = drive - h * r * c * stretch;
                let t0 = c * stretch + g * r * big_r / taut_d;
                lhs += n * n.transpose() * (h * tension_gain);
                rhs += n * (h * t0);
                winch.speed_free[k] = big_r / taut_d;
                winch.speed_gain[k] = h * r * g / taut_d;
            } else {
                winch.speed_free[k] = drive / slack_d;
                winch.speed_gain[k] = 0.0;
            }
        }
        // lhs is symmetric positive definite (m > 0, the cable terms positive semi-definite).
        let v_avg = match lhs.cholesky() {
            Some(chol) => chol.solve(&rhs),
            None => rhs / (2.0 * m),
        };
        for k in 0..robot.n_cables() {
            // omega(avg) = (R + h r g n . V) / D: the cable pulls the drum as the end effector recedes.
            let omega_avg = winch.speed_free[k] + winch.speed_gain[k] * winch.directions[k].dot(&v_avg);
            winch.angular_speed[k] = 2.0 * omega_avg - winch.angular_speed[k];
            winch.rest_length[k] -= h * r * omega_avg;
        }
        ee.position = x + v_avg * h;
        ee.velocity = v_avg * 2.0 - v;
    }
}
