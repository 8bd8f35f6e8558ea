//! Rewards (thesis eq. 3.11 for `collaborative`, eq. 5.11 for `individual`; model.md §5).
//!
//! Each term is normalised to [0, 1] (the error-change term to [-1, 1]), weighted by
//! alpha_1..alpha_4, the action change weight (`action_change`) and the pretension
//! weight (`pretension`; neither in the thesis, both default 0), divided by the sum of
//! the weights and multiplied by -scale, so with the default alpha_2 = 0 every reward
//! lies in [-scale, 0].
//!
//! Normalisations (stated once here, used everywhere):
//! - position and cable-length errors are divided by the observation length scale
//!   (shared by all robots, so rewards are comparable across robots) and capped at 1;
//! - currents are mapped from [i_min, i_max] of the motor to [0, 1];
//! - the saturation gap |a - u_sat| is measured in normalised action units (u_sat divided
//!   by the set-speed limit) and divided by 2, the width of the action range;
//! - the action change |a_t - a_t-1| is divided by 2 as well;
//! - the pretension term is the current term of the n - dof least-loaded cables, counted
//!   among the cables still attached (a broken cable draws no current and holds nothing).

use crate::config::RewardConfig;
use crate::error::ConfigError;

/// How the reward is shared between the cable agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RewardMode {
    /// Every agent receives the same reward from the end-effector position error (r1).
    Collaborative,
    /// Agent k is rewarded on its own cable-length error and current (r2).
    Individual,
}

impl RewardMode {
    pub const NAMES: [&'static str; 2] = ["collaborative", "individual"];

    pub fn parse(name: &str) -> Result<Self, ConfigError> {
        match name {
            "collaborative" => Ok(Self::Collaborative),
            "individual" => Ok(Self::Individual),
            other => Err(ConfigError::new(
                "reward_mode",
                format!("unknown reward mode {other:?}; choose one of {}", Self::NAMES.join(", ")),
            )),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Collaborative => "collaborative",
            Self::Individual => "individual",
        }
    }
}

/// What one step's rewards are computed from.
#[derive(Debug, Clone, Copy)]
pub struct RewardInputs<'a> {
    /// |X_target - X| now and one step earlier, m.
    pub position_error: f64,
    pub previous_position_error: f64,
    /// |L_target,k - L_k| now and one step earlier, m.
    pub cable_error: &'a [f64],
    pub previous_cable_error: &'a [f64],
    /// Motor currents, A.
    pub current: &'a [f64],
    /// Normalised action a_k (clipped to [-1, 1]) and applied set speed u_sat,k / limit.
    pub action: &'a [f64],
    pub applied: &'a [f64],
    /// The normalised actions of the step before, a_t-1 (0 after a reset).
    pub previous_action: &'a [f64],
    /// Which cables are still attached (false once a cable has broken).
    pub alive: &'a [bool],
}

/// Normalisation constants of the reward terms.
#[derive(Debug, Clone, Copy)]
pub struct RewardScales {
    /// Errors are divided by this, m.
    pub length_scale: f64,
    /// Motor current limits [i_min, i_max], A.
    pub current_limits: [f64; 2],
    /// The end effector's degrees of freedom: the attached cables beyond them are how
    /// many the least current distribution of a wrench leaves at a bound (a vertex of
    /// its LP).
    pub dof: usize,
}

/// x >= 0 itself (`delta` = 0), or its Huber form with a quadratic well of width `delta`.
#[inline]
fn huber(x: f64, delta: f64) -> f64 {
    if x < delta {
        x * x / (2.0 * delta)
    } else {
        x - 0.5 * delta
    }
}

/// An error (>= 0, m) as a reward term: e / scale (Huber-shaped with `smoothing`, m), capped at 1.
#[inline]
fn error_term(error: f64, scale: f64, smoothing: f64) -> f64 {
    (huber(error, smoothing) / scale).min(1.0)
}

#[inline]
fn current_term(current: f64, limits: [f64; 2]) -> f64 {
    ((current - limits[0]) / (limits[1] - limits[0])).clamp(0.0, 1.0)
}

/// The saturation gap |a - u_sat| / 2 (Huber-shaped with `smoothing`, normalised units), capped at 1.
#[inline]
fn gap_term(action: f64, applied: f64, smoothing: f64) -> f64 {
    huber((action - applied).abs() * 0.5, smoothing).min(1.0)
}

/// The action change |a_t - a_t-1| / 2, in [0, 1] for actions in [-1, 1].
#[inline]
fn change_term(action: f64, previous: f64) -> f64 {
    (action - previous).abs() * 0.5
}

/// The current terms of the attached cables beyond the degrees of freedom that draw the
/// least (the attached cables' terms are written into `scratch`): their mean, and the
/// largest of them (the threshold of "least-loaded"); nothing when none is beyond them.
fn least_loaded(current: &[f64], alive: &[bool], limits: [f64; 2], dof: usize, scratch: &mut [f64]) -> (f64, f64) {
    let mut attached = 0;
    for (&c, _) in current.iter().zip(alive).filter(|(_, &a)| a) {
        scratch[attached] = current_term(c, limits);
        attached += 1;
    }
    if attached <= dof {
        return (0.0, f64::NEG_INFINITY);
    }
    let r = attached - dof;
    let (smaller, nth, _) = scratch[..attached].select_nth_unstable_by(r - 1, f64::total_cmp);
    ((smaller.iter().sum::<f64>() + *nth) / r as f64, *nth)
}

/// Write one reward per cable into `out`.
pub fn compute(mode: RewardMode, cfg: &RewardConfig, scales: RewardScales, inputs: &RewardInputs<'_>, out: &mut [f64]) {
    let [a1, a2, a3, a4] = cfg.alpha;
    let a5 = cfg.action_change;
    let a6 = cfg.pretension;
    let norm = -cfg.scale / (a1 + a2 + a3 + a4 + a5 + a6);
    // `out` is the scratch of the sort; skipped when unpriced (a sort per step).
    let (pretension, threshold) = if a6 > 0.0 {
        least_loaded(inputs.current, inputs.alive, scales.current_limits, scales.dof, out)
    } else {
        (0.0, f64::NEG_INFINITY)
    };
    let ls = scales.length_scale;
    match mode {
        RewardMode::Collaborative => {
            let n = inputs.current.len() as f64;
            let e = error_term(inputs.position_error, ls, cfg.error_smoothing);
            let de = ((inputs.position_error - inputs.previous_position_error) / ls).clamp(-1.0, 1.0);
            let i = inputs.current.iter().map(|&c| current_term(c, scales.current_limits)).sum::<f64>() / n;
            let gap =
                inputs.action.iter().zip(inputs.applied).map(|(&a, &u)| gap_term(a, u, cfg.gap_smoothing)).sum::<f64>()
                    / n;
            let change =
                inputs.action.iter().zip(inputs.previous_action).map(|(&a, &p)| change_term(a, p)).sum::<f64>() / n;
            let r = norm * (a1 * e + a2 * de + a3 * i + a4 * gap + a5 * change + a6 * pretension);
            out.fill(r);
        }
        RewardMode::Individual => {
            for (k, o) in out.iter_mut().enumerate() {
                let e = error_term(inputs.cable_error[k], ls, cfg.error_smoothing);
                let de = ((inputs.cable_error[k] - inputs.previous_cable_error[k]) / ls).clamp(-1.0, 1.0);
                let own = current_term(inputs.current[k], scales.current_limits);
                let i = own.powi(2);
                let gap = gap_term(inputs.action[k], inputs.applied[k], cfg.gap_smoothing);
                let change = change_term(inputs.action[k], inputs.previous_action[k]);
                // A least-loaded cable pays for its own current above i_min.
                let pretension = if own <= threshold { own } else { 0.0 };
                *o = norm * (a1 * e + a2 * de + a3 * i + a4 * gap + a5 * change + a6 * pretension);
            }
        }
    }
}
