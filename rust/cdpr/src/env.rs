//! One robot as an RL environment: reset / step producing per-cable observations,
//! rewards, terminations and diagnostics (model.md §5-7).
//!
//! Timeline of a step: the agents see the observation of time t (cable lengths, the
//! target length for the target of time t, currents); their set speeds are saturated
//! with the measured winding speeds of time t and held over [t, t + dt]; the target then
//! advances to t + 1 and the error, reward and next observation are computed against it.
//! A controller that only sees the current target therefore lags one step (model.md §7).

use std::path::Path;
use std::sync::Arc;

use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::actuator::{current, saturate};
use crate::checks::{CheckReport, StepChecks};
use crate::config::DynamicsModel;
use crate::dynamics::{integrate_ideal, winding_speeds, EeState};
use crate::elastic::{self, integrate_elastic, WinchState};
use crate::error::EnvError;
use crate::kinematics::cable_lengths;
use crate::reward::{self, RewardInputs, RewardMode, RewardScales};
use crate::robot::{project, Robot, Vec3};
use crate::statics::tension_distribution;
use crate::trajectory::{Trajectory, TrajectoryKind};

/// Entries of one agent's observation: L_{t-3}, L_{t-2}, L_{t-1}, L_t, L_target,t, I_t.
pub const OBS_DIM: usize = 6;

/// Everything one step reports. Per-cable vectors have one entry per cable.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// n x OBS_DIM, row-major, normalised to [-1, 1] (eq. 5.2), noise included.
    pub observation: Vec<f32>,
    pub reward: Vec<f64>,
    /// Cable lengths L_k, m.
    pub cable_length: Vec<f64>,
    /// IK of the current target, m.
    pub target_length: Vec<f64>,
    /// Measured motor currents, A.
    pub current: Vec<f64>,
    /// Cable tensions, N.
    pub tension: Vec<f64>,
    /// Set speed the motor received over the last step (after saturation), rps.
    pub set_speed: Vec<f64>,
    /// The agent's action after clipping to [-1, 1].
    pub action: Vec<f64>,
    /// Whether the current limits changed the agent's command.
    pub saturated: Vec<bool>,
    /// Whether the cable is slack (zero tension) at the end of the step.
    pub slack: Vec<bool>,
    /// Collision and wrench-feasibility checks at the end of the step (model.md §8).
    pub checks: CheckReport,
    pub ee_position: Vec3,
    pub ee_velocity: Vec3,
    pub target_position: Vec3,
    /// |X_target - X|, m.
    pub tracking_error: f64,
    pub terminated: bool,
    pub truncated: bool,
    /// Conventional centralised observation (eq. 5.1): X_t, X_t-1, e_t, e_t-1, I_t.
    pub central_observation: Vec<f32>,
    /// Centralised state: eq. 5.1 plus the target position, noise-free.
    pub state: Vec<f32>,
}

impl Outputs {
    fn new(n: usize, dof: usize) -> Self {
        Self {
            observation: vec![0.0; n * OBS_DIM],
            reward: vec![0.0; n],
            cable_length: vec![0.0; n],
            target_length: vec![0.0; n],
            current: vec![0.0; n],
            tension: vec![0.0; n],
            set_speed: vec![0.0; n],
            action: vec![0.0; n],
            saturated: vec![false; n],
            slack: vec![false; n],
            checks: CheckReport::UNCHECKED,
            ee_position: Vec3::zeros(),
            ee_velocity: Vec3::zeros(),
            target_position: Vec3::zeros(),
            tracking_error: 0.0,
            terminated: false,
            truncated: false,
            central_observation: vec![0.0; central_observation_dim(n, dof)],
            state: vec![0.0; state_dim(n, dof)],
        }
    }
}

/// Length of the centralised observation of eq. 5.1.
pub fn central_observation_dim(n: usize, dof: usize) -> usize {
    4 * dof + n
}

/// Length of the centralised state (eq. 5.1 plus the target).
pub fn state_dim(n: usize, dof: usize) -> usize {
    5 * dof + n
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    NotReset,
    Running,
    Over,
}

/// How an env is set up besides its robot.
#[derive(Debug, Clone)]
pub struct EnvOptions {
    pub reward_mode: RewardMode,
    pub trajectory: TrajectoryKind,
    /// Truncate after this many steps (finite trajectories also end with their path).
    pub max_cycles: usize,
    /// Seed used until `reset` is given another.
    pub seed: u64,
}

/// One simulated robot following one trajectory.
#[derive(Debug, Clone)]
pub struct Env {
    robot: Arc<Robot>,
    options: EnvOptions,
    trajectory: Trajectory,
    target_rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    ee: EeState,
    previous_position: Vec3,
    previous_error: Vec3,
    previous_position_error: f64,
    previous_cable_error: Vec<f64>,
    cable_error: Vec<f64>,
    /// Per cable: L_{t-3}, L_{t-2}, L_{t-1}, L_t.
    length_history: Vec<[f64; 4]>,
    winding: Vec<f64>,
    applied_normalised: Vec<f64>,
    /// Drum speeds and rest lengths of the elastic model; `None` for the ideal one.
    winch: Option<WinchState>,
    /// Cable tensions before clamping at zero, N.
    raw_tension: Vec<f64>,
    /// Integration sub-steps per control step.
    substeps: usize,
    checks: StepChecks,
    steps: usize,
    phase: Phase,
    /// Where the next `random` episode may start (the last pose of a finished episode).
    continue_from: Option<Vec3>,
    out: Outputs,
}

impl Env {
    /// Build an env; fails if the trajectory does not fit the robot or a start pose
    /// cannot be held within the current limits.
    pub fn new(robot: Arc<Robot>, options: EnvOptions, config_dir: Option<&Path>) -> Result<Self, EnvError> {
        if options.max_cycles == 0 {
            return Err(EnvError::Config(crate::error::ConfigError::new("max_cycles", "must be at least 1")));
        }
        let trajectory = Trajectory::new(&robot, options.trajectory, config_dir)?;
        let start = trajectory.fixed_start().unwrap_or(robot.start);
        if let Err(e) = tension_distribution(&robot, &start, &Vec3::zeros()) {
            let field = if trajectory.fixed_start().is_some() {
                format!("trajectories.{}", options.trajectory.name())
            } else {
                "start".to_string()
            };
            return Err(EnvError::Infeasible(format!(
                "`{field}`: the start pose {:?} cannot be held: {e}",
                crate::robot::to_coords(&start, robot.dof)
            )));
        }
        let n = robot.n_cables();
        let dof = robot.dof;
        let mut checks = StepChecks::new(&robot)?;
        let report = checks.run(&start);
        let failed = checks.failed(!robot.workspace.contains(&start), &report, &[]);
        if !failed.is_empty() {
            let names: Vec<&str> = failed.iter().map(|c| c.name()).collect();
            return Err(EnvError::Infeasible(format!(
                "`start`: the start pose {:?} fails the checks that end episodes: {}",
                crate::robot::to_coords(&start, robot.dof),
                names.join(", ")
            )));
        }
        let (winch, substeps) = match robot.config.dynamics {
            DynamicsModel::Ideal => (None, robot.config.substeps),
            DynamicsModel::Elastic => {
                (Some(WinchState::holding(&robot, &start, &vec![0.0; n])), elastic::substeps(&robot))
            }
        };
        let mut env = Self {
            trajectory,
            target_rng: ChaCha8Rng::seed_from_u64(0),
            noise_rng: ChaCha8Rng::seed_from_u64(0),
            ee: EeState::at_rest(start),
            previous_position: start,
            previous_error: Vec3::zeros(),
            previous_position_error: 0.0,
            previous_cable_error: vec![0.0; n],
            cable_error: vec![0.0; n],
            length_history: vec![[0.0; 4]; n],
            winding: vec![0.0; n],
            applied_normalised: vec![0.0; n],
            winch,
            raw_tension: vec![0.0; n],
            substeps,
            checks,
            steps: 0,
            phase: Phase::NotReset,
            continue_from: None,
            out: Outputs::new(n, dof),
            options,
            robot,
        };
        env.seed(env.options.seed);
        Ok(env)
    }

    fn seed(&mut self, seed: u64) {
        // Separate streams: switching observation noise on or off leaves targets unchanged.
        self.target_rng = ChaCha8Rng::seed_from_u64(seed);
        self.target_rng.set_stream(1);
        self.noise_rng = ChaCha8Rng::seed_from_u64(seed);
        self.noise_rng.set_stream(2);
    }

    pub fn robot(&self) -> &Arc<Robot> {
        &self.robot
    }

    pub fn options(&self) -> &EnvOptions {
        &self.options
    }

    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Outputs of the last `reset` or `step`.
    pub fn outputs(&self) -> &Outputs {
        &self.out
    }

    /// Control steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Steps an episode lasts at most: `max_cycles`, or less for a shorter path.
    pub fn episode_length(&self) -> usize {
        match self.trajectory.steps() {
            Some(steps) => steps.min(self.options.max_cycles),
            None => self.options.max_cycles,
        }
    }

    pub fn set_max_cycles(&mut self, max_cycles: usize) -> Result<(), EnvError> {
        if max_cycles == 0 {
            return Err(EnvError::Config(crate::error::ConfigError::new("max_cycles", "must be at least 1")));
        }
        self.options.max_cycles = max_cycles;
        Ok(())
    }

    /// Start an episode. With a seed, the RNGs restart and the robot starts at its
    /// configured start; without, `random` episodes continue from where the last one
    /// ended when that pose is valid (thesis 3.3).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<&Outputs, EnvError> {
        if let Some(seed) = seed {
            self.seed(seed);
            self.continue_from = None;
        }
        let robot = Arc::clone(&self.robot);
        let candidates = [self.trajectory.fixed_start(), self.continue_from.take(), Some(robot.start)];
        let mut start_and_tension = None;
        for start in candidates.into_iter().flatten() {
            if let Ok(tension) = tension_distribution(&robot, &start, &Vec3::zeros()) {
                start_and_tension = Some((start, tension));
                break;
            }
        }
        let Some((start, tension)) = start_and_tension else {
            return Err(EnvError::Infeasible("no start pose can be held within the current limits".into()));
        };
        let motor = &robot.config.motor;
        self.ee = EeState::at_rest(start);
        if let Some(winch) = &mut self.winch {
            *winch = WinchState::holding(&robot, &start, &tension);
        }
        self.previous_position = start;
        self.steps = 0;
        for (k, t) in tension.iter().enumerate() {
            // At rest (v = 0) the hold current i = T / (K_c / r) needs the set speed i / K_motor.
            let hold_current = t / robot.tension_per_amp;
            self.out.set_speed[k] = hold_current / motor.speed_gain;
            self.out.action[k] = 0.0;
            self.out.saturated[k] = false;
            self.applied_normalised[k] = self.out.set_speed[k] / motor.speed_limit;
        }
        let target = self.trajectory.reset(&start, &mut self.target_rng);
        self.out.target_position = target;
        self.measure();
        for (history, &length) in self.length_history.iter_mut().zip(&self.out.cable_length) {
            *history = [length; 4];
        }
        self.previous_error = target - start;
        self.previous_position_error = self.out.tracking_error;
        self.previous_cable_error.copy_from_slice(&self.cable_error);
        self.out.checks = self.checks.run(&start);
        self.out.reward.fill(0.0);
        self.out.terminated = false;
        self.out.truncated = false;
        self.observe();
        self.phase = Phase::Running;
        Ok(&self.out)
    }

    /// Apply one normalised action per cable (values outside [-1, 1] are clipped; NaN or
    /// infinite values are rejected) and advance one control step.
    pub fn step(&mut self, actions: &[f64]) -> Result<&Outputs, EnvError> {
        match self.phase {
            Phase::NotReset => return Err(EnvError::NotReset),
            Phase::Over => return Err(EnvError::EpisodeOver),
            Phase::Running => {}
        }
        let n = self.robot.n_cables();
        if actions.len() != n {
            return Err(EnvError::ActionCount { expected: n, got: actions.len() });
        }
        if let Some((cable, &value)) = actions.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(EnvError::NonFiniteAction { cable, value });
        }
        let robot = Arc::clone(&self.robot);
        let motor = &robot.config.motor;
        // self.winding holds the measured winding speeds of time t (from measure()).
        for (k, action) in actions.iter().enumerate() {
            let a = action.clamp(-1.0, 1.0);
            let sat = saturate(motor, a, self.winding[k]);
            self.out.action[k] = a;
            self.out.set_speed[k] = sat.applied;
            self.out.saturated[k] = sat.saturated;
            self.applied_normalised[k] = sat.applied / motor.speed_limit;
        }
        self.previous_position = self.ee.position;
        self.previous_error = self.out.target_position - self.ee.position;
        self.previous_position_error = self.out.tracking_error;
        self.previous_cable_error.copy_from_slice(&self.cable_error);
        let h = robot.config.dt / self.substeps as f64;
        match &mut self.winch {
            None => integrate_ideal(&robot, &mut self.ee, &self.out.set_speed, h, self.substeps),
            Some(winch) => integrate_elastic(&robot, &mut self.ee, winch, &self.out.set_speed, h, self.substeps),
        }
        self.steps += 1;
        self.out.target_position = self.trajectory.advance(&mut self.target_rng);
        self.measure();
        for (history, &length) in self.length_history.iter_mut().zip(&self.out.cable_length) {
            *history = [history[1], history[2], history[3], length];
        }
        self.observe();
        let inputs = RewardInputs {
            position_error: self.out.tracking_error,
            previous_position_error: self.previous_position_error,
            cable_error: &self.cable_error,
            previous_cable_error: &self.previous_cable_error,
            current: &self.out.current,
            action: &self.out.action,
            applied: &self.applied_normalised,
        };
        let scales =
            RewardScales { length_scale: robot.config.observation.length_scale, current_limits: motor.current_limits };
        reward::compute(self.options.reward_mode, &robot.config.reward, scales, &inputs, &mut self.out.reward);

        let position = self.ee.position;
        self.out.checks = self.checks.run(&position);
        let ended = !position.iter().all(|x| x.is_finite())
            || self.checks.terminates(!robot.workspace.contains(&position), &self.out.checks, &self.out.slack);
        self.out.terminated = ended;
        self.out.truncated = !ended && self.steps >= self.episode_length();
        if self.out.terminated || self.out.truncated {
            self.phase = Phase::Over;
            self.continue_from = (!ended && robot.target_box.contains(&position)).then_some(position);
        }
        Ok(&self.out)
    }

    /// Measurements at the current state: lengths, winding speeds, currents, tensions,
    /// target lengths and errors.
    fn measure(&mut self) {
        let robot = &self.robot;
        let motor = &robot.config.motor;
        cable_lengths(robot, &self.ee.position, &mut self.out.cable_length);
        cable_lengths(robot, &self.out.target_position, &mut self.out.target_length);
        match &self.winch {
            None => winding_speeds(robot, &self.ee, &mut self.winding),
            Some(winch) => {
                winch.winding_speeds(&mut self.winding);
                winch.raw_tensions(robot, &self.ee, &mut self.raw_tension);
            }
        }
        for k in 0..robot.n_cables() {
            let i = current(motor, self.out.set_speed[k], self.winding[k]);
            self.out.current[k] = i;
            // Ideal model: tension follows the current; elastic: the cable model (eq. 2.18).
            let raw = if self.winch.is_some() { self.raw_tension[k] } else { robot.tension_per_amp * i };
            self.out.tension[k] = raw.max(0.0);
            self.out.slack[k] = raw <= 0.0;
            self.cable_error[k] = (self.out.target_length[k] - self.out.cable_length[k]).abs();
        }
        self.out.ee_position = self.ee.position;
        self.out.ee_velocity = self.ee.velocity;
        self.out.tracking_error = (self.out.target_position - self.ee.position).norm();
    }

    /// Normalised observations (eq. 5.2 per agent, eq. 5.1 centralised).
    fn observe(&mut self) {
        let robot = &self.robot;
        let obs_cfg = &robot.config.observation;
        let length = |l: f64| ((l / obs_cfg.length_scale - 0.5) * 2.0).clamp(-1.0, 1.0);
        let [i_lo, i_hi] = obs_cfg.current_range;
        let amps = |i: f64| (((i - i_lo) / (i_hi - i_lo) - 0.5) * 2.0).clamp(-1.0, 1.0);
        let (std, trunc) = (obs_cfg.noise_std, obs_cfg.noise_truncation);
        let noisy = std > 0.0 && trunc > 0.0;
        for k in 0..robot.n_cables() {
            let h = self.length_history[k];
            let row = [
                length(h[0]),
                length(h[1]),
                length(h[2]),
                length(h[3]),
                length(self.out.target_length[k]),
                amps(self.out.current[k]),
            ];
            for (j, value) in row.into_iter().enumerate() {
                let value = if noisy {
                    (value + truncated_normal(&mut self.noise_rng, std, trunc)).clamp(-1.0, 1.0)
                } else {
                    value
                };
                self.out.observation[k * OBS_DIM + j] = value as f32;
            }
        }

        // Centralised view, positions normalised as thesis eq. 3.12-3.13.
        let dof = robot.dof;
        let origin = robot.workspace.min;
        let extent = robot.workspace.max_extent();
        let mut coords = [0.0; 3];
        let mut write = |out: &mut Vec<f32>, offset: &mut usize, v: &Vec3, is_position: bool| {
            let p = if is_position { (v - origin) / extent * 2.0 - Vec3::repeat(1.0) } else { v / extent };
            project(&p, dof, &mut coords[..dof]);
            for c in &coords[..dof] {
                out[*offset] = c.clamp(-1.0, 1.0) as f32;
                *offset += 1;
            }
        };
        let error = self.out.target_position - self.ee.position;
        let mut offset = 0;
        let state = &mut self.out.state;
        write(state, &mut offset, &self.ee.position, true);
        write(state, &mut offset, &self.previous_position, true);
        write(state, &mut offset, &error, false);
        write(state, &mut offset, &self.previous_error, false);
        for &i in &self.out.current {
            state[offset] = amps(i) as f32;
            offset += 1;
        }
        write(state, &mut offset, &self.out.target_position, true);
        let central_len = self.out.central_observation.len();
        for (dst, &src) in self.out.central_observation.iter_mut().zip(&self.out.state[..central_len]) {
            *dst = if noisy {
                (src as f64 + truncated_normal(&mut self.noise_rng, std, trunc)).clamp(-1.0, 1.0) as f32
            } else {
                src
            };
        }
    }
}

/// Gaussian noise of standard deviation `std`, rejected outside [-trunc, trunc].
fn truncated_normal<R: Rng>(rng: &mut R, std: f64, trunc: f64) -> f64 {
    for _ in 0..64 {
        let x: f64 = StandardNormal.sample(rng);
        let x = x * std;
        if x.abs() <= trunc {
            return x;
        }
    }
    0.0
}
