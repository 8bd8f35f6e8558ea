//! # cdpr: cable-driven parallel robot model
//!
//! The physics of the marl library, in pure Rust (no Python): n-cable robots with a
//! translational end effector, their kinematics and dynamics, the winches' speed loop
//! and current saturation, target trajectories and rewards, and one robot as an RL
//! environment with one agent per cable. The contract is `docs/model.md` (the
//! "model.md §N" of comments are its sections); equation numbers in comments refer to
//! the thesis it is distilled from (Chapter 2-5).
//!
//! Module map: [`config`] (schema, validation) -> [`robot`] (validated geometry) ->
//! [`kinematics`], [`actuator`], [`dynamics`] (ideal) and [`elastic`], [`statics`] ->
//! [`trajectory`], [`reward`], [`randomize`] (per-episode physical parameters), [`faults`]
//! (cable and winch failures) ->
//! [`outputs`] (the one table of what a step reports, and its buffers) -> [`env`] (one
//! robot) -> [`batch`] (many robots stepped in parallel) -> [`group`] (batches of different robots,
//! each row driven by its PID or given actions, stepped in one call); [`control`] is the PID
//! baseline that drives an env from its measurements. The pose checks: [`collision`] (parry3d), [`feasibility`] (wrench
//! feasibility, capacity margin), both run per step by [`checks`], and mapped over a grid
//! by [`workspace`]. [`shipped`] holds the robot configs compiled into the library;
//! [`snapshot`] saves and restores the state of envs and batches (pickling, copies).

pub mod actuator;
pub mod batch;
pub mod checks;
pub mod collision;
pub mod config;
pub mod control;
pub mod dynamics;
pub mod elastic;
pub mod env;
pub mod error;
pub mod faults;
pub mod feasibility;
pub mod group;
pub mod kinematics;
pub mod outputs;
pub mod randomize;
pub mod reward;
pub mod robot;
pub mod shipped;
pub mod snapshot;
pub mod statics;
pub mod trajectory;
pub mod workspace;

pub use batch::{Batch, BatchOptions};
pub use config::{ObservationLayout, RobotConfig};
pub use control::{PidBatch, PidConfig, PidController};
pub use env::{Env, EnvOptions, EnvState};
pub use error::{BatchError, ConfigError, EnvError};
pub use group::{BatchGroup, GroupError};
pub use outputs::{BatchOutputs, OutputsMut, OutputsRef, OUTPUT_FIELDS};
pub use reward::RewardMode;
pub use robot::{Robot, Vec3};
pub use snapshot::SnapshotError;
pub use trajectory::TrajectoryKind;
