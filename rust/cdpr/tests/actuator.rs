//! Current saturation of the action (model.md §4, thesis eq. 3.4-3.6).

mod common;

use cdpr::actuator::{current, saturate};
use common::{rng, robot, robot_with};
use rand::Rng;

/// For random actions in [-1, 1] and measured winding speeds, the applied set speed gives
/// a current within [i_min, i_max]; unsaturated commands pass unchanged. Tolerance 1e-9 A:
/// u_sat = i_sat / K + v and back costs a few ulps of |v| <= 100 rps, i.e. ~1e-14 A.
#[test]
fn applied_set_speed_keeps_the_current_within_limits() {
    let mut rng = rng(11);
    for overrides in [None, Some("motor: {speed_gain: 2.5, current_limits: [0.5, 4.0]}")] {
        let robot = robot_with("cdpr8", overrides);
        let motor = &robot.config.motor;
        let [i_min, i_max] = motor.current_limits;
        let (mut saturated, mut passed) = (0, 0);
        for _ in 0..20_000 {
            let a = rng.random_range(-1.0..=1.0);
            // Measured speeds beyond the set-speed limit occur when the EE is pushed.
            let v = rng.random_range(-2.0 * motor.speed_limit..2.0 * motor.speed_limit);
            let s = saturate(motor, a, v);
            assert_eq!(s.requested, a * motor.speed_limit);
            let i = current(motor, s.applied, v);
            assert!(i >= i_min - 1e-9 && i <= i_max + 1e-9, "a {a}, v {v}: current {i} outside [{i_min}, {i_max}]");
            let unsaturated = current(motor, s.requested, v);
            if (i_min..=i_max).contains(&unsaturated) {
                assert!(!s.saturated);
                assert_eq!(s.applied, s.requested, "an unsaturated command must pass unchanged");
                passed += 1;
            } else {
                assert!(s.saturated);
                // Saturation lands exactly on the violated limit.
                let limit = if unsaturated < i_min { i_min } else { i_max };
                assert!((i - limit).abs() < 1e-9, "a {a}, v {v}: saturated to {i}, not {limit}");
                saturated += 1;
            }
        }
        // Both branches were exercised.
        assert!(saturated > 1000 && passed > 100, "saturated {saturated}, passed {passed}");
    }
}

/// The speed loop: i = K_motor (u - v) (eq. 2.16).
#[test]
fn speed_loop_current() {
    let robot = robot_with("cdpr4", Some("motor: {speed_gain: 2.0}"));
    let motor = &robot.config.motor;
    assert_eq!(current(motor, 3.0, 1.0), 4.0);
    assert_eq!(current(motor, -1.0, 1.0), -4.0);
}

/// Thesis example: at rest a = 0.02 (1 rps) gives 1 A, inside [0.3, 6]: unchanged; a = 0
/// (0 A) is raised to i_min: u_sat = 0.3 rps; a = 1 (50 A) is cut to 6 rps.
#[test]
fn saturation_examples_at_rest() {
    let robot = robot("cdpr4");
    let motor = &robot.config.motor;
    let s = saturate(motor, 0.02, 0.0);
    assert!(!s.saturated && s.applied == s.requested && (s.requested - 1.0).abs() < 1e-12);
    let s = saturate(motor, 0.0, 0.0);
    assert!(s.saturated && (s.applied - 0.3).abs() < 1e-12);
    let s = saturate(motor, 1.0, 0.0);
    assert!(s.saturated && (s.applied - 6.0).abs() < 1e-12);
    // Reeling in at 10 rps, a = 0.3 (15 rps) gives 5 A: unchanged.
    let s = saturate(motor, 0.3, 10.0);
    assert!(!s.saturated && (s.applied - 15.0).abs() < 1e-12);
}
