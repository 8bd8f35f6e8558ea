//! State snapshots of envs and batches: what they carry from one step to the next, as
//! bytes, restored into an env or batch built from the same robot and options (the
//! binding pickles and copies envs this way; docs/scaling.md).
//!
//! A snapshot holds what the robot and options do not determine: the RNG streams,
//! the episode's draw, its cable failures (its physical robot as config YAML), the end effector and winches,
//! where the trajectory is, the histories the observations and rewards need, the
//! episode's phase and the outputs of the last reset or step. What is built from the
//! robot (paths, collision and wrench models, scratch) is rebuilt, not stored, so a
//! restored env continues bit-identically and a snapshot stays small.
//!
//! Encoding: [`MAGIC`], the format version (u32, little endian), the CRC-32 of the
//! payload (u32, little endian), then the payload in postcard (floats as their IEEE bits).
//! A blob of another format version, a damaged one, or one of another robot or options is
//! refused with a [`SnapshotError`], and the env is left unchanged.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::RobotConfig;
use crate::robot::Robot;

/// First bytes of every snapshot.
pub const MAGIC: [u8; 8] = *b"marlstat";

/// Version of the snapshot layout; bump it whenever a snapshot type changes.
pub const FORMAT_VERSION: u32 = 5;

const HEADER_LEN: usize = MAGIC.len() + 8;

/// Why a snapshot could not be written or restored.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum SnapshotError {
    #[error("not a marl state snapshot (it lacks the snapshot header)")]
    NotASnapshot,
    #[error(
        "state snapshot of format version {found}, but this marl reads version {expected}: \
         restore it with the marl version that saved it"
    )]
    Version { found: u32, expected: u32 },
    #[error("the state snapshot is corrupted: {0}")]
    Corrupted(String),
    #[error("the state snapshot does not fit this env: {0}")]
    Mismatch(String),
    #[error("cannot save the state: {0}")]
    Encode(String),
}

/// `payload` behind the snapshot header.
pub(crate) fn encode<T: Serialize>(payload: &T) -> Result<Vec<u8>, SnapshotError> {
    let body = postcard::to_stdvec(payload).map_err(|e| SnapshotError::Encode(e.to_string()))?;
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// The payload of a snapshot written by [`encode`], after checking its header and checksum.
pub(crate) fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, SnapshotError> {
    if bytes.get(..MAGIC.len()) != Some(&MAGIC[..]) {
        return Err(SnapshotError::NotASnapshot);
    }
    let word = |at: usize| bytes.get(at..at + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    let (Some(version), Some(checksum)) = (word(MAGIC.len()), word(MAGIC.len() + 4)) else {
        return Err(SnapshotError::Corrupted("it ends inside its header".into()));
    };
    if version != FORMAT_VERSION {
        return Err(SnapshotError::Version { found: version, expected: FORMAT_VERSION });
    }
    let body = &bytes[HEADER_LEN..];
    if crc32fast::hash(body) != checksum {
        return Err(SnapshotError::Corrupted("its checksum does not match (bytes changed or cut off)".into()));
    }
    let (payload, rest) = postcard::take_from_bytes(body).map_err(|e| SnapshotError::Corrupted(e.to_string()))?;
    if !rest.is_empty() {
        return Err(SnapshotError::Corrupted(format!("{} bytes follow its end", rest.len())));
    }
    Ok(payload)
}

/// Which robot a snapshot was taken with: its name and a checksum of its validated
/// config (overrides change the config, not the name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct RobotId {
    name: String,
    /// CRC-32 of the config as YAML.
    config: u32,
}

impl RobotId {
    pub(crate) fn of(robot: &Robot) -> Result<Self, SnapshotError> {
        Ok(Self { name: robot.config.name.clone(), config: crc32fast::hash(config_yaml(&robot.config)?.as_bytes()) })
    }

    /// Refuse a snapshot taken with another robot than `self` (the one restoring it).
    pub(crate) fn check(&self, saved: &RobotId) -> Result<(), SnapshotError> {
        if saved.name != self.name {
            return Err(SnapshotError::Mismatch(format!(
                "it was saved with robot {:?}, this one has {:?}",
                saved.name, self.name
            )));
        }
        if saved.config != self.config {
            return Err(SnapshotError::Mismatch(format!(
                "it was saved with another configuration of robot {:?} (other overrides or file contents)",
                self.name
            )));
        }
        Ok(())
    }
}

/// What an env or batch was built from, recorded so that a snapshot is only restored into
/// one of the same robot (config included), reward mode and trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Setup {
    robot: RobotId,
    reward_mode: String,
    trajectory: String,
}

impl Setup {
    pub(crate) fn of(robot: &Robot, options: &crate::EnvOptions) -> Result<Self, SnapshotError> {
        Ok(Self {
            robot: RobotId::of(robot)?,
            reward_mode: options.reward_mode.name().to_string(),
            trajectory: options.trajectory.name().to_string(),
        })
    }

    /// Refuse a snapshot taken with another setup than `self` (the env restoring it).
    pub(crate) fn check(&self, saved: &Setup) -> Result<(), SnapshotError> {
        self.robot.check(&saved.robot)?;
        let differs = |what: &str, saved: &str, here: &str| {
            Err(SnapshotError::Mismatch(format!("it was saved with {what} {saved:?}, this env has {here:?}")))
        };
        if saved.reward_mode != self.reward_mode {
            return differs("reward mode", &saved.reward_mode, &self.reward_mode);
        }
        if saved.trajectory != self.trajectory {
            return differs("trajectory", &saved.trajectory, &self.trajectory);
        }
        Ok(())
    }
}

/// A robot config as YAML (floats written shortest-exact, so they read back bit for bit).
pub(crate) fn config_yaml(config: &RobotConfig) -> Result<String, SnapshotError> {
    serde_norway::to_string(config).map_err(|e| SnapshotError::Encode(format!("robot config: {e}")))
}

/// Refuse a stored sequence of the wrong length (`what` names it).
pub(crate) fn check_len(what: &str, len: usize, expected: usize) -> Result<(), SnapshotError> {
    if len != expected {
        return Err(SnapshotError::Corrupted(format!("`{what}` has {len} entries, expected {expected}")));
    }
    Ok(())
}
