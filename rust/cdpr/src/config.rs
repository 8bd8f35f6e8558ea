//! Robot and environment configuration: the schema of `configs/robots/*.yaml`.
//!
//! A config is read from YAML into a generic value, keyword overrides are merged into
//! it, and only then is it deserialised (unknown keys are errors) and validated. Every
//! error names the field at fault, e.g. `cables[2].anchor`, so that a researcher who
//! mistypes a key or passes `mass=-1` is told exactly what to fix.

use serde::{Deserialize, Serialize};
use serde_norway::{Mapping, Value};

use crate::error::ConfigError;

/// Axis-aligned box given by its corners, in the robot's coordinates ((x, z) or (x, y, z)).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxConfig {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

/// One cable: the winch exit point in the fixed frame and the attachment on the end
/// effector relative to its centre (zero for a point mass).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CableConfig {
    pub anchor: Vec<f64>,
    pub attachment: Vec<f64>,
}

/// End-effector body used for collision and frame checks (half-extents of a box; zeros
/// for a point mass).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EndEffectorConfig {
    pub half_extents: Vec<f64>,
}

/// Winch motor and its internal speed loop (thesis table 2.1, eq. 2.16, eq. 3.4-3.6).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotorConfig {
    /// K_c, N m/A.
    pub torque_constant: f64,
    /// K_motor, A/rps: i = K_motor (u - v).
    pub speed_gain: f64,
    /// r, m.
    pub drum_radius: f64,
    /// [i_min, i_max], A.
    pub current_limits: [f64; 2],
    /// Set-speed limit, rps: actions in [-1, 1] map to [-limit, limit].
    pub speed_limit: f64,
}

/// Which dynamics model integrates the end effector.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DynamicsModel {
    /// Thesis "simulation 1": taut inextensible cables, tension proportional to current.
    Ideal,
    /// Thesis "simulation 2": motor inertia (eq. 2.14) and elastic, damped cables that go
    /// slack (eq. 2.18-2.19); parameters in [`ElasticConfig`].
    Elastic,
}

/// Parameters of the elastic model (`dynamics: elastic`, model.md §3b). The thesis
/// identified c_ref and d_ref on the real robot but does not publish them, nor the motor
/// inertia: every default is a choice, explained there.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ElasticConfig {
    /// c, N/m: tension per metre of stretch (eq. 2.18), the same for every cable.
    pub cable_stiffness: f64,
    /// d, N s/m: tension per m/s of stretch rate (eq. 2.18).
    pub cable_damping: f64,
    /// J_motor, kg m^2: rotor plus drum inertia of one winch (eq. 2.14).
    pub motor_inertia: f64,
}

impl Default for ElasticConfig {
    fn default() -> Self {
        Self { cable_stiffness: 2.0e4, cable_damping: 20.0, motor_inertia: 5.0e-5 }
    }
}

/// An obstacle in the robot's frame, in the robot's coordinates ((x, z) or (x, y, z)).
/// Planar robots' obstacles are prisms across the plane (their y extent is irrelevant).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleConfig {
    /// Axis-aligned box given by its corners.
    Box { min: Vec<f64>, max: Vec<f64> },
    /// Sphere (a disc for planar robots).
    Sphere { centre: Vec<f64>, radius: f64 },
    /// Convex hull of the points (a convex mesh given by its vertices).
    Convex { points: Vec<Vec<f64>> },
}

/// Half-width across the plane of a planar robot's obstacles and end-effector body, m:
/// everything of a planar robot lies in the y = 0 plane, so any positive value works.
pub const PLANAR_HALF_WIDTH: f64 = 1.0;

impl ObstacleConfig {
    /// Check the obstacle's data for a robot with `dof` coordinates; errors name `field`
    /// (e.g. `obstacles[2]`). `collision::obstacle_shape` builds the shape of one that passed.
    pub fn validate(&self, dof: usize, field: &str) -> Result<(), ConfigError> {
        let coords = |name: &str, v: &[f64]| -> Result<(), ConfigError> {
            if v.len() != dof {
                return Err(ConfigError::new(
                    format!("{field}.{name}"),
                    format!("must have {dof} coordinates, got {}", v.len()),
                ));
            }
            match v.iter().find(|x| !x.is_finite()) {
                Some(x) => Err(ConfigError::new(format!("{field}.{name}"), format!("must be finite, got {x}"))),
                None => Ok(()),
            }
        };
        match self {
            ObstacleConfig::Box { min, max } => {
                coords("min", min)?;
                coords("max", max)?;
                if min.iter().zip(max).any(|(lo, hi)| lo >= hi) {
                    return Err(ConfigError::new(
                        field,
                        format!("min {min:?} must be below max {max:?} on every axis"),
                    ));
                }
            }
            ObstacleConfig::Sphere { centre, radius } => {
                coords("centre", centre)?;
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(ConfigError::new(format!("{field}.radius"), format!("must be positive, got {radius}")));
                }
            }
            ObstacleConfig::Convex { points } => {
                check_count(&format!("{field}.points"), points.len(), 1, bounds::CONVEX_POINTS)?;
                for (i, p) in points.iter().enumerate() {
                    coords(&format!("points[{i}]"), p)?;
                }
                if !spans_solid(&convex_vertices(points, dof)) {
                    return Err(ConfigError::new(
                        format!("{field}.points"),
                        format!(
                            "the {} points do not span a solid (need at least {} points not all on one {})",
                            points.len(),
                            dof + 1,
                            if dof == 2 { "line" } else { "plane" }
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The 3D vertices of a convex obstacle: a planar robot's polygon in the x-z plane
/// becomes a prism across it.
pub fn convex_vertices(points: &[Vec<f64>], dof: usize) -> Vec<nalgebra::Vector3<f64>> {
    use nalgebra::Vector3;
    if dof == 2 {
        points
            .iter()
            .flat_map(|p| [Vector3::new(p[0], -PLANAR_HALF_WIDTH, p[1]), Vector3::new(p[0], PLANAR_HALF_WIDTH, p[1])])
            .collect()
    } else {
        points.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect()
    }
}

/// Whether `points` are not all on one plane (relative tolerance 1e-9): the first point,
/// the farthest from it, the farthest from their line and the farthest from their plane.
fn spans_solid(points: &[nalgebra::Vector3<f64>]) -> bool {
    let Some(&p0) = points.first() else { return false };
    let farthest = |f: &dyn Fn(&nalgebra::Vector3<f64>) -> f64| points.iter().max_by(|a, b| f(a).total_cmp(&f(b)));
    let Some(&p1) = farthest(&|p| (p - p0).norm()) else { return false };
    let along = p1 - p0;
    let size = along.norm();
    let Some(&p2) = farthest(&|p| along.cross(&(p - p0)).norm()) else { return false };
    let normal = along.cross(&(p2 - p0));
    let Some(&p3) = farthest(&|p| normal.dot(&(p - p0)).abs()) else { return false };
    size > 0.0 && normal.dot(&(p3 - p0)).abs() > 1e-9 * size * size * size
}

/// A check whose failure can end an episode (`checks.terminate_on`).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TerminationCause {
    /// The end-effector centre left the workspace box.
    Workspace,
    /// Two cables that may interfere came closer than two cable radii.
    Interference,
    /// A cable crossed the end-effector body, or the body left the frame.
    EeCollision,
    /// A cable or the end effector touched an obstacle.
    ObstacleCollision,
    /// No tensions within the limits hold the pose (and the required wrench).
    WrenchInfeasible,
    /// A cable went slack (zero tension).
    Slack,
}

impl TerminationCause {
    /// The name used in configs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Workspace => "workspace",
            Self::Interference => "interference",
            Self::EeCollision => "ee_collision",
            Self::ObstacleCollision => "obstacle_collision",
            Self::WrenchInfeasible => "wrench_infeasible",
            Self::Slack => "slack",
        }
    }

    /// Which per-step check must run for this cause to be detectable.
    pub fn needs(self) -> Option<&'static str> {
        match self {
            Self::Interference | Self::EeCollision | Self::ObstacleCollision => Some("collisions"),
            Self::WrenchInfeasible => Some("wrench_feasibility"),
            Self::Workspace | Self::Slack => None,
        }
    }
}

/// The checks run once per control step (model.md §8) and which of them end an episode.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ChecksConfig {
    /// Run the cable-cable, cable-end-effector, obstacle and frame checks every step.
    pub collisions: bool,
    /// Compute wrench feasibility and the capacity margin every step.
    pub wrench_feasibility: bool,
    /// Box of net forces (N, robot coordinates) the cables must be able to produce at
    /// every pose besides holding the weight (for a translational end effector the wrench
    /// is a force); `null` means holding the weight only.
    pub required_wrench: Option<BoxConfig>,
    /// Which failed checks end the episode (terminated); every check is reported in the
    /// step's infos either way.
    pub terminate_on: Vec<TerminationCause>,
}

impl Default for ChecksConfig {
    fn default() -> Self {
        Self {
            collisions: true,
            wrench_feasibility: true,
            required_wrench: None,
            terminate_on: vec![
                TerminationCause::Workspace,
                TerminationCause::Interference,
                TerminationCause::EeCollision,
                TerminationCause::ObstacleCollision,
            ],
        }
    }
}

/// Domain randomisation (docs/model.md §9): physical parameters each episode draws
/// uniformly within the given ranges, from its own RNG stream. Every range is
/// `[low, high]` (equal ends fix the value); an absent entry keeps the config's value.
/// What is drawn changes the simulated robot only: targets, observation scaling and what a
/// controller knows (the nominal model) stay as configured, so anchor errors act like a
/// calibration error.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RandomizeConfig {
    /// End-effector mass, kg.
    pub mass: Option<[f64; 2]>,
    /// Standard deviation of the observation noise, normalised units (truncated at the
    /// config's truncation-to-std ratio, or 10 standard deviations when that is 0).
    pub observation_noise: Option<[f64; 2]>,
    /// Standard deviation of the per-step error of the position estimate in the
    /// centralised observation (X_t, e_t), m.
    pub pose_error: Option<[f64; 2]>,
    /// Each anchor coordinate is moved by a uniform draw in +-this, m.
    pub anchor_error: Option<f64>,
    /// Each attachment coordinate is moved by a uniform draw in +-this, m.
    pub attachment_error: Option<f64>,
    /// Factors on the motor's torque constant K_c and speed gain K_motor.
    pub torque_constant_scale: Option<[f64; 2]>,
    pub speed_gain_scale: Option<[f64; 2]>,
    /// Factors on the elastic model's cable stiffness, cable damping and motor inertia.
    pub cable_stiffness_scale: Option<[f64; 2]>,
    pub cable_damping_scale: Option<[f64; 2]>,
    pub motor_inertia_scale: Option<[f64; 2]>,
}

impl RandomizeConfig {
    /// Whether anything is drawn.
    pub fn enabled(&self) -> bool {
        *self != Self::default()
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let ranges = [
            ("randomize.mass", self.mass, false),
            ("randomize.observation_noise", self.observation_noise, true),
            ("randomize.pose_error", self.pose_error, true),
            ("randomize.torque_constant_scale", self.torque_constant_scale, false),
            ("randomize.speed_gain_scale", self.speed_gain_scale, false),
            ("randomize.cable_stiffness_scale", self.cable_stiffness_scale, false),
            ("randomize.cable_damping_scale", self.cable_damping_scale, true),
            ("randomize.motor_inertia_scale", self.motor_inertia_scale, false),
        ];
        for (field, range, zero_allowed) in ranges {
            let Some([lo, hi]) = range else { continue };
            check_finite(field, lo)?;
            check_finite(field, hi)?;
            if lo > hi {
                return Err(ConfigError::new(field, format!("low {lo} must not exceed high {hi}")));
            }
            if lo < 0.0 || (!zero_allowed && lo == 0.0) {
                let bound = if zero_allowed { ">= 0" } else { "> 0" };
                return Err(ConfigError::new(field, format!("values must be {bound}, got [{lo}, {hi}]")));
            }
            // Masses in kg, noises and factors: the bounds of the values they replace or scale.
            let most = if field == "randomize.mass" { 1.0e4 } else { 1.0e2 };
            check_in(field, hi, 0.0, most)?;
        }
        for (field, error) in
            [("randomize.anchor_error", self.anchor_error), ("randomize.attachment_error", self.attachment_error)]
        {
            if let Some(e) = error {
                check_in(field, e, 0.0, 1.0)?;
            }
        }
        Ok(())
    }
}

/// What a failure does to its cable (docs/model.md §10).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The cable snaps: no tension from then on; its agent leaves.
    Break,
    /// The winch's drum locks: the cable keeps its rest length (winding speed 0).
    Stuck,
    /// The motor can draw only `factor` times its upper current limit.
    Weak,
}

impl FaultKind {
    pub const ALL: [FaultKind; 3] = [FaultKind::Break, FaultKind::Stuck, FaultKind::Weak];

    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Break => "break",
            FaultKind::Stuck => "stuck",
            FaultKind::Weak => "weak",
        }
    }

    /// The `fault_kind` output's code: 0 for a working cable, then 1, 2, 3 in [`Self::ALL`] order.
    pub fn code(self) -> f64 {
        match self {
            FaultKind::Break => 1.0,
            FaultKind::Stuck => 2.0,
            FaultKind::Weak => 3.0,
        }
    }

    pub fn from_code(code: f64) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.code() == code)
    }
}

fn default_weak_factor() -> f64 {
    0.5
}

/// One failure at a known time (`faults.scheduled`).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScheduledFault {
    /// Index of the cable (agent `cable_<k>`).
    pub cable: usize,
    pub kind: FaultKind,
    /// Episode time of the failure, s (it takes effect at the first control step at or after it).
    pub time: f64,
    /// `weak` only: share of the upper current limit left, in (0, 1].
    #[serde(default = "default_weak_factor")]
    pub factor: f64,
}

/// A failure each episode may draw (`faults.random`): with `probability`, one cable drawn
/// uniformly fails with `kind` at a time drawn uniformly in `time`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RandomFault {
    pub probability: f64,
    /// [earliest, latest] failure time, s.
    pub time: [f64; 2],
    #[serde(default = "default_break")]
    pub kind: FaultKind,
    #[serde(default = "default_weak_factor")]
    pub factor: f64,
}

fn default_break() -> FaultKind {
    FaultKind::Break
}

fn default_grace() -> f64 {
    0.5
}

/// Cable and winch failures (docs/model.md §10): scheduled ones and a random one per
/// episode, drawn from their own RNG stream. Without failures nothing changes.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct FaultsConfig {
    pub scheduled: Vec<ScheduledFault>,
    pub random: Option<RandomFault>,
    /// After a failure the episode ends once the pose has been wrench infeasible for longer
    /// than this, s (the remaining cables cannot hold it).
    pub infeasible_grace_s: f64,
}

impl Default for FaultsConfig {
    fn default() -> Self {
        Self { scheduled: Vec::new(), random: None, infeasible_grace_s: default_grace() }
    }
}

impl FaultsConfig {
    /// Whether an episode may see a failure.
    pub fn enabled(&self) -> bool {
        !self.scheduled.is_empty() || self.random.as_ref().is_some_and(|r| r.probability > 0.0)
    }

    fn validate(&self, n_cables: usize, motor: &MotorConfig, checks: &ChecksConfig) -> Result<(), ConfigError> {
        check_count("faults.scheduled", self.scheduled.len(), 0, bounds::CABLES)?;
        let factor = |field: &str, kind: FaultKind, factor: f64| -> Result<(), ConfigError> {
            check_in(field, factor, 0.0, 1.0)?;
            let [i_min, i_max] = motor.current_limits;
            if kind == FaultKind::Weak && factor * i_max <= i_min {
                return Err(ConfigError::new(
                    field,
                    format!("{factor} x the upper current limit {i_max} A must stay above the lower one {i_min} A"),
                ));
            }
            Ok(())
        };
        for (i, fault) in self.scheduled.iter().enumerate() {
            let field = format!("faults.scheduled[{i}]");
            if fault.cable >= n_cables {
                return Err(ConfigError::new(
                    format!("{field}.cable"),
                    format!("no cable {} on a robot of {n_cables} cables (0..{})", fault.cable, n_cables - 1),
                ));
            }
            check_in(&format!("{field}.time"), fault.time, 0.0, 1.0e9)?;
            factor(&format!("{field}.factor"), fault.kind, fault.factor)?;
            if let Some(j) = self.scheduled[..i].iter().position(|f| f.cable == fault.cable) {
                return Err(ConfigError::new(
                    format!("{field}.cable"),
                    format!("cable {} already fails in faults.scheduled[{j}]", fault.cable),
                ));
            }
        }
        if let Some(r) = &self.random {
            check_in("faults.random.probability", r.probability, 0.0, 1.0)?;
            check_in("faults.random.time", r.time[0], 0.0, 1.0e9)?;
            check_in("faults.random.time", r.time[1], r.time[0], 1.0e9)?;
            factor("faults.random.factor", r.kind, r.factor)?;
        }
        check_in("faults.infeasible_grace_s", self.infeasible_grace_s, 0.0, 1.0e9)?;
        if self.enabled() && !checks.wrench_feasibility {
            return Err(ConfigError::new(
                "faults",
                "episodes with failures end by the wrench-feasibility check, but checks.wrench_feasibility is false",
            ));
        }
        Ok(())
    }
}

/// Which entries each agent observes (docs/model.md §5). Both are per-cable only, so a
/// policy of either layout runs on any number of cables.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ObservationLayout {
    /// Thesis eq. 5.2: L_t-3, L_t-2, L_t-1, L_t, L_target,t, I_t.
    #[default]
    Thesis,
    /// Eq. 5.2 followed by L_target,t-1: the target length's rate, the reference
    /// information a tracking controller's feed-forward uses.
    Anticipation,
    /// Anticipation followed by u_t-1, the set speed applied in the previous step
    /// (after saturation) over the speed limit: the winch's own last command, so that a
    /// policy can act in increments on it (the velocity form of integral action).
    Incremental,
    /// Anticipation followed by E_t, the integral of the cable's length error
    /// (L - L_target) over the episode, over `observation.integral_scale` (integral action:
    /// the integral stops moving only where the error is zero).
    Integral,
}

/// Every entry an agent's observation may hold, in the order [`EnvState`] computes them;
/// a layout picks some by [`ObservationLayout::columns`].
///
/// [`EnvState`]: crate::env::EnvState
pub const OBSERVATION_ENTRIES: [&str; 9] =
    ["L_t-3", "L_t-2", "L_t-1", "L_t", "L_target_t", "I_t", "L_target_t-1", "u_t-1", "E_t"];
/// The first this many of [`OBSERVATION_ENTRIES`] are sensor readings, which carry the
/// observation noise; the rest (the winch's own command, the controller's integral) are
/// known exactly.
pub const SENSOR_ENTRIES: usize = 7;

impl ObservationLayout {
    pub const ALL: [Self; 4] = [Self::Thesis, Self::Anticipation, Self::Incremental, Self::Integral];

    /// Which of [`OBSERVATION_ENTRIES`] one agent observes, in order.
    pub fn columns(self) -> &'static [usize] {
        match self {
            Self::Thesis => &[0, 1, 2, 3, 4, 5],
            Self::Anticipation => &[0, 1, 2, 3, 4, 5, 6],
            Self::Incremental => &[0, 1, 2, 3, 4, 5, 6, 7],
            Self::Integral => &[0, 1, 2, 3, 4, 5, 6, 8],
        }
    }

    /// The names of one agent's observation entries, in order.
    pub fn entries(self) -> Vec<&'static str> {
        self.columns().iter().map(|&c| OBSERVATION_ENTRIES[c]).collect()
    }

    /// Length of one agent's observation.
    pub fn dim(self) -> usize {
        self.columns().len()
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Thesis => "thesis",
            Self::Anticipation => "anticipation",
            Self::Incremental => "incremental",
            Self::Integral => "integral",
        }
    }
}

/// How observations are normalised. These constants belong to the *policy*: a policy
/// trained with one length scale must be run with the same one on every robot.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObservationConfig {
    /// The entries of each agent's observation (default: the thesis's).
    #[serde(default)]
    pub layout: ObservationLayout,
    /// Cable lengths are normalised over [0, length_scale] m.
    pub length_scale: f64,
    /// Currents are normalised over this range, A (eq. 3.14).
    pub current_range: [f64; 2],
    /// Standard deviation of the truncated Gaussian noise, in normalised units.
    pub noise_std: f64,
    /// Truncation of that noise, in normalised units.
    pub noise_truncation: f64,
    /// The integral layout's E_t is normalised by this, m s; the integral itself is held
    /// within +-integral_scale (anti-windup). Default 0.01 (a PI law's integral at 1 m/s
    /// of cable speed is of the order of 2e-3 m s, docs/model.md §5).
    #[serde(default = "default_integral_scale")]
    pub integral_scale: f64,
}

fn default_integral_scale() -> f64 {
    0.01
}

/// Reward coefficients (thesis eq. 3.11 / 5.11) and scale.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// alpha_1..alpha_4: error, error change, current, saturation gap.
    pub alpha: [f64; 4],
    /// The normalised reward in [-1, 0] is multiplied by this.
    pub scale: f64,
    /// Subtracted from every agent's reward in the step that terminates the episode
    /// (not in the thesis, whose default this 0 is). With rewards <= 0 an early end cuts
    /// the stream of penalties short, so a learner can prefer crashing; a penalty at
    /// least `scale / (1 - gamma)` removes that incentive.
    #[serde(default)]
    pub termination_penalty: f64,
    /// Width delta of a quadratic well at the bottom of the error terms, m (default 0:
    /// the thesis's linear |e|; not in the thesis). With delta > 0 an error e counts
    /// e^2 / (2 delta) below delta and e - delta / 2 above (Huber), so the best action no
    /// longer sits on a kink of the value function, where a deterministic policy
    /// gradient keeps its full size and flips sign (docs/training.md).
    #[serde(default)]
    pub error_smoothing: f64,
    /// The same Huber well for the saturation-gap term, in its own units (|a - u_sat| / 2;
    /// default 0: the thesis's linear gap). The gap is zero inside the current limits and
    /// grows linearly outside: a kink at the limit, which this rounds.
    #[serde(default)]
    pub gap_smoothing: f64,
    /// Weight alpha_5 of an action change term |a_t - a_t-1| / 2, counted with the alphas
    /// in the normalising sum (default 0: the thesis's reward; not in the thesis). It
    /// prices chatter, which none of alpha_1..alpha_4 sees. On the request, not on the
    /// applied set speed: a policy priced on the latter hides its chatter in the current
    /// limits' saturation (docs/results.md).
    #[serde(default)]
    pub action_change: f64,
    /// Weight alpha_6 of a pretension term: the current term of the n - dof least-loaded
    /// cables (their mean in `collaborative`; a cable's own when it is one of them in
    /// `individual`), counted in the normalising sum (default 0; not in the thesis). The
    /// least-current distribution of a wrench holds n - dof cables at a bound, usually
    /// i_min; current above it there is tension the robot does not need, which the
    /// mean-current term alpha_3 prices no differently from the current that carries
    /// the load.
    #[serde(default)]
    pub pretension: f64,
}

/// `random` training targets (thesis 3.3, table 3.1).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RandomTrajectoryConfig {
    /// a_max per axis, m/s^2: the Gaussian acceleration is clipped to +-a_max.
    pub max_acceleration: f64,
    /// Standard deviation of the Gaussian acceleration before clipping, m/s^2.
    pub acceleration_std: f64,
    /// v_max per axis, m/s.
    pub max_speed: f64,
}

/// `spiral` validation target (thesis eq. 3.16-3.17).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpiralConfig {
    /// Number of turns; the radius of turn j is `radius * j / 24`.
    pub j_max: u32,
    /// Radius at j = 24, m (0.5 in the thesis).
    pub radius: f64,
    /// Period of one turn, s (0.8 s, 80 steps at 100 Hz).
    pub period: f64,
    /// Centre of the spiral; `null` means the centre of the workspace.
    #[serde(default)]
    pub centre: Option<Vec<f64>>,
    /// Spatial robots only: amplitude of the slow y sinusoid, m.
    pub y_amplitude: f64,
    /// Spatial robots only: period of the slow y sinusoid, s.
    pub y_period: f64,
}

/// `cardioid` test target: a cardioid whose period varies along the trajectory.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CardioidConfig {
    /// Size parameter a of x = a (2 cos t - cos 2t), z = a (2 sin t - sin 2t), m.
    pub size: f64,
    /// Longest and shortest period of one loop, s; the period sweeps between them.
    pub period_range: [f64; 2],
    /// Duration of the whole trajectory, s.
    pub duration: f64,
    /// Centre of the cardioid's bounding box; `null` means the centre of the workspace.
    #[serde(default)]
    pub centre: Option<Vec<f64>>,
}

/// A recorded track (CSV with columns t, x, y, z). `insect` uses the shipped track unless
/// a path is given; planar robots use its (x, z) projection.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordedConfig {
    /// `shipped` for the committed synthetic insect track, else a CSV path (relative
    /// paths are resolved against the robot config's folder). Required when used.
    #[serde(default)]
    pub track: Option<String>,
    /// `absolute` keeps the recorded coordinates; `centre` moves the track's bounding-box
    /// centre to the workspace centre.
    #[serde(default)]
    pub placement: Placement,
}

/// How a recorded track is placed in the robot's frame.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// Use the coordinates as recorded.
    #[default]
    Absolute,
    /// Shift the track so its bounding-box centre is the workspace centre.
    Centre,
}

/// `noisy_fixed` robustness target (thesis 4.4.8).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoisyFixedConfig {
    /// Fixed base position; `null` means the centre of the workspace.
    #[serde(default)]
    pub base: Option<Vec<f64>>,
    /// Half-width of the uniform noise on x, m.
    pub amplitude: f64,
    /// The noise is redrawn every `hold_steps` control steps.
    pub hold_steps: u32,
}

/// `hold` target: a stationary point, the start pose moved by a random offset (each axis
/// uniform in +-`offset`, kept inside the target box) and held for the whole episode.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct HoldConfig {
    /// Largest offset of the held point from the start pose per axis, m.
    pub offset: f64,
}

impl Default for HoldConfig {
    fn default() -> Self {
        Self { offset: 0.05 }
    }
}

/// One kind a `mixture` episode may draw.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MixtureComponent {
    /// A trajectory name other than `mixture` (`random`, `noisy_fixed`, `hold`,
    /// `recorded`, ...).
    pub kind: String,
    /// Relative probability of drawing this component (>= 0; the weights need not sum to 1).
    pub weight: f64,
    /// Settings of this component, merged over `trajectories.<kind>` (for example
    /// `{amplitude: 0.05}` for a `noisy_fixed` component).
    #[serde(default)]
    pub settings: Option<Value>,
}

/// `mixture` training target: each episode draws one component by weight.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct MixtureConfig {
    pub components: Vec<MixtureComponent>,
}

/// Names of the trajectory kinds, as configs and envs write them
/// ([`crate::trajectory::TrajectoryKind`]).
pub const TRAJECTORY_NAMES: [&str; 8] =
    ["random", "spiral", "cardioid", "insect", "recorded", "noisy_fixed", "hold", "mixture"];

/// Parameters of every trajectory kind; the env picks one by name.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrajectoriesConfig {
    pub random: RandomTrajectoryConfig,
    pub spiral: SpiralConfig,
    pub cardioid: CardioidConfig,
    pub insect: RecordedConfig,
    pub recorded: RecordedConfig,
    pub noisy_fixed: NoisyFixedConfig,
    /// Stationary holds (defaults when absent).
    #[serde(default)]
    pub hold: HoldConfig,
    /// Per-episode draws from weighted kinds (empty when absent; required to use `mixture`).
    #[serde(default)]
    pub mixture: MixtureConfig,
}

/// The whole robot + environment configuration, as written in `configs/robots/*.yaml`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// 2 (planar, coordinates (x, z)) or 3 (spatial, (x, y, z)).
    pub dof: usize,
    /// The frame the robot lives in; the end-effector body must stay inside it.
    pub frame: BoxConfig,
    /// The box the end-effector centre must stay in; leaving it ends the episode.
    pub workspace: BoxConfig,
    /// The box target trajectories are kept in (the thesis's "virtual limits").
    pub target_box: BoxConfig,
    /// Default start pose of the end-effector centre, at rest.
    pub start: Vec<f64>,
    /// End-effector mass, kg.
    pub mass: f64,
    pub end_effector: EndEffectorConfig,
    /// Cable radius, m (for interference checks).
    pub cable_radius: f64,
    pub cables: Vec<CableConfig>,
    /// Pairs of cables that form a parallelogram with an end-effector edge (cdpr12).
    #[serde(default)]
    pub parallelogram_pairs: Vec<[usize; 2]>,
    pub motor: MotorConfig,
    /// Gravitational acceleration, m/s^2, along -z.
    pub gravity: f64,
    /// Control period, s.
    pub dt: f64,
    /// Integration sub-steps per control step.
    pub substeps: usize,
    pub dynamics: DynamicsModel,
    /// Parameters of `dynamics: elastic` (defaults when absent).
    #[serde(default)]
    pub elastic: ElasticConfig,
    /// Obstacles the cables and the end effector must not touch (none by default).
    #[serde(default)]
    pub obstacles: Vec<ObstacleConfig>,
    /// Per-step checks and which of them end an episode (defaults when absent).
    #[serde(default)]
    pub checks: ChecksConfig,
    /// Per-episode draws of physical parameters (nothing drawn when absent).
    #[serde(default)]
    pub randomize: RandomizeConfig,
    /// Cable and winch failures (none when absent).
    #[serde(default)]
    pub faults: FaultsConfig,
    pub observation: ObservationConfig,
    pub reward: RewardConfig,
    pub trajectories: TrajectoriesConfig,
}

/// Short keyword overrides accepted next to the config's own top-level keys.
const ALIASES: &[(&str, &[&str])] = &[
    ("obs_noise", &["observation", "noise_std"]),
    ("length_scale", &["observation", "length_scale"]),
    ("reward_scale", &["reward", "scale"]),
    ("alpha", &["reward", "alpha"]),
    ("current_limits", &["motor", "current_limits"]),
    ("speed_limit", &["motor", "speed_limit"]),
    ("terminate_on", &["checks", "terminate_on"]),
];

/// Top-level keys the schema fills with defaults, so a robot file may omit them and an
/// override may still set them.
const OPTIONAL_KEYS: &[&str] =
    &["description", "parallelogram_pairs", "elastic", "obstacles", "checks", "randomize", "faults"];

impl RobotConfig {
    /// Parse YAML text, merge `overrides` (a mapping of top-level keys or aliases, nested
    /// mappings merge recursively), deserialise and validate.
    pub fn from_yaml_str(text: &str, overrides: Option<&Value>) -> Result<Self, ConfigError> {
        let mut value: Value =
            serde_norway::from_str(text).map_err(|e| ConfigError::new("<yaml>", format!("cannot parse YAML: {e}")))?;
        if let Some(overrides) = overrides {
            apply_overrides(&mut value, overrides)?;
        }
        let config: RobotConfig = deserialize_named(value)?;
        config.validate()?;
        Ok(config)
    }

    /// Check every value against its physical meaning; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let dof = self.dof;
        if dof != 2 && dof != 3 {
            return Err(ConfigError::new("dof", format!("must be 2 (planar x-z) or 3 (spatial), got {dof}")));
        }
        check_box("frame", &self.frame, dof)?;
        check_box("workspace", &self.workspace, dof)?;
        check_box("target_box", &self.target_box, dof)?;
        check_box_inside("workspace", &self.workspace, "frame", &self.frame)?;
        check_box_inside("target_box", &self.target_box, "workspace", &self.workspace)?;
        check_point("start", &self.start, dof)?;
        if !inside(&self.start, &self.workspace) {
            return Err(ConfigError::new(
                "start",
                format!("{:?} is outside the workspace {:?}..{:?}", self.start, self.workspace.min, self.workspace.max),
            ));
        }
        check_positive_upto("mass", self.mass, 1.0e4)?;
        check_vec("end_effector.half_extents", &self.end_effector.half_extents, dof)?;
        for (i, h) in self.end_effector.half_extents.iter().enumerate() {
            check_in(&format!("end_effector.half_extents[{i}]"), *h, 0.0, 1.0e2)?;
        }
        // The end-effector body must fit in the frame wherever its centre may go.
        let body_fits = (0..dof).all(|i| {
            let h = self.end_effector.half_extents[i];
            self.workspace.min[i] - h >= self.frame.min[i] - 1e-12
                && self.workspace.max[i] + h <= self.frame.max[i] + 1e-12
        });
        if !body_fits {
            return Err(ConfigError::new(
                "workspace",
                format!(
                    "with end-effector half-extents {:?} the body would leave the frame {:?}..{:?}; shrink the workspace by the half-extents",
                    self.end_effector.half_extents, self.frame.min, self.frame.max
                ),
            ));
        }
        check_in("cable_radius", self.cable_radius, 0.0, 1.0)?;

        let n = self.cables.len();
        if n < dof + 1 {
            return Err(ConfigError::new(
                "cables",
                format!("a {dof}-DOF robot needs at least {} cables (cables can only pull), got {n}", dof + 1),
            ));
        }
        check_count("cables", n, dof + 1, bounds::CABLES)?;
        for (k, cable) in self.cables.iter().enumerate() {
            check_point(&format!("cables[{k}].anchor"), &cable.anchor, dof)?;
            check_point(&format!("cables[{k}].attachment"), &cable.attachment, dof)?;
        }
        for i in 0..n {
            for j in i + 1..n {
                if distance(&self.cables[i].anchor, &self.cables[j].anchor) < 1e-9 {
                    return Err(ConfigError::new(
                        format!("cables[{j}].anchor"),
                        format!("coincides with cables[{i}].anchor at {:?}", self.cables[i].anchor),
                    ));
                }
            }
        }
        for (p, pair) in self.parallelogram_pairs.iter().enumerate() {
            let field = format!("parallelogram_pairs[{p}]");
            let [a, b] = *pair;
            if a >= n || b >= n || a == b {
                return Err(ConfigError::new(field, format!("must name two different cables in 0..{n}, got {pair:?}")));
            }
            let anchor_offset: Vec<f64> =
                self.cables[b].anchor.iter().zip(&self.cables[a].anchor).map(|(x, y)| x - y).collect();
            let attachment_offset: Vec<f64> =
                self.cables[b].attachment.iter().zip(&self.cables[a].attachment).map(|(x, y)| x - y).collect();
            if distance(&anchor_offset, &attachment_offset) > 1e-9 {
                return Err(ConfigError::new(
                    field,
                    format!(
                        "cables {a} and {b} do not form a parallelogram: anchor offset {anchor_offset:?} != attachment offset {attachment_offset:?}"
                    ),
                ));
            }
        }

        if self.end_effector.half_extents.iter().any(|h| *h > 0.0) {
            for (k, cable) in self.cables.iter().enumerate() {
                let inside =
                    cable.attachment.iter().zip(&self.end_effector.half_extents).all(|(b, h)| b.abs() < h - 1e-12);
                if inside {
                    return Err(ConfigError::new(
                        format!("cables[{k}].attachment"),
                        format!(
                            "{:?} lies inside the end-effector body (half-extents {:?}): attach cables on its surface",
                            cable.attachment, self.end_effector.half_extents
                        ),
                    ));
                }
            }
        }

        let m = &self.motor;
        check_positive_upto("motor.torque_constant", m.torque_constant, 1.0e3)?;
        check_positive_upto("motor.speed_gain", m.speed_gain, 1.0e4)?;
        check_positive_upto("motor.drum_radius", m.drum_radius, 10.0)?;
        check_positive_upto("motor.speed_limit", m.speed_limit, 1.0e5)?;
        check_range("motor.current_limits", m.current_limits, true)?;
        check_in("motor.current_limits[1]", m.current_limits[1], 0.0, 1.0e4)?;
        check_in("gravity", self.gravity, 0.0, 1.0e3)?;
        check_in("dt", self.dt, bounds::DT[0], bounds::DT[1])?;
        check_count("substeps", self.substeps, 1, bounds::SUBSTEPS)?;

        let e = &self.elastic;
        check_positive_upto("elastic.cable_stiffness", e.cable_stiffness, 1.0e9)?;
        check_in("elastic.cable_damping", e.cable_damping, 0.0, 1.0e7)?;
        check_in("elastic.motor_inertia", e.motor_inertia, 1.0e-9, 1.0e3)?;
        check_count("obstacles", self.obstacles.len(), 0, bounds::OBSTACLES)?;
        for (i, obstacle) in self.obstacles.iter().enumerate() {
            obstacle.validate(dof, &format!("obstacles[{i}]"))?;
        }
        self.validate_checks()?;
        self.randomize.validate()?;
        self.faults.validate(n, &self.motor, &self.checks)?;

        let o = &self.observation;
        check_positive_upto("observation.length_scale", o.length_scale, 1.0e4)?;
        check_range("observation.current_range", o.current_range, false)?;
        check_in("observation.noise_std", o.noise_std, 0.0, 1.0)?;
        check_in("observation.noise_truncation", o.noise_truncation, 0.0, 10.0)?;
        check_positive_upto("observation.integral_scale", o.integral_scale, 1.0e3)?;

        let r = &self.reward;
        for (i, a) in r.alpha.iter().enumerate() {
            check_in(&format!("reward.alpha[{i}]"), *a, 0.0, 1.0e6)?;
        }
        if r.alpha.iter().sum::<f64>() <= 0.0 {
            return Err(ConfigError::new("reward.alpha", "at least one coefficient must be positive"));
        }
        check_positive_upto("reward.scale", r.scale, 1.0e6)?;
        check_in("reward.termination_penalty", r.termination_penalty, 0.0, 1.0e9)?;
        check_in("reward.error_smoothing", r.error_smoothing, 0.0, 1.0e3)?;
        check_in("reward.gap_smoothing", r.gap_smoothing, 0.0, 1.0e3)?;
        check_in("reward.action_change", r.action_change, 0.0, 1.0e6)?;
        check_in("reward.pretension", r.pretension, 0.0, 1.0e6)?;

        self.trajectories.validate(dof)?;
        Ok(())
    }

    fn validate_checks(&self) -> Result<(), ConfigError> {
        let checks = &self.checks;
        if let Some(wrench) = &checks.required_wrench {
            check_vec("checks.required_wrench.min", &wrench.min, self.dof)?;
            check_vec("checks.required_wrench.max", &wrench.max, self.dof)?;
            if wrench.min.iter().zip(&wrench.max).any(|(lo, hi)| lo > hi) {
                return Err(ConfigError::new(
                    "checks.required_wrench",
                    format!("min {:?} must not exceed max {:?} on any axis", wrench.min, wrench.max),
                ));
            }
        }
        for (i, cause) in checks.terminate_on.iter().enumerate() {
            let enabled = match cause.needs() {
                Some("collisions") => checks.collisions,
                Some(_) => checks.wrench_feasibility,
                None => true,
            };
            if !enabled {
                return Err(ConfigError::new(
                    format!("checks.terminate_on[{i}]"),
                    format!(
                        "`{}` ends episodes but checks.{} is false: enable that check or remove the cause",
                        cause.name(),
                        cause.needs().unwrap_or_default()
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl TrajectoriesConfig {
    /// Check every trajectory's parameters, and each mixture component with its settings.
    fn validate(&self, dof: usize) -> Result<(), ConfigError> {
        self.validate_kinds(dof)?;
        let components = &self.mixture.components;
        check_count("trajectories.mixture.components", components.len(), 0, bounds::MIXTURE_COMPONENTS)?;
        for (i, component) in components.iter().enumerate() {
            let field = format!("trajectories.mixture.components[{i}]");
            if component.kind == "mixture" {
                return Err(ConfigError::new(format!("{field}.kind"), "a mixture cannot contain a mixture"));
            }
            if !TRAJECTORY_NAMES.contains(&component.kind.as_str()) {
                return Err(ConfigError::new(
                    format!("{field}.kind"),
                    format!("unknown trajectory {:?}; choose one of {}", component.kind, TRAJECTORY_NAMES.join(", ")),
                ));
            }
            check_in(&format!("{field}.weight"), component.weight, 0.0, 1.0e6)?;
            self.for_component(i)?.validate_kinds(dof).map_err(|e| component_error(i, &component.kind, e))?;
        }
        if !components.is_empty() && components.iter().map(|c| c.weight).sum::<f64>() <= 0.0 {
            return Err(ConfigError::new("trajectories.mixture.components", "at least one weight must be positive"));
        }
        Ok(())
    }

    /// The trajectories config mixture component `index` uses: its settings merged over
    /// `trajectories.<kind>`.
    pub fn for_component(&self, index: usize) -> Result<TrajectoriesConfig, ConfigError> {
        let component = &self.mixture.components[index];
        let Some(settings) = &component.settings else {
            return Ok(self.clone());
        };
        let mut value = serde_norway::to_value(self)
            .map_err(|e| ConfigError::new("trajectories", format!("cannot serialise: {e}")))?;
        let Value::Mapping(root) = &mut value else { unreachable!("a struct serialises to a mapping") };
        match root.get_mut(component.kind.as_str()) {
            Some(slot) => merge(slot, settings.clone()),
            None => {
                return Err(ConfigError::new(
                    format!("trajectories.mixture.components[{index}].settings"),
                    format!("`{}` takes no settings", component.kind),
                ))
            }
        }
        let mut wrapped = Mapping::new();
        wrapped.insert(Value::from("trajectories"), value);
        #[derive(Deserialize)]
        struct Wrapped {
            trajectories: TrajectoriesConfig,
        }
        deserialize_named::<Wrapped>(Value::Mapping(wrapped))
            .map(|w| w.trajectories)
            .map_err(|e| component_error(index, &component.kind, e))
    }

    fn validate_kinds(&self, dof: usize) -> Result<(), ConfigError> {
        let t = self;
        check_positive_upto("trajectories.random.max_acceleration", t.random.max_acceleration, 1.0e4)?;
        check_in("trajectories.random.acceleration_std", t.random.acceleration_std, 0.0, 1.0e4)?;
        check_positive_upto("trajectories.random.max_speed", t.random.max_speed, 1.0e3)?;
        check_count("trajectories.spiral.j_max", t.spiral.j_max as usize, 1, 10_000)?;
        check_positive_upto("trajectories.spiral.radius", t.spiral.radius, 1.0e3)?;
        check_positive_upto("trajectories.spiral.period", t.spiral.period, 1.0e4)?;
        check_in("trajectories.spiral.y_amplitude", t.spiral.y_amplitude, 0.0, 1.0e3)?;
        check_positive_upto("trajectories.spiral.y_period", t.spiral.y_period, 1.0e6)?;
        if let Some(c) = &t.spiral.centre {
            check_point("trajectories.spiral.centre", c, dof)?;
        }
        check_positive_upto("trajectories.cardioid.size", t.cardioid.size, 1.0e3)?;
        check_range("trajectories.cardioid.period_range", t.cardioid.period_range, false)?;
        if t.cardioid.period_range[0] <= 0.0 {
            return Err(ConfigError::new("trajectories.cardioid.period_range", "periods must be positive"));
        }
        check_in("trajectories.cardioid.period_range[1]", t.cardioid.period_range[1], 0.0, 1.0e4)?;
        check_positive_upto("trajectories.cardioid.duration", t.cardioid.duration, 1.0e5)?;
        if let Some(c) = &t.cardioid.centre {
            check_point("trajectories.cardioid.centre", c, dof)?;
        }
        if let Some(b) = &t.noisy_fixed.base {
            check_point("trajectories.noisy_fixed.base", b, dof)?;
        }
        check_in("trajectories.noisy_fixed.amplitude", t.noisy_fixed.amplitude, 0.0, 1.0e3)?;
        check_count("trajectories.noisy_fixed.hold_steps", t.noisy_fixed.hold_steps as usize, 1, 1_000_000_000)?;
        check_in("trajectories.hold.offset", t.hold.offset, 0.0, 1.0e3)?;
        Ok(())
    }
}

/// Name a mixture component's settings in an error about `trajectories.<kind>...`.
pub(crate) fn component_error(index: usize, kind: &str, e: ConfigError) -> ConfigError {
    let prefix = format!("trajectories.{kind}");
    let field = match e.field.strip_prefix(&prefix) {
        Some(rest) => format!("trajectories.mixture.components[{index}].settings{rest}"),
        None => e.field,
    };
    ConfigError::new(field, e.message)
}

/// Deserialise a config value; an error names the field at fault (also used by the
/// controller configs of `control`).
pub(crate) fn deserialize_named<T: serde::de::DeserializeOwned>(value: Value) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let message = e.into_inner().to_string();
        let mut field = if path == "." { String::new() } else { path };
        // serde reports a missing key at the enclosing mapping: name the key itself.
        if let Some(name) = message.strip_prefix("missing field `").and_then(|m| m.split('`').next()) {
            field = if field.is_empty() { name.to_owned() } else { format!("{field}.{name}") };
        }
        ConfigError::new(if field.is_empty() { "<root>" } else { &field }, message)
    })
}

/// Merge `overrides` into the config value. Keys must be top-level config keys or one of
/// [`ALIASES`]; anything else is reported with the list of valid keys.
fn apply_overrides(value: &mut Value, overrides: &Value) -> Result<(), ConfigError> {
    let Value::Mapping(overrides) = overrides else {
        return Err(ConfigError::new("<overrides>", "overrides must be a mapping of config keys to values"));
    };
    let Value::Mapping(root) = value else {
        return Err(ConfigError::new("<root>", "a robot config must be a YAML mapping"));
    };
    for (key, new) in overrides {
        let Some(name) = key.as_str() else {
            return Err(ConfigError::new("<overrides>", format!("override keys must be strings, got {key:?}")));
        };
        let path: Vec<&str> = match ALIASES.iter().find(|(alias, _)| *alias == name) {
            Some((_, path)) => path.to_vec(),
            None => vec![name],
        };
        if !root.contains_key(path[0]) && OPTIONAL_KEYS.contains(&path[0]) {
            root.insert(Value::from(path[0]), Value::Null);
        }
        if !root.contains_key(path[0]) {
            let mut valid: Vec<String> = root.keys().filter_map(|k| k.as_str().map(str::to_owned)).collect();
            valid.extend(ALIASES.iter().map(|(a, _)| a.to_string()));
            valid.extend(OPTIONAL_KEYS.iter().filter(|k| !root.contains_key(**k)).map(|k| k.to_string()));
            valid.sort();
            return Err(ConfigError::new(name, format!("unknown config key; valid keys are: {}", valid.join(", "))));
        }
        let slot = descend(root, &path, name)?;
        merge(slot, new.clone());
    }
    Ok(())
}

fn descend<'a>(root: &'a mut Mapping, path: &[&str], name: &str) -> Result<&'a mut Value, ConfigError> {
    let mut slot = root.get_mut(path[0]).ok_or_else(|| ConfigError::new(name, "unknown config key"))?;
    for part in &path[1..] {
        if slot.is_null() {
            *slot = Value::Mapping(Mapping::new()); // an optional section not yet written
        }
        let Value::Mapping(map) = slot else {
            return Err(ConfigError::new(name, format!("cannot set `{part}` inside a non-mapping")));
        };
        slot = map.entry(Value::from(*part)).or_insert(Value::Null);
    }
    Ok(slot)
}

/// Recursive merge: mappings merge key by key, anything else replaces.
pub(crate) fn merge(slot: &mut Value, new: Value) {
    match (slot, new) {
        (Value::Mapping(old), Value::Mapping(new)) => {
            for (k, v) in new {
                match old.get_mut(&k) {
                    Some(existing) => merge(existing, v),
                    None => {
                        old.insert(k, v);
                    }
                }
            }
        }
        (slot, new) => *slot = new,
    }
}

fn check_finite(field: &str, x: f64) -> Result<(), ConfigError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must be a finite number, got {x}")))
    }
}

/// Bounds of config values that no robot of this library's scale exceeds; they keep
/// every allocation and loop finite (docs/model.md §1, "Bounds").
pub mod bounds {
    /// |coordinate| of any point (frame, anchors, starts, centres), m.
    pub const COORDINATE: f64 = 1.0e3;
    /// Most cables of one robot.
    pub const CABLES: usize = 256;
    /// Most obstacles, and points of one convex obstacle.
    pub const OBSTACLES: usize = 1_000;
    pub const CONVEX_POINTS: usize = 10_000;
    /// Control period, s.
    pub const DT: [f64; 2] = [1.0e-5, 1.0];
    /// Integration sub-steps per control step (also the elastic model's own need).
    pub const SUBSTEPS: usize = 10_000;
    /// Most points of a precomputed path (spiral, cardioid, recorded): 48 MB, 5.5 h at 100 Hz.
    pub const PATH_POINTS: usize = 2_000_000;
    /// Most components of a mixture.
    pub const MIXTURE_COMPONENTS: usize = 100;
    /// Longest episode, steps.
    pub const MAX_CYCLES: usize = 1_000_000_000;
}

/// `x` finite and within [lo, hi].
pub(crate) fn check_in(field: &str, x: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    check_finite(field, x)?;
    if (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must lie in [{lo}, {hi}], got {x}")))
    }
}

/// `x` finite, positive and at most `hi`.
pub(crate) fn check_positive_upto(field: &str, x: f64, hi: f64) -> Result<(), ConfigError> {
    check_positive(field, x)?;
    if x <= hi {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must lie in (0, {hi}], got {x}")))
    }
}

/// A count within [lo, hi].
pub(crate) fn check_count(field: &str, n: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&n) {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must lie in [{lo}, {hi}], got {n}")))
    }
}

pub(crate) fn check_positive(field: &str, x: f64) -> Result<(), ConfigError> {
    check_finite(field, x)?;
    if x > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must be positive, got {x}")))
    }
}

pub(crate) fn check_non_negative(field: &str, x: f64) -> Result<(), ConfigError> {
    check_finite(field, x)?;
    if x >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must be >= 0, got {x}")))
    }
}

fn check_range(field: &str, r: [f64; 2], allow_zero_low: bool) -> Result<(), ConfigError> {
    check_finite(field, r[0])?;
    check_finite(field, r[1])?;
    if r[0] < 0.0 && allow_zero_low {
        return Err(ConfigError::new(field, format!("lower limit must be >= 0, got {}", r[0])));
    }
    if r[0] >= r[1] {
        return Err(ConfigError::new(field, format!("lower limit {} must be below upper limit {}", r[0], r[1])));
    }
    Ok(())
}

pub(crate) fn check_vec(field: &str, v: &[f64], dof: usize) -> Result<(), ConfigError> {
    if v.len() != dof {
        let axes = if dof == 2 { "(x, z)" } else { "(x, y, z)" };
        return Err(ConfigError::new(field, format!("must have {dof} coordinates {axes}, got {}", v.len())));
    }
    for (i, x) in v.iter().enumerate() {
        check_finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

/// A point: `dof` finite coordinates within +-[`bounds::COORDINATE`] m.
pub(crate) fn check_point(field: &str, v: &[f64], dof: usize) -> Result<(), ConfigError> {
    check_vec(field, v, dof)?;
    for (i, x) in v.iter().enumerate() {
        check_in(&format!("{field}[{i}]"), *x, -bounds::COORDINATE, bounds::COORDINATE)?;
    }
    Ok(())
}

fn check_box(field: &str, b: &BoxConfig, dof: usize) -> Result<(), ConfigError> {
    check_point(&format!("{field}.min"), &b.min, dof)?;
    check_point(&format!("{field}.max"), &b.max, dof)?;
    for i in 0..dof {
        if b.min[i] >= b.max[i] {
            return Err(ConfigError::new(
                field,
                format!("min {:?} must be below max {:?} on every axis", b.min, b.max),
            ));
        }
    }
    Ok(())
}

fn check_box_inside(field: &str, inner: &BoxConfig, outer_name: &str, outer: &BoxConfig) -> Result<(), ConfigError> {
    let ok =
        inner.min.iter().zip(&outer.min).all(|(a, b)| a >= b) && inner.max.iter().zip(&outer.max).all(|(a, b)| a <= b);
    if ok {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("{:?}..{:?} must lie inside {outer_name} {:?}..{:?}", inner.min, inner.max, outer.min, outer.max),
        ))
    }
}

fn inside(p: &[f64], b: &BoxConfig) -> bool {
    p.iter().zip(b.min.iter().zip(&b.max)).all(|(x, (lo, hi))| x >= lo && x <= hi)
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}
