//! Python exceptions of the binding, the panic guard every entry runs in, and the
//! conversion of each core error type to the Python exception users catch.

use cdpr::control::ControlError;
use cdpr::group::GroupError;
use cdpr::{BatchError, ConfigError as CoreConfigError, EnvError, SnapshotError};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _core,
    ConfigError,
    PyValueError,
    "An invalid robot or environment configuration; the message names the field."
);
create_exception!(
    _core,
    EnvStateError,
    PyRuntimeError,
    "An env method called in the wrong state (step before reset, step after the episode ended)."
);

create_exception!(
    _core,
    InternalError,
    PyRuntimeError,
    "A bug in marl: the core panicked. The call had no effect you can rely on; please report it."
);

/// Run a binding entry, turning a Rust panic into `InternalError` (an `Exception`; pyo3's
/// own `PanicException` derives from `BaseException`, which `except Exception` misses).
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(InternalError::new_err(format!("internal error in the marl core (please report it): {message}")))
        }
    }
}

/// Panic inside a guarded entry (for the test that the guard holds).
#[pyfunction]
pub(crate) fn _force_panic() -> PyResult<()> {
    guard(|| panic!("forced by _force_panic"))
}

pub(crate) fn config_err(e: CoreConfigError) -> PyErr {
    ConfigError::new_err(e.to_string())
}

pub(crate) fn env_err(e: EnvError) -> PyErr {
    env_err_in("", e)
}

/// `e` as a Python exception whose message starts with `context`.
pub(crate) fn env_err_in(context: &str, e: EnvError) -> PyErr {
    let message = format!("{context}{e}");
    match e {
        EnvError::Config(_) | EnvError::Infeasible(_) => ConfigError::new_err(message),
        EnvError::NotReset | EnvError::EpisodeOver => EnvStateError::new_err(message),
        EnvError::ActionCount { .. } | EnvError::NonFiniteAction { .. } => PyValueError::new_err(message),
    }
}

/// A batch error, naming the env (and, for actions, the agent) at fault.
pub(crate) fn batch_err(e: BatchError) -> PyErr {
    batch_err_in("", e)
}

/// `batch_err` with a message that starts with `context`.
pub(crate) fn batch_err_in(context: &str, e: BatchError) -> PyErr {
    match (e.env, e.source) {
        (Some(env), EnvError::NonFiniteAction { cable, value }) => {
            PyValueError::new_err(format!("{context}action of env {env}, agent cable_{cable} is not finite ({value})"))
        }
        (Some(env), source) => env_err_in(&format!("{context}env {env}: "), source),
        (None, source) => env_err_in(context, source),
    }
}

/// A snapshot that cannot be restored (another version, damaged, another env's) is bad
/// input: ValueError; failing to write one is a RuntimeError.
pub(crate) fn snapshot_err(e: SnapshotError) -> PyErr {
    match e {
        SnapshotError::Encode(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub(crate) fn control_err(e: ControlError) -> PyErr {
    match e {
        ControlError::Config(c) => config_err(c),
        ControlError::Measurement(msg) => PyValueError::new_err(msg),
    }
}

/// A group error, naming the batch (and env, and agent) at fault.
pub(crate) fn group_err(e: GroupError) -> PyErr {
    match e {
        GroupError::Config(c) => config_err(c),
        GroupError::Batch { member, source } => batch_err_in(&format!("batch {member}: "), source),
        GroupError::Control { .. } => PyValueError::new_err(e.to_string()),
    }
}
