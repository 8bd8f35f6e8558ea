//! `workspace_map`: every check on a grid over a robot's workspace.

use std::sync::Arc;

use cdpr::workspace::{self, FeasibilityMethod, Grid, AXIS_NAMES};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArray1, PyArrayDyn};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{config_err, guard};
use crate::robot::PyRobot;

/// Every check on a grid over `robot`'s workspace (cdpr::workspace): a dict of the grid
/// axes, their coordinates and one array (grid shape) per quantity. `plane` = (axis name,
/// value) maps one plane of a spatial robot. `progress(done, total)` is called from time
/// to time; an exception it raises stops the work and propagates.
#[pyfunction]
#[pyo3(signature = (robot, resolution, plane=None, method="hyperplane", progress=None))]
pub(crate) fn workspace_map<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    resolution: f64,
    plane: Option<(String, f64)>,
    method: &str,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let plane = match plane {
            None => None,
            Some((name, value)) => Some((workspace::plane_axis(&name).map_err(config_err)?, value)),
        };
        let grid = Grid::new(&robot.inner, resolution, plane).map_err(config_err)?;
        let method = FeasibilityMethod::parse_for(method, &robot.inner).map_err(config_err)?;
        let callback = progress.map(Bound::unbind);
        let mut failure: Option<PyErr> = None;
        let inner = Arc::clone(&robot.inner);
        let result = py.detach(|| {
            let mut report = |done: usize, total: usize| -> bool {
                Python::attach(|py| {
                    let outcome = py.check_signals().and_then(|()| match &callback {
                        Some(cb) => cb.call1(py, (done, total)).map(|_| ()),
                        None => Ok(()),
                    });
                    outcome.map_err(|e| failure = Some(e)).is_ok()
                })
            };
            workspace::analyze(&inner, grid, method, &mut report)
        });
        if let Some(e) = failure {
            return Err(e);
        }
        let map = result.map_err(|e| PyRuntimeError::new_err(e.to_string()))?.expect("only a failed callback cancels");
        let shape = map.grid.shape();
        let dict = PyDict::new(py);
        let names: Vec<&str> = map.grid.axes.iter().map(|a| AXIS_NAMES[*a]).collect();
        dict.set_item("axes", names)?;
        let coords: Vec<Bound<'py, PyArray1<f64>>> =
            map.grid.coordinates.iter().map(|c| PyArray1::from_slice(py, c)).collect();
        dict.set_item("coordinates", coords)?;
        let floats = |v: Vec<f64>| -> Bound<'py, PyArrayDyn<f64>> {
            ArrayD::from_shape_vec(IxDyn(&shape), v).expect("grid shape").into_pyarray(py)
        };
        let flags = |v: Vec<bool>| -> Bound<'py, PyArrayDyn<bool>> {
            ArrayD::from_shape_vec(IxDyn(&shape), v).expect("grid shape").into_pyarray(py)
        };
        dict.set_item("wrench_feasible", flags(map.wrench_feasible))?;
        dict.set_item("capacity_margin", floats(map.capacity_margin))?;
        dict.set_item("interference_free", flags(map.interference_free))?;
        dict.set_item("min_cable_distance", floats(map.min_cable_distance))?;
        dict.set_item("collision_free", flags(map.collision_free))?;
        dict.set_item("stiffness", floats(map.stiffness))?;
        Ok(dict)
    })
}
