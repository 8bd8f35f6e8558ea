//! Cable and winch failures (docs/model.md §10, the `faults:` section of the robot config):
//! which cables fail in an episode, when, and what each cable is since.
//!
//! An episode's failures are planned at reset: the scheduled ones, and the random one
//! drawn from the fifth RNG stream of the episode seed (so env `i` of a batch seeded `s`
//! plans what a single env reset with `env_seed(s, i)` plans). A failure takes effect at
//! the first control step that starts at or after its time. What it does is carried out
//! where the physics lives: the integrators ([`crate::dynamics`], [`crate::elastic`]) read
//! [`CableCondition`], the saturation uses [`FaultState::current_limits`], the checks
//! drop broken cables ([`crate::checks::StepChecks::with_faults`]) and the env zeroes a
//! broken cable's observation and reward and ends the episode when the pose stays
//! wrench infeasible (`faults.infeasible_grace_s`).

use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{FaultKind, FaultsConfig};
use crate::robot::Robot;

/// What a cable is at a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CableCondition {
    Working,
    /// No tension; the motor runs unloaded.
    Broken,
    /// The drum is locked: the cable is an elastic cable of fixed rest length
    /// `rest_length` (m; the elastic model keeps its own rest length).
    Stuck {
        rest_length: f64,
    },
    /// The upper current limit is `factor` times the configured one.
    Weak {
        factor: f64,
    },
}

/// One planned failure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    pub cable: usize,
    pub kind: FaultKind,
    /// The control step it takes effect at (its time rounded up to the control period).
    pub step: usize,
    pub factor: f64,
}

/// The failures of one env's episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultState {
    rng: ChaCha8Rng,
    /// This episode's failures not yet in effect, in step order.
    pending: Vec<Fault>,
    condition: Vec<CableCondition>,
    /// Per cable: when it failed, s (-1 while it works).
    failure_time: Vec<f64>,
    /// Per cable: the control step it failed in (`usize::MAX` while it works).
    failure_step: Vec<usize>,
    /// Consecutive control steps, since a failure, at infeasible poses.
    infeasible_steps: usize,
    /// Whether any cable is not `Working` (kept with `condition`: the step's plain path
    /// asks this several times per step).
    any_failed: bool,
}

impl FaultState {
    pub fn new(n_cables: usize) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(0),
            pending: Vec::new(),
            condition: vec![CableCondition::Working; n_cables],
            failure_time: vec![-1.0; n_cables],
            failure_step: vec![usize::MAX; n_cables],
            infeasible_steps: 0,
            any_failed: false,
        }
    }

    /// Restart the RNG from the episode seed (stream 4).
    pub fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.rng.set_stream(4);
    }

    /// Plan a new episode: every cable works again; the scheduled failures and, with its
    /// probability, the random one (drawn only when configured, so the stream is untouched
    /// otherwise).
    pub fn reset(&mut self, config: &FaultsConfig, dt: f64) {
        let n = self.condition.len();
        self.condition.fill(CableCondition::Working);
        self.failure_time.fill(-1.0);
        self.failure_step.fill(usize::MAX);
        self.infeasible_steps = 0;
        self.any_failed = false;
        // Rounded up, less a rounding allowance: a failure at 2 s with dt = 0.01 s acts at step 200.
        let step = |time: f64| (time / dt - 1e-9).ceil().max(0.0) as usize;
        self.pending = config
            .scheduled
            .iter()
            .map(|f| Fault { cable: f.cable, kind: f.kind, step: step(f.time), factor: f.factor })
            .collect();
        if let Some(r) = &config.random {
            if self.rng.random::<f64>() < r.probability {
                let [lo, hi] = r.time;
                let time = if lo < hi { self.rng.random_range(lo..=hi) } else { lo };
                let cable = self.rng.random_range(0..n);
                self.pending.push(Fault { cable, kind: r.kind, step: step(time), factor: r.factor });
            }
        }
        // Stable: of two failures of one cable at one step, the scheduled one acts.
        self.pending.sort_by_key(|f| f.step);
    }

    /// The failures that take effect at control step `step` (the step about to be taken),
    /// now removed from the plan. A cable that already failed keeps its first failure.
    pub fn due(&mut self, step: usize) -> Vec<Fault> {
        let due = self.pending.iter().take_while(|f| f.step <= step).count();
        if due == 0 {
            return Vec::new(); // the step of (almost) every step: nothing allocated
        }
        let mut seen = vec![false; self.condition.len()];
        let mut faults: Vec<Fault> = self.pending.drain(..due).collect();
        faults.retain(|f| {
            self.condition[f.cable] == CableCondition::Working && !std::mem::replace(&mut seen[f.cable], true)
        });
        faults
    }

    /// Put `fault` into effect in control step `step` (at time `time`); a stuck cable
    /// keeps `rest_length`.
    pub fn fail(&mut self, fault: &Fault, step: usize, time: f64, rest_length: f64) {
        self.condition[fault.cable] = match fault.kind {
            FaultKind::Break => CableCondition::Broken,
            FaultKind::Stuck => CableCondition::Stuck { rest_length },
            FaultKind::Weak => CableCondition::Weak { factor: fault.factor },
        };
        self.failure_time[fault.cable] = time;
        self.failure_step[fault.cable] = step;
        self.any_failed = true;
    }

    /// Whether a cable has failed in this episode.
    pub fn any_failed(&self) -> bool {
        self.any_failed
    }

    pub fn condition(&self) -> &[CableCondition] {
        &self.condition
    }

    pub fn is_broken(&self, cable: usize) -> bool {
        self.condition[cable] == CableCondition::Broken
    }

    /// Whether cable `cable`'s agent has left once `steps` control steps are taken: it
    /// broke in an earlier step than the last (the step it broke in gives its final observation).
    pub fn left_before(&self, cable: usize, steps: usize) -> bool {
        self.is_broken(cable) && self.failure_step[cable].saturating_add(1) < steps
    }

    /// Cable `cable`'s current limits [i_min, i_max], A, on `robot`.
    pub fn current_limits(&self, robot: &Robot, cable: usize) -> [f64; 2] {
        let [lo, hi] = robot.config.motor.current_limits;
        match self.condition[cable] {
            CableCondition::Weak { factor } => [lo, hi * factor],
            _ => [lo, hi],
        }
    }

    /// Each cable's tension limits [T_min, T_max], N, for the wrench feasibility: `None`
    /// for a broken cable (it takes no part), the lowered upper limit for a weak one.
    pub fn tension_limits(&self, robot: &Robot) -> Vec<Option<[f64; 2]>> {
        (0..robot.n_cables())
            .map(|k| {
                let [lo, hi] = self.current_limits(robot, k);
                (!self.is_broken(k)).then_some([lo * robot.tension_per_amp, hi * robot.tension_per_amp])
            })
            .collect()
    }

    /// Put into effect the scheduled failures of `robot`'s config due by control step
    /// `step` (the random one is an episode's draw and is left out):
    /// what a static analysis of a failed robot needs. Returns whether a cable failed.
    pub fn apply_scheduled(&mut self, robot: &Robot, step: usize) -> bool {
        let due = self.due(step);
        for fault in &due {
            // Only the dynamics read a stuck cable's rest length; the checks do not.
            self.fail(fault, step, step as f64 * robot.config.dt, 0.0);
        }
        !due.is_empty()
    }

    /// The failures of `robot`'s `faults.scheduled`, planned for an episode (no random one).
    pub fn scheduled(robot: &Robot) -> Self {
        let mut state = Self::new(robot.n_cables());
        let config = FaultsConfig { random: None, ..robot.config.faults.clone() };
        state.reset(&config, robot.config.dt);
        state
    }

    /// Count one control step at a pose that is (or is not) wrench feasible; whether the
    /// remaining cables have failed to hold the pose for longer than `grace_s`.
    pub fn infeasible_too_long(&mut self, feasible: bool, dt: f64, grace_s: f64) -> bool {
        if !self.any_failed() || feasible {
            self.infeasible_steps = 0;
            return false;
        }
        self.infeasible_steps += 1;
        self.infeasible_steps as f64 * dt > grace_s
    }

    /// Write the `alive`, `fault_kind` and `fault_time` outputs.
    pub fn report(&self, alive: &mut [bool], kind: &mut [f64], time: &mut [f64]) {
        if !self.any_failed {
            // One pass, not three `fill`s: for a few cables, three memset calls cost more.
            for ((a, k), t) in alive.iter_mut().zip(kind.iter_mut()).zip(time.iter_mut()) {
                (*a, *k, *t) = (true, 0.0, -1.0);
            }
            return;
        }
        for (k, condition) in self.condition.iter().enumerate() {
            alive[k] = *condition != CableCondition::Broken;
            kind[k] = match condition {
                CableCondition::Working => 0.0,
                CableCondition::Broken => FaultKind::Break.code(),
                CableCondition::Stuck { .. } => FaultKind::Stuck.code(),
                CableCondition::Weak { .. } => FaultKind::Weak.code(),
            };
        }
        time.copy_from_slice(&self.failure_time);
    }

    /// Whether `self` (from a snapshot) fits `robot`: one entry per cable, planned cables
    /// that exist, `any_failed` that agrees with the conditions, finite stuck lengths, and
    /// weak factors (in effect or planned) that leave the upper current limit above the
    /// lower (what validation ensures for a config).
    pub(crate) fn fits(&self, robot: &Robot) -> bool {
        let n = robot.n_cables();
        let [lo, hi] = robot.config.motor.current_limits;
        let weak_ok = |factor: f64| hi * factor > lo; // false for NaN too
        [self.condition.len(), self.failure_time.len(), self.failure_step.len()].iter().all(|len| *len == n)
            && self.pending.iter().all(|f| f.cable < n && (f.kind != FaultKind::Weak || weak_ok(f.factor)))
            && self.any_failed == self.condition.iter().any(|c| *c != CableCondition::Working)
            && self.condition.iter().all(|c| match c {
                CableCondition::Stuck { rest_length } => rest_length.is_finite(),
                CableCondition::Weak { factor } => weak_ok(*factor),
                _ => true,
            })
    }
}
