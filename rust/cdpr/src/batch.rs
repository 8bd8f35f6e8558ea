//! Many robots of one configuration, stepped together (docs/architecture.md, "Batch").
//!
//! A [`Batch`] holds `num_envs` [`EnvState`]s that share one robot and one set of
//! options, and writes their outputs into structure-of-arrays buffers allocated once
//! ([`BatchOutputs`]: observations `[num_envs, n, obs_dim]`, rewards `[num_envs, n]`, ...;
//! quantities of one shape and type share a buffer, named by the `*_FIELDS` lists),
//! so that a binding can hand them out as arrays without copying. A step validates every
//! action first (a bad one rejects the whole call and advances no env), then steps the
//! envs in parallel with rayon through the same [`EnvState::step`] the single
//! [`crate::Env`] uses; nothing is allocated per step.
//!
//! Seeds: env `i` of a batch seeded `s` is seeded with [`env_seed`]`(s, i)`, so a batch is
//! reproducible and each of its envs can be replayed alone (a single env reset with that
//! seed produces the same episode).
//!
//! Episode ends: with `auto_reset`, an env whose episode ended is reset (without a new
//! seed: its RNG streams continue, and a `random` episode continues from the last pose, as
//! `Env::reset(None)` does) within the same step; its final outputs are kept in
//! [`Batch::final_outputs`], and its row of the main buffers holds the first observation
//! and infos of its new episode with the reward and `terminated`/`truncated` flags of
//! the step that ended the old one. Without `auto_reset`, an ended env waits for [`Batch::reset_envs`] and
//! stepping it is an error (torchrl's protocol: the collector resets ended envs).
//!
//! Threads: the step runs on rayon's global pool (sized by `RAYON_NUM_THREADS`, else one
//! thread per core) unless `num_threads` asks for a pool of its own; `Some(1)` steps in the
//! calling thread. In a process forked after the pool started (whose threads a fork does
//! not copy), batches step serially instead of waiting for threads that do not exist.

use std::path::Path;
use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use crate::env::{central_observation_dim, check_actions, state_dim, EnvOptions, EnvState, Outputs, OutputsMut};
use crate::error::{BatchError, ConfigError, EnvError};
use crate::randomize::parameter_dim;
use crate::robot::{Robot, Vec3};

/// Per-cable quantities in the `cable` buffer, in this order (each `[num_envs, n]`).
pub const CABLE_FIELDS: [&str; 6] = ["cable_length", "target_length", "current", "tension", "set_speed", "action"];
/// Per-cable flags in the `cable_flags` buffer, in this order (each `[num_envs, n]`).
pub const CABLE_FLAG_FIELDS: [&str; 2] = ["saturated", "slack"];
/// 3D vectors in the `ee` buffer, in this order (each `[num_envs, 3]`, x, y, z).
pub const EE_FIELDS: [&str; 3] = ["ee_position", "ee_velocity", "target_position"];
/// Per-env check flags in the `check_flags` buffer, in this order (each `[num_envs]`).
pub const CHECK_FLAG_FIELDS: [&str; 4] = ["interference", "ee_collision", "obstacle_collision", "wrench_feasible"];
/// Per-env check values in the `check_values` buffer, in this order (each `[num_envs]`).
pub const CHECK_VALUE_FIELDS: [&str; 2] = ["min_cable_distance", "capacity_margin"];

/// Fewest envs one rayon task steps: below this, splitting costs more than it saves.
const MIN_ENVS_PER_TASK: usize = 8;

/// The process that first used rayon's global pool through a batch. A forked child
/// inherits the pool but not its threads (a parallel step there would wait forever), so
/// batches step serially in any other process.
static GLOBAL_POOL_PID: OnceLock<u32> = OnceLock::new();

/// Seed of env `index` in a batch seeded `seed`: the `index + 1`-th output of a SplitMix64
/// generator started at `seed` (Steele et al. 2014), so neighbouring batch seeds give
/// unrelated envs.
pub fn env_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed.wrapping_add((index as u64).wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// How a batch is set up besides its robot and env options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchOptions {
    pub num_envs: usize,
    /// Reset an env within the step in which its episode ends (see the module docs).
    pub auto_reset: bool,
    /// Threads of a pool of the batch's own; `None` uses rayon's global pool.
    pub num_threads: Option<usize>,
}

/// The outputs of every env of a batch, structure of arrays, env-major: env `i`'s entries
/// are row `i` of every buffer. Field meanings and units are those of [`crate::Outputs`].
#[derive(Debug, Clone, PartialEq)]
pub struct BatchOutputs {
    n_cables: usize,
    dof: usize,
    /// Entries of one agent's observation.
    obs_dim: usize,
    /// `[num_envs, n, obs_dim]`.
    observation: Vec<f32>,
    /// `[num_envs, n]`.
    reward: Vec<f64>,
    /// `[num_envs, CABLE_FIELDS.len(), n]`.
    cable: Vec<f64>,
    /// `[num_envs, CABLE_FLAG_FIELDS.len(), n]`.
    cable_flags: Vec<bool>,
    /// `[num_envs, EE_FIELDS.len(), 3]`.
    ee: Vec<f64>,
    /// `[num_envs]`.
    tracking_error: Vec<f64>,
    /// `[num_envs, CHECK_FLAG_FIELDS.len()]`.
    check_flags: Vec<bool>,
    /// `[num_envs, CHECK_VALUE_FIELDS.len()]`.
    check_values: Vec<f64>,
    /// `[num_envs]`.
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// `[num_envs, 4 dof + n]`.
    central_observation: Vec<f32>,
    /// `[num_envs, 5 dof + n]`.
    state: Vec<f32>,
    /// `[num_envs, parameter_dim(n, dof)]`.
    episode_parameters: Vec<f64>,
}

impl BatchOutputs {
    fn new(num_envs: usize, n: usize, dof: usize, obs_dim: usize) -> Self {
        Self {
            n_cables: n,
            dof,
            obs_dim,
            observation: vec![0.0; num_envs * n * obs_dim],
            reward: vec![0.0; num_envs * n],
            cable: vec![0.0; num_envs * CABLE_FIELDS.len() * n],
            cable_flags: vec![false; num_envs * CABLE_FLAG_FIELDS.len() * n],
            ee: vec![0.0; num_envs * EE_FIELDS.len() * 3],
            tracking_error: vec![0.0; num_envs],
            check_flags: vec![false; num_envs * CHECK_FLAG_FIELDS.len()],
            check_values: vec![0.0; num_envs * CHECK_VALUE_FIELDS.len()],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            central_observation: vec![0.0; num_envs * central_observation_dim(n, dof)],
            state: vec![0.0; num_envs * state_dim(n, dof)],
            episode_parameters: vec![0.0; num_envs * parameter_dim(n, dof)],
        }
    }

    pub fn num_envs(&self) -> usize {
        self.tracking_error.len()
    }

    pub fn observation(&self) -> &[f32] {
        &self.observation
    }
    /// Entries of one agent's observation (the robot's observation layout).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn reward(&self) -> &[f64] {
        &self.reward
    }
    pub fn cable(&self) -> &[f64] {
        &self.cable
    }
    pub fn cable_flags(&self) -> &[bool] {
        &self.cable_flags
    }
    pub fn ee(&self) -> &[f64] {
        &self.ee
    }
    pub fn tracking_error(&self) -> &[f64] {
        &self.tracking_error
    }
    pub fn check_flags(&self) -> &[bool] {
        &self.check_flags
    }
    pub fn check_values(&self) -> &[f64] {
        &self.check_values
    }
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }
    pub fn central_observation(&self) -> &[f32] {
        &self.central_observation
    }
    pub fn state(&self) -> &[f32] {
        &self.state
    }
    pub fn episode_parameters(&self) -> &[f64] {
        &self.episode_parameters
    }
    /// Entries of one env's episode parameters.
    pub fn parameter_dim(&self) -> usize {
        parameter_dim(self.n_cables, self.dof)
    }

    fn central_dim(&self) -> usize {
        central_observation_dim(self.n_cables, self.dof)
    }

    fn state_dim(&self) -> usize {
        state_dim(self.n_cables, self.dof)
    }

    /// A copy of env `i`'s outputs (for inspection and tests; stepping never copies).
    pub fn env_outputs(&self, i: usize) -> Outputs {
        let n = self.n_cables;
        let rows = |v: &[f64], len: usize| v[i * len..(i + 1) * len].to_vec();
        // Field order of CABLE_FIELDS, CABLE_FLAG_FIELDS, EE_FIELDS and CHECK_*_FIELDS.
        let cable = |j: usize| self.cable[(i * CABLE_FIELDS.len() + j) * n..][..n].to_vec();
        let cable_flags = |j: usize| self.cable_flags[(i * CABLE_FLAG_FIELDS.len() + j) * n..][..n].to_vec();
        let ee = |j: usize| Vec3::from_column_slice(&self.ee[(i * EE_FIELDS.len() + j) * 3..][..3]);
        let check_flag = |j: usize| self.check_flags[i * CHECK_FLAG_FIELDS.len() + j];
        let check_value = |j: usize| self.check_values[i * CHECK_VALUE_FIELDS.len() + j];
        let (c, s) = (self.central_dim(), self.state_dim());
        Outputs {
            observation: self.observation[i * n * self.obs_dim..(i + 1) * n * self.obs_dim].to_vec(),
            reward: rows(&self.reward, n),
            cable_length: cable(0),
            target_length: cable(1),
            current: cable(2),
            tension: cable(3),
            set_speed: cable(4),
            action: cable(5),
            saturated: cable_flags(0),
            slack: cable_flags(1),
            ee_position: ee(0),
            ee_velocity: ee(1),
            target_position: ee(2),
            tracking_error: self.tracking_error[i],
            interference: check_flag(0),
            ee_collision: check_flag(1),
            obstacle_collision: check_flag(2),
            wrench_feasible: check_flag(3),
            min_cable_distance: check_value(0),
            capacity_margin: check_value(1),
            terminated: self.terminated[i],
            truncated: self.truncated[i],
            central_observation: self.central_observation[i * c..(i + 1) * c].to_vec(),
            state: self.state[i * s..(i + 1) * s].to_vec(),
            episode_parameters: rows(&self.episode_parameters, self.parameter_dim()),
        }
    }

    /// Env `i`'s rows as one [`OutputsMut`].
    pub fn env_mut(&mut self, i: usize) -> OutputsMut<'_> {
        let n = self.n_cables;
        let (c, s) = (self.central_dim(), self.state_dim());
        let cable = CABLE_FIELDS.len() * n;
        let cable_flags = CABLE_FLAG_FIELDS.len() * n;
        let ee = EE_FIELDS.len() * 3;
        let (flags, values) = (CHECK_FLAG_FIELDS.len(), CHECK_VALUE_FIELDS.len());
        let p = self.parameter_dim();
        outputs_from_rows(
            n,
            (
                &mut self.observation[i * n * self.obs_dim..(i + 1) * n * self.obs_dim],
                &mut self.reward[i * n..(i + 1) * n],
                &mut self.cable[i * cable..(i + 1) * cable],
                &mut self.cable_flags[i * cable_flags..(i + 1) * cable_flags],
                &mut self.ee[i * ee..(i + 1) * ee],
                &mut self.tracking_error[i],
                &mut self.check_flags[i * flags..(i + 1) * flags],
                (
                    &mut self.check_values[i * values..(i + 1) * values],
                    &mut self.episode_parameters[i * p..(i + 1) * p],
                ),
                &mut self.terminated[i],
                &mut self.truncated[i],
                &mut self.central_observation[i * c..(i + 1) * c],
                &mut self.state[i * s..(i + 1) * s],
            ),
        )
    }

    /// Every env's rows as [`OutputsMut`], as a parallel iterator in env order.
    pub fn par_envs_mut(&mut self) -> impl IndexedParallelIterator<Item = OutputsMut<'_>> {
        let n = self.n_cables;
        let (c, s, p) = (self.central_dim(), self.state_dim(), self.parameter_dim());
        (
            self.observation.par_chunks_mut(n * self.obs_dim),
            self.reward.par_chunks_mut(n),
            self.cable.par_chunks_mut(CABLE_FIELDS.len() * n),
            self.cable_flags.par_chunks_mut(CABLE_FLAG_FIELDS.len() * n),
            self.ee.par_chunks_mut(EE_FIELDS.len() * 3),
            self.tracking_error.par_iter_mut(),
            self.check_flags.par_chunks_mut(CHECK_FLAG_FIELDS.len()),
            (self.check_values.par_chunks_mut(CHECK_VALUE_FIELDS.len()), self.episode_parameters.par_chunks_mut(p)),
            self.terminated.par_iter_mut(),
            self.truncated.par_iter_mut(),
            self.central_observation.par_chunks_mut(c),
            self.state.par_chunks_mut(s),
        )
            .into_par_iter()
            .map(move |rows| outputs_from_rows(n, rows))
    }
}

/// One env's rows of every batch buffer, in [`BatchOutputs`] field order. (rayon zips
/// at most 12 iterators: a new output joins the buffer of its shape and type, or a
/// nested tuple.)
type Rows<'a> = (
    &'a mut [f32],
    &'a mut [f64],
    &'a mut [f64],
    &'a mut [bool],
    &'a mut [f64],
    &'a mut f64,
    &'a mut [bool],
    (&'a mut [f64], &'a mut [f64]),
    &'a mut bool,
    &'a mut bool,
    &'a mut [f32],
    &'a mut [f32],
);

/// Split one env's rows of the batch buffers into the fields of an [`OutputsMut`].
fn outputs_from_rows(n: usize, rows: Rows<'_>) -> OutputsMut<'_> {
    let (
        observation,
        reward,
        cable,
        cable_flags,
        ee,
        tracking_error,
        check_flags,
        (check_values, episode_parameters),
        terminated,
        truncated,
        central_observation,
        state,
    ) = rows;
    let mut cable = cable.chunks_exact_mut(n);
    let mut next = || cable.next().expect("cable rows match CABLE_FIELDS");
    let (cable_length, target_length, current, tension, set_speed, action) =
        (next(), next(), next(), next(), next(), next());
    let (saturated, slack) = cable_flags.split_at_mut(n); // CABLE_FLAG_FIELDS order
    let mut ee = ee.chunks_exact_mut(3);
    let mut next = || ee.next().expect("ee rows match EE_FIELDS");
    let (ee_position, ee_velocity, target_position) = (next(), next(), next());
    let [interference, ee_collision, obstacle_collision, wrench_feasible] = check_flags else {
        unreachable!("check_flags rows match CHECK_FLAG_FIELDS")
    };
    let [min_cable_distance, capacity_margin] = check_values else {
        unreachable!("check_values rows match CHECK_VALUE_FIELDS")
    };
    OutputsMut {
        observation,
        reward,
        cable_length,
        target_length,
        current,
        tension,
        set_speed,
        action,
        saturated,
        slack,
        ee_position,
        ee_velocity,
        target_position,
        tracking_error,
        interference,
        min_cable_distance,
        ee_collision,
        obstacle_collision,
        wrench_feasible,
        capacity_margin,
        terminated,
        truncated,
        central_observation,
        state,
        episode_parameters,
    }
}

/// `num_envs` robots of one configuration, stepped together.
#[derive(Debug)]
pub struct Batch {
    robot: Arc<Robot>,
    options: EnvOptions,
    batch: BatchOptions,
    envs: Vec<EnvState>,
    outputs: BatchOutputs,
    /// Outputs of the step that ended each env's last episode (only with `auto_reset`).
    final_outputs: Option<BatchOutputs>,
    pool: Option<rayon::ThreadPool>,
    /// The process that built `pool` (see [`GLOBAL_POOL_PID`]).
    pool_pid: u32,
}

impl Batch {
    /// Build a batch; `options.seed` is the batch seed (env `i` gets [`env_seed`]`(seed, i)`).
    /// Fails where [`crate::Env::new`] fails, and for zero envs or zero threads.
    pub fn new(
        robot: Arc<Robot>,
        options: EnvOptions,
        batch: BatchOptions,
        config_dir: Option<&Path>,
    ) -> Result<Self, EnvError> {
        if batch.num_envs == 0 {
            return Err(ConfigError::new("num_envs", "must be at least 1").into());
        }
        let pool = match batch.num_threads {
            Some(0) => return Err(ConfigError::new("num_threads", "must be at least 1").into()),
            Some(1) | None => None,
            Some(threads) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| ConfigError::new("num_threads", format!("cannot start {threads} threads: {e}")))?,
            ),
        };
        // Build (and check) one env, then copy it: trajectories share their paths.
        let template = EnvState::new(&robot, &options, config_dir)?;
        let envs = (0..batch.num_envs)
            .map(|i| {
                let mut env = template.clone();
                env.seed(env_seed(options.seed, i));
                env
            })
            .collect();
        let (n, dof, obs) = (robot.n_cables(), robot.dof, robot.config.observation.layout.dim());
        Ok(Self {
            outputs: BatchOutputs::new(batch.num_envs, n, dof, obs),
            final_outputs: batch.auto_reset.then(|| BatchOutputs::new(batch.num_envs, n, dof, obs)),
            envs,
            pool,
            pool_pid: std::process::id(),
            robot,
            options,
            batch,
        })
    }

    pub fn robot(&self) -> &Arc<Robot> {
        &self.robot
    }

    pub fn options(&self) -> &EnvOptions {
        &self.options
    }

    pub fn batch_options(&self) -> &BatchOptions {
        &self.batch
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// The per-env states (episode step counters, phases, trajectories).
    pub fn envs(&self) -> &[EnvState] {
        &self.envs
    }

    /// Outputs of the last `reset`, `reset_envs` or `step`.
    pub fn outputs(&self) -> &BatchOutputs {
        &self.outputs
    }

    /// With `auto_reset`: env `i`'s row holds the outputs of the step that ended its last
    /// episode (meaningful for the envs whose `terminated` or `truncated` flag is set in
    /// those rows; rows of envs that never ended are zero).
    pub fn final_outputs(&self) -> Option<&BatchOutputs> {
        self.final_outputs.as_ref()
    }

    /// Reset every env; with a seed, env `i` is reseeded with [`env_seed`]`(seed, i)`.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<&BatchOutputs, BatchError> {
        self.reset_where(seed, |_| true)
    }

    /// Reset the envs whose entry of `mask` (one per env) is true; the others keep their
    /// state and outputs. With a seed, reset env `i` is reseeded with [`env_seed`]`(seed, i)`.
    pub fn reset_envs(&mut self, mask: &[bool], seed: Option<u64>) -> Result<&BatchOutputs, BatchError> {
        if mask.len() != self.num_envs() {
            return Err(BatchError::batch(
                ConfigError::new(
                    "mask",
                    format!("expected one entry per env ({}), got {}", self.num_envs(), mask.len()),
                )
                .into(),
            ));
        }
        self.reset_where(seed, |i| mask[i])
    }

    fn reset_where(
        &mut self,
        seed: Option<u64>,
        selected: impl Fn(usize) -> bool + Sync,
    ) -> Result<&BatchOutputs, BatchError> {
        let robot = Arc::clone(&self.robot);
        self.for_each_env(|i, env, mut out, _| match selected(i) {
            true => env.reset(&robot, seed.map(|s| env_seed(s, i)), &mut out),
            false => Ok(()),
        })?;
        Ok(&self.outputs)
    }

    /// Advance every env one control step. `actions` holds `n_cables` normalised actions per
    /// env, env-major (`[num_envs, n_cables]`); values outside [-1, 1] are clipped. Fails,
    /// stepping no env, if the count is wrong, an action is NaN or infinite, or an env is
    /// not running (not reset yet, or ended without `auto_reset`).
    pub fn step<A: Copy + Into<f64> + Sync>(&mut self, actions: &[A]) -> Result<&BatchOutputs, BatchError> {
        let n = self.robot.n_cables();
        let expected = self.num_envs() * n;
        if actions.len() != expected {
            return Err(BatchError::batch(EnvError::ActionCount { expected, got: actions.len() }));
        }
        for (i, (env, a)) in self.envs.iter().zip(actions.chunks_exact(n)).enumerate() {
            env.check_running().map_err(|e| BatchError::env(i, e))?;
            check_actions(n, a).map_err(|e| BatchError::env(i, e))?;
        }
        let robot = Arc::clone(&self.robot);
        let options = self.options.clone();
        self.for_each_env(|i, env, mut out, last| {
            env.step(&robot, &options, &actions[i * n..(i + 1) * n], &mut out);
            match last {
                Some(mut last) if out.done() => {
                    last.copy_from(&out);
                    env.reset(&robot, None, &mut out)?;
                    // The observation and infos are the new episode's; the reward and the
                    // end flags stay those of the transition that ended the old one.
                    out.reward.copy_from_slice(last.reward);
                    (*out.terminated, *out.truncated) = (*last.terminated, *last.truncated);
                    Ok(())
                }
                _ => Ok(()),
            }
        })?;
        Ok(&self.outputs)
    }

    /// Call `f(i, env, outputs, final_outputs)` for every env `i`, on the batch's threads
    /// (serially for small or single-threaded batches); stops at the first error.
    fn for_each_env<F>(&mut self, f: F) -> Result<(), BatchError>
    where
        F: Fn(usize, &mut EnvState, OutputsMut<'_>, Option<OutputsMut<'_>>) -> Result<(), EnvError> + Sync,
    {
        let pool_pid = match self.pool {
            Some(_) => self.pool_pid,
            None => *GLOBAL_POOL_PID.get_or_init(std::process::id),
        };
        let forked = pool_pid != std::process::id();
        let serial = forked || self.batch.num_threads == Some(1) || self.envs.len() < 2 * MIN_ENVS_PER_TASK;
        let Self { envs, outputs, final_outputs, pool, .. } = self;
        let f = |i, env: &mut EnvState, out: OutputsMut<'_>, last: Option<OutputsMut<'_>>| {
            f(i, env, out, last).map_err(|e| BatchError::env(i, e))
        };
        if serial {
            for (i, env) in envs.iter_mut().enumerate() {
                f(i, env, outputs.env_mut(i), final_outputs.as_mut().map(|last| last.env_mut(i)))?;
            }
            return Ok(());
        }
        let pool = pool.as_ref();
        match final_outputs {
            Some(finals) => run(pool, || {
                envs.par_iter_mut()
                    .zip(outputs.par_envs_mut())
                    .zip(finals.par_envs_mut())
                    .enumerate()
                    .with_min_len(MIN_ENVS_PER_TASK)
                    .try_for_each(|(i, ((env, out), last))| f(i, env, out, Some(last)))
            }),
            None => run(pool, || {
                envs.par_iter_mut()
                    .zip(outputs.par_envs_mut())
                    .enumerate()
                    .with_min_len(MIN_ENVS_PER_TASK)
                    .try_for_each(|(i, (env, out))| f(i, env, out, None))
            }),
        }
    }
}

/// Run `f` on the batch's own pool, or on rayon's global pool.
fn run<R: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}
