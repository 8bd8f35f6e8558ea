//! The winch's internal speed loop and the current saturation of the action
//! (thesis eq. 2.16 and eq. 3.4-3.6, model.md §4).

use crate::config::MotorConfig;

/// Result of saturating one set speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturated {
    /// Set speed requested by the agent, rps (a * speed_limit).
    pub requested: f64,
    /// Set speed the motor receives, rps: u_sat = i_sat / K_motor + v (eq. 3.6).
    pub applied: f64,
    /// Whether the current limits changed the command.
    pub saturated: bool,
}

/// Saturate the normalised action `action` (already clipped to [-1, 1]) for a winch whose
/// measured winding speed is `v` rps: i = K_motor (u - v) (eq. 3.4), clipped to the
/// current limits (eq. 3.5), mapped back to a set speed (eq. 3.6).
#[inline]
pub fn saturate(motor: &MotorConfig, action: f64, v: f64) -> Saturated {
    let requested = action * motor.speed_limit;
    let current = motor.speed_gain * (requested - v);
    let [i_min, i_max] = motor.current_limits;
    let clipped = current.clamp(i_min, i_max);
    if clipped == current {
        Saturated { requested, applied: requested, saturated: false }
    } else {
        Saturated { requested, applied: clipped / motor.speed_gain + v, saturated: true }
    }
}

/// Motor current of the speed loop, A: i = K_motor (u - v) (eq. 2.16).
#[inline]
pub fn current(motor: &MotorConfig, set_speed: f64, v: f64) -> f64 {
    motor.speed_gain * (set_speed - v)
}
