//! The single env's info outputs (the fields the table marks `info`) as fresh Python
//! objects, for the infos the Python envs hand out every step. Converting them here costs
//! a fraction of what per-element numpy calls cost in Python, which was more than the
//! step itself (benchmarks/RESULTS.md, "Per-step infos built in the binding").

use cdpr::outputs::{FieldData, OutputField, Shape};
use cdpr::BatchOutputs;
use numpy::PyArray1;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString};

/// The info fields' names as interned Python strings, made once per env, in table order:
/// a string keeps its hash, so setting it in a dict does not hash it again.
pub(crate) struct InfoKeys(Vec<Py<PyString>>);

impl InfoKeys {
    pub(crate) fn new(py: Python<'_>, outputs: &BatchOutputs) -> Self {
        Self(info_fields(outputs).map(|(f, _)| PyString::intern(py, f.name).unbind()).collect())
    }

    /// The info fields of `outputs` with their data and keys.
    fn fields<'a>(
        &'a self,
        py: Python<'a>,
        outputs: &'a BatchOutputs,
    ) -> impl Iterator<Item = (&'static OutputField, FieldData<'a>, &'a Bound<'a, PyString>)> {
        info_fields(outputs).zip(&self.0).map(move |((f, data), key)| (f, data, key.bind(py)))
    }
}

/// The fields of `outputs` the table marks `info`, in table order.
fn info_fields(outputs: &BatchOutputs) -> impl Iterator<Item = (&'static OutputField, FieldData<'_>)> {
    outputs.fields().filter(|(f, _)| f.info)
}

/// One value of a buffer as a Python float or bool (what numpy's `item` and `tolist`
/// give: float32 widens exactly).
fn item<'py>(py: Python<'py>, data: &FieldData<'_>, i: usize) -> PyResult<Bound<'py, PyAny>> {
    Ok(match data {
        FieldData::F64(d) => d[i].into_pyobject(py)?.into_any(),
        FieldData::F32(d) => f64::from(d[i]).into_pyobject(py)?.into_any(),
        FieldData::Bool(d) => PyBool::new(py, d[i]).to_owned().into_any(),
    })
}

/// A copy of one env's entries of a buffer, seen with `shape` and `strides` (elements;
/// those of `Shape::view`), as a new numpy array of the buffer's dtype. Info fields are
/// 1-D (points and per-cable values); numpy fills its own memory, which costs less than
/// handing it a Rust array.
fn array<'py>(py: Python<'py>, name: &str, data: &FieldData<'_>, shape: &[usize], strides: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let (&[len], &[step]) = (shape, strides) else {
        return Err(PyRuntimeError::new_err(format!("info output `{name}` has shape {shape:?}: only 1-D infos are converted")));
    };
    Ok(match data {
        FieldData::F64(d) => PyArray1::from_iter(py, d.iter().step_by(step).take(len).copied()).into_any(),
        FieldData::F32(d) => PyArray1::from_iter(py, d.iter().step_by(step).take(len).copied()).into_any(),
        FieldData::Bool(d) => PyArray1::from_iter(py, d.iter().step_by(step).take(len).copied()).into_any(),
    })
}

/// Set copies of the info outputs into `into`: arrays for per-cable and point fields (as
/// the views of `Env.buffers()` show them), Python scalars for scalar ones; only the
/// robot-wide ones unless `cables`.
pub(crate) fn copy_infos(
    into: &Bound<'_, PyDict>,
    outputs: &BatchOutputs,
    keys: &InfoKeys,
    cables: bool,
) -> PyResult<()> {
    let py = into.py();
    let dims = outputs.dims();
    for (field, data, key) in keys.fields(py, outputs) {
        if !cables && field.shape == Shape::Cable {
            continue;
        }
        let value = match field.shape {
            Shape::Scalar => item(py, &data, 0)?,
            shape => {
                let (shape, strides) = shape.view(&dims);
                array(py, field.name, &data, &shape, &strides)?
            }
        };
        into.set_item(key, value)?;
    }
    Ok(())
}

/// One dict per cable of `cables`: a copy of `template` with that cable's per-cable info
/// outputs (Python floats and bools) and its entry of every `(key, values)` of `extra`
/// (`values`: one per cable) set.
pub(crate) fn cable_infos<'py>(
    template: &Bound<'py, PyDict>,
    extra: &[(Bound<'py, PyString>, Bound<'py, PyList>)],
    outputs: &BatchOutputs,
    keys: &InfoKeys,
    cables: &[usize],
) -> PyResult<Bound<'py, PyList>> {
    let py = template.py();
    let fields: Vec<_> = keys.fields(py, outputs).filter(|(f, _, _)| f.shape == Shape::Cable).collect();
    let infos = PyList::empty(py);
    for &k in cables {
        let info = template.copy()?;
        for (_, data, key) in &fields {
            info.set_item(*key, item(py, data, k)?)?;
        }
        for (key, values) in extra {
            info.set_item(key, values.get_item(k)?)?;
        }
        infos.append(info)?;
    }
    Ok(infos)
}
