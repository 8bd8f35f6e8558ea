//! Batches of different robots and trajectories stepped together: the evaluation
//! harness runs every run of an evaluation, the PID's included, in one call per step.
//!
//! A [`BatchGroup`] holds member [`Batch`]es (each one robot variant and one set of env
//! options, without `auto_reset`) and, per member, either a [`PidBatch`] (one PID per
//! row, acting in the core on the row's own outputs) or none (the caller gives the
//! actions). [`BatchGroup::step`] steps every running row of every member in one rayon
//! pass over all rows: a PID row's tension QP costs tens of env steps, and an evaluation's
//! batches are small (one per robot variant and trajectory), so rows, not batches, are the
//! unit of work. Rows whose episode ended are left alone: their outputs stay those of the
//! step that ended it.
//!
//! A group records the outputs it is asked to after every step ([`History`]: one growing
//! buffer per field, time-major), so that a caller reads whole episodes once instead of
//! copying every step's buffers.
//!
//! Every row is an [`EnvState`] stepped by [`EnvState::step`], as a single env's, and a
//! PID row's actions come from [`PidController::act`] on the measurements a single
//! env reports: a row reset with seed `s` and a PID seeded `s'` replays a single env
//! reset with `s` driven by a single PID seeded `s'`, bit for bit.

use rayon::prelude::*;
use thiserror::Error;

use crate::batch::{global_pool_usable, Batch};
use crate::control::{ControlError, PidBatch, PidController};
use crate::env::{check_actions, EnvOptions, EnvState, Phase};
use crate::error::{BatchError, ConfigError, EnvError};
use crate::outputs::{BatchOutputs, FieldData, OutputField, OutputsMut, OUTPUT_FIELDS};
use crate::robot::Robot;

/// Why a group could not be built or stepped; names the member batch and env at fault.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum GroupError {
    /// A bad setup or call as a whole.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// A member batch refused its actions or seeds, or a row that cannot step.
    #[error("batch {member}: {source}")]
    Batch { member: usize, source: BatchError },
    /// A member's PID could not act on a row's measurements.
    #[error("batch {member}, env {env}: PID: {source}")]
    Control { member: usize, env: usize, source: ControlError },
}

/// A recorded field's steps, by element type.
#[derive(Debug, Clone, PartialEq)]
pub enum HistoryData {
    F32(Vec<f32>),
    F64(Vec<f64>),
    Bool(Vec<bool>),
}

impl HistoryData {
    fn empty(field: &OutputField) -> Self {
        match field.dtype {
            "f32" => HistoryData::F32(Vec::new()),
            "bool" => HistoryData::Bool(Vec::new()),
            _ => HistoryData::F64(Vec::new()),
        }
    }

    fn reserve(&mut self, entries: usize) {
        match self {
            HistoryData::F32(v) => v.reserve(entries),
            HistoryData::F64(v) => v.reserve(entries),
            HistoryData::Bool(v) => v.reserve(entries),
        }
    }

    fn extend(&mut self, data: FieldData<'_>) {
        match (self, data) {
            (HistoryData::F32(v), FieldData::F32(d)) => v.extend_from_slice(d),
            (HistoryData::F64(v), FieldData::F64(d)) => v.extend_from_slice(d),
            (HistoryData::Bool(v), FieldData::Bool(d)) => v.extend_from_slice(d),
            _ => {} // a field's element type is fixed by the table: the pairs always match
        }
    }

    pub fn as_field_data(&self) -> FieldData<'_> {
        match self {
            HistoryData::F32(v) => FieldData::F32(v),
            HistoryData::F64(v) => FieldData::F64(v),
            HistoryData::Bool(v) => FieldData::Bool(v),
        }
    }
}

/// The recorded outputs of a member batch: per field, one block of every row's entries
/// (a [`BatchOutputs`] buffer) per step in which any of its rows ran. The rows start
/// together, so row `i`'s episode is the first `steps` blocks of its entries, `steps`
/// being its env's step count ([`EnvState::steps`]); later blocks repeat its last outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    fields: Vec<(&'static OutputField, HistoryData)>,
    steps: usize,
}

impl History {
    fn new(fields: &[&'static OutputField]) -> Self {
        Self { fields: fields.iter().map(|f| (*f, HistoryData::empty(f))).collect(), steps: 0 }
    }

    fn append(&mut self, outputs: &BatchOutputs) {
        for (field, data) in outputs.fields() {
            if let Some((_, buffer)) = self.fields.iter_mut().find(|(f, _)| std::ptr::eq(*f, field)) {
                buffer.extend(data);
            }
        }
        self.steps += 1;
    }

    /// Blocks recorded (steps in which a row of the batch ran).
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Each recorded field with its blocks, `[steps, num_envs, ...]` flattened.
    pub fn fields(&self) -> impl Iterator<Item = (&'static OutputField, FieldData<'_>)> {
        self.fields.iter().map(|(f, data)| (*f, data.as_field_data()))
    }
}

#[derive(Debug)]
struct Member {
    batch: Batch,
    pid: Option<PidBatch>,
    history: History,
    /// Whether a row of the batch ran in the step under way.
    stepping: bool,
}

/// Batches of any robots and options, each row driven by its PID or by given actions,
/// stepped together (see the module docs).
#[derive(Debug, Default)]
pub struct BatchGroup {
    members: Vec<Member>,
    /// The fields every member records after each step.
    record: Vec<&'static OutputField>,
}

/// What drives one row in a step.
enum Drive<'a> {
    Pid(&'a mut PidController, &'a mut [f64]),
    Given(&'a [f64]),
}

/// One row of one member, borrowed for one step.
struct Row<'a> {
    member: usize,
    index: usize,
    robot: &'a Robot,
    options: &'a EnvOptions,
    env: &'a mut EnvState,
    out: OutputsMut<'a>,
    drive: Drive<'a>,
}

impl BatchGroup {
    /// An empty group whose members record the outputs named in `record` (names of
    /// [`OUTPUT_FIELDS`]) after every step.
    pub fn new(record: &[&str]) -> Result<Self, GroupError> {
        let record = record
            .iter()
            .map(|name| {
                OUTPUT_FIELDS.iter().find(|f| f.name == *name).ok_or_else(|| {
                    let names: Vec<_> = OUTPUT_FIELDS.iter().map(|f| f.name).collect();
                    ConfigError::new("record", format!("unknown output `{name}`; the outputs are {}", names.join(", ")))
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { members: Vec::new(), record })
    }

    /// Add a member batch (without `auto_reset`: a row that ends must stay ended), with a
    /// PID per row or none; returns its index. Its buffers are never reallocated.
    pub fn push(&mut self, batch: Batch, pid: Option<PidBatch>) -> Result<usize, GroupError> {
        let member = self.members.len();
        if batch.batch_options().auto_reset {
            return Err(ConfigError::new("auto_reset", format!("batch {member}: a group steps batches without auto_reset")).into());
        }
        if let Some(pid) = &pid {
            let robot = batch.robot();
            let first = &pid.controllers()[0];
            if pid.len() != batch.num_envs() || first.robot().n_cables() != robot.n_cables() || first.robot().dof != robot.dof {
                let message = format!(
                    "batch {member}: {} PIDs for {}-cable robots, for {} envs of {} cables (one PID per env, same cables)",
                    pid.len(),
                    first.robot().n_cables(),
                    batch.num_envs(),
                    robot.n_cables()
                );
                return Err(ConfigError::new("pid", message).into());
            }
        }
        let mut history = History::new(&self.record);
        let dims = batch.outputs().dims();
        let steps = batch.envs()[0].episode_length(batch.options().max_cycles);
        for (field, data) in &mut history.fields {
            data.reserve(steps * batch.num_envs() * field.shape.width(&dims));
        }
        self.members.push(Member { batch, pid, history, stepping: false });
        Ok(member)
    }

    /// Member batches, in the order they were added.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    pub fn batch(&self, member: usize) -> &Batch {
        &self.members[member].batch
    }

    pub fn pid(&self, member: usize) -> Option<&PidBatch> {
        self.members[member].pid.as_ref()
    }

    /// What member `member` recorded since its last reset.
    pub fn history(&self, member: usize) -> &History {
        &self.members[member].history
    }

    /// Reset row `i` of member `k` with exactly `seeds[k][i]` (see [`Batch::reset_seeded`])
    /// and start a new episode in every PID.
    pub fn reset(&mut self, seeds: &[&[u64]]) -> Result<(), GroupError> {
        if seeds.len() != self.members.len() {
            let message = format!("expected one list of seeds per batch ({}), got {}", self.members.len(), seeds.len());
            return Err(ConfigError::new("seeds", message).into());
        }
        for (member, (m, seeds)) in self.members.iter_mut().zip(seeds).enumerate() {
            m.batch.reset_seeded(seeds).map_err(|source| GroupError::Batch { member, source })?;
            if let Some(pid) = &mut m.pid {
                pid.reset();
            }
            m.history = History::new(&self.record);
        }
        Ok(())
    }

    /// Step every running row of every member: a member with a PID acts from its rows'
    /// outputs (its entry of `actions` must be `None`), any other takes its entry,
    /// `[num_envs, n_cables]` normalised actions (the rows that ended included; theirs are
    /// ignored), or `None` once none of its rows is running. Given actions and the rows' states are checked before any row moves; a
    /// PID that cannot act fails the call with the rows stepped so far moved. Returns how
    /// many rows are still running.
    pub fn step(&mut self, actions: &[Option<&[f64]>]) -> Result<usize, GroupError> {
        self.check(actions)?;
        let mut rows = Vec::with_capacity(self.members.iter().map(|m| m.batch.num_envs()).sum());
        for (member, (m, given)) in self.members.iter_mut().zip(actions).enumerate() {
            m.stepping = m.batch.envs().iter().any(|env| env.phase() == Phase::Running);
            let n = m.batch.robot().n_cables();
            let (robot, options, envs) = m.batch.rows_mut();
            let row = |index, env, out, drive| Row { member, index, robot, options, env, out, drive };
            match (&mut m.pid, given) {
                (Some(pid), _) => rows.extend(
                    envs.zip(pid.rows_mut()).enumerate().map(|(i, ((env, out), (c, a)))| row(i, env, out, Drive::Pid(c, a))),
                ),
                (None, Some(given)) => rows.extend(
                    envs.zip(given.chunks_exact(n)).enumerate().map(|(i, ((env, out), a))| row(i, env, out, Drive::Given(a))),
                ),
                (None, None) => {} // no running row (`check`)
            }
        }
        rows.retain(|row| row.env.phase() == Phase::Running);
        if global_pool_usable() {
            rows.into_par_iter().with_min_len(1).try_for_each(step_row)?;
        } else {
            rows.into_iter().try_for_each(step_row)?;
        }
        let mut running = 0;
        for m in self.members.iter_mut().filter(|m| m.stepping) {
            m.history.append(m.batch.outputs());
            running += m.batch.envs().iter().filter(|env| env.phase() == Phase::Running).count();
        }
        Ok(running)
    }

    /// The checks of [`Self::step`] before anything moves.
    fn check(&self, actions: &[Option<&[f64]>]) -> Result<(), GroupError> {
        if actions.len() != self.members.len() {
            let message = format!("expected one entry per batch ({}), got {}", self.members.len(), actions.len());
            return Err(ConfigError::new("actions", message).into());
        }
        for (member, (m, given)) in self.members.iter().zip(actions).enumerate() {
            let n = m.batch.robot().n_cables();
            let batch_error = |source| GroupError::Batch { member, source };
            match (&m.pid, given) {
                (Some(_), Some(_)) => {
                    let message = format!("batch {member} is driven by its PID: give None as its actions");
                    return Err(ConfigError::new("actions", message).into());
                }
                (None, None) if m.batch.envs().iter().any(|env| env.phase() == Phase::Running) => {
                    let message = format!("batch {member} has no PID and running envs: give its actions");
                    return Err(ConfigError::new("actions", message).into());
                }
                (None, None) => {}
                (None, Some(given)) => {
                    let expected = m.batch.num_envs() * n;
                    if given.len() != expected {
                        return Err(batch_error(BatchError::batch(EnvError::ActionCount { expected, got: given.len() })));
                    }
                }
                (Some(_), None) => {}
            }
            for (i, env) in m.batch.envs().iter().enumerate() {
                match env.phase() {
                    Phase::NotReset => return Err(batch_error(BatchError::env(i, EnvError::NotReset))),
                    Phase::Over => {}
                    Phase::Running => {
                        if let Some(given) = given {
                            check_actions(n, &given[i * n..(i + 1) * n]).map_err(|e| batch_error(BatchError::env(i, e)))?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// One row's step: its PID's actions (checked as any actions are) or the given ones.
fn step_row(row: Row<'_>) -> Result<(), GroupError> {
    let Row { member, index, robot, options, env, mut out, drive } = row;
    let actions: &[f64] = match drive {
        Drive::Pid(pid, actions) => {
            pid.act_on(&out, actions).map_err(|source| GroupError::Control { member, env: index, source })?;
            check_actions(robot.n_cables(), actions)
                .map_err(|e| GroupError::Batch { member, source: BatchError::env(index, e) })?;
            actions
        }
        Drive::Given(actions) => actions,
    };
    env.step(robot, options, actions, &mut out);
    Ok(())
}
