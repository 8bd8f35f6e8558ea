//! Rewards (model.md §5, thesis eq. 3.11 and 5.11).

mod common;

use cdpr::config::RewardConfig;
use cdpr::reward::{compute, RewardInputs, RewardMode, RewardScales};
use cdpr::{Env, EnvOptions, TrajectoryKind};
use common::{arc_robot, rng, robot, ROBOTS};
use rand::Rng;

const MODES: [RewardMode; 2] = [RewardMode::Collaborative, RewardMode::Individual];

/// Rounding slack on the range check: the reward is a sum of a few O(scale) terms.
const EPS: f64 = 1e-9;

#[derive(Clone)]
struct Sample {
    position_error: f64,
    previous_position_error: f64,
    cable_error: Vec<f64>,
    previous_cable_error: Vec<f64>,
    current: Vec<f64>,
    action: Vec<f64>,
    applied: Vec<f64>,
    previous_action: Vec<f64>,
    alive: Vec<bool>,
}

impl Sample {
    fn inputs(&self) -> RewardInputs<'_> {
        RewardInputs {
            position_error: self.position_error,
            previous_position_error: self.previous_position_error,
            cable_error: &self.cable_error,
            previous_cable_error: &self.previous_cable_error,
            current: &self.current,
            action: &self.action,
            applied: &self.applied,
            previous_action: &self.previous_action,
            alive: &self.alive,
        }
    }
}

/// Random inputs well beyond the normal ranges (errors past the length scale, negative
/// currents and currents past i_max, applied set speeds past the action range).
fn random_sample<R: Rng>(rng: &mut R, n: usize) -> Sample {
    let mut v = |lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| rng.random_range(lo..hi)).collect() };
    let (cable_error, previous_cable_error) = (v(0.0, 12.0), v(0.0, 12.0));
    let (current, action, applied) = (v(-3.0, 10.0), v(-1.0, 1.0), v(-3.0, 3.0));
    let previous_action = v(-1.0, 1.0);
    Sample {
        position_error: rng.random_range(0.0..12.0),
        previous_position_error: rng.random_range(0.0..12.0),
        cable_error,
        previous_cable_error,
        current,
        action,
        applied,
        previous_action,
        alive: vec![true; n],
    }
}

/// A robot on target at rest: no errors, no actions, only its cables' currents and
/// which of them are attached.
fn at_rest(current: Vec<f64>, alive: Vec<bool>) -> Sample {
    let n = current.len();
    Sample {
        position_error: 0.0,
        previous_position_error: 0.0,
        cable_error: vec![0.0; n],
        previous_cable_error: vec![0.0; n],
        current,
        action: vec![0.0; n],
        applied: vec![0.0; n],
        previous_action: vec![0.0; n],
        alive,
    }
}

fn scales(robot: &cdpr::Robot) -> RewardScales {
    RewardScales {
        length_scale: robot.config.observation.length_scale,
        current_limits: robot.config.motor.current_limits,
        dof: robot.dof,
    }
}

/// With the default alphas (alpha_2 = 0) every reward lies in [-scale, 0], both modes,
/// and the collaborative reward is the same for every cable.
#[test]
fn rewards_lie_in_minus_scale_to_zero_for_random_inputs() {
    let mut rng = rng(21);
    for name in ROBOTS {
        let robot = robot(name);
        let cfg = &robot.config.reward;
        assert_eq!(cfg.alpha[1], 0.0, "{name}: the default alpha_2 is 0");
        let n = robot.n_cables();
        let mut out = vec![f64::NAN; n];
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..2000 {
            let s = random_sample(&mut rng, n);
            for mode in MODES {
                compute(mode, cfg, scales(&robot), &s.inputs(), &mut out);
                for r in &out {
                    assert!(*r >= -cfg.scale - EPS && *r <= EPS, "{name} {mode:?}: reward {r}");
                    lo = lo.min(*r);
                    hi = hi.max(*r);
                }
                if mode == RewardMode::Collaborative {
                    assert!(out.iter().all(|r| *r == out[0]), "{name}: collaborative rewards differ: {out:?}");
                }
            }
        }
        // The random inputs reach deep into the range (not a vacuous check).
        assert!(lo < -0.5 * cfg.scale && hi > -0.5 * cfg.scale, "{name}: rewards only in [{lo}, {hi}]");
    }
}

/// The worst case reaches -scale exactly: every term at its maximum.
#[test]
fn worst_case_reward_is_minus_scale() {
    let robot = robot("cdpr4");
    let cfg = &robot.config.reward;
    let n = 4;
    let s = Sample {
        position_error: 100.0,
        previous_position_error: 100.0,
        cable_error: vec![100.0; n],
        previous_cable_error: vec![100.0; n],
        current: vec![6.0; n],
        action: vec![1.0; n],
        applied: vec![-1.0; n],
        previous_action: vec![-1.0; n],
        alive: vec![true; n],
    };
    let mut out = vec![0.0; n];
    // With and without the action change and pretension terms.
    for cfg in [cfg.clone(), RewardConfig { action_change: 0.7, pretension: 0.3, ..cfg.clone() }] {
        for mode in MODES {
            compute(mode, &cfg, scales(&robot), &s.inputs(), &mut out);
            for r in &out {
                assert!((r + cfg.scale).abs() < 1e-12, "{mode:?}: {r}");
            }
        }
    }
}

/// Perfect tracking with no saturation gap: only the (tiny, alpha_3 = 0.001) current term
/// remains, so the reward is within 0.1 % of the range from the top; at i_min it is 0.
#[test]
fn perfect_tracking_rewards_near_the_top() {
    let robot = robot("cdpr8");
    let cfg = &robot.config.reward;
    let n = robot.n_cables();
    let mut s = Sample {
        position_error: 0.0,
        previous_position_error: 0.0,
        cable_error: vec![0.0; n],
        previous_cable_error: vec![0.0; n],
        current: vec![1.4; n], // a typical hold current, A
        action: vec![0.03; n],
        applied: vec![0.03; n],
        previous_action: vec![0.03; n],
        alive: vec![true; n],
    };
    let mut out = vec![0.0; n];
    for mode in MODES {
        compute(mode, cfg, scales(&robot), &s.inputs(), &mut out);
        for r in &out {
            assert!(*r <= 0.0 && *r > -1e-3 * cfg.scale, "{mode:?}: perfect tracking gave {r}");
        }
    }
    s.current = vec![robot.config.motor.current_limits[0]; n];
    for mode in MODES {
        compute(mode, cfg, scales(&robot), &s.inputs(), &mut out);
        assert!(out.iter().all(|r| *r == 0.0), "{mode:?}: {out:?}");
    }
}

/// Each term alone, at its normalisation: the reward is -scale * alpha_i / sum(alpha).
#[test]
fn terms_are_normalised_as_documented() {
    let robot = robot("cdpr4");
    let cfg = &robot.config.reward;
    let [a1, a2, a3, a4] = cfg.alpha;
    let sum = a1 + a2 + a3 + a4;
    let ls = robot.config.observation.length_scale;
    let [i_min, i_max] = robot.config.motor.current_limits;
    let base = at_rest(vec![i_min; 4], vec![true; 4]);
    let mut out = vec![0.0; 4];
    let check = |mode, s: &Sample, expected: f64, out: &mut Vec<f64>| {
        compute(mode, cfg, scales(&robot), &s.inputs(), out);
        assert!((out[0] - expected).abs() < 1e-12, "{mode:?}: {} vs {expected}", out[0]);
    };
    // Error of half the length scale: term 0.5.
    let s = Sample { position_error: 0.5 * ls, cable_error: vec![0.5 * ls; 4], ..base.clone() };
    check(RewardMode::Collaborative, &s, -cfg.scale * a1 * 0.5 / sum, &mut out);
    check(RewardMode::Individual, &s, -cfg.scale * a1 * 0.5 / sum, &mut out);
    // Current halfway up the range: term 0.5 (collaborative), 0.25 (individual, squared).
    let s = Sample { current: vec![0.5 * (i_min + i_max); 4], ..base.clone() };
    check(RewardMode::Collaborative, &s, -cfg.scale * a3 * 0.5 / sum, &mut out);
    check(RewardMode::Individual, &s, -cfg.scale * a3 * 0.25 / sum, &mut out);
    // Gap of 1 action unit: term 0.5 (divided by the width 2 of the action range).
    let s = Sample { action: vec![0.5; 4], applied: vec![-0.5; 4], ..base.clone() };
    check(RewardMode::Collaborative, &s, -cfg.scale * a4 * 0.5 / sum, &mut out);
    check(RewardMode::Individual, &s, -cfg.scale * a4 * 0.5 / sum, &mut out);
    // Action changed by 1 unit (no gap): term 0.5, its weight in the sum.
    let a5 = 0.3;
    let weighted = RewardConfig { action_change: a5, ..cfg.clone() };
    let s = Sample { action: vec![0.5; 4], applied: vec![0.5; 4], previous_action: vec![-0.5; 4], ..base.clone() };
    for mode in MODES {
        compute(mode, &weighted, scales(&robot), &s.inputs(), &mut out);
        let expected = -cfg.scale * a5 * 0.5 / (sum + a5);
        assert!((out[0] - expected).abs() < 1e-12, "{mode:?}: {} vs {expected}", out[0]);
        // Unweighted (the default), the change costs nothing.
        compute(mode, cfg, scales(&robot), &s.inputs(), &mut out);
        assert_eq!(out[0], 0.0, "{mode:?}");
    }
}

/// Individual rewards follow each cable's own error; collaborative ones do not.
#[test]
fn individual_rewards_are_per_cable() {
    let robot = robot("cdpr4");
    let cfg = &robot.config.reward;
    let s = Sample {
        position_error: 0.1,
        previous_position_error: 0.1,
        cable_error: vec![0.0, 0.1, 0.2, 0.4],
        ..at_rest(vec![1.0; 4], vec![true; 4])
    };
    let mut out = vec![0.0; 4];
    compute(RewardMode::Individual, cfg, scales(&robot), &s.inputs(), &mut out);
    assert!(out[0] > out[1] && out[1] > out[2] && out[2] > out[3], "{out:?}");
    compute(RewardMode::Collaborative, cfg, scales(&robot), &s.inputs(), &mut out);
    assert!(out.iter().all(|r| *r == out[0]));
    // The same for the action change: cable k pays for its own change.
    let weighted = RewardConfig { action_change: 1.0, ..cfg.clone() };
    let s = Sample {
        position_error: 0.0,
        cable_error: vec![0.0; 4],
        current: vec![robot.config.motor.current_limits[0]; 4],
        action: vec![0.0, 0.1, 0.2, 0.4],
        applied: vec![0.0, 0.1, 0.2, 0.4],
        ..s.clone()
    };
    compute(RewardMode::Individual, &weighted, scales(&robot), &s.inputs(), &mut out);
    assert!(out[0] == 0.0 && out[0] > out[1] && out[1] > out[2] && out[2] > out[3], "{out:?}");
}

/// The Huber shape both smoothing settings give a term x: x^2 / (2 delta) below delta,
/// x - delta / 2 above.
fn huber(x: f64, delta: f64) -> f64 {
    if x < delta {
        x * x / (2.0 * delta)
    } else {
        x - delta / 2.0
    }
}

/// A reward config with one term (weight 1 at `term`), scale 1, no smoothing.
fn one_term(term: usize) -> RewardConfig {
    let mut alpha = [0.0; 4];
    alpha[term] = 1.0;
    RewardConfig {
        alpha,
        scale: 1.0,
        termination_penalty: 0.0,
        error_smoothing: 0.0,
        gap_smoothing: 0.0,
        action_change: 0.0,
        pretension: 0.0,
    }
}

/// Cable 0's reward (`mode`) when every cable and the end effector have error `error`
/// (m) and every cable's command `action` was cut to 0 by the saturation.
fn reward_at(cfg: &RewardConfig, mode: RewardMode, error: f64, action: f64) -> f64 {
    let robot = robot("cdpr4");
    let s = Sample {
        position_error: error,
        previous_position_error: error,
        cable_error: vec![error; 4],
        previous_cable_error: vec![error; 4],
        current: vec![1.0; 4],
        action: vec![action; 4],
        applied: vec![0.0; 4],
        previous_action: vec![0.0; 4],
        alive: vec![true; 4],
    };
    let mut out = vec![0.0; 4];
    compute(mode, cfg, scales(&robot), &s.inputs(), &mut out);
    out[0]
}

/// `reward.error_smoothing` (Huber, width delta) in both modes: continuous with a
/// continuous slope at delta, flat at the bottom, and the thesis's linear term when
/// delta = 0.
#[test]
fn error_smoothing_is_a_huber_well() {
    let delta = 0.02;
    let linear = one_term(0);
    let smooth = RewardConfig { error_smoothing: delta, ..linear.clone() };
    let ls = robot("cdpr4").config.observation.length_scale;
    for mode in MODES {
        let reward = |cfg: &RewardConfig, e: f64| reward_at(cfg, mode, e, 0.0);
        for e in [0.0, 0.005, 0.01, 0.019, 0.05, 0.3] {
            assert!((reward(&linear, e) + e / ls).abs() < 1e-12, "{mode:?}: linear at {e}");
            assert!((reward(&smooth, e) + huber(e, delta) / ls).abs() < 1e-12, "{mode:?}: huber at {e}");
        }
        let (below, above) = (reward(&smooth, delta - 1e-9), reward(&smooth, delta + 1e-9));
        assert!((below - above).abs() < 1e-9, "continuous at delta");
        let slope = |e: f64| (reward(&smooth, e + 1e-7) - reward(&smooth, e - 1e-7)) / 2e-7;
        assert!((slope(delta - 1e-6) - slope(delta + 1e-6)).abs() < 1e-3, "slope continuous at delta");
        assert!(slope(1e-4).abs() < 0.01 * slope(0.1).abs(), "flat at the bottom of the well");
    }
}

/// `reward.gap_smoothing` shapes the saturation gap g = |a - u_sat| / 2 the same way.
#[test]
fn gap_smoothing_is_a_huber_well() {
    let delta = 0.05;
    let linear = one_term(3);
    let smooth = RewardConfig { gap_smoothing: delta, ..linear.clone() };
    for a in [0.0, 0.02, 0.09, 0.2, 1.0] {
        let g: f64 = a / 2.0;
        assert!((reward_at(&linear, RewardMode::Individual, 0.0, a) + g).abs() < 1e-12, "linear at {a}");
        assert!((reward_at(&smooth, RewardMode::Individual, 0.0, a) + huber(g, delta)).abs() < 1e-12, "huber at {a}");
    }
}

/// With alpha_2 > 0 the error-change term can reward progress: the range becomes
/// [-scale, scale * alpha_2 / sum(alpha)].
#[test]
fn error_change_term_bounds() {
    let robot = robot("cdpr4");
    let cfg = RewardConfig {
        alpha: [1.0, 0.5, 0.001, 0.5],
        scale: 20.0,
        termination_penalty: 0.0,
        error_smoothing: 0.0,
        gap_smoothing: 0.0,
        action_change: 0.0,
        pretension: 0.0,
    };
    let sum: f64 = cfg.alpha.iter().sum();
    let mut rng = rng(22);
    let mut out = vec![0.0; 4];
    for _ in 0..2000 {
        let s = random_sample(&mut rng, 4);
        for mode in MODES {
            compute(mode, &cfg, scales(&robot), &s.inputs(), &mut out);
            for r in &out {
                assert!(*r >= -cfg.scale - EPS && *r <= cfg.scale * 0.5 / sum + EPS, "{mode:?}: {r}");
            }
        }
    }
}

/// Env rollouts with random actions (episodes end quickly: reset and go on): every
/// reward in [-scale, 0], collaborative rewards equal across cables. The reward scale is
/// an override here (10) to check it reaches the env.
#[test]
fn env_rollout_rewards_lie_in_range() {
    let mut rng = rng(23);
    for name in ROBOTS {
        let robot = arc_robot(name, Some("reward: {scale: 10.0}"));
        let scale = robot.config.reward.scale;
        assert_eq!(scale, 10.0);
        for mode in MODES {
            let options =
                EnvOptions { reward_mode: mode, trajectory: TrajectoryKind::Random, max_cycles: 1000, seed: 5 };
            let mut env = Env::new(robot.clone(), options, None).unwrap();
            env.reset(None).unwrap();
            let n = robot.n_cables();
            let (mut lo, mut episodes) = (0.0_f64, 0);
            for _ in 0..150 {
                let actions: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let out = env.step(&actions).unwrap();
                for r in out.reward {
                    assert!(*r >= -scale - EPS && *r <= EPS, "{name} {mode:?}: reward {r}");
                    lo = lo.min(*r);
                }
                if mode == RewardMode::Collaborative {
                    assert!(out.reward.iter().all(|r| *r == out.reward[0]));
                }
                if out.terminated || out.truncated {
                    episodes += 1;
                    env.reset(None).unwrap();
                }
            }
            assert!(lo < -0.05 * scale, "{name} {mode:?}: rewards never left the top ({lo})");
            println!("{name} {mode:?}: {episodes} episodes ended, lowest reward {lo:.2}");
        }
    }
}

/// Check alpha_6 alone on `s` against its definition: the mean current term of the
/// attached cables beyond the degrees of freedom that draw the least, for every cable
/// (collaborative); an attached cable's own term when it is one of them, else 0
/// (individual; a broken cable's reward is masked by the env, not here).
fn assert_pretension(name: &str, robot: &cdpr::Robot, s: &Sample) {
    let [i_min, i_max] = robot.config.motor.current_limits;
    let term = |i: f64| (i - i_min) / (i_max - i_min);
    let mut sorted: Vec<f64> = s.current.iter().zip(&s.alive).filter(|(_, &a)| a).map(|(&i, _)| i).collect();
    sorted.sort_by(f64::total_cmp);
    let r = sorted.len() - robot.dof;
    let least = &sorted[..r];
    let mean = least.iter().map(|&i| term(i)).sum::<f64>() / r as f64;
    let a6 = 0.4;
    let cfg = RewardConfig { pretension: a6, ..one_term(0) };
    let n = s.current.len();
    let mut out = vec![f64::NAN; n];
    compute(RewardMode::Collaborative, &cfg, scales(robot), &s.inputs(), &mut out);
    for o in &out {
        assert!((o + a6 * mean / (1.0 + a6)).abs() < 1e-12, "{name} collaborative: {o} vs {}", -a6 * mean / (1.0 + a6));
    }
    compute(RewardMode::Individual, &cfg, scales(robot), &s.inputs(), &mut out);
    for k in (0..n).filter(|&k| s.alive[k]) {
        let own = s.current[k];
        let expected = if least.contains(&own) { -a6 * term(own) / (1.0 + a6) } else { 0.0 };
        assert!((out[k] - expected).abs() < 1e-12, "{name} individual cable {k}: {} vs {expected}", out[k]);
    }
}

/// `reward.pretension` alpha_6 prices the current terms of the n - dof least-loaded
/// cables: their mean for every cable (collaborative), a cable's own when it is one of
/// them (individual); the loaded cables' currents cost nothing; unweighted, nothing.
#[test]
fn pretension_prices_the_least_loaded_cables() {
    for (name, currents) in
        [("cdpr4", vec![3.0, 1.2, 4.5, 0.9]), ("cdpr8", vec![2.0, 0.5, 3.1, 0.8, 1.1, 5.0, 0.7, 1.6])]
    {
        let robot = robot(name);
        let n = robot.n_cables();
        let s = at_rest(currents, vec![true; n]);
        // n - dof = 2 of 4 and 5 of 8 cables priced.
        assert_pretension(name, &robot, &s);
        // Unweighted, the currents cost nothing beyond alpha_3 (0 here).
        let mut out = vec![f64::NAN; n];
        compute(RewardMode::Collaborative, &one_term(0), scales(&robot), &s.inputs(), &mut out);
        assert!(out.iter().all(|o| *o == 0.0), "{name}: {out:?}");
    }
}

/// A broken cable (no current, `alive` false) is not one of the least-loaded cables:
/// the term prices the attached cables beyond the degrees of freedom, and nothing once
/// no attached cable is beyond them.
#[test]
fn pretension_counts_only_attached_cables() {
    let robot = robot("cdpr4");
    let (n, dof) = (robot.n_cables(), robot.dof);
    // Cable 1 broken: of the three attached, the least-loaded one (1.2 A) is priced.
    assert_pretension(
        "cdpr4, cable 1 broken",
        &robot,
        &at_rest(vec![3.0, 0.0, 4.5, 1.2], vec![true, false, true, true]),
    );
    // Only the degrees of freedom left attached: no cable is redundant, nothing priced.
    let s = at_rest(vec![3.0, 4.5, 0.0, 0.0], (0..n).map(|k| k < dof).collect());
    let cfg = RewardConfig { pretension: 0.4, ..one_term(0) };
    let mut out = vec![f64::NAN; n];
    for mode in MODES {
        compute(mode, &cfg, scales(&robot), &s.inputs(), &mut out);
        assert!(out.iter().all(|o| *o == 0.0), "{mode:?}: {out:?}");
    }
}
