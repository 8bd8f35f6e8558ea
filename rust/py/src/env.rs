//! `Env`: one robot following one trajectory.

use std::sync::Arc;

use cdpr::{Env, EnvOptions};
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::batch::output_views;
use crate::convert::Reduced;
use crate::errors::{config_err, env_err, guard, snapshot_err};
use crate::robot::PyRobot;

/// One robot following one trajectory (see `cdpr::env`): its outputs are a batch's row.
/// Pickled (and copied) as its constructor's arguments and its state (`cdpr::snapshot`).
#[pyclass(name = "Env", module = "marl._core")]
pub(crate) struct PyEnv {
    inner: Env,
    robot: Py<PyRobot>,
}

/// The arguments of `Env(...)`, in order.
pub(crate) type EnvArgs = (Py<PyRobot>, &'static str, &'static str, usize, u64);

#[pymethods]
impl PyEnv {
    #[new]
    #[pyo3(signature = (robot, reward_mode, trajectory, max_cycles, seed))]
    fn new(
        robot: Bound<'_, PyRobot>,
        reward_mode: &str,
        trajectory: &str,
        max_cycles: i64,
        seed: u64,
    ) -> PyResult<Self> {
        guard(|| {
            let options = EnvOptions::parse(reward_mode, trajectory, max_cycles, seed).map_err(config_err)?;
            let r = robot.get();
            let inner = Env::new(Arc::clone(&r.inner), options, r.config_dir.as_deref()).map_err(env_err)?;
            Ok(Self { inner, robot: robot.unbind() })
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py, EnvArgs>> {
        guard(|| {
            let py = slf.py();
            let this = slf.borrow();
            let state = this.inner.save_state().map_err(snapshot_err)?;
            let o = this.inner.options();
            let args = (this.robot.clone_ref(py), o.reward_mode.name(), o.trajectory.name(), o.max_cycles, o.seed);
            Ok((slf.get_type().into_any(), args, PyBytes::new(py, &state)))
        })
    }

    /// Continue from the state bytes of `__reduce__` (ValueError for bytes of another
    /// env or version, or damaged ones; the env is then unchanged).
    fn __setstate__(&mut self, state: &[u8]) -> PyResult<()> {
        guard(|| self.inner.restore_state(state).map_err(snapshot_err))
    }

    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<u64>) -> PyResult<()> {
        guard(|| self.inner.reset(seed).map(|_| ()).map_err(env_err))
    }

    /// Step with one normalised action per cable (float64, shape (n,)).
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        guard(|| {
            let actions = actions.as_slice()?;
            let inner = &mut self.inner;
            py.detach(|| inner.step(actions).map(|_| ())).map_err(env_err)
        })
    }

    /// Zero-copy numpy views of the outputs, by name, shaped as one row of
    /// `Batch.buffers()`; overwritten in place by every reset and step.
    fn buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| output_views(slf.as_any(), slf.borrow().inner.buffers(), false))
    }

    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }
    #[getter]
    fn episode_length(&self) -> usize {
        self.inner.episode_length()
    }
    #[getter]
    fn max_cycles(&self) -> usize {
        self.inner.options().max_cycles
    }
    #[setter]
    fn set_max_cycles(&mut self, value: i64) -> PyResult<()> {
        guard(|| {
            let max_cycles = cdpr::env::parse_max_cycles(value).map_err(config_err)?;
            self.inner.set_max_cycles(max_cycles).map_err(env_err)
        })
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
