//! Batches of different robots and trajectories stepped together: the evaluation
//! harness runs every run of an evaluation, the PID's included, through one group.
//!
//! A [`BatchGroup`] holds member [`Batch`]es (each one robot variant and one set of env
//! options, without `auto_reset`) and, per member, either a [`PidBatch`] (one PID per
//! row, acting in the core on the row's own outputs) or none (the caller gives the
//! actions). [`BatchGroup::step`] steps every running row of every member in one rayon
//! pass over all rows; [`BatchGroup::run_pid_episodes`] runs every PID-driven row to the
//! end of its episode in one call, one task per row, so that rows neither wait for each
//! other between steps nor evict each other's solver from the cache. Rows, not batches,
//! are the unit of work: a PID row's tension QP costs tens of env steps, and an
//! evaluation's batches are small (one per robot variant and trajectory). Rows whose
//! episode ended are left alone: their outputs stay those of the step that ended it.
//!
//! Each row records the outputs the group was asked to keep after each of its steps
//! ([`RowHistory`]), so that a caller reads whole episodes once instead of copying every
//! step's buffers.
//!
//! Every row is an [`EnvState`] stepped by [`EnvState::step`], as a single env's, and a
//! PID row's actions come from [`PidController::act`] on the measurements a single
//! env reports: a row reset with seed `s` and a PID seeded `s'` replays a single env
//! reset with `s` driven by a single PID seeded `s'`, bit for bit.

use std::path::Path;
use std::sync::Arc;

use rayon::prelude::*;
use thiserror::Error;

use crate::batch::{global_pool_usable, Batch, BatchOptions};
use crate::control::{ControlError, PidBatch, PidController};
use crate::env::{check_actions, EnvOptions, EnvState, Phase};
use crate::error::{BatchError, ConfigError, EnvError};
use crate::outputs::{FieldData, OutputField, OutputsMut, OUTPUT_FIELDS};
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
enum HistoryData {
    F32(Vec<f32>),
    F64(Vec<f64>),
    Bool(Vec<bool>),
}

impl HistoryData {
    /// An empty buffer of `data`'s element type, with room for `entries`.
    fn with_capacity_like(data: FieldData<'_>, entries: usize) -> Self {
        match data {
            FieldData::F32(_) => HistoryData::F32(Vec::with_capacity(entries)),
            FieldData::F64(_) => HistoryData::F64(Vec::with_capacity(entries)),
            FieldData::Bool(_) => HistoryData::Bool(Vec::with_capacity(entries)),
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

    fn as_field_data(&self) -> FieldData<'_> {
        match self {
            HistoryData::F32(v) => FieldData::F32(v),
            HistoryData::F64(v) => FieldData::F64(v),
            HistoryData::Bool(v) => FieldData::Bool(v),
        }
    }
}

/// The recorded outputs of one row since its reset: per recorded field (in table order),
/// the row's entries after each of its steps, `[steps, ...]` flattened.
#[derive(Debug, Clone, PartialEq)]
pub struct RowHistory {
    /// (index in [`OUTPUT_FIELDS`], entries), by index.
    fields: Vec<(usize, HistoryData)>,
    steps: usize,
}

impl RowHistory {
    /// An empty history of the fields at `indices` of [`OUTPUT_FIELDS`], with room for
    /// `steps` steps of rows like `out`.
    fn new(indices: &[usize], out: &OutputsMut<'_>, steps: usize) -> Self {
        let fields = out
            .fields()
            .enumerate()
            .filter(|(i, _)| indices.contains(i))
            .map(|(i, (_, row))| (i, HistoryData::with_capacity_like(row, steps * row.len())))
            .collect();
        Self { fields, steps: 0 }
    }

    fn append(&mut self, out: &OutputsMut<'_>) {
        let mut buffers = self.fields.iter_mut().peekable();
        for (index, (_, data)) in out.fields().enumerate() {
            if let Some((_, buffer)) = buffers.next_if(|(i, _)| *i == index) {
                buffer.extend(data);
            }
        }
        self.steps += 1;
    }

    /// Steps recorded (the row's steps since its reset).
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Each recorded field with its entries, `[steps, ...]` flattened, in table order.
    pub fn fields(&self) -> impl Iterator<Item = (&'static OutputField, FieldData<'_>)> {
        self.fields.iter().map(|(i, data)| (&OUTPUT_FIELDS[*i], data.as_field_data()))
    }
}

#[derive(Debug)]
struct Member {
    batch: Batch,
    pid: Option<PidBatch>,
    /// One per row, since its last reset.
    histories: Vec<RowHistory>,
}

/// Batches of any robots and options, each row driven by its PID or by given actions,
/// stepped together (see the module docs).
#[derive(Debug, Default)]
pub struct BatchGroup {
    members: Vec<Member>,
    /// Indices in [`OUTPUT_FIELDS`] of the outputs every row records, ascending.
    record: Vec<usize>,
}

/// What drives one row in a step.
enum Drive<'a> {
    Pid(&'a mut PidController, &'a mut [f64]),
    Given(&'a [f64]),
}

/// One row of one member, borrowed for a step or an episode.
struct Row<'a> {
    member: usize,
    index: usize,
    robot: &'a Robot,
    options: &'a EnvOptions,
    env: &'a mut EnvState,
    out: OutputsMut<'a>,
    history: &'a mut RowHistory,
    drive: Drive<'a>,
}

impl BatchGroup {
    /// An empty group whose rows record the outputs named in `record` (names of
    /// [`OUTPUT_FIELDS`]) after every step.
    pub fn new(record: &[&str]) -> Result<Self, GroupError> {
        let mut indices = record
            .iter()
            .map(|name| {
                OUTPUT_FIELDS.iter().position(|f| f.name == *name).ok_or_else(|| {
                    let names: Vec<_> = OUTPUT_FIELDS.iter().map(|f| f.name).collect();
                    ConfigError::new("record", format!("unknown output `{name}`; the outputs are {}", names.join(", ")))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        indices.sort_unstable();
        indices.dedup();
        Ok(Self { members: Vec::new(), record: indices })
    }

    /// Add a member batch (without `auto_reset`: a row that ends must stay ended), with a
    /// PID per row or none; returns its index. Its buffers are never reallocated.
    pub fn push(&mut self, batch: Batch, pid: Option<PidBatch>) -> Result<usize, GroupError> {
        let member = self.members.len();
        if batch.batch_options().auto_reset {
            return Err(ConfigError::new(
                "auto_reset",
                format!("batch {member}: a group steps batches without auto_reset"),
            )
            .into());
        }
        if let Some(pid) = &pid {
            let robot = batch.robot();
            let first = &pid.controllers()[0];
            if pid.len() != batch.num_envs()
                || first.robot().n_cables() != robot.n_cables()
                || first.robot().dof != robot.dof
            {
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
        self.members.push(Member { batch, pid, histories: Vec::new() });
        Ok(member)
    }

    /// Add a member of `num_envs` envs of `robot` with `options` (their seed unused: rows
    /// are reset with exact seeds) and, with `pids`, one PID per env driving it; returns
    /// its index. The batch runs without `auto_reset` and steps in the calling thread
    /// (the group spreads the rows over threads itself); `config_dir` is where relative track files
    /// are read from.
    pub fn add(
        &mut self,
        robot: Arc<Robot>,
        options: EnvOptions,
        num_envs: usize,
        pids: Option<Vec<PidController>>,
        config_dir: Option<&Path>,
    ) -> Result<usize, GroupError> {
        let batch_options = BatchOptions { num_envs, auto_reset: false, num_threads: Some(1) };
        let batch = Batch::new(robot, options, batch_options, config_dir)
            .map_err(|source| GroupError::Batch { member: self.len(), source: BatchError::batch(source) })?;
        let pid = pids.map(PidBatch::new).transpose()?;
        self.push(batch, pid)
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

    /// [`BatchGroup::batch`] of an index a caller gives: an error naming it when the group
    /// has no such member.
    pub fn member(&self, member: usize) -> Result<&Batch, GroupError> {
        self.members.get(member).map(|m| &m.batch).ok_or_else(|| {
            ConfigError::new("member", format!("batch {member} out of range: the group has {}", self.len())).into()
        })
    }

    pub fn pid(&self, member: usize) -> Option<&PidBatch> {
        self.members[member].pid.as_ref()
    }

    /// What each row of member `member` recorded since its reset (none before a reset).
    pub fn histories(&self, member: usize) -> &[RowHistory] {
        &self.members[member].histories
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
            let steps = m.batch.envs()[0].episode_length(m.batch.options().max_cycles);
            let (_, _, mut rows) = m.batch.rows_mut();
            let Some((_, out)) = rows.next() else { continue };
            m.histories = vec![RowHistory::new(&self.record, &out, steps); seeds.len()];
        }
        Ok(())
    }

    /// Step every running row of every member: a member with a PID acts from its rows'
    /// outputs (its entry of `actions` must be `None`), any other takes its entry,
    /// `[num_envs, n_cables]` normalised actions (the rows that ended included; theirs are
    /// ignored), or `None` once none of its rows is running. Given actions and the rows'
    /// states are checked before any row moves; a PID that cannot act fails the call with
    /// the rows stepped so far moved. Returns how many rows are still running.
    pub fn step(&mut self, actions: &[Option<&[f64]>]) -> Result<usize, GroupError> {
        self.check(actions)?;
        let rows = self.running_rows(|member| actions[member]);
        for_each_row(rows, step_row)?;
        Ok(self.running())
    }

    /// Run every running row of every member with a PID to the end of its episode, one
    /// task per row (see the module docs); the other members' rows do not move.
    pub fn run_pid_episodes(&mut self) -> Result<(), GroupError> {
        for (member, m) in self.members.iter().enumerate().filter(|(_, m)| m.pid.is_some()) {
            if let Some(i) = m.batch.envs().iter().position(|env| env.phase() == Phase::NotReset) {
                return Err(GroupError::Batch { member, source: BatchError::env(i, EnvError::NotReset) });
            }
        }
        let rows = self.running_rows(|_| None);
        for_each_row(rows, |row| {
            while row.env.phase() == Phase::Running {
                step_row(row)?;
            }
            Ok(())
        })
    }

    /// Rows running in some member.
    fn running(&self) -> usize {
        self.members.iter().flat_map(|m| m.batch.envs()).filter(|env| env.phase() == Phase::Running).count()
    }

    /// The running rows of every member with a PID, and of every other member whose
    /// `given(member)` actions are there.
    fn running_rows<'a>(&'a mut self, given: impl Fn(usize) -> Option<&'a [f64]>) -> Vec<Row<'a>> {
        let mut rows = Vec::with_capacity(self.members.iter().map(|m| m.batch.num_envs()).sum());
        for (member, m) in self.members.iter_mut().enumerate() {
            let n = m.batch.robot().n_cables();
            let (robot, options, envs) = m.batch.rows_mut();
            let row =
                |(index, ((env, out), history)), drive| Row { member, index, robot, options, env, out, history, drive };
            let envs = envs.zip(m.histories.iter_mut()).enumerate();
            match (&mut m.pid, given(member)) {
                (Some(pid), _) => {
                    rows.extend(envs.zip(pid.rows_mut()).map(|(r, (c, a))| row(r, Drive::Pid(c, a))));
                }
                (None, Some(given)) => {
                    rows.extend(envs.zip(given.chunks_exact(n)).map(|(r, a)| row(r, Drive::Given(a))))
                }
                (None, None) => {}
            }
        }
        rows.retain(|row| row.env.phase() == Phase::Running);
        rows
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
                        return Err(batch_error(BatchError::batch(EnvError::ActionCount {
                            expected,
                            got: given.len(),
                        })));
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
                            check_actions(n, &given[i * n..(i + 1) * n])
                                .map_err(|e| batch_error(BatchError::env(i, e)))?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// `f` on every row, in parallel where rayon's pool is usable; stops at the first error.
fn for_each_row(
    rows: Vec<Row<'_>>,
    f: impl Fn(&mut Row<'_>) -> Result<(), GroupError> + Sync,
) -> Result<(), GroupError> {
    if global_pool_usable() {
        rows.into_par_iter().with_min_len(1).try_for_each(|mut row| f(&mut row))
    } else {
        rows.into_iter().try_for_each(|mut row| f(&mut row))
    }
}

/// One row's step: its PID's actions (checked as any actions are) or the given ones; then
/// the row records what it keeps.
fn step_row(row: &mut Row<'_>) -> Result<(), GroupError> {
    let (member, index) = (row.member, row.index);
    let actions: &[f64] = match &mut row.drive {
        Drive::Pid(pid, actions) => {
            pid.act_on(&row.out, actions).map_err(|source| GroupError::Control { member, env: index, source })?;
            check_actions(row.robot.n_cables(), actions)
                .map_err(|e| GroupError::Batch { member, source: BatchError::env(index, e) })?;
            actions
        }
        Drive::Given(actions) => actions,
    };
    row.env.step(row.robot, row.options, actions, &mut row.out);
    row.history.append(&row.out);
    Ok(())
}
