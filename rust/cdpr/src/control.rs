//! The PID baseline controller of the real robot (thesis 2.5, fig. 2.7).
//!
//! One control step, from the measurements of time t to one normalised action per winch:
//!
//! 1. **Pose estimate**: forward kinematics of the measured cable lengths (thesis 2.4),
//!    plus an optional configured bias and Gaussian noise (the "error in position
//!    estimation" robustness test of table 5.1).
//! 2. **PID** on the position error e = X_target - X_hat gives an end-effector velocity
//!    command V = kp e + ki int(e) dt + kd de/dt (+ an optional feed-forward of the
//!    target's finite-difference velocity; off by default: the thesis describes a PID on
//!    the error only).
//! 3. **Jacobian**: the winding speeds that realise V, u_kin = -J V / (2 pi r) (rps,
//!    positive when reeling in, because dL/dt = J dX/dt).
//! 4. **Tension control QP**: the set speeds u = u_kin + delta, with the smallest
//!    correction delta such that every motor current i_k = K_motor (u_k - v_k), predicted
//!    from the measured winding speeds v_k (eq. 2.16), lies in [i_min, i_max]: current is
//!    the robot's tension proxy (thesis 2.7.1). The correction is also asked not to change
//!    the net cable force on the end effector (W delta = 0, W = -J^T): on a redundant
//!    robot such internal tension exists, so the QP raises slack cables and relieves
//!    overloaded ones without disturbing the motion the PID asked for. Where the limits
//!    cannot be met that way, the force change is kept as small as possible. Without this
//!    coupling the smallest correction would be a per-cable clip, which is what the env's
//!    current saturation (eq. 3.4-3.6) already does to any command.
//!
//!    ```text
//!    min 1/2 |delta|^2 + 1/2 force_weight |s|^2
//!    s.t. J^T delta - s = 0,   lo_k <= delta_k <= hi_k,
//!    lo_k = (i_min + margin) / K_motor + v_k - u_kin,k,  hi_k = (i_max - margin) / K_motor + v_k - u_kin,k
//!    ```
//!
//!    (and the set-speed limits where they can be met together with the current limits),
//!    solved with Clarabel. The actions are u / speed_limit, in [-1, 1].
//!
//! The controller uses only the geometry (IK, Jacobian, FK) and the motor's speed-loop
//! gain, never the dynamic model, as the thesis's controller (2.5). It works for any
//! number of cables; the gains are per robot in principle, and the shipped ones were tuned
//! on `cdpr4` (`configs/controllers/pid.yaml`, `scripts/tune_pid.py`).

use std::sync::Arc;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use serde_norway::Value;
use thiserror::Error;

use crate::config::{check_non_negative, check_positive, check_vec, deserialize_named, merge, FaultKind};
use crate::error::ConfigError;
use crate::kinematics::{forward_kinematics, jacobian};
use crate::outputs::OutputsMut;
use crate::robot::{axes, embed, Robot, Vec3};
use crate::snapshot::{self, check_len, RobotId, SnapshotError};

/// The shipped PID settings (gains tuned on `cdpr4` by `scripts/tune_pid.py`).
pub const DEFAULT_PID_YAML: &str = include_str!("../../../configs/controllers/pid.yaml");

/// PID settings, as written in `configs/controllers/pid.yaml`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PidConfig {
    /// Proportional gain, 1/s: end-effector speed (m/s) per metre of position error.
    pub kp: f64,
    /// Integral gain, 1/s^2.
    pub ki: f64,
    /// Derivative gain, dimensionless (m/s of command per m/s of error rate).
    pub kd: f64,
    /// Share of the target's finite-difference velocity added to the command (0: none).
    pub feedforward: f64,
    /// Bound on |ki * int(e) dt|, m/s (anti-windup).
    pub integral_limit: f64,
    /// Bound on the commanded end-effector speed |V|, m/s.
    pub max_speed: f64,
    /// The QP keeps commanded currents in [i_min + margin, i_max - margin], A. A margin
    /// above rounding error keeps commands that sit on a limit from being re-clipped.
    pub current_margin: f64,
    /// Weight of the net-force change in the QP objective (relative to |delta|^2).
    pub force_weight: f64,
    /// Standard deviation of Gaussian noise added to each axis of the pose estimate, m.
    pub pose_noise_std: f64,
    /// Constant error added to the pose estimate, m (dof coordinates), or none.
    #[serde(default)]
    pub pose_bias: Option<Vec<f64>>,
    /// Whether the controller knows which cables failed (the env's `fault_kind`): broken
    /// and stuck cables then leave its Jacobian and tension QP (docs/faults.md). Without
    /// it, it drives every cable as if it worked.
    #[serde(default)]
    pub known_faults: bool,
}

impl PidConfig {
    /// The shipped settings with `overrides` (a mapping of keys to values) merged in.
    pub fn from_yaml_str(text: &str, overrides: Option<&Value>) -> Result<Self, ConfigError> {
        let mut value: Value = serde_norway::from_str(text)
            .map_err(|e| ConfigError::new("<pid yaml>", format!("cannot parse YAML: {e}")))?;
        if let Some(overrides) = overrides {
            if !matches!(overrides, Value::Mapping(_)) {
                return Err(ConfigError::new("<overrides>", "PID overrides must be a mapping of keys to values"));
            }
            merge(&mut value, overrides.clone());
        }
        let config: PidConfig = deserialize_named(value)?;
        config.validate()?;
        Ok(config)
    }

    /// The shipped settings with `overrides`.
    pub fn shipped(overrides: Option<&Value>) -> Result<Self, ConfigError> {
        Self::from_yaml_str(DEFAULT_PID_YAML, overrides)
    }

    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, x) in [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("feedforward", self.feedforward),
            ("current_margin", self.current_margin),
            ("force_weight", self.force_weight),
            ("pose_noise_std", self.pose_noise_std),
        ] {
            check_non_negative(field, x)?;
        }
        check_positive("integral_limit", self.integral_limit)?;
        check_positive("max_speed", self.max_speed)?;
        Ok(())
    }
}

/// PID settings as YAML (floats written shortest-exact).
fn pid_yaml(config: &PidConfig) -> Result<String, SnapshotError> {
    serde_norway::to_string(config).map_err(|e| SnapshotError::Encode(format!("PID settings: {e}")))
}

/// Why the controller could not act.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum ControlError {
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// A measurement of the wrong size or a non-finite value.
    #[error("{0}")]
    Measurement(String),
}

/// The PID baseline for one robot (one env). See the module docs for the law.
#[derive(Debug, Clone)]
pub struct PidController {
    robot: Arc<Robot>,
    config: PidConfig,
    bias: Vec3,
    memory: PidMemory,
    qp: TensionQp,
}

/// What a [`PidController`] carries from step to step, and all of it that its snapshot
/// saves beside the tension QP's data ([`crate::snapshot`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PidMemory {
    seed: u64,
    noise_rng: ChaCha8Rng,
    /// int(e) dt, m s.
    integral: Vec3,
    previous_error: Option<Vec3>,
    previous_target: Option<Vec3>,
    pose_estimate: Vec3,
    velocity_command: Vec3,
    commanded_current: Vec<f64>,
    qp_fallbacks: usize,
    kinematic_speed: Vec<f64>,
    /// Per cable: whether it is left out as failed (`known_faults`).
    dropped: Vec<bool>,
}

/// The snapshot of a [`PidController`] ([`crate::snapshot`]): its state, less the robot
/// and settings it is rebuilt from.
#[derive(Serialize, Deserialize)]
struct PidSnapshot {
    robot: RobotId,
    /// The settings as YAML, to refuse a snapshot of a controller with others.
    config: String,
    memory: PidMemory,
    qp_set_up: Option<QpData>,
}

impl PidController {
    /// Everything this controller carries between steps, as bytes ([`crate::snapshot`]).
    pub fn save_state(&self) -> Result<Vec<u8>, SnapshotError> {
        // Destructured, so that a new field does not compile until it is saved (or rebuilt).
        let Self { robot, config, bias: _, memory, qp } = self;
        snapshot::encode(&PidSnapshot {
            robot: RobotId::of(robot)?,
            config: pid_yaml(config)?,
            memory: memory.clone(),
            qp_set_up: qp.set_up.clone(),
        })
    }

    /// Continue from a [`save_state`](Self::save_state) of a controller of the same robot
    /// and settings: it then acts exactly as the saved one would. Fails, changing nothing,
    /// for a snapshot of another controller, version or a damaged one.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), SnapshotError> {
        let saved: PidSnapshot = snapshot::decode(bytes)?;
        RobotId::of(&self.robot)?.check(&saved.robot)?;
        if saved.config != pid_yaml(&self.config)? {
            return Err(SnapshotError::Mismatch("it was saved with other PID settings".into()));
        }
        let n = self.robot.n_cables();
        check_len("commanded_current", saved.memory.commanded_current.len(), n)?;
        check_len("kinematic_speed", saved.memory.kinematic_speed.len(), n)?;
        check_len("dropped", saved.memory.dropped.len(), n)?;
        let qp = match saved.qp_set_up {
            None => TensionQp::default(),
            Some(data) => {
                if (data.n, data.dof) != (n, self.robot.dof) || !data.fits() {
                    return Err(SnapshotError::Corrupted("the tension QP's data do not fit this robot".into()));
                }
                TensionQp::set_up(data)
            }
        };
        self.memory = saved.memory;
        self.qp = qp;
        Ok(())
    }

    /// A controller for `robot`; `seed` drives the pose-estimate noise.
    pub fn new(robot: Arc<Robot>, config: PidConfig, seed: u64) -> Result<Self, ConfigError> {
        config.validate()?;
        let dof = robot.dof;
        let bias = match &config.pose_bias {
            Some(b) => {
                check_vec("pose_bias", b, dof)?;
                embed(b, dof)
            }
            None => Vec3::zeros(),
        };
        let [i_min, i_max] = robot.config.motor.current_limits;
        if 2.0 * config.current_margin >= i_max - i_min {
            return Err(ConfigError::new(
                "current_margin",
                format!("{} A leaves no room inside the current limits [{i_min}, {i_max}] A", config.current_margin),
            ));
        }
        let n = robot.n_cables();
        let mut controller = Self {
            robot,
            config,
            bias,
            memory: PidMemory {
                seed,
                noise_rng: ChaCha8Rng::seed_from_u64(seed),
                integral: Vec3::zeros(),
                previous_error: None,
                previous_target: None,
                pose_estimate: Vec3::zeros(),
                velocity_command: Vec3::zeros(),
                commanded_current: vec![0.0; n],
                qp_fallbacks: 0,
                kinematic_speed: vec![0.0; n],
                dropped: vec![false; n],
            },
            qp: TensionQp::default(),
        };
        controller.reset(None);
        Ok(controller)
    }

    /// Forget the integral and the previous error (a new episode); with a seed, restart
    /// the noise stream from it, else from the seed given last.
    pub fn reset(&mut self, seed: Option<u64>) {
        if let Some(seed) = seed {
            self.memory.seed = seed;
        }
        self.memory.noise_rng = ChaCha8Rng::seed_from_u64(self.memory.seed);
        self.memory.noise_rng.set_stream(3);
        self.memory.integral = Vec3::zeros();
        self.memory.previous_error = None;
        self.memory.previous_target = None;
        self.memory.qp_fallbacks = 0;
        self.memory.dropped.fill(false);
    }

    /// Tell the controller the cables' failures (the env's `fault_kind`, one code per
    /// cable); with `known_faults` off it ignores them, as a controller that is not told.
    pub fn set_faults(&mut self, fault_kind: &[f64]) -> Result<(), ControlError> {
        let n = self.robot.n_cables();
        if fault_kind.len() != n {
            return Err(ControlError::Measurement(format!(
                "expected {n} fault kinds (one per cable), got {}",
                fault_kind.len()
            )));
        }
        if self.config.known_faults {
            for (dropped, code) in self.memory.dropped.iter_mut().zip(fault_kind) {
                *dropped = matches!(FaultKind::from_code(*code), Some(FaultKind::Break | FaultKind::Stuck));
            }
        }
        Ok(())
    }

    pub fn robot(&self) -> &Arc<Robot> {
        &self.robot
    }

    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// The pose estimate of the last `act` (forward kinematics plus bias and noise).
    pub fn pose_estimate(&self) -> Vec3 {
        self.memory.pose_estimate
    }

    /// The end-effector velocity command of the last `act`, m/s.
    pub fn velocity_command(&self) -> Vec3 {
        self.memory.velocity_command
    }

    /// Currents K_motor (u - v) the last command asks for at the measured winding speeds, A.
    pub fn commanded_current(&self) -> &[f64] {
        &self.memory.commanded_current
    }

    /// Steps of this episode where the QP solver failed and the correction fell back to
    /// clipping each cable's current separately.
    pub fn qp_fallbacks(&self) -> usize {
        self.memory.qp_fallbacks
    }

    /// One control step: from the measured cable lengths (m) and winding speeds (rps) and
    /// the target position of time t, write one normalised action per cable.
    pub fn act(
        &mut self,
        cable_length: &[f64],
        winding_speed: &[f64],
        target: &Vec3,
        actions: &mut [f64],
    ) -> Result<(), ControlError> {
        let robot = Arc::clone(&self.robot);
        let n = robot.n_cables();
        for (what, len) in [("winding speeds", winding_speed.len()), ("actions", actions.len())] {
            if len != n {
                return Err(ControlError::Measurement(format!("expected {n} {what} (one per cable), got {len}")));
            }
        }
        if let Some(k) = winding_speed.iter().position(|v| !v.is_finite()) {
            return Err(ControlError::Measurement(format!(
                "winding speed of cable {k} is not finite ({})",
                winding_speed[k]
            )));
        }
        if !target.iter().all(|x| x.is_finite()) {
            return Err(ControlError::Measurement(format!("target position {:?} is not finite", target.as_slice())));
        }
        let dt = robot.config.dt;

        // (i) pose estimate.
        let mut estimate = forward_kinematics(&robot, cable_length)
            .map_err(|e| ControlError::Measurement(format!("pose estimate: {e}")))?;
        estimate += self.bias;
        if self.config.pose_noise_std > 0.0 {
            for &axis in axes(robot.dof) {
                let z: f64 = StandardNormal.sample(&mut self.memory.noise_rng);
                estimate[axis] += self.config.pose_noise_std * z;
            }
        }
        self.memory.pose_estimate = estimate;

        // (ii) PID on the position error -> end-effector velocity command.
        let c = &self.config;
        let error = target - estimate;
        self.memory.integral += error * dt;
        let integral_term = self.memory.integral * c.ki;
        if integral_term.norm() > c.integral_limit {
            self.memory.integral *= c.integral_limit / integral_term.norm();
        }
        let error_rate = self.memory.previous_error.map_or(Vec3::zeros(), |previous| (error - previous) / dt);
        let target_velocity = self.memory.previous_target.map_or(Vec3::zeros(), |previous| (target - previous) / dt);
        self.memory.previous_error = Some(error);
        self.memory.previous_target = Some(*target);
        let mut velocity =
            error * c.kp + self.memory.integral * c.ki + error_rate * c.kd + target_velocity * c.feedforward;
        if velocity.norm() > c.max_speed {
            velocity *= c.max_speed / velocity.norm();
        }
        self.memory.velocity_command = velocity;

        // (iii) Jacobian: winding speeds (rps, positive reeling in) u_kin = -J V / (2 pi r).
        let mut j = jacobian(&robot, &estimate);
        for k in (0..n).filter(|k| self.memory.dropped[*k]) {
            j.row_mut(k).fill(0.0); // a failed cable neither moves nor holds the end effector
        }
        let axes = axes(robot.dof);
        for k in 0..n {
            let cable_speed: f64 = axes.iter().enumerate().map(|(col, &axis)| j[(k, col)] * velocity[axis]).sum();
            self.memory.kinematic_speed[k] = -cable_speed * robot.rps_per_mps;
        }

        // (iv) tension control: the smallest correction that keeps the currents in bounds.
        let correction = self.tension_correction(&j, winding_speed);
        let motor = &robot.config.motor;
        for k in 0..n {
            let set_speed =
                (self.memory.kinematic_speed[k] + correction[k]).clamp(-motor.speed_limit, motor.speed_limit);
            actions[k] = set_speed / motor.speed_limit;
            self.memory.commanded_current[k] = motor.speed_gain * (set_speed - winding_speed[k]);
        }
        Ok(())
    }

    /// [`Self::act`] on an env's own outputs of the last reset or step: its measured cable
    /// lengths and winding speeds and its target (what the harness passes `act` too).
    pub fn act_on(&mut self, out: &OutputsMut<'_>, actions: &mut [f64]) -> Result<(), ControlError> {
        let target = Vec3::from_column_slice(out.target_position);
        self.set_faults(out.fault_kind)?;
        self.act(out.cable_length, out.winding_speed, &target, actions)
    }

    /// Solve the tension-control QP of the module docs; falls back to the per-cable clip
    /// (the exact solution without the force term) if the solver does not converge.
    fn tension_correction(&mut self, j: &DMatrix<f64>, winding_speed: &[f64]) -> Vec<f64> {
        let robot = &self.robot;
        let motor = &robot.config.motor;
        let n = robot.n_cables();
        let [i_min, i_max] = motor.current_limits;
        let margin = self.config.current_margin;
        let mut lo = vec![0.0; n];
        let mut hi = vec![0.0; n];
        for k in 0..n {
            let u = self.memory.kinematic_speed[k];
            let v = winding_speed[k];
            // Current limits as bounds on delta; the speed limits too where both can hold.
            let (cur_lo, cur_hi) =
                ((i_min + margin) / motor.speed_gain + v - u, (i_max - margin) / motor.speed_gain + v - u);
            let (spd_lo, spd_hi) = (cur_lo.max(-motor.speed_limit - u), cur_hi.min(motor.speed_limit - u));
            (lo[k], hi[k]) = if self.memory.dropped[k] {
                (0.0, 0.0) // u_kin is 0 too: a failed cable is commanded to stand still
            } else if spd_lo <= spd_hi {
                (spd_lo, spd_hi)
            } else {
                (cur_lo, cur_hi)
            };
        }
        let projection: Vec<f64> = lo.iter().zip(&hi).map(|(l, h)| 0.0_f64.clamp(*l, *h)).collect();
        if projection.iter().all(|d| *d == 0.0) {
            return projection; // the PID's command already respects every limit
        }

        let solved = self.qp.solve(j, &lo, &hi, self.config.force_weight);
        match solved {
            // The solver's tolerance may leave delta a hair outside its bounds.
            Some(delta) => delta.iter().zip(lo.iter().zip(&hi)).map(|(d, (l, h))| d.clamp(*l, *h)).collect(),
            None => {
                self.memory.qp_fallbacks += 1;
                projection
            }
        }
    }
}

/// One PID per row of a batch, in row order, each with its own settings, seed and QP
/// solver (kept between steps), and the actions of their last step: what a
/// [`crate::group::BatchGroup`] drives a batch's rows with.
#[derive(Debug, Clone)]
pub struct PidBatch {
    controllers: Vec<PidController>,
    /// `[rows, n_cables]`, env-major.
    actions: Vec<f64>,
}

impl PidBatch {
    /// The PIDs of a batch's rows (at least one, all for robots of one number of cables).
    pub fn new(controllers: Vec<PidController>) -> Result<Self, ConfigError> {
        let Some(first) = controllers.first() else {
            return Err(ConfigError::new("controllers", "a PID batch needs at least one controller"));
        };
        let n = first.robot.n_cables();
        if let Some(k) = controllers.iter().position(|c| c.robot.n_cables() != n) {
            let message =
                format!("controller {k} is for {} cables, controller 0 for {n}", controllers[k].robot.n_cables());
            return Err(ConfigError::new("controllers", message));
        }
        let actions = vec![0.0; controllers.len() * n];
        Ok(Self { controllers, actions })
    }

    pub fn controllers(&self) -> &[PidController] {
        &self.controllers
    }

    /// The actions of the last step, `[rows, n_cables]` (rows not stepped keep theirs).
    pub fn actions(&self) -> &[f64] {
        &self.actions
    }

    pub fn len(&self) -> usize {
        self.controllers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.controllers.is_empty()
    }

    /// Start an episode in every row (see [`PidController::reset`]).
    pub fn reset(&mut self) {
        self.controllers.iter_mut().for_each(|c| c.reset(None));
    }

    /// Each row's controller with its row of the actions.
    pub(crate) fn rows_mut(&mut self) -> impl Iterator<Item = (&mut PidController, &mut [f64])> {
        let n = self.actions.len() / self.controllers.len();
        self.controllers.iter_mut().zip(self.actions.chunks_exact_mut(n))
    }
}

/// The tension-control QP of the module docs, with a Clarabel solver kept between steps:
/// its sparsity never changes, so later steps only overwrite the values of A (the
/// Jacobian) and b (the bounds), which saves the set-up of every solve.
///
/// Clarabel scales a problem by the data it is set up with and keeps that scaling through
/// later updates, so a solver's results depend on its set-up data: they are kept
/// (`set_up`), and a copy (a clone, a restored snapshot) sets its solver up from them, to
/// solve exactly as the original.
#[derive(Default)]
struct TensionQp {
    solver: Option<DefaultSolver<f64>>,
    /// What `solver` was set up with.
    set_up: Option<QpData>,
    /// Nonzero values of A in CSC order, rewritten each step.
    a_values: Vec<f64>,
    b: Vec<f64>,
}

/// The data of one tension QP of n cables and dof coordinates (see [`TensionQp::solve`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct QpData {
    n: usize,
    dof: usize,
    a_values: Vec<f64>,
    b: Vec<f64>,
    force_weight: f64,
}

impl QpData {
    /// Whether the values have the lengths A and b of n cables in dof coordinates have.
    fn fits(&self) -> bool {
        let (n, dof) = (self.n, self.dof);
        self.a_values.len() == n * (dof + 2) + dof && self.b.len() == dof + 2 * n
    }
}

impl Clone for TensionQp {
    fn clone(&self) -> Self {
        match &self.set_up {
            Some(data) => Self::set_up(data.clone()),
            None => Self::default(),
        }
    }
}

impl std::fmt::Debug for TensionQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TensionQp").field("built", &self.solver.is_some()).finish()
    }
}

impl TensionQp {
    /// A solver set up with `data`, as the one that was.
    fn set_up(data: QpData) -> Self {
        let solver = Self::build(data.n, data.dof, &data.a_values, &data.b, data.force_weight);
        Self { solver, set_up: Some(data), a_values: Vec::new(), b: Vec::new() }
    }

    /// Solve for delta with bounds lo <= delta <= hi and the Jacobian `j` (n x dof);
    /// `None` if the solver does not converge.
    fn solve(&mut self, j: &DMatrix<f64>, lo: &[f64], hi: &[f64], force_weight: f64) -> Option<Vec<f64>> {
        let (n, dof) = j.shape();
        // Variables z = [delta (n); s (dof)]. Rows: J^T delta - s = 0 (dof, zero cone);
        // delta <= hi and -delta <= -lo (2n, nonnegative cone). Column k of A is
        // [J[k, :]; e_k; -e_k], column n + c is [-e_c; 0; 0].
        self.a_values.clear();
        for k in 0..n {
            self.a_values.extend((0..dof).map(|c| j[(k, c)]));
            self.a_values.extend([1.0, -1.0]);
        }
        self.a_values.extend(std::iter::repeat_n(-1.0, dof));
        self.b.clear();
        self.b.extend(std::iter::repeat_n(0.0, dof));
        self.b.extend_from_slice(hi);
        self.b.extend(lo.iter().map(|l| -l));

        let updated = match &mut self.solver {
            Some(solver) => solver.update_A(&self.a_values).is_ok() && solver.update_b(&self.b).is_ok(),
            None => false,
        };
        if !updated {
            self.solver = Self::build(n, dof, &self.a_values, &self.b, force_weight);
            self.set_up = self.solver.is_some().then(|| QpData {
                n,
                dof,
                a_values: self.a_values.clone(),
                b: self.b.clone(),
                force_weight,
            });
        }
        let solver = self.solver.as_mut()?;
        solver.solve();
        matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
            .then(|| solver.solution.x[..n].to_vec())
    }

    fn build(n: usize, dof: usize, a_values: &[f64], b: &[f64], force_weight: f64) -> Option<DefaultSolver<f64>> {
        let mut colptr = Vec::with_capacity(n + dof + 1);
        let mut rowval = Vec::with_capacity(a_values.len());
        colptr.push(0);
        for k in 0..n {
            rowval.extend(0..dof);
            rowval.extend([dof + k, dof + n + k]);
            colptr.push(rowval.len());
        }
        for c in 0..dof {
            rowval.push(c);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(dof + 2 * n, n + dof, colptr, rowval, a_values.to_vec());
        let m = n + dof;
        let weights = (0..m).map(|i| if i < n { 1.0 } else { force_weight }).collect();
        let p = CscMatrix::new(m, m, (0..=m).collect(), (0..m).collect(), weights);
        let q = vec![0.0; m];
        let cones = [SupportedConeT::ZeroConeT(dof), SupportedConeT::NonnegativeConeT(2 * n)];
        // Data updates need the problem kept as given: no presolve, no dropped zeros.
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .build()
            .ok()?;
        DefaultSolver::new(&p, &q, &a, b, &cones, settings).ok()
    }
}
