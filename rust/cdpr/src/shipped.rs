//! The robot configs shipped with the library, compiled in so that they are available
//! however the package is installed. The YAML files under `configs/robots/` are the
//! source; each documents the choices the thesis leaves open.

use std::path::{Path, PathBuf};

use crate::config::RobotConfig;
use crate::error::ConfigError;

/// (name, YAML text) of every shipped robot.
pub const ROBOTS: [(&str, &str); 4] = [
    ("cdpr4", include_str!("../../../configs/robots/cdpr4.yaml")),
    ("cdpr8", include_str!("../../../configs/robots/cdpr8.yaml")),
    ("cdpr8_crossed", include_str!("../../../configs/robots/cdpr8_crossed.yaml")),
    ("cdpr12", include_str!("../../../configs/robots/cdpr12.yaml")),
];

/// Names of the shipped robots.
pub fn names() -> Vec<&'static str> {
    ROBOTS.iter().map(|(name, _)| *name).collect()
}

/// YAML text of a shipped robot.
pub fn yaml(name: &str) -> Result<&'static str, ConfigError> {
    ROBOTS.iter().find(|(n, _)| *n == name).map(|(_, text)| *text).ok_or_else(|| {
        ConfigError::new(
            "robot",
            format!("unknown robot {name:?}; shipped robots are {}, or pass a path to a YAML file", names().join(", ")),
        )
    })
}

/// Load a shipped robot's config with optional overrides.
pub fn load(name: &str, overrides: Option<&serde_norway::Value>) -> Result<RobotConfig, ConfigError> {
    RobotConfig::from_yaml_str(yaml(name)?, overrides)
}

/// Whether `source` names a YAML file rather than a shipped robot: it ends in `.yaml` or
/// `.yml`, or holds a path separator.
pub fn is_path(source: &str) -> bool {
    source.ends_with(".yaml") || source.ends_with(".yml") || source.contains(std::path::MAIN_SEPARATOR)
}

/// A robot's config from `source`, a shipped robot's name or a YAML file's path (see
/// [`is_path`]), with optional overrides; for a file, also its folder (where the config's
/// relative paths, such as recorded tracks, are read from). The error's message names the
/// source.
pub fn load_source(
    source: &str,
    overrides: Option<&serde_norway::Value>,
) -> Result<(RobotConfig, Option<PathBuf>), SourceError> {
    if !is_path(source) {
        let config = load(source, overrides).map_err(|e| SourceError(format!("robot {source:?}: {e}")))?;
        return Ok((config, None));
    }
    let path = Path::new(source);
    let text = std::fs::read_to_string(path).map_err(|e| SourceError(format!("`robot`: cannot read {source}: {e}")))?;
    let config = RobotConfig::from_yaml_str(&text, overrides).map_err(|e| SourceError(format!("{source}: {e}")))?;
    Ok((config, path.parent().map(Path::to_path_buf)))
}

/// A robot source that could not be loaded; its message names the source.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceError(pub String);

impl std::fmt::Display for SourceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SourceError {}
