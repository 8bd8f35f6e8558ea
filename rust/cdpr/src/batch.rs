//! Many robots of one configuration, stepped together (docs/architecture.md, "Batch").
//!
//! A [`Batch`] holds `num_envs` [`EnvState`]s that share one robot and one set of
//! options, and writes their outputs into structure-of-arrays buffers allocated once
//! ([`BatchOutputs`], one buffer per field of [`crate::outputs`]: observations
//! `[num_envs, n, obs_dim]`, rewards `[num_envs, n]`, ...), so that a binding can hand
//! them out as arrays without copying. A step validates every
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
use serde::{Deserialize, Serialize};

use crate::env::{check_actions, EnvOptions, EnvState, EnvStateSnapshot};
use crate::error::{BatchError, ConfigError, EnvError};
use crate::outputs::{BatchOutputs, OutputDims, OutputsMut};
use crate::robot::Robot;
use crate::snapshot::{self, Setup, SnapshotError};

/// Fewest envs one rayon task steps: below this, splitting costs more than it saves.
const MIN_ENVS_PER_TASK: usize = 8;

/// The process that first used rayon's global pool through a batch. A forked child
/// inherits the pool but not its threads (a parallel step there would wait forever), so
/// batches step serially in any other process.
static GLOBAL_POOL_PID: OnceLock<u32> = OnceLock::new();

/// Whether rayon's global pool has threads in this process (see [`GLOBAL_POOL_PID`]);
/// callers step serially where it has not.
pub(crate) fn global_pool_usable() -> bool {
    *GLOBAL_POOL_PID.get_or_init(std::process::id) == std::process::id()
}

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

/// The snapshot of a [`Batch`] (its thread pool is not state: a restored batch keeps its own).
#[derive(Serialize, Deserialize)]
struct BatchSnapshot {
    setup: Setup,
    max_cycles: usize,
    auto_reset: bool,
    envs: Vec<EnvStateSnapshot>,
    outputs: BatchOutputs,
    final_outputs: Option<BatchOutputs>,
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
        let dims = OutputDims::of(&robot);
        Ok(Self {
            outputs: BatchOutputs::new(batch.num_envs, dims),
            final_outputs: batch.auto_reset.then(|| BatchOutputs::new(batch.num_envs, dims)),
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

    /// Steps an episode lasts at most (the same for every env: they follow copies of
    /// one trajectory; see [`EnvState::episode_length`]).
    pub fn episode_length(&self) -> usize {
        self.envs[0].episode_length(self.options.max_cycles)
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
        self.reset_where(|i| Some(seed.map(|s| env_seed(s, i))))
    }

    /// Reset every env `i` with exactly `seeds[i]` (not [`env_seed`]): each row then replays
    /// a single env reset with that seed, as the evaluation harness's runs do.
    pub fn reset_seeded(&mut self, seeds: &[u64]) -> Result<&BatchOutputs, BatchError> {
        if seeds.len() != self.num_envs() {
            let message = format!("expected one seed per env ({}), got {}", self.num_envs(), seeds.len());
            return Err(BatchError::batch(ConfigError::new("seeds", message).into()));
        }
        self.reset_where(|i| Some(Some(seeds[i])))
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
        self.reset_where(|i| mask[i].then(|| seed.map(|s| env_seed(s, i))))
    }

    /// Reset env `i` where `seed_of(i)` is `Some(seed)` (with that seed, or none), leave
    /// the others.
    fn reset_where(
        &mut self,
        seed_of: impl Fn(usize) -> Option<Option<u64>> + Sync,
    ) -> Result<&BatchOutputs, BatchError> {
        let robot = Arc::clone(&self.robot);
        self.for_each_env(|i, env, mut out, _| match seed_of(i) {
            Some(seed) => env.reset(&robot, seed, &mut out),
            None => Ok(()),
        })?;
        Ok(&self.outputs)
    }

    /// The robot, the options and every env with its row of the outputs, for stepping the
    /// rows from outside (a [`crate::group::BatchGroup`] steps the rows of several batches
    /// in one parallel pass).
    pub(crate) fn rows_mut(&mut self) -> (&Robot, &EnvOptions, impl Iterator<Item = (&mut EnvState, OutputsMut<'_>)>) {
        let Self { robot, options, envs, outputs, .. } = self;
        (robot, options, envs.iter_mut().zip(outputs.rows_mut()))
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

    /// Everything this batch carries between steps, as bytes ([`crate::snapshot`]).
    pub fn save_state(&self) -> Result<Vec<u8>, SnapshotError> {
        snapshot::encode(&BatchSnapshot {
            setup: Setup::of(&self.robot, &self.options)?,
            max_cycles: self.options.max_cycles,
            auto_reset: self.batch.auto_reset,
            envs: self.envs.iter().map(EnvState::snapshot).collect::<Result<_, _>>()?,
            outputs: self.outputs.clone(),
            final_outputs: self.final_outputs.clone(),
        })
    }

    /// Continue from a [`save_state`](Self::save_state) of a batch of as many envs of the
    /// same robot, reward mode, trajectory, `max_cycles` and `auto_reset`: every env then
    /// steps exactly as the saved one would. Fails, changing nothing, otherwise.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), SnapshotError> {
        let saved: BatchSnapshot = snapshot::decode(bytes)?;
        Setup::of(&self.robot, &self.options)?.check(&saved.setup)?;
        let mismatch = |what: &str, saved: String, here: String| {
            SnapshotError::Mismatch(format!("it was saved with {what} {saved}, this batch has {here}"))
        };
        if saved.envs.len() != self.num_envs() {
            return Err(mismatch("num_envs", saved.envs.len().to_string(), self.num_envs().to_string()));
        }
        if saved.max_cycles != self.options.max_cycles {
            return Err(mismatch("max_cycles", saved.max_cycles.to_string(), self.options.max_cycles.to_string()));
        }
        if saved.auto_reset != self.batch.auto_reset {
            return Err(mismatch("auto_reset", saved.auto_reset.to_string(), self.batch.auto_reset.to_string()));
        }
        if let Some(problem) = self.outputs.shape_mismatch(&saved.outputs) {
            return Err(SnapshotError::Mismatch(problem));
        }
        if let (Some(finals), Some(saved_finals)) = (&self.final_outputs, &saved.final_outputs) {
            if let Some(problem) = finals.shape_mismatch(saved_finals) {
                return Err(SnapshotError::Mismatch(problem));
            }
        }
        if self.final_outputs.is_some() != saved.final_outputs.is_some() {
            return Err(SnapshotError::Corrupted("final outputs present without auto_reset, or missing".into()));
        }
        let envs = self
            .envs
            .iter()
            .zip(saved.envs)
            .enumerate()
            .map(|(i, (env, state))| {
                env.restored(&self.robot, state).map_err(|e| match e {
                    SnapshotError::Mismatch(m) => SnapshotError::Mismatch(format!("env {i}: {m}")),
                    SnapshotError::Corrupted(m) => SnapshotError::Corrupted(format!("env {i}: {m}")),
                    other => other,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        // Everything is checked: nothing below fails.
        self.envs = envs;
        self.outputs.assign(&saved.outputs).map_err(SnapshotError::Mismatch)?;
        if let (Some(finals), Some(saved_finals)) = (&mut self.final_outputs, &saved.final_outputs) {
            finals.assign(saved_finals).map_err(SnapshotError::Mismatch)?;
        }
        Ok(())
    }

    /// Call `f(i, env, outputs, final_outputs)` for every env `i`, on the batch's threads
    /// (serially for small or single-threaded batches); stops at the first error.
    fn for_each_env<F>(&mut self, f: F) -> Result<(), BatchError>
    where
        F: Fn(usize, &mut EnvState, OutputsMut<'_>, Option<OutputsMut<'_>>) -> Result<(), EnvError> + Sync,
    {
        let forked = match self.pool {
            Some(_) => self.pool_pid != std::process::id(),
            None => !global_pool_usable(),
        };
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
                    .zip(outputs.par_rows_mut())
                    .zip(finals.par_rows_mut())
                    .enumerate()
                    .with_min_len(MIN_ENVS_PER_TASK)
                    .try_for_each(|(i, ((env, out), last))| f(i, env, out, Some(last)))
            }),
            None => run(pool, || {
                envs.par_iter_mut()
                    .zip(outputs.par_rows_mut())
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
