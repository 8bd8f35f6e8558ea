//! `Batch` and `BatchGroup`, and the zero-copy numpy views of their output buffers
//! (which the single `Env`, a batch's row, shares).

use std::sync::Arc;

use cdpr::group::BatchGroup;
use cdpr::outputs::FieldData;
use cdpr::{Batch, BatchOptions, BatchOutputs, EnvOptions};
use numpy::ndarray::{ArrayView, IxDyn, ShapeBuilder};
use numpy::{Element, IntoPyArray, PyArray1, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use crate::control::new_pid;
use crate::convert::Reduced;
use crate::errors::{batch_err, config_err, env_err, group_err, guard, snapshot_err};
use crate::robot::PyRobot;

/// A numpy array viewing `data` (no copy) with the given shape and element strides,
/// kept alive by `owner`.
///
/// SAFETY (for callers): `data` must be a buffer of `owner` that is never reallocated
/// while `owner` lives (the outputs are allocated once, in `Batch::new` and `Env::new`).
pub(crate) unsafe fn view<'py, T: Element>(
    owner: &Bound<'py, PyAny>,
    name: &str,
    data: &[T],
    shape: &[usize],
    strides: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let array = ArrayView::from_shape(IxDyn(shape).strides(IxDyn(strides)), data)
        .map_err(|e| PyRuntimeError::new_err(format!("output `{name}`: cannot view its buffer as {shape:?}: {e}")))?;
    Ok(unsafe { PyArrayDyn::borrow_from_array(&array, owner.clone()) })
}

/// Zero-copy views of every buffer of `outputs` (owned by `owner`), by output name:
/// `[num_envs, ...]`, or one env's row without the env axis (`env_axis` false, the
/// single env).
pub(crate) fn output_views<'py>(
    owner: &Bound<'py, PyAny>,
    outputs: &BatchOutputs,
    env_axis: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(owner.py());
    let dims = outputs.dims();
    for (field, data) in outputs.fields() {
        let (mut shape, mut strides) = field.shape.view(&dims);
        if env_axis {
            shape.insert(0, outputs.num_envs());
            strides.insert(0, field.shape.width(&dims));
        }
        // SAFETY: every buffer is one the batch or env `owner` holds (see `view`).
        let array = unsafe {
            match data {
                FieldData::F32(d) => view(owner, field.name, d, &shape, &strides)?.into_any(),
                FieldData::F64(d) => view(owner, field.name, d, &shape, &strides)?.into_any(),
                FieldData::Bool(d) => view(owner, field.name, d, &shape, &strides)?.into_any(),
            }
        };
        dict.set_item(field.name, array)?;
    }
    Ok(dict)
}

/// Many robots of one configuration stepped together (see `cdpr::batch`). Pickled (and
/// copied) as its constructor's arguments and its state (`cdpr::snapshot`).
#[pyclass(name = "Batch", module = "marl._core")]
pub(crate) struct PyBatch {
    inner: Batch,
    robot: Py<PyRobot>,
}

/// The arguments of `Batch(...)`, in order.
pub(crate) type BatchArgs = (Py<PyRobot>, &'static str, &'static str, usize, u64, usize, bool, Option<usize>);

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (robot, reward_mode, trajectory, max_cycles, seed, num_envs, auto_reset=true, num_threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        robot: Bound<'_, PyRobot>,
        reward_mode: &str,
        trajectory: &str,
        max_cycles: i64,
        seed: u64,
        num_envs: usize,
        auto_reset: bool,
        num_threads: Option<usize>,
    ) -> PyResult<Self> {
        guard(|| {
            let options = EnvOptions::parse(reward_mode, trajectory, max_cycles, seed).map_err(config_err)?;
            let batch = BatchOptions { num_envs, auto_reset, num_threads };
            let r = robot.get();
            let inner = Batch::new(Arc::clone(&r.inner), options, batch, r.config_dir.as_deref()).map_err(env_err)?;
            Ok(Self { inner, robot: robot.unbind() })
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py, BatchArgs>> {
        guard(|| {
            let py = slf.py();
            let this = slf.borrow();
            let inner = &this.inner;
            let state = py.detach(|| inner.save_state()).map_err(snapshot_err)?;
            let (o, b) = (this.inner.options(), this.inner.batch_options());
            let args = (
                this.robot.clone_ref(py),
                o.reward_mode.name(),
                o.trajectory.name(),
                o.max_cycles,
                o.seed,
                b.num_envs,
                b.auto_reset,
                b.num_threads,
            );
            Ok((slf.get_type().into_any(), args, PyBytes::new(py, &state)))
        })
    }

    /// Continue from the state bytes of `__reduce__` (ValueError for bytes of another
    /// batch or version, or damaged ones; the batch is then unchanged).
    fn __setstate__(&mut self, py: Python<'_>, state: &[u8]) -> PyResult<()> {
        guard(|| {
            let inner = &mut self.inner;
            py.detach(|| inner.restore_state(state)).map_err(snapshot_err)
        })
    }

    /// Reset every env (env i reseeded with env_seed(seed, i) when a seed is given).
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        guard(|| {
            let inner = &mut self.inner;
            py.detach(|| inner.reset(seed).map(|_| ())).map_err(batch_err)
        })
    }

    /// Reset the envs where `mask` (bool, shape (num_envs,)) is true.
    #[pyo3(signature = (mask, seed=None))]
    fn reset_envs(&mut self, py: Python<'_>, mask: PyReadonlyArray1<'_, bool>, seed: Option<u64>) -> PyResult<()> {
        guard(|| {
            let mask = mask.as_slice()?;
            let inner = &mut self.inner;
            py.detach(|| inner.reset_envs(mask, seed).map(|_| ())).map_err(batch_err)
        })
    }

    /// Step every env with float32 actions of shape (num_envs, n_cables), C-contiguous.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
        guard(|| {
            let expected = [self.inner.num_envs(), self.inner.robot().n_cables()];
            if actions.shape() != expected {
                return Err(PyValueError::new_err(format!(
                    "actions must have shape (num_envs, n_cables) = ({}, {}), got {:?}",
                    expected[0],
                    expected[1],
                    actions.shape()
                )));
            }
            let actions = actions.as_slice()?;
            let inner = &mut self.inner;
            py.detach(|| inner.step(actions).map(|_| ())).map_err(batch_err)
        })
    }

    /// Zero-copy numpy views of the output buffers, by name; overwritten in place by
    /// every reset and step.
    fn buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| output_views(slf.as_any(), slf.borrow().inner.outputs(), true))
    }

    /// Zero-copy views of the final outputs of the envs' last episodes (auto_reset
    /// batches), or None.
    fn final_buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyDict>>> {
        guard(|| {
            let this = slf.borrow();
            this.inner.final_outputs().map(|f| output_views(slf.as_any(), f, true)).transpose()
        })
    }

    /// Steps taken in each env's current episode.
    fn steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_iter(py, self.inner.envs().iter().map(|e| e.steps() as u64))
    }
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    #[getter]
    fn auto_reset(&self) -> bool {
        self.inner.batch_options().auto_reset
    }
    #[getter]
    fn episode_length(&self) -> usize {
        self.inner.episode_length()
    }
    #[getter]
    fn max_cycles(&self) -> usize {
        self.inner.options().max_cycles
    }
    #[getter]
    fn trajectory(&self) -> &'static str {
        self.inner.options().trajectory.name()
    }
    #[getter]
    fn reward_mode(&self) -> &'static str {
        self.inner.options().reward_mode.name()
    }
}

/// Batches of different robots and trajectories stepped together, each row driven by its
/// PID in the core or by given actions (see `cdpr::group`): the evaluation harness.
#[pyclass(name = "BatchGroup", module = "marl._core")]
pub(crate) struct PyBatchGroup {
    inner: BatchGroup,
}

#[pymethods]
impl PyBatchGroup {
    /// An empty group whose batches record the outputs named in `record` after every step.
    #[new]
    #[pyo3(signature = (record=Vec::new()))]
    fn new(record: Vec<String>) -> PyResult<Self> {
        guard(|| {
            let names: Vec<&str> = record.iter().map(String::as_str).collect();
            Ok(Self { inner: BatchGroup::new(&names).map_err(group_err)? })
        })
    }

    /// Add a batch of `num_envs` envs of `robot` (no auto-reset); with `pid`, one
    /// `(overrides or None, seed)` per env: the PID that drives it. Returns its index.
    #[pyo3(signature = (robot, reward_mode, trajectory, max_cycles, num_envs, pid=None))]
    fn add(
        &mut self,
        robot: &PyRobot,
        reward_mode: &str,
        trajectory: &str,
        max_cycles: i64,
        num_envs: usize,
        pid: Option<Vec<(Option<Bound<'_, PyDict>>, u64)>>,
    ) -> PyResult<usize> {
        guard(|| {
            let options = EnvOptions::parse(reward_mode, trajectory, max_cycles, 0).map_err(config_err)?;
            let pids = pid
                .map(|rows| rows.iter().map(|(overrides, seed)| new_pid(robot, overrides.as_ref(), *seed)).collect())
                .transpose()?;
            let robot_dir = robot.config_dir.as_deref();
            self.inner.add(Arc::clone(&robot.inner), options, num_envs, pids, robot_dir).map_err(group_err)
        })
    }

    /// Reset env i of batch k with exactly `seeds[k][i]`, and every PID.
    fn reset(&mut self, py: Python<'_>, seeds: Vec<Vec<u64>>) -> PyResult<()> {
        guard(|| {
            let seeds: Vec<&[u64]> = seeds.iter().map(Vec::as_slice).collect();
            let inner = &mut self.inner;
            py.detach(|| inner.reset(&seeds)).map_err(group_err)
        })
    }

    /// Step every running env of every batch: `actions[k]` is None for a batch driven by
    /// its PIDs, else float64 actions of shape (num_envs, n_cables), C-contiguous.
    /// Returns how many envs are still running.
    fn step(&mut self, py: Python<'_>, actions: Vec<Option<PyReadonlyArray2<'_, f64>>>) -> PyResult<usize> {
        guard(|| {
            let given =
                actions.iter().map(|a| a.as_ref().map(|a| a.as_slice()).transpose()).collect::<Result<Vec<_>, _>>()?;
            let inner = &mut self.inner;
            py.detach(|| inner.step(&given)).map_err(group_err)
        })
    }

    /// Zero-copy numpy views of batch `member`'s output buffers, by name (as
    /// `Batch.buffers()`); overwritten in place by every reset and step.
    fn buffers<'py>(slf: &Bound<'py, Self>, member: usize) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let this = slf.borrow();
            let batch = this.inner.member(member).map_err(group_err)?;
            output_views(slf.as_any(), batch.outputs(), true)
        })
    }

    /// Run every running env of every batch with PIDs to the end of its episode, one
    /// task per env (the other batches do not move). Releases the GIL.
    fn run_pid_episodes(&mut self, py: Python<'_>) -> PyResult<()> {
        guard(|| {
            let inner = &mut self.inner;
            py.detach(|| inner.run_pid_episodes()).map_err(group_err)
        })
    }

    /// What each env of batch `member` recorded since its reset: by output name, one
    /// array (steps, ...) per env (copies), its episode's steps so far.
    fn history<'py>(&self, py: Python<'py>, member: usize) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let dims = self.inner.member(member).map_err(group_err)?.outputs().dims();
            let histories = self.inner.histories(member);
            let dict = PyDict::new(py);
            let Some(first) = histories.first() else { return Ok(dict) };
            let lists: Vec<_> = first.fields().map(|_| PyList::empty(py)).collect();
            for history in histories {
                for ((field, data), list) in history.fields().zip(&lists) {
                    let (mut shape, mut strides) = field.shape.view(&dims);
                    shape.insert(0, history.steps());
                    strides.insert(0, field.shape.width(&dims));
                    let array = match data {
                        FieldData::F32(d) => owned_array(py, field.name, d, &shape, &strides)?.into_any(),
                        FieldData::F64(d) => owned_array(py, field.name, d, &shape, &strides)?.into_any(),
                        FieldData::Bool(d) => owned_array(py, field.name, d, &shape, &strides)?.into_any(),
                    };
                    list.append(array)?;
                }
            }
            for ((field, _), list) in first.fields().zip(lists) {
                dict.set_item(field.name, list)?;
            }
            Ok(dict)
        })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}

/// A numpy array holding a copy of `data` seen with the given shape and element strides.
pub(crate) fn owned_array<'py, T: Element + Clone>(
    py: Python<'py>,
    name: &str,
    data: &[T],
    shape: &[usize],
    strides: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let array = ArrayView::from_shape(IxDyn(shape).strides(IxDyn(strides)), data)
        .map_err(|e| PyRuntimeError::new_err(format!("history of `{name}`: cannot view it as {shape:?}: {e}")))?;
    Ok(array.to_owned().into_pyarray(py))
}
