//! One robot as an RL environment: reset / step producing per-cable observations,
//! rewards, terminations and diagnostics (model.md §4-6, the per-step checks §8).
//!
//! Timeline of a step: the agents see the observation of time t (cable lengths, the
//! target length for the target of time t, currents); their set speeds are saturated
//! with the measured winding speeds of time t and held over [t, t + dt]; the target then
//! advances to t + 1 and the error, reward and next observation are computed against it.
//! A controller that only sees the current target therefore lags one step (model.md §5).
//! The checks (collisions, wrench feasibility) then run once at the new pose and, with
//! leaving the workspace or a slack cable, may end the episode (`checks.terminate_on`).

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
use crate::error::{ConfigError, EnvError};
use crate::kinematics::cable_lengths;
use crate::randomize::{parameter_dim, EpisodeDraw, TRAJECTORY_COMPONENT};
use crate::reward::{self, RewardInputs, RewardMode, RewardScales};
use crate::robot::{project, Robot, Vec3};
use crate::statics::tension_distribution;
use crate::trajectory::{Trajectory, TrajectoryKind};

/// Everything one step reports. Per-cable vectors have one entry per cable.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// n x obs_dim (the robot's [`crate::config::ObservationLayout`]), row-major,
    /// normalised to [-1, 1] (eq. 5.2), noise included.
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
    pub ee_position: Vec3,
    pub ee_velocity: Vec3,
    pub target_position: Vec3,
    /// |X_target - X|, m.
    pub tracking_error: f64,
    /// The checks at the end of the step (model.md §8; a check switched off in the
    /// config reads false, or NaN for a number): two cables interfere.
    pub interference: bool,
    /// Smallest centre-line distance between two tested cables, m.
    pub min_cable_distance: f64,
    /// A cable crosses the end-effector body, or the body left the frame.
    pub ee_collision: bool,
    /// A cable or the end effector touches an obstacle.
    pub obstacle_collision: bool,
    /// Tensions within the limits hold the pose (and the required wrench).
    pub wrench_feasible: bool,
    /// Capacity margin, N (negative: infeasible).
    pub capacity_margin: f64,
    pub terminated: bool,
    pub truncated: bool,
    /// Conventional centralised observation (eq. 5.1): X_t, X_t-1, e_t, e_t-1, I_t.
    pub central_observation: Vec<f32>,
    /// Centralised state: eq. 5.1 plus the target position, noise-free.
    pub state: Vec<f32>,
    /// What this episode drew (domain randomisation, the mixture's component), in the
    /// order of [`crate::randomize::parameter_names`]; the nominal values when nothing is
    /// drawn. Written at reset.
    pub episode_parameters: Vec<f64>,
}

impl Outputs {
    fn new(n: usize, dof: usize, obs_dim: usize) -> Self {
        Self {
            observation: vec![0.0; n * obs_dim],
            reward: vec![0.0; n],
            cable_length: vec![0.0; n],
            target_length: vec![0.0; n],
            current: vec![0.0; n],
            tension: vec![0.0; n],
            set_speed: vec![0.0; n],
            action: vec![0.0; n],
            saturated: vec![false; n],
            slack: vec![false; n],
            ee_position: Vec3::zeros(),
            ee_velocity: Vec3::zeros(),
            target_position: Vec3::zeros(),
            tracking_error: 0.0,
            interference: false,
            min_cable_distance: f64::NAN,
            ee_collision: false,
            obstacle_collision: false,
            wrench_feasible: false,
            capacity_margin: f64::NAN,
            terminated: false,
            truncated: false,
            central_observation: vec![0.0; central_observation_dim(n, dof)],
            state: vec![0.0; state_dim(n, dof)],
            episode_parameters: vec![0.0; parameter_dim(n, dof)],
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

/// One env's output buffers as mutable slices: the single [`Env`] points them at its
/// [`Outputs`], a [`crate::batch::Batch`] at env i's rows of its structure-of-arrays
/// buffers. Per-cable slices have n entries, 3D vectors 3 (x, y, z; y = 0 for planar robots).
/// The step only writes these (it never reads back an earlier step's outputs), so whatever
/// a caller does with the buffers between steps cannot change the physics.
#[derive(Debug)]
pub struct OutputsMut<'a> {
    pub observation: &'a mut [f32],
    pub reward: &'a mut [f64],
    pub cable_length: &'a mut [f64],
    pub target_length: &'a mut [f64],
    pub current: &'a mut [f64],
    pub tension: &'a mut [f64],
    pub set_speed: &'a mut [f64],
    pub action: &'a mut [f64],
    pub saturated: &'a mut [bool],
    pub slack: &'a mut [bool],
    pub ee_position: &'a mut [f64],
    pub ee_velocity: &'a mut [f64],
    pub target_position: &'a mut [f64],
    pub tracking_error: &'a mut f64,
    pub interference: &'a mut bool,
    pub min_cable_distance: &'a mut f64,
    pub ee_collision: &'a mut bool,
    pub obstacle_collision: &'a mut bool,
    pub wrench_feasible: &'a mut bool,
    pub capacity_margin: &'a mut f64,
    pub terminated: &'a mut bool,
    pub truncated: &'a mut bool,
    pub central_observation: &'a mut [f32],
    pub state: &'a mut [f32],
    pub episode_parameters: &'a mut [f64],
}

impl OutputsMut<'_> {
    /// Copy every output of `other` (same robot) into `self`.
    pub fn copy_from(&mut self, other: &OutputsMut<'_>) {
        self.observation.copy_from_slice(other.observation);
        self.reward.copy_from_slice(other.reward);
        self.cable_length.copy_from_slice(other.cable_length);
        self.target_length.copy_from_slice(other.target_length);
        self.current.copy_from_slice(other.current);
        self.tension.copy_from_slice(other.tension);
        self.set_speed.copy_from_slice(other.set_speed);
        self.action.copy_from_slice(other.action);
        self.saturated.copy_from_slice(other.saturated);
        self.slack.copy_from_slice(other.slack);
        self.ee_position.copy_from_slice(other.ee_position);
        self.ee_velocity.copy_from_slice(other.ee_velocity);
        self.target_position.copy_from_slice(other.target_position);
        *self.tracking_error = *other.tracking_error;
        *self.interference = *other.interference;
        *self.min_cable_distance = *other.min_cable_distance;
        *self.ee_collision = *other.ee_collision;
        *self.obstacle_collision = *other.obstacle_collision;
        *self.wrench_feasible = *other.wrench_feasible;
        *self.capacity_margin = *other.capacity_margin;
        *self.terminated = *other.terminated;
        *self.truncated = *other.truncated;
        self.central_observation.copy_from_slice(other.central_observation);
        self.state.copy_from_slice(other.state);
        self.episode_parameters.copy_from_slice(other.episode_parameters);
    }

    /// Whether the episode ended at this step.
    #[inline]
    pub fn done(&self) -> bool {
        *self.terminated || *self.truncated
    }

    /// Write the per-step check results.
    #[inline]
    fn set_checks(&mut self, report: &CheckReport) {
        let (c, w) = (&report.collision, &report.wrench);
        *self.interference = c.interference;
        *self.min_cable_distance = c.min_cable_distance;
        *self.ee_collision = c.ee_collision;
        *self.obstacle_collision = c.obstacle_collision;
        *self.wrench_feasible = w.feasible;
        *self.capacity_margin = w.capacity_margin;
    }
}

impl Outputs {
    /// Mutable slices over these outputs, for [`EnvState::reset`] and [`EnvState::step`].
    pub fn view_mut(&mut self) -> OutputsMut<'_> {
        OutputsMut {
            observation: &mut self.observation,
            reward: &mut self.reward,
            cable_length: &mut self.cable_length,
            target_length: &mut self.target_length,
            current: &mut self.current,
            tension: &mut self.tension,
            set_speed: &mut self.set_speed,
            action: &mut self.action,
            saturated: &mut self.saturated,
            slack: &mut self.slack,
            ee_position: self.ee_position.as_mut_slice(),
            ee_velocity: self.ee_velocity.as_mut_slice(),
            target_position: self.target_position.as_mut_slice(),
            tracking_error: &mut self.tracking_error,
            interference: &mut self.interference,
            min_cable_distance: &mut self.min_cable_distance,
            ee_collision: &mut self.ee_collision,
            obstacle_collision: &mut self.obstacle_collision,
            wrench_feasible: &mut self.wrench_feasible,
            capacity_margin: &mut self.capacity_margin,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            central_observation: &mut self.central_observation,
            state: &mut self.state,
            episode_parameters: &mut self.episode_parameters,
        }
    }
}

/// Where an env is in its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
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

impl EnvOptions {
    /// The options of an env or batch from the values a user gives (names as in the
    /// config, `max_cycles` signed so that a negative count is reported, not wrapped):
    /// the one place where they are validated, for every front end.
    pub fn parse(reward_mode: &str, trajectory: &str, max_cycles: i64, seed: u64) -> Result<Self, ConfigError> {
        Ok(Self {
            reward_mode: RewardMode::parse(reward_mode)?,
            trajectory: TrajectoryKind::parse(trajectory)?,
            max_cycles: parse_max_cycles(max_cycles)?,
            seed,
        })
    }

    fn check(&self) -> Result<(), EnvError> {
        check_max_cycles(self.max_cycles)
    }
}

/// `max_cycles` as given by a user, range-checked.
pub fn parse_max_cycles(max_cycles: i64) -> Result<usize, ConfigError> {
    let most = crate::config::bounds::MAX_CYCLES;
    let n = usize::try_from(max_cycles)
        .map_err(|_| ConfigError::new("max_cycles", format!("must lie in [1, {most}], got {max_cycles}")))?;
    crate::config::check_count("max_cycles", n, 1, most)?;
    Ok(n)
}

fn check_max_cycles(max_cycles: usize) -> Result<(), EnvError> {
    Ok(crate::config::check_count("max_cycles", max_cycles, 1, crate::config::bounds::MAX_CYCLES)?)
}

/// Sub-steps the elastic model of `robot` needs, or an error when its stiffness would
/// need more than [`crate::config::bounds::SUBSTEPS`] (a step that never ends).
fn elastic_substeps(robot: &Robot) -> Result<usize, EnvError> {
    let needed = elastic::substeps(robot);
    let most = crate::config::bounds::SUBSTEPS;
    if needed > most {
        return Err(ConfigError::new(
            "elastic.cable_stiffness",
            format!("the elastic model would need {needed} sub-steps per control step (at most {most}): lower the stiffness or the control period"),
        )
        .into());
    }
    Ok(needed)
}

/// Check one env's actions: one per cable, all finite.
pub fn check_actions<A: Copy + Into<f64>>(n_cables: usize, actions: &[A]) -> Result<(), EnvError> {
    if actions.len() != n_cables {
        return Err(EnvError::ActionCount { expected: n_cables, got: actions.len() });
    }
    if let Some((cable, value)) = actions.iter().map(|&a| a.into()).enumerate().find(|(_, a)| !a.is_finite()) {
        return Err(EnvError::NonFiniteAction { cable, value });
    }
    Ok(())
}

/// Everything one env carries from one step to the next: the end effector (and the
/// winches of the elastic model), the target generator, the RNGs, the histories the
/// observations and rewards need and the per-step checks' scratch. The step
/// logic lives here, once, and writes its results into an [`OutputsMut`]; the robot and
/// options are passed in, so that a batch shares one copy of them.
#[derive(Debug, Clone)]
pub struct EnvState {
    trajectory: Trajectory,
    target_rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    /// Draws the episode's physical parameters (`randomize`).
    randomize_rng: ChaCha8Rng,
    /// This episode's physical robot and sensor noise ([`crate::randomize`]).
    draw: EpisodeDraw,
    /// Errors of the centralised position estimate at t and t-1, m (`randomize.pose_error`).
    pose_noise: Vec3,
    previous_pose_noise: Vec3,
    ee: EeState,
    target: Vec3,
    position_error: f64,
    previous_position: Vec3,
    previous_error: Vec3,
    previous_position_error: f64,
    previous_cable_error: Vec<f64>,
    cable_error: Vec<f64>,
    /// Per cable: L_{t-3}, L_{t-2}, L_{t-1}, L_t.
    length_history: Vec<[f64; 4]>,
    /// Per cable: L_target,t-1 (the anticipation layout's last entry).
    previous_target_length: Vec<f64>,
    winding: Vec<f64>,
    applied_normalised: Vec<f64>,
    /// Drum speeds and rest lengths of the elastic model; `None` for the ideal one.
    winch: Option<WinchState>,
    /// Cable tensions before clamping at zero, N (elastic model).
    raw_tension: Vec<f64>,
    /// Integration sub-steps per control step (the elastic model may need more than
    /// `substeps`: [`elastic::substeps`]).
    substeps: usize,
    checks: StepChecks,
    steps: usize,
    phase: Phase,
    /// Where the next `random` episode may start (the last pose of a finished episode).
    continue_from: Option<Vec3>,
}

impl EnvState {
    /// Build the state of an env; fails if the trajectory does not fit the robot, a
    /// start pose cannot be held within the current limits or it fails a check that ends
    /// episodes.
    pub fn new(robot: &Robot, options: &EnvOptions, config_dir: Option<&Path>) -> Result<Self, EnvError> {
        options.check()?;
        let trajectory = Trajectory::new(robot, options.trajectory, config_dir)?;
        let start = trajectory.fixed_start().unwrap_or(robot.start);
        if let Err(e) = tension_distribution(robot, &start, &Vec3::zeros()) {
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
        let mut checks = StepChecks::new(robot)?;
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
                (Some(WinchState::holding(robot, &start, &vec![0.0; n])), elastic_substeps(robot)?)
            }
        };
        let mut state = Self {
            trajectory,
            target_rng: ChaCha8Rng::seed_from_u64(0),
            noise_rng: ChaCha8Rng::seed_from_u64(0),
            randomize_rng: ChaCha8Rng::seed_from_u64(0),
            draw: EpisodeDraw::nominal(robot),
            pose_noise: Vec3::zeros(),
            previous_pose_noise: Vec3::zeros(),
            ee: EeState::at_rest(start),
            target: start,
            position_error: 0.0,
            previous_position: start,
            previous_error: Vec3::zeros(),
            previous_position_error: 0.0,
            previous_cable_error: vec![0.0; n],
            cable_error: vec![0.0; n],
            length_history: vec![[0.0; 4]; n],
            previous_target_length: vec![0.0; n],
            winding: vec![0.0; n],
            applied_normalised: vec![0.0; n],
            winch,
            raw_tension: vec![0.0; n],
            substeps,
            checks,
            steps: 0,
            phase: Phase::NotReset,
            continue_from: None,
        };
        state.seed(options.seed);
        Ok(state)
    }

    /// Restart the RNGs from `seed`.
    pub fn seed(&mut self, seed: u64) {
        // Separate streams: switching observation noise on or off leaves targets unchanged.
        self.target_rng = ChaCha8Rng::seed_from_u64(seed);
        self.target_rng.set_stream(1);
        self.noise_rng = ChaCha8Rng::seed_from_u64(seed);
        self.noise_rng.set_stream(2);
        self.randomize_rng = ChaCha8Rng::seed_from_u64(seed);
        self.randomize_rng.set_stream(3);
    }

    /// What this episode drew (the nominal robot when `randomize` is off).
    pub fn episode_draw(&self) -> &EpisodeDraw {
        &self.draw
    }

    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Control steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Measured winding speeds of time t, rps (positive when reeling in): the v_k of
    /// i_k = K_motor (u_k - v_k) that the next step's saturation uses (the PID reads them).
    pub fn winding_speed(&self) -> &[f64] {
        &self.winding
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Steps an episode lasts at most: `max_cycles`, or less for a shorter path.
    pub fn episode_length(&self, max_cycles: usize) -> usize {
        match self.trajectory.steps() {
            Some(steps) => steps.min(max_cycles),
            None => max_cycles,
        }
    }

    /// Whether `step` may be called now.
    pub fn check_running(&self) -> Result<(), EnvError> {
        match self.phase {
            Phase::NotReset => Err(EnvError::NotReset),
            Phase::Over => Err(EnvError::EpisodeOver),
            Phase::Running => Ok(()),
        }
    }

    /// Start an episode. With a seed, the RNGs restart and the robot starts at its
    /// configured start; without, `random` episodes continue from where the last one
    /// ended when that pose is valid (thesis 3.3).
    pub fn reset(&mut self, robot: &Robot, seed: Option<u64>, out: &mut OutputsMut<'_>) -> Result<(), EnvError> {
        if let Some(seed) = seed {
            self.seed(seed);
            self.continue_from = None;
        }
        // Until this reset succeeds, the env has no episode to step.
        self.phase = Phase::NotReset;
        self.trajectory.draw_episode(&mut self.target_rng);
        if robot.config.randomize.enabled() {
            self.draw = EpisodeDraw::draw(robot, &mut self.randomize_rng);
            let body = self.draw.physical.as_deref().unwrap_or(robot);
            self.checks = StepChecks::new(body)?;
            if self.winch.is_some() {
                self.substeps = elastic_substeps(body)?;
            }
        }
        let physical = self.draw.physical.clone();
        let body = physical.as_deref().unwrap_or(robot);
        let candidates = [self.trajectory.fixed_start(), self.continue_from.take(), Some(robot.start)];
        let mut start_and_tension = None;
        for start in candidates.into_iter().flatten() {
            if let Ok(tension) = tension_distribution(body, &start, &Vec3::zeros()) {
                start_and_tension = Some((start, tension));
                break;
            }
        }
        let Some((start, tension)) = start_and_tension else {
            return Err(EnvError::Infeasible("no start pose can be held within the current limits".into()));
        };
        let motor = &body.config.motor;
        self.ee = EeState::at_rest(start);
        if let Some(winch) = &mut self.winch {
            *winch = WinchState::holding(body, &start, &tension);
        }
        self.previous_position = start;
        self.steps = 0;
        for (k, t) in tension.iter().enumerate() {
            // At rest (v = 0) the hold current i = T / (K_c / r) needs the set speed i / K_motor.
            let hold_current = t / body.tension_per_amp;
            out.set_speed[k] = hold_current / motor.speed_gain;
            out.action[k] = 0.0;
            out.saturated[k] = false;
            self.applied_normalised[k] = out.set_speed[k] / motor.speed_limit;
        }
        self.target = self.trajectory.reset(&start, &mut self.target_rng);
        self.pose_noise = Vec3::zeros();
        self.previous_pose_noise = Vec3::zeros();
        self.measure(robot, body, out);
        for (history, &length) in self.length_history.iter_mut().zip(out.cable_length.iter()) {
            *history = [length; 4];
        }
        // A target at rest before the first step (as the PID's feed-forward assumes).
        self.previous_target_length.copy_from_slice(out.target_length);
        self.previous_error = self.target - start;
        self.previous_position_error = self.position_error;
        self.previous_cable_error.copy_from_slice(&self.cable_error);
        out.set_checks(&self.checks.run(&start));
        out.episode_parameters.copy_from_slice(&self.draw.parameters);
        out.episode_parameters[TRAJECTORY_COMPONENT] = self.trajectory.component().map_or(-1.0, |c| c as f64);
        out.reward.fill(0.0);
        *out.terminated = false;
        *out.truncated = false;
        self.observe(robot, out);
        self.phase = Phase::Running;
        Ok(())
    }

    /// Advance one control step with one normalised action per cable, already checked
    /// by [`check_actions`] (values outside [-1, 1] are clipped here) while the env is
    /// running ([`EnvState::check_running`]).
    pub fn step<A: Copy + Into<f64>>(
        &mut self,
        robot: &Robot,
        options: &EnvOptions,
        actions: &[A],
        out: &mut OutputsMut<'_>,
    ) {
        debug_assert_eq!(self.phase, Phase::Running);
        let physical = self.draw.physical.clone();
        let body = physical.as_deref().unwrap_or(robot);
        let motor = &body.config.motor;
        // self.winding holds the measured winding speeds of time t (from measure()).
        for (k, &action) in actions.iter().enumerate() {
            let a = action.into().clamp(-1.0, 1.0);
            let sat = saturate(motor, a, self.winding[k]);
            out.action[k] = a;
            out.set_speed[k] = sat.applied;
            out.saturated[k] = sat.saturated;
            self.applied_normalised[k] = sat.applied / motor.speed_limit;
        }
        self.previous_position = self.ee.position;
        self.previous_error = self.target - self.ee.position;
        self.previous_position_error = self.position_error;
        self.previous_cable_error.copy_from_slice(&self.cable_error);
        let h = robot.config.dt / self.substeps as f64;
        match &mut self.winch {
            None => integrate_ideal(body, &mut self.ee, out.set_speed, h, self.substeps),
            Some(winch) => integrate_elastic(body, &mut self.ee, winch, out.set_speed, h, self.substeps),
        }
        self.steps += 1;
        self.target = self.trajectory.advance(&mut self.target_rng);
        self.measure(robot, body, out);
        for (history, &length) in self.length_history.iter_mut().zip(out.cable_length.iter()) {
            *history = [history[1], history[2], history[3], length];
        }
        self.observe(robot, out);
        self.previous_target_length.copy_from_slice(out.target_length);
        let inputs = RewardInputs {
            position_error: self.position_error,
            previous_position_error: self.previous_position_error,
            cable_error: &self.cable_error,
            previous_cable_error: &self.previous_cable_error,
            current: out.current,
            action: out.action,
            applied: &self.applied_normalised,
        };
        let scales = RewardScales {
            length_scale: robot.config.observation.length_scale,
            current_limits: robot.config.motor.current_limits,
        };
        reward::compute(options.reward_mode, &robot.config.reward, scales, &inputs, out.reward);

        let position = self.ee.position;
        // Once per control step, not per sub-step (model.md §8).
        let report = self.checks.run(&position);
        out.set_checks(&report);
        let ended = !position.iter().all(|x| x.is_finite())
            || self.checks.terminates(!robot.workspace.contains(&position), &report, out.slack);
        *out.terminated = ended;
        *out.truncated = !ended && self.steps >= self.episode_length(options.max_cycles);
        if ended {
            let penalty = robot.config.reward.termination_penalty;
            out.reward.iter_mut().for_each(|r| *r -= penalty);
        }
        if out.done() {
            self.phase = Phase::Over;
            self.continue_from = (!ended && robot.target_box.contains(&position)).then_some(position);
        }
    }

    /// Measurements at the current state of the simulated robot `body` (the nominal
    /// `robot`, or this episode's draw): lengths, winding speeds, currents, tensions,
    /// and errors; target lengths are the nominal robot's inverse kinematics (what a
    /// planner computes). Reads the set speeds of this step from `out`.
    fn measure(&mut self, robot: &Robot, body: &Robot, out: &mut OutputsMut<'_>) {
        let motor = &body.config.motor;
        cable_lengths(body, &self.ee.position, out.cable_length);
        cable_lengths(robot, &self.target, out.target_length);
        match &self.winch {
            None => winding_speeds(body, &self.ee, &mut self.winding),
            Some(winch) => {
                winch.winding_speeds(&mut self.winding);
                winch.raw_tensions(body, &self.ee, &mut self.raw_tension);
            }
        }
        for k in 0..body.n_cables() {
            let i = current(motor, out.set_speed[k], self.winding[k]);
            out.current[k] = i;
            // Ideal model: tension follows the current; elastic: the cable model (eq. 2.18).
            let raw = if self.winch.is_some() { self.raw_tension[k] } else { body.tension_per_amp * i };
            out.tension[k] = raw.max(0.0);
            out.slack[k] = raw <= 0.0;
            self.cable_error[k] = (out.target_length[k] - out.cable_length[k]).abs();
        }
        self.position_error = (self.target - self.ee.position).norm();
        out.ee_position.copy_from_slice(self.ee.position.as_slice());
        out.ee_velocity.copy_from_slice(self.ee.velocity.as_slice());
        out.target_position.copy_from_slice(self.target.as_slice());
        *out.tracking_error = self.position_error;
    }

    /// Normalised observations (eq. 5.2 per agent, eq. 5.1 centralised).
    fn observe(&mut self, robot: &Robot, out: &mut OutputsMut<'_>) {
        let obs_cfg = &robot.config.observation;
        let length = |l: f64| ((l / obs_cfg.length_scale - 0.5) * 2.0).clamp(-1.0, 1.0);
        let [i_lo, i_hi] = obs_cfg.current_range;
        let amps = |i: f64| (((i - i_lo) / (i_hi - i_lo) - 0.5) * 2.0).clamp(-1.0, 1.0);
        let (std, trunc) = (self.draw.noise_std, self.draw.noise_truncation);
        let noisy = std > 0.0 && trunc > 0.0;
        let dim = obs_cfg.layout.dim();
        for k in 0..robot.n_cables() {
            let h = self.length_history[k];
            // Every layout's entries in ObservationLayout::entries order; a layout takes a prefix.
            let row = [
                length(h[0]),
                length(h[1]),
                length(h[2]),
                length(h[3]),
                length(out.target_length[k]),
                amps(out.current[k]),
                length(self.previous_target_length[k]),
            ];
            for (j, value) in row.into_iter().take(dim).enumerate() {
                let value = if noisy {
                    (value + truncated_normal(&mut self.noise_rng, std, trunc)).clamp(-1.0, 1.0)
                } else {
                    value
                };
                out.observation[k * dim + j] = value as f32;
            }
        }

        // Centralised view, positions normalised as thesis eq. 3.12-3.13.
        let dof = robot.dof;
        let origin = robot.workspace.min;
        let extent = robot.workspace.max_extent();
        let mut coords = [0.0; 3];
        let mut write = |out: &mut [f32], offset: &mut usize, v: &Vec3, is_position: bool| {
            let p = if is_position { (v - origin) / extent * 2.0 - Vec3::repeat(1.0) } else { v / extent };
            project(&p, dof, &mut coords[..dof]);
            for c in &coords[..dof] {
                out[*offset] = c.clamp(-1.0, 1.0) as f32;
                *offset += 1;
            }
        };
        let error = self.target - self.ee.position;
        let mut offset = 0;
        let state = &mut *out.state;
        write(state, &mut offset, &self.ee.position, true);
        write(state, &mut offset, &self.previous_position, true);
        write(state, &mut offset, &error, false);
        write(state, &mut offset, &self.previous_error, false);
        for &i in out.current.iter() {
            state[offset] = amps(i) as f32;
            offset += 1;
        }
        write(state, &mut offset, &self.target, true);
        let central_len = out.central_observation.len();
        out.central_observation.copy_from_slice(&out.state[..central_len]);
        if self.draw.pose_error > 0.0 {
            // The position estimate X_t + n_t replaces X_t, and e_t = target - estimate.
            self.previous_pose_noise = self.pose_noise;
            for &axis in crate::robot::axes(dof) {
                let z: f64 = StandardNormal.sample(&mut self.noise_rng);
                self.pose_noise[axis] = self.draw.pose_error * z;
            }
            let estimate = self.ee.position + self.pose_noise;
            let previous_estimate = self.previous_position + self.previous_pose_noise;
            let (e, e_prev) = (self.target - estimate, self.previous_error - self.previous_pose_noise);
            let mut offset = 0;
            let central = &mut *out.central_observation;
            for (v, is_position) in [(&estimate, true), (&previous_estimate, true), (&e, false), (&e_prev, false)] {
                write(central, &mut offset, v, is_position);
            }
        }
        if noisy {
            for dst in out.central_observation.iter_mut() {
                *dst = (*dst as f64 + truncated_normal(&mut self.noise_rng, std, trunc)).clamp(-1.0, 1.0) as f32;
            }
        }
    }
}

/// One simulated robot following one trajectory: an [`EnvState`] with its own robot,
/// options and output buffers.
#[derive(Debug, Clone)]
pub struct Env {
    robot: Arc<Robot>,
    options: EnvOptions,
    state: EnvState,
    out: Outputs,
}

impl Env {
    /// Build an env; fails where [`EnvState::new`] fails.
    pub fn new(robot: Arc<Robot>, options: EnvOptions, config_dir: Option<&Path>) -> Result<Self, EnvError> {
        let state = EnvState::new(&robot, &options, config_dir)?;
        let out = Outputs::new(robot.n_cables(), robot.dof, robot.config.observation.layout.dim());
        Ok(Self { robot, options, state, out })
    }

    pub fn robot(&self) -> &Arc<Robot> {
        &self.robot
    }

    pub fn options(&self) -> &EnvOptions {
        &self.options
    }

    pub fn trajectory(&self) -> &Trajectory {
        self.state.trajectory()
    }

    /// Outputs of the last `reset` or `step`.
    pub fn outputs(&self) -> &Outputs {
        &self.out
    }

    /// Control steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.state.steps()
    }

    /// Measured winding speeds of time t, rps (see [`EnvState::winding_speed`]).
    pub fn winding_speed(&self) -> &[f64] {
        self.state.winding_speed()
    }

    /// Steps an episode lasts at most: `max_cycles`, or less for a shorter path.
    pub fn episode_length(&self) -> usize {
        self.state.episode_length(self.options.max_cycles)
    }

    pub fn set_max_cycles(&mut self, max_cycles: usize) -> Result<(), EnvError> {
        check_max_cycles(max_cycles)?;
        self.options.max_cycles = max_cycles;
        Ok(())
    }

    /// Start an episode (see [`EnvState::reset`]).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<&Outputs, EnvError> {
        self.state.reset(&self.robot, seed, &mut self.out.view_mut())?;
        Ok(&self.out)
    }

    /// Apply one normalised action per cable (values outside [-1, 1] are clipped; NaN or
    /// infinite values are rejected) and advance one control step.
    pub fn step(&mut self, actions: &[f64]) -> Result<&Outputs, EnvError> {
        self.state.check_running()?;
        check_actions(self.robot.n_cables(), actions)?;
        self.state.step(&self.robot, &self.options, actions, &mut self.out.view_mut());
        Ok(&self.out)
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
