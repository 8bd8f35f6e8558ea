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
use serde::{Deserialize, Serialize};

use crate::actuator::{current, saturate, Saturated};
use crate::checks::{CheckReport, StepChecks};
use crate::config::{DynamicsModel, MotorConfig, SENSOR_ENTRIES};
use crate::dynamics::{integrate_ideal_with, winding_speeds, EeState};
use crate::elastic::{self, integrate_elastic_with, WinchState};
use crate::error::{ConfigError, EnvError};
use crate::faults::{CableCondition, Fault, FaultState};
use crate::kinematics::{cable_direction, cable_lengths};
use crate::outputs::{BatchOutputs, OutputDims, OutputsMut, OutputsRef};
use crate::randomize::{DrawSnapshot, EpisodeDraw, TRAJECTORY_COMPONENT};
use crate::reward::{self, RewardInputs, RewardMode, RewardScales};
use crate::robot::{project, Robot, Vec3};
use crate::snapshot::{self, check_len, Setup, SnapshotError};
use crate::statics::tension_distribution;
use crate::trajectory::{Trajectory, TrajectoryKind, TrajectoryState};

impl OutputsMut<'_> {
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

/// Where an env is in its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    /// This episode's cable failures ([`crate::faults`], their own RNG stream).
    faults: FaultState,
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
    /// Per cable: the integral of L - L_target over the episode, m s, held within
    /// +-`observation.integral_scale` (the integral layout's E_t).
    error_integral: Vec<f64>,
    /// Measured winding speeds of time t (the `winding_speed` output; the next step
    /// saturates with these, never with what a caller may have written to the output).
    winding: Vec<f64>,
    /// Applied set speeds u_sat / speed_limit of the last step (or of the hold at reset).
    applied_normalised: Vec<f64>,
    /// The last step's actions a_t-1, clipped to [-1, 1] (0 at reset and for a broken
    /// cable): the reward's action change.
    last_action: Vec<f64>,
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
            faults: FaultState::new(n),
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
            error_integral: vec![0.0; n],
            winding: vec![0.0; n],
            applied_normalised: vec![0.0; n],
            last_action: vec![0.0; n],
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
        self.faults.seed(seed);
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
        // Checks that dropped a broken cable are rebuilt whole for the new episode.
        let had_failures = self.faults.any_failed();
        self.faults.reset(&robot.config.faults, robot.config.dt);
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
        if had_failures && !robot.config.randomize.enabled() {
            self.checks = StepChecks::new(body)?;
        }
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
        self.last_action.fill(0.0);
        self.target = self.trajectory.reset(&start, &mut self.target_rng);
        self.pose_noise = Vec3::zeros();
        self.previous_pose_noise = Vec3::zeros();
        self.measure(robot, body, out);
        for (history, &length) in self.length_history.iter_mut().zip(out.cable_length.iter()) {
            *history = [length; 4];
        }
        // A target at rest before the first step (as the PID's feed-forward assumes).
        self.previous_target_length.copy_from_slice(out.target_length);
        self.error_integral.fill(0.0);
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
        let due = self.faults.due(self.steps);
        if !due.is_empty() {
            self.fail(body, &due);
        }
        // Two compiled loops, as in the integrators: every cable working, or not.
        if self.faults.any_failed() {
            self.act::<true, A>(body, actions, out);
        } else {
            self.act::<false, A>(body, actions, out);
        }
        self.previous_position = self.ee.position;
        self.previous_error = self.target - self.ee.position;
        self.previous_position_error = self.position_error;
        self.previous_cable_error.copy_from_slice(&self.cable_error);
        let h = robot.config.dt / self.substeps as f64;
        // Every cable working: the integrators' plain path.
        let condition = if self.faults.any_failed() { self.faults.condition() } else { &[] };
        match &mut self.winch {
            None => integrate_ideal_with(body, &mut self.ee, out.set_speed, condition, h, self.substeps),
            Some(winch) => {
                integrate_elastic_with(body, &mut self.ee, winch, out.set_speed, condition, h, self.substeps)
            }
        }
        self.steps += 1;
        self.target = self.trajectory.advance(&mut self.target_rng);
        self.measure(robot, body, out);
        for (history, &length) in self.length_history.iter_mut().zip(out.cable_length.iter()) {
            *history = [history[1], history[2], history[3], length];
        }
        let bound = robot.config.observation.integral_scale;
        for ((integral, &length), &target) in
            self.error_integral.iter_mut().zip(out.cable_length.iter()).zip(out.target_length.iter())
        {
            *integral = (*integral + (length - target) * robot.config.dt).clamp(-bound, bound);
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
            previous_action: &self.last_action,
            alive: out.alive,
        };
        let scales = RewardScales {
            length_scale: robot.config.observation.length_scale,
            current_limits: robot.config.motor.current_limits,
            dof: robot.dof,
        };
        reward::compute(options.reward_mode, &robot.config.reward, scales, &inputs, out.reward);
        self.last_action.copy_from_slice(out.action);
        // A broken cable's agent has left: its reward is masked.
        if self.faults.any_failed() {
            for (r, alive) in out.reward.iter_mut().zip(out.alive.iter()) {
                if !alive {
                    *r = 0.0;
                }
            }
        }

        let position = self.ee.position;
        // Once per control step, not per sub-step (model.md §8).
        let report = self.checks.run(&position);
        out.set_checks(&report);
        // After a failure, the remaining cables must hold the pose (docs/model.md §10).
        let unheld = self.faults.infeasible_too_long(
            report.wrench.feasible,
            robot.config.dt,
            robot.config.faults.infeasible_grace_s,
        );
        let ended = !position.iter().all(|x| x.is_finite())
            || self.checks.terminates(!robot.workspace.contains(&position), &report, out.slack)
            || unheld;
        *out.terminated = ended;
        *out.truncated = !ended && self.steps >= self.episode_length(options.max_cycles);
        if ended {
            let penalty = robot.config.reward.termination_penalty;
            out.reward.iter_mut().zip(out.alive.iter()).filter(|(_, alive)| **alive).for_each(|(r, _)| *r -= penalty);
        }
        if out.done() {
            self.phase = Phase::Over;
            self.continue_from = (!ended && robot.target_box.contains(&position)).then_some(position);
        }
    }

    /// Saturate this step's actions into set speeds (`out.action`, `out.set_speed`,
    /// `out.saturated`); `FAILED`: some cable has failed (read each cable's condition).
    fn act<const FAILED: bool, A: Copy + Into<f64>>(&mut self, body: &Robot, actions: &[A], out: &mut OutputsMut<'_>) {
        let motor = &body.config.motor;
        // self.winding holds the measured winding speeds of time t (from measure()).
        for (k, &action) in actions.iter().enumerate() {
            let a = action.into().clamp(-1.0, 1.0);
            let condition = if FAILED { self.faults.condition()[k] } else { CableCondition::Working };
            let sat = match condition {
                // Nothing to drive: the agent has left.
                CableCondition::Broken => Saturated { requested: 0.0, applied: 0.0, saturated: false },
                CableCondition::Weak { .. } => {
                    let weak = MotorConfig { current_limits: self.faults.current_limits(body, k), ..motor.clone() };
                    saturate(&weak, a, self.winding[k])
                }
                _ => saturate(motor, a, self.winding[k]),
            };
            out.action[k] = if condition == CableCondition::Broken { 0.0 } else { a };
            out.set_speed[k] = sat.applied;
            out.saturated[k] = sat.saturated;
            self.applied_normalised[k] = sat.applied / motor.speed_limit;
        }
    }

    /// Put the failures `due` into effect at the start of this step (time steps x dt).
    fn fail(&mut self, body: &Robot, due: &[Fault]) {
        let time = self.steps as f64 * body.config.dt;
        let stiffness = body.config.elastic.cable_stiffness;
        for fault in due {
            let k = fault.cable;
            let rest_length = match &mut self.winch {
                Some(winch) => {
                    winch.angular_speed[k] = 0.0; // the drum stops at once
                    winch.rest_length[k]
                }
                // The ideal cable: a rest length that keeps its tension of time t.
                None => {
                    let i = current(
                        &body.config.motor,
                        self.applied_normalised[k] * body.config.motor.speed_limit,
                        self.winding[k],
                    );
                    let (_, length) = cable_direction(&body.pivots[k], &self.ee.position);
                    length - (body.tension_per_amp * i).max(0.0) / stiffness
                }
            };
            self.faults.fail(fault, self.steps, time, rest_length);
        }
        self.checks.apply_faults(body, &self.faults);
    }

    /// Measurements at the current state of the simulated robot `body` (the nominal
    /// `robot`, or this episode's draw): lengths, winding speeds, currents, tensions,
    /// and errors; target lengths are the nominal robot's inverse kinematics (what a
    /// planner computes). Reads the set speeds of this step from `out`.
    fn measure(&mut self, robot: &Robot, body: &Robot, out: &mut OutputsMut<'_>) {
        cable_lengths(body, &self.ee.position, out.cable_length);
        cable_lengths(robot, &self.target, out.target_length);
        match &self.winch {
            None => winding_speeds(body, &self.ee, &mut self.winding),
            Some(winch) => {
                winch.winding_speeds(&mut self.winding);
                winch.raw_tensions(body, &self.ee, &mut self.raw_tension);
            }
        }
        if self.faults.any_failed() {
            self.measure_cables::<true>(body, out);
        } else {
            self.measure_cables::<false>(body, out);
        }
        self.faults.report(out.alive, out.fault_kind, out.fault_time);
        out.winding_speed.copy_from_slice(&self.winding);
        self.position_error = (self.target - self.ee.position).norm();
        out.ee_position.copy_from_slice(self.ee.position.as_slice());
        out.ee_velocity.copy_from_slice(self.ee.velocity.as_slice());
        out.target_position.copy_from_slice(self.target.as_slice());
        *out.tracking_error = self.position_error;
    }

    /// [`measure`](Self::measure)'s per-cable currents, tensions, slack and length errors;
    /// `FAILED`: some cable has failed (read each cable's condition).
    fn measure_cables<const FAILED: bool>(&mut self, body: &Robot, out: &mut OutputsMut<'_>) {
        let motor = &body.config.motor;
        let elastic = &body.config.elastic;
        for k in 0..body.n_cables() {
            let condition = if FAILED { self.faults.condition()[k] } else { CableCondition::Working };
            if let CableCondition::Stuck { .. } = condition {
                self.winding[k] = 0.0; // the drum stands still
            }
            let i = current(motor, out.set_speed[k], self.winding[k]);
            // Ideal model: tension follows the current; elastic: the cable model (eq. 2.18).
            let raw = match (condition, &self.winch) {
                (_, Some(_)) => self.raw_tension[k],
                // The ideal model's stuck cable: the elastic cable at its fixed rest length.
                (CableCondition::Stuck { rest_length }, None) => {
                    let (n, length) = cable_direction(&body.pivots[k], &self.ee.position);
                    elastic.cable_stiffness * (length - rest_length) - elastic.cable_damping * n.dot(&self.ee.velocity)
                }
                (_, None) => body.tension_per_amp * i,
            };
            let broken = condition == CableCondition::Broken;
            out.current[k] = if broken { 0.0 } else { i };
            out.tension[k] = if broken { 0.0 } else { raw.max(0.0) };
            out.slack[k] = !broken && raw <= 0.0;
            self.cable_error[k] = (out.target_length[k] - out.cable_length[k]).abs();
        }
    }

    /// Normalised observations (eq. 5.2 per agent, eq. 5.1 centralised).
    fn observe(&mut self, robot: &Robot, out: &mut OutputsMut<'_>) {
        let obs_cfg = &robot.config.observation;
        let length = |l: f64| ((l / obs_cfg.length_scale - 0.5) * 2.0).clamp(-1.0, 1.0);
        let [i_lo, i_hi] = obs_cfg.current_range;
        let amps = |i: f64| (((i - i_lo) / (i_hi - i_lo) - 0.5) * 2.0).clamp(-1.0, 1.0);
        let (std, trunc) = (self.draw.noise_std, self.draw.noise_truncation);
        let noisy = std > 0.0 && trunc > 0.0;
        let columns = obs_cfg.layout.columns();
        let dim = columns.len();
        let failed = self.faults.any_failed();
        for k in 0..robot.n_cables() {
            let h = self.length_history[k];
            // Every entry in config::OBSERVATION_ENTRIES order; a layout picks its columns.
            let row = [
                length(h[0]),
                length(h[1]),
                length(h[2]),
                length(h[3]),
                length(out.target_length[k]),
                amps(out.current[k]),
                length(self.previous_target_length[k]),
                self.applied_normalised[k].clamp(-1.0, 1.0),
                self.error_integral[k] / obs_cfg.integral_scale,
            ];
            for (j, &column) in columns.iter().enumerate() {
                let value = row[column];
                let value = if noisy && column < SENSOR_ENTRIES {
                    (value + truncated_normal(&mut self.noise_rng, std, trunc)).clamp(-1.0, 1.0)
                } else {
                    value
                };
                out.observation[k * dim + j] = value as f32;
            }
            // The agent has left: after its final observation (of the step its cable broke in), zeros.
            if failed && self.faults.left_before(k, self.steps) {
                out.observation[k * dim..(k + 1) * dim].fill(0.0);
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

/// What an [`EnvState`] carries that its robot and options do not determine (the
/// snapshot of [`crate::snapshot`]): its fields are [`EnvState`]'s, less what is rebuilt
/// from the robot (the trajectory's paths, the checks, the winches' scratch).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct EnvStateSnapshot {
    trajectory: TrajectoryState,
    target_rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    randomize_rng: ChaCha8Rng,
    draw: DrawSnapshot,
    faults: FaultState,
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
    length_history: Vec<[f64; 4]>,
    previous_target_length: Vec<f64>,
    error_integral: Vec<f64>,
    winding: Vec<f64>,
    applied_normalised: Vec<f64>,
    last_action: Vec<f64>,
    /// The elastic model's drum speeds and rest lengths.
    winch: Option<(Vec<f64>, Vec<f64>)>,
    raw_tension: Vec<f64>,
    substeps: usize,
    steps: usize,
    phase: Phase,
    continue_from: Option<Vec3>,
}

impl EnvState {
    /// This env's state as a snapshot.
    pub(crate) fn snapshot(&self) -> Result<EnvStateSnapshot, SnapshotError> {
        // Destructured, so that a new field does not compile until it is saved (or rebuilt).
        let Self {
            trajectory,
            target_rng,
            noise_rng,
            randomize_rng,
            draw,
            faults,
            pose_noise,
            previous_pose_noise,
            ee,
            target,
            position_error,
            previous_position,
            previous_error,
            previous_position_error,
            previous_cable_error,
            cable_error,
            length_history,
            previous_target_length,
            error_integral,
            winding,
            applied_normalised,
            last_action,
            winch,
            raw_tension,
            substeps,
            checks: _,
            steps,
            phase,
            continue_from,
        } = self;
        Ok(EnvStateSnapshot {
            trajectory: trajectory.state(),
            target_rng: target_rng.clone(),
            noise_rng: noise_rng.clone(),
            randomize_rng: randomize_rng.clone(),
            draw: draw.snapshot()?,
            faults: faults.clone(),
            pose_noise: *pose_noise,
            previous_pose_noise: *previous_pose_noise,
            ee: *ee,
            target: *target,
            position_error: *position_error,
            previous_position: *previous_position,
            previous_error: *previous_error,
            previous_position_error: *previous_position_error,
            previous_cable_error: previous_cable_error.clone(),
            cable_error: cable_error.clone(),
            length_history: length_history.clone(),
            previous_target_length: previous_target_length.clone(),
            error_integral: error_integral.clone(),
            winding: winding.clone(),
            applied_normalised: applied_normalised.clone(),
            last_action: last_action.clone(),
            winch: winch.as_ref().map(|w| (w.angular_speed.clone(), w.rest_length.clone())),
            raw_tension: raw_tension.clone(),
            substeps: *substeps,
            steps: *steps,
            phase: *phase,
            continue_from: *continue_from,
        })
    }

    /// A copy of this env (built from `robot` and the options the snapshot was taken
    /// with) in the state of `saved`.
    pub(crate) fn restored(&self, robot: &Robot, saved: EnvStateSnapshot) -> Result<Self, SnapshotError> {
        let n = robot.n_cables();
        for (what, len) in [
            ("previous_cable_error", saved.previous_cable_error.len()),
            ("cable_error", saved.cable_error.len()),
            ("length_history", saved.length_history.len()),
            ("previous_target_length", saved.previous_target_length.len()),
            ("error_integral", saved.error_integral.len()),
            ("winding", saved.winding.len()),
            ("applied_normalised", saved.applied_normalised.len()),
            ("last_action", saved.last_action.len()),
            ("raw_tension", saved.raw_tension.len()),
        ] {
            check_len(what, len, n)?;
        }
        let most = crate::config::bounds::SUBSTEPS;
        if !(1..=most).contains(&saved.substeps) {
            return Err(SnapshotError::Corrupted(format!("{} sub-steps, outside [1, {most}]", saved.substeps)));
        }
        let mut trajectory = self.trajectory.clone();
        trajectory.set_state(saved.trajectory).map_err(SnapshotError::Mismatch)?;
        let draw = EpisodeDraw::restore(robot, saved.draw)?;
        if !saved.faults.fits(robot) {
            return Err(SnapshotError::Corrupted(format!("its cable failures do not fit a robot of {n} cables")));
        }
        let body = draw.physical.as_deref().unwrap_or(robot);
        let mut checks =
            StepChecks::new(body).map_err(|e| SnapshotError::Mismatch(format!("the episode's robot: {e}")))?;
        checks.apply_faults(body, &saved.faults);
        let winch = match (&self.winch, saved.winch) {
            (None, None) => None,
            (Some(template), Some((angular_speed, rest_length))) => {
                check_len("winch angular_speed", angular_speed.len(), n)?;
                check_len("winch rest_length", rest_length.len(), n)?;
                let mut winch = template.clone(); // its scratch, sized for this robot
                (winch.angular_speed, winch.rest_length) = (angular_speed, rest_length);
                Some(winch)
            }
            _ => return Err(SnapshotError::Mismatch("it was saved with the other dynamics model".into())),
        };
        Ok(Self {
            trajectory,
            target_rng: saved.target_rng,
            noise_rng: saved.noise_rng,
            randomize_rng: saved.randomize_rng,
            draw,
            faults: saved.faults,
            pose_noise: saved.pose_noise,
            previous_pose_noise: saved.previous_pose_noise,
            ee: saved.ee,
            target: saved.target,
            position_error: saved.position_error,
            previous_position: saved.previous_position,
            previous_error: saved.previous_error,
            previous_position_error: saved.previous_position_error,
            previous_cable_error: saved.previous_cable_error,
            cable_error: saved.cable_error,
            length_history: saved.length_history,
            previous_target_length: saved.previous_target_length,
            error_integral: saved.error_integral,
            winding: saved.winding,
            applied_normalised: saved.applied_normalised,
            last_action: saved.last_action,
            winch,
            raw_tension: saved.raw_tension,
            substeps: saved.substeps,
            checks,
            steps: saved.steps,
            phase: saved.phase,
            continue_from: saved.continue_from,
        })
    }
}

/// The snapshot of an [`Env`].
#[derive(Serialize, Deserialize)]
struct EnvSnapshot {
    setup: Setup,
    max_cycles: usize,
    state: EnvStateSnapshot,
    outputs: BatchOutputs,
}

/// One simulated robot following one trajectory: an [`EnvState`] with its own robot,
/// options and outputs, a batch of one (the binding views them as a batch's row).
#[derive(Debug, Clone)]
pub struct Env {
    robot: Arc<Robot>,
    options: EnvOptions,
    state: EnvState,
    out: BatchOutputs,
}

impl Env {
    /// Build an env; fails where [`EnvState::new`] fails.
    pub fn new(robot: Arc<Robot>, options: EnvOptions, config_dir: Option<&Path>) -> Result<Self, EnvError> {
        let state = EnvState::new(&robot, &options, config_dir)?;
        let out = BatchOutputs::new(1, OutputDims::of(&robot));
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
    pub fn outputs(&self) -> OutputsRef<'_> {
        self.out.env(0)
    }

    /// The same outputs as buffers of one env (allocated once, in `new`).
    pub fn buffers(&self) -> &BatchOutputs {
        &self.out
    }

    /// Control steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.state.steps()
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
    pub fn reset(&mut self, seed: Option<u64>) -> Result<OutputsRef<'_>, EnvError> {
        self.state.reset(&self.robot, seed, &mut self.out.env_mut(0))?;
        Ok(self.outputs())
    }

    /// Everything this env carries between steps, as bytes ([`crate::snapshot`]).
    pub fn save_state(&self) -> Result<Vec<u8>, SnapshotError> {
        snapshot::encode(&EnvSnapshot {
            setup: Setup::of(&self.robot, &self.options)?,
            max_cycles: self.options.max_cycles,
            state: self.state.snapshot()?,
            outputs: self.out.clone(),
        })
    }

    /// Continue from a [`save_state`](Self::save_state) of an env of the same robot,
    /// reward mode and trajectory: the env then steps exactly as the saved one would.
    /// Fails, changing nothing, for a snapshot of another env, version or a damaged one.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), SnapshotError> {
        let saved: EnvSnapshot = snapshot::decode(bytes)?;
        Setup::of(&self.robot, &self.options)?.check(&saved.setup)?;
        check_max_cycles(saved.max_cycles).map_err(|e| SnapshotError::Corrupted(e.to_string()))?;
        if let Some(mismatch) = self.out.shape_mismatch(&saved.outputs) {
            return Err(SnapshotError::Mismatch(mismatch));
        }
        self.state = self.state.restored(&self.robot, saved.state)?;
        self.options.max_cycles = saved.max_cycles;
        self.out.assign(&saved.outputs).map_err(SnapshotError::Mismatch)
    }

    /// Apply one normalised action per cable (values outside [-1, 1] are clipped; NaN or
    /// infinite values are rejected) and advance one control step. Actions are `f64`, or
    /// `f32` as policies produce them (widened exactly).
    pub fn step<A: Copy + Into<f64>>(&mut self, actions: &[A]) -> Result<OutputsRef<'_>, EnvError> {
        self.state.check_running()?;
        check_actions(self.robot.n_cables(), actions)?;
        self.state.step(&self.robot, &self.options, actions, &mut self.out.env_mut(0));
        Ok(self.outputs())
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
