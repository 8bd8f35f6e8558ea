//! The robot configs shipped with the library, compiled in so that they are available
//! however the package is installed. The YAML files under `configs/robots/` are the
//! source; each documents the choices the thesis leaves open.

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
