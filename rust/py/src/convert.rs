//! Python values <-> config values (YAML), and coordinates <-> numpy arrays.

use cdpr::robot::{checked_point, to_coords, Aabb};
use cdpr::Vec3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_norway::{Mapping, Value};

use crate::errors::{config_err, ConfigError};

/// Python object -> YAML value, keeping NaN/inf so validation can name the field; an
/// error names the path of the value at fault (`trajectories.spiral.j_max`,
/// `obstacles[0].min[1]`). Tested in tests/test_bad_input.py.
///
/// Not `pythonize::depythonize` (0.30, the release for pyo3 0.30): it passes NaN on as
/// well, but it refuses numpy arrays and numpy integer, bool and float32 scalars (none of
/// them a list, `int`, `bool` or `float`), which overrides built with numpy hold, and its
/// errors name no path.
pub(crate) fn to_value(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.cast::<PyInt>().is_ok() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
    }
    if obj.cast::<PyFloat>().is_ok() {
        return Ok(Value::from(obj.extract::<f64>()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = Mapping::new();
        for (k, v) in d.iter() {
            let key: String =
                k.extract().map_err(|_| ConfigError::new_err(format!("`{path}`: keys must be strings, got {k}")))?;
            let child = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            map.insert(Value::String(key), to_value(&v, &child)?);
        }
        return Ok(Value::Mapping(map));
    }
    // numpy scalars and arrays, tuples, lists: anything with tolist() or iterable.
    if obj.hasattr("tolist")? && obj.cast::<PyList>().is_err() {
        return to_value(&obj.call_method0("tolist")?, path);
    }
    if obj.cast::<PyList>().is_ok() || obj.cast::<PyTuple>().is_ok() {
        let mut seq = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            seq.push(to_value(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(Value::Sequence(seq));
    }
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(Value::from(x));
    }
    Err(ConfigError::new_err(format!("`{path}`: cannot use a value of type {} in a config", obj.get_type().name()?)))
}

/// YAML value -> Python object.
pub(crate) fn from_value<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Sequence(seq) => {
            let list = PyList::empty(py);
            for item in seq {
                list.append(from_value(py, item)?)?;
            }
            list.into_any()
        }
        Value::Mapping(map) => {
            let dict = PyDict::new(py);
            for (k, item) in map {
                dict.set_item(from_value(py, k)?, from_value(py, item)?)?;
            }
            dict.into_any()
        }
        Value::Tagged(t) => from_value(py, &t.value)?,
    })
}

/// A point argument `what` in robot coordinates (checked by the core), in 3D.
pub(crate) fn vec3_from(py_coords: &[f64], dof: usize, what: &str) -> PyResult<Vec3> {
    checked_point(py_coords, dof, what).map_err(config_err)
}

pub(crate) fn rows<'py>(py: Python<'py>, points: &[Vec3], dof: usize) -> Bound<'py, PyArray2<f64>> {
    let mut flat = Vec::with_capacity(points.len() * dof);
    for p in points {
        flat.extend(to_coords(p, dof));
    }
    Array2::from_shape_vec((points.len(), dof), flat).expect("shape matches data").into_pyarray(py)
}

pub(crate) fn box_array<'py>(py: Python<'py>, b: &Aabb, dof: usize) -> Bound<'py, PyArray2<f64>> {
    rows(py, &[b.min, b.max], dof)
}

/// What `__reduce__` returns: what to call, with which arguments, and the state bytes
/// given to `__setstate__` then.
pub(crate) type Reduced<'py, Args> = (Bound<'py, PyAny>, Args, Bound<'py, PyBytes>);
