//! Every parameter of the controller in one place, with the paper's defaults.

use crate::cem::CemConfig;
use crate::interval::Interval;
use crate::supervisor::SupervisorConfig;

/// Impedance of the controlled axis (section 2.1, eq. 1-2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisImpedance {
    /// Apparent mass M [kg].
    pub mass: f64,
    /// Nominal stiffness K [N/m].
    pub stiffness: f64,
    /// Nominal damping ratio zeta (used by `fixed` and before the first action).
    pub damping_ratio: f64,
}

impl Default for AxisImpedance {
    fn default() -> Self {
        AxisImpedance { mass: 10.0, stiffness: 500.0, damping_ratio: 0.7 }
    }
}

/// Plausibility limits of a measurement; anything outside is rejected (safety layer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasurementLimits {
    pub max_speed: f64,
    pub position: Interval,
    pub max_force: f64,
    /// Largest disagreement per control period between the position's change and the
    /// change the measured velocities give (trapezoid rule) [m]: a position that jumps
    /// (a glitch, a dropped sensor word read as 0) is rejected like a NaN.
    pub max_jump: f64,
}

impl Default for MeasurementLimits {
    fn default() -> Self {
        MeasurementLimits { max_speed: 3.0, position: Interval::new(-2.0, 2.0), max_force: 400.0, max_jump: 0.1 }
    }
}

/// What every high-level controller shares (Q-LMPVIC, MBRLC, the fixed impedance): the
/// control period, the inputs' saturation, the setpoint law and rate limit, the
/// reference impedance, the measurement limits, the seed and whether it learns.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerConfig {
    /// High-level control period [s] (paper: 6 Hz).
    pub control_period: f64,
    /// Saturation of u1, the setpoint [m] (the paper's virtual walls).
    pub setpoint_bounds: Interval,
    /// Saturation of u2, the damping ratio.
    pub damping_bounds: Interval,
    /// Largest setpoint change per control step [m], for every controller (a safety
    /// limit the human's motion never needs: 0.1 m per period is 0.6 m/s at 6 Hz, twice
    /// the scripted intent's peak; 0.04 m, 0.24 m/s, held every controller back. See
    /// docs/decisions.md).
    pub setpoint_rate_limit: f64,
    /// Gain G of the setpoint law x_d = x + G f_h / K of reference [20] (fixed impedance,
    /// MBRLC, Q-LMPVIC's warm-up); 0.1 in [20].
    pub lead_gain: f64,
    pub impedance: AxisImpedance,
    pub learning: bool,
    pub seed: u64,
    pub limits: MeasurementLimits,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            control_period: 1.0 / 6.0,
            setpoint_bounds: Interval::new(0.3, 0.7),
            damping_bounds: Interval::new(0.1, 5.0),
            setpoint_rate_limit: 0.1,
            lead_gain: 0.1,
            impedance: AxisImpedance::default(),
            learning: true,
            seed: 0,
            limits: MeasurementLimits::default(),
        }
    }
}

/// Q-LMPVIC configuration (sections 2.3-2.8), defaults as in the paper: the shared part
/// and the learner's.
#[derive(Clone, Debug, PartialEq)]
pub struct QlmpcConfig {
    pub base: ControllerConfig,
    /// Transitions between training events N_h (Algorithm 3).
    pub train_every: usize,
    /// How far the actor may put the setpoint from the measured position [m].
    pub setpoint_reach: f64,
    /// Std of the Gaussian exploration noise added to the actor's [setpoint, damping
    /// ratio] while learning, scaled by min(1, |f_h| / force_ref) so that there is no
    /// jitter while the human holds still. Not in the paper: without it the executed setpoint is a
    /// deterministic function of the state, and the ensemble cannot tell the input's
    /// effect (g1, g2 of eq. 11-13) from the state's.
    pub exploration_std: [f64; 2],
    /// Transitions of initial data collection (our addition, as in model-based RL
    /// practice): until the buffer holds this many, the executed command is the
    /// setpoint law of reference [20] with the damping ratio drawn uniformly in its
    /// bounds and the setpoint perturbed by `warmup_setpoint_std`, while the ensemble,
    /// critic and actor already learn. On-policy data from an untrained actor make the
    /// setpoint's effect unidentifiable (it moves with the state); this data does not.
    pub warmup_transitions: usize,
    pub warmup_setpoint_std: f64,
    /// Control periods each warm-up damping ratio is held (drawn log-uniformly).
    pub warmup_damping_hold: usize,
    /// Control periods the wall brake looks ahead at the proposed damping ratio, before
    /// one period at the most (`safety::wall_brake`; 0: off). Ours,
    /// not in the paper: the warm-up's low damping ratios carried the lab arm through a
    /// wall at 0.9 m/s (docs/decisions.md).
    pub wall_brake_periods: f64,
    /// Bound the executed setpoint by `lyapunov::structural_setpoint_bound`: U-bar's
    /// setpoint case with b1's sign from the plant's structure, not the learned model
    /// (ours; docs/decisions.md).
    pub force_sign_bound: bool,
    /// Largest lead gain of the executed setpoint: |x_d - x| <= max_lead_gain |f_h| / K
    /// (ours): the setpoint law of [20] with G = 0.1 is the same form, so this bounds the
    /// loop gain of the learned lead like a force-proportional setpoint law's. Infinite:
    /// no bound. 1.5 (docs/decisions.md): the best constant per subject often takes the
    /// grid's largest gain, 1.0, and the learned lead varies around it.
    pub max_lead_gain: f64,
    /// The damping floor raised by observed oscillation (`crate::supervisor`; ours).
    pub supervisor: SupervisorConfig,
    /// Sensed force below which the human is taken to hold still [N] (for
    /// `force_sign_bound`; the sensor's dead-band already maps small forces to 0).
    pub rest_force: f64,
    /// Compute the per-action diagnostics (Sontag's law h, the Lyapunov value V, the
    /// predicted f_h and the ensemble's disagreement; `ControllerStats`) of every action,
    /// beside the control path and published one period later (`qlmpc::monitor`). They
    /// cost a 7-period model rollout and change no command, so a plant that never reads
    /// them may turn them off (the Panda runs do). The FMU keeps them on: they are its
    /// outputs.
    pub diagnostics: bool,
    pub lyapunov: LyapunovConfig,
    pub cem: CemConfig,
    pub ensemble: EnsembleConfig,
    pub actor: ActorConfig,
    pub critic: CriticConfig,
    /// Discount gamma of the MPC cost and the Bellman target (eq. 78).
    pub discount: f64,
    /// Force scale of the stage cost (f_h / f_ref)^2 [N]; scaling does not move the optimum.
    pub force_ref: f64,
    /// Force below which there is "no interaction" (the sensor dead-band) [N].
    pub deadband: f64,
    /// Upper end of the damping ratios the learner chooses from (the actor's output
    /// range, the MPC's search, the warm-up's draws, and by default the supervisor's
    /// floor's cap; ours). 1.5: 0.6 N less over 80 held-out lab subjects (docs/decisions.md).
    /// None: the saturation's, the paper's [0.1, 5]. The guard and the wall brake keep the
    /// saturation.
    pub learned_damping_max: Option<f64>,
    pub batch_size: usize,
    /// Transitions kept for the ensemble and critic.
    pub replay_capacity: usize,
    /// Where training events run: 0 inline inside `act` (the paper's loop), n >= 1 on a
    /// worker thread beside the control loop, with the ensemble's members on up to n
    /// threads. The commands are the same for every value (see `qlmpc::training`).
    pub train_threads: usize,
    /// How far the training worker's nice value is raised above the control thread's
    /// (Linux; 0, the default: the same priority), see `crate::priority`.
    pub train_nice: u32,
}

impl Default for QlmpcConfig {
    fn default() -> Self {
        QlmpcConfig {
            base: ControllerConfig::default(),
            train_every: 5,
            setpoint_reach: 0.15,
            exploration_std: [0.005, 0.2],
            warmup_transitions: 360,
            warmup_setpoint_std: 0.03,
            warmup_damping_hold: 3,
            wall_brake_periods: 1.0,
            force_sign_bound: true,
            max_lead_gain: 1.5,
            supervisor: SupervisorConfig::default(),
            rest_force: 0.5,
            diagnostics: true,
            lyapunov: LyapunovConfig::default(),
            cem: CemConfig::default(),
            ensemble: EnsembleConfig::default(),
            actor: ActorConfig::default(),
            critic: CriticConfig::default(),
            discount: 0.9,
            force_ref: 10.0,
            learned_damping_max: Some(1.5),
            deadband: 2.0,
            batch_size: 32,
            replay_capacity: 3000,
            train_threads: 2,
            train_nice: 0,
        }
    }
}

/// The Lyapunov function (eq. 32) and the bounds U-bar (eq. 85-87).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LyapunovConfig {
    /// Weights P1 (velocity) and P2 (force) of V, eq. 32.
    pub p1: f64,
    pub p2: f64,
    /// Control periods of model response the Lie derivatives are taken over
    /// (`Ensemble::affine_over`); 1 is eq. 11-13 literally (docs/decisions.md).
    pub lie_periods: usize,
    /// Force f_rho of the Lyapunov region: where V <= 1/2 P2 f_rho^2, U-bar is not applied
    /// (the two-mode Lyapunov-based MPC of Mhaskar et al.; docs/decisions.md).
    pub region_force: f64,
    /// Apply U-bar to the actor's executed setpoint and damping ratio too. Off: over 18
    /// subjects it lowered the force for some and raised it for others, either input
    /// alone too (docs/decisions.md).
    pub bound_actor: [bool; 2],
    /// U-bar on the executed command only where the ensemble's members agree: each
    /// input is bounded by the loosest of the members' bounds, so where their Lie
    /// derivatives differ in sign it is free (off: the mean model's U-bar, which once
    /// locked the robot against the human; docs/decisions.md).
    pub agreement: bool,
}

impl Default for LyapunovConfig {
    fn default() -> Self {
        LyapunovConfig { p1: 1e-5, p2: 4e-4, lie_periods: 7, region_force: 15.0, bound_actor: [false; 2], agreement: true }
    }
}

impl LyapunovConfig {
    /// V on the Lyapunov region's boundary, 1/2 P2 f_rho^2.
    pub fn region_value(&self) -> f64 {
        0.5 * self.p2 * self.region_force.powi(2)
    }

    /// V of eq. 32 with these weights.
    pub fn function(&self) -> crate::lyapunov::Lyapunov {
        crate::lyapunov::Lyapunov { p1: self.p1, p2: self.p2 }
    }
}

/// The ensemble model (section 2.4): members, network shape, training.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnsembleConfig {
    pub members: usize,
    pub hidden_layers: usize,
    /// Units per hidden layer: 256, not the paper's 512 (`--set ensemble.width=512`): a
    /// quarter of the FLOPs, the same effort on held-out subjects (docs/decisions.md).
    pub width: usize,
    pub lr: f32,
    /// Adam minibatch steps per member and training event.
    pub steps: usize,
    /// The model also reads [xdot, f_h] one control period back (`replay::History`;
    /// ours, docs/decisions.md).
    pub history: bool,
}

impl Default for EnsembleConfig {
    fn default() -> Self {
        EnsembleConfig { members: 2, hidden_layers: 5, width: 256, lr: 1e-3, steps: 2, history: false }
    }
}

/// The actor (section 2.8, eq. 69-74), regressed on the CEM's answers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorConfig {
    /// Adam learning rate at strong interaction, at weak interaction, with none.
    pub lr_max: f32,
    pub lr_min: f32,
    pub lr_idle: f32,
    /// Force at which the learning rate reaches its maximum [N].
    pub lr_force: f64,
    /// Minibatch steps per training event, over the recent CEM answers.
    pub steps: usize,
    /// CEM answers kept for the regression.
    pub label_capacity: usize,
    /// The damping output log-uniform on its bounds (`Actor::log_damping`; ours).
    pub log_damping: bool,
    /// Under the lead law, output the lead gain instead of the setpoint (`SetpointOutput`).
    pub lead_output: bool,
    /// The untrained actor's damping ratio (its output bias; `Actor::start_damping_at`;
    /// ours). None: tanh 0, the geometric mean 0.71 of the bounds.
    pub initial_damping_ratio: Option<f64>,
}

impl Default for ActorConfig {
    fn default() -> Self {
        ActorConfig {
            lr_max: 1e-4,
            lr_min: 5e-5,
            lr_idle: 1e-5,
            lr_force: 20.0,
            steps: 20,
            label_capacity: 1000,
            log_damping: true,
            lead_output: false,
            initial_damping_ratio: None,
        }
    }
}

/// The critic (eq. 78-81).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CriticConfig {
    pub lr: f32,
    pub steps: usize,
    /// Output scale: Q = scale * network output.
    pub scale: f64,
    /// Weight of the terminal cost-to-go gamma^H Q(z_H, pi(z_H)) in the MPC's cost
    /// (Algorithm 2; 1 is the paper's, 0 leaves the horizon open).
    pub terminal_weight: f64,
}

impl Default for CriticConfig {
    fn default() -> Self {
        CriticConfig { lr: 1e-3, steps: 8, scale: 10.0, terminal_weight: 1.0 }
    }
}

impl QlmpcConfig {
    /// Sets one parameter by name from text (`qlmpvic ... --set NAME=VALUE`); the names
    /// are the fields' (`cem.samples`, `impedance.stiffness`, `lyapunov.lyapunov.bound_actor`,
    /// `cem.plain` = true for the paper's plain search; the parts' fields also by their
    /// older flat names, `bound_actor`, `ensemble_steps`). An unknown name or a bad value is an error naming both.
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
        let num = || value.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| format!("{name}={value}: not a finite number"));
        let count = || value.trim().parse::<usize>().map_err(|_| format!("{name}={value}: not a count"));
        let count_within = |lo: usize, hi: usize| {
            count().and_then(|n| (lo..=hi).contains(&n).then_some(n).ok_or_else(|| format!("{name}={value}: not a count in [{lo}, {hi}]")))
        };
        let flag = || value.trim().parse::<bool>().map_err(|_| format!("{name}={value}: not true or false"));
        let rate = || num().and_then(|v| (0.0..=1.0).contains(&v).then_some(v as f32).ok_or_else(|| format!("{name}={value}: not a learning rate in [0, 1]")));
        match name {
            "control_period" => {
                self.base.control_period =
                    num().and_then(|p| (p > 0.0 && p <= 60.0).then_some(p).ok_or_else(|| format!("{name}={value}: not a period in (0, 60] s")))?
            }
            "train_every" => self.train_every = count()?.max(1),
            "replay_capacity" => self.replay_capacity = count()?.max(1),
            "setpoint_rate_limit" => self.base.setpoint_rate_limit = num()?,
            "learned_damping_max" => {
                let v = num()?;
                Self::check_learned_damping_max(v, self.base.damping_bounds).map_err(|e| format!("{name}={value}: {e}"))?;
                self.learned_damping_max = Some(v);
            }
            "damping_bounds.lo" | "damping_bounds.hi" => {
                let (v, b) = (num()?, &mut self.base.damping_bounds);
                let (lo, hi) = if name.ends_with(".lo") { (v, b.hi) } else { (b.lo, v) };
                if !(lo > 0.0 && lo < hi) {
                    return Err(format!("{name}={value}: the damping bounds must satisfy 0 < lo < hi (now [{lo}, {hi}])"));
                }
                *b = Interval::new(lo, hi);
            }
            "lead_gain" => self.base.lead_gain = num()?,
            "setpoint_reach" => self.setpoint_reach = num()?,
            "exploration_std.setpoint" => self.exploration_std[0] = num()?,
            "exploration_std.damping_ratio" => self.exploration_std[1] = num()?,
            "warmup_transitions" => self.warmup_transitions = count()?,
            "warmup_setpoint_std" => self.warmup_setpoint_std = num()?,
            "impedance.stiffness" => self.base.impedance.stiffness = num()?,
            "impedance.damping_ratio" => self.base.impedance.damping_ratio = num()?,
            "impedance.mass" => self.base.impedance.mass = num()?,
            "wall_brake_periods" => self.wall_brake_periods = num()?.max(0.0),
            "lyapunov.lie_periods" | "lie_periods" => self.lyapunov.lie_periods = count()?.max(1),
            "lyapunov.region_force" | "lyapunov_region_force" => self.lyapunov.region_force = num()?,
            "lyapunov.bound_actor" | "bound_actor" => self.lyapunov.bound_actor = [flag()?; 2],
            "lyapunov.bound_actor.setpoint" => self.lyapunov.bound_actor[0] = flag()?,
            "lyapunov.bound_actor.damping_ratio" => self.lyapunov.bound_actor[1] = flag()?,
            "lyapunov.agreement" => self.lyapunov.agreement = flag()?,
            "force_sign_bound" => self.force_sign_bound = flag()?,
            "diagnostics" => self.diagnostics = flag()?,
            "supervisor.enabled" => self.supervisor.enabled = flag()?,
            "max_lead_gain" => {
                self.max_lead_gain = value.trim().parse::<f64>().ok().filter(|v| *v >= 0.0).ok_or_else(|| format!("{name}={value}: not a gain >= 0"))?
            }
            "supervisor.start" => self.supervisor.start = num()?,
            "supervisor.raise" => self.supervisor.raise = num()?,
            "supervisor.decay" => self.supervisor.decay = num()?,
            "supervisor.lead_cut" => self.supervisor.lead_cut = num()?.max(0.0),
            "supervisor.damping_floor" => self.supervisor.damping_floor = flag()?,
            "supervisor.episode_reset" => self.supervisor.episode_reset = flag()?,
            "supervisor.ceiling_decay" => {
                let v = num()?;
                if !(v > 0.0 && v <= 1.0) {
                    return Err(format!("{name}={value}: not a factor in (0, 1]"));
                }
                self.supervisor.ceiling_decay = v;
            }
            "supervisor.ceiling_start" => self.supervisor.ceiling_start = num()?,
            "supervisor.ceiling_raise" => self.supervisor.ceiling_raise = num()?.max(1.0),
            "supervisor.ceiling_memory" => self.supervisor.ceiling_memory = num()?.max(0.0),
            "supervisor.max_floor" if value.trim() == "auto" => self.supervisor.max_floor = None,
            "supervisor.max_floor" => {
                let v = num()?;
                if !(v > 0.0) {
                    return Err(format!("{name}={value}: not a damping ratio > 0 (or auto: the learner's top)"));
                }
                self.supervisor.max_floor = Some(v);
            }
            "lyapunov.p1" | "p1" => self.lyapunov.p1 = num()?,
            "lyapunov.p2" | "p2" => self.lyapunov.p2 = num()?,
            "discount" => self.discount = num()?,
            "force_ref" => self.force_ref = num()?,
            "ensemble.steps" | "ensemble_steps" => self.ensemble.steps = count()?,
            "ensemble.history" => self.ensemble.history = flag()?,
            "ensemble.width" => self.ensemble.width = count_within(1, 4096)?,
            "ensemble.hidden_layers" => self.ensemble.hidden_layers = count_within(1, 16)?,
            "actor.steps" | "actor_steps" => self.actor.steps = count()?,
            "actor.log_damping" | "actor_log_damping" => self.actor.log_damping = flag()?,
            "actor.lr_max" => self.actor.lr_max = rate()?,
            "actor.lr_min" => self.actor.lr_min = rate()?,
            "actor.lr_idle" => self.actor.lr_idle = rate()?,
            "actor.label_capacity" => self.actor.label_capacity = count()?.max(1),
            "actor.lead_output" => self.actor.lead_output = flag()?,
            "actor.initial_damping_ratio" => {
                let v = num()?;
                if !(self.base.damping_bounds.lo..=self.base.damping_bounds.hi).contains(&v) {
                    let b = self.base.damping_bounds;
                    return Err(format!("{name}={value}: outside the damping bounds [{}, {}]", b.lo, b.hi));
                }
                self.actor.initial_damping_ratio = Some(v);
            }
            "critic.steps" | "critic_steps" => self.critic.steps = count()?,
            "critic.terminal_weight" => {
                let v = num()?;
                if v < 0.0 {
                    return Err(format!("{name}={value}: not a weight >= 0"));
                }
                self.critic.terminal_weight = v;
            }
            "train_threads" => self.train_threads = count_within(0, 64)?,
            "train_nice" => self.train_nice = count_within(0, 19)? as u32,
            "cem.samples" => self.cem.samples = count_within(1, 4096)?,
            "cem.horizon" => self.cem.horizon = count_within(1, 100)?,
            "cem.iterations" => self.cem.iterations = count_within(1, 20)?,
            "cem.elites" => self.cem.elites = count_within(1, 4096)?,
            "cem.init_std_fraction" => self.cem.init_std_fraction = num()?,
            "cem.optimism" => {
                let v = num()?;
                if v < 0.0 {
                    return Err(format!("{name}={value}: not a weight >= 0"));
                }
                self.cem.optimism = v;
            }
            "cem.lead_law" => {
                // On: one gain held over the horizon; off: the setpoint drawn per step.
                self.cem.lead_law = flag()?;
                self.cem.hold[0] = self.cem.lead_law;
            }
            "cem.plain" => {
                if flag()? {
                    self.cem = self.cem.plain();
                }
            }
            _ => return Err(format!("{name}: no such controller parameter")),
        }
        Ok(())
    }

    /// The one check of a `learned_damping_max` (the `--set`, a scene file, the FMU): a
    /// damping ratio in (lo, hi] of the saturation `bounds`.
    pub fn check_learned_damping_max(top: f64, bounds: Interval) -> Result<(), String> {
        if top > bounds.lo && top <= bounds.hi {
            Ok(())
        } else {
            Err(format!("{top} is not a damping ratio in ({}, {}]", bounds.lo, bounds.hi))
        }
    }

    /// The damping ratios the learner chooses from: the saturation, its top lowered to
    /// `learned_damping_max` where set.
    pub fn learned_damping(&self) -> Interval {
        let b = self.base.damping_bounds;
        self.learned_damping_max.map_or(b, |hi| Interval::new(b.lo, hi.clamp(b.lo, b.hi)))
    }

    /// The highest the supervisor's floor rises: `supervisor.max_floor` where set, else
    /// the top of `learned_damping`.
    pub fn floor_cap(&self) -> f64 {
        self.supervisor.floor_cap(self.learned_damping().hi)
    }

    /// The inputs' saturation as the learner plans and acts within it: [setpoint bounds,
    /// `learned_damping`] (the actor's range, the MPC's and U-bar's saturation).
    pub fn learned_saturation(&self) -> [Interval; 2] {
        [self.base.setpoint_bounds, self.learned_damping()]
    }

    /// The setpoint law the MPC searches and the actor outputs, where `cem.lead_law`
    /// (gains [0, max_lead_gain], at most 3 where the lead is unbounded).
    pub fn lead_law(&self) -> Option<crate::impedance::LeadLaw> {
        let gains = Interval::new(0.0, self.max_lead_gain.min(3.0));
        self.cem.lead_law.then_some(crate::impedance::LeadLaw { stiffness: self.base.impedance.stiffness, walls: self.base.setpoint_bounds, gains })
    }

    /// The executed setpoint's bounds about the measured position (structural and lead).
    pub fn setpoint_window(&self) -> crate::lyapunov::SetpointWindow {
        crate::lyapunov::SetpointWindow {
            sign_bound: self.force_sign_bound,
            rest_force: self.rest_force,
            max_lead_gain: self.max_lead_gain,
            stiffness: self.base.impedance.stiffness,
        }
    }

    /// This configuration with the setpoint saturated to `walls`.
    pub fn with_setpoint_bounds(mut self, walls: Interval) -> Self {
        self.base.setpoint_bounds = walls;
        self
    }

    /// This configuration learning or not.
    pub fn with_learning(mut self, on: bool) -> Self {
        self.base.learning = on;
        self
    }

    /// This configuration with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.base.seed = seed;
        self
    }

    /// Applies `NAME=VALUE` settings in order.
    pub fn apply(&mut self, settings: &[String]) -> Result<(), String> {
        for s in settings {
            let (k, v) = s.split_once('=').ok_or_else(|| format!("{s}: expected NAME=VALUE"))?;
            self.set(k.trim(), v)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_by_name_reach_their_part_and_bad_values_are_refused() {
        let mut c = QlmpcConfig::default();
        c.apply(&[
            "lyapunov.bound_actor=true".into(),
            "cem.samples=9".into(),
            "control_period=0.1".into(),
            "actor.lr_max=1e-3".into(),
            "actor.lr_idle=0".into(),
            "supervisor.episode_reset=true".into(),
            "train_nice=10".into(),
            "actor.initial_damping_ratio=0.3".into(),
            "supervisor.ceiling_decay=0.995".into(),
            "supervisor.max_floor=2".into(),
            "replay_capacity=1440".into(),
            "actor.label_capacity=360".into(),
            "cem.optimism=2".into(),
            "critic.terminal_weight=0.5".into(),
            "damping_bounds.hi=2".into(),
            "ensemble.width=512".into(),
            "ensemble.hidden_layers=3".into(),
        ])
        .unwrap();
        assert_eq!(c.lyapunov.bound_actor, [true; 2]);
        assert_eq!((c.cem.samples, c.base.control_period, c.supervisor.episode_reset, c.train_nice), (9, 0.1, true, 10));
        assert_eq!((c.actor.lr_max, c.actor.lr_min, c.actor.lr_idle), (1e-3, ActorConfig::default().lr_min, 0.0));
        assert_eq!((c.actor.initial_damping_ratio, c.supervisor.ceiling_decay, c.supervisor.max_floor), (Some(0.3), 0.995, Some(2.0)));
        assert_eq!((c.replay_capacity, c.actor.label_capacity, c.cem.optimism, c.critic.terminal_weight), (1440, 360, 2.0, 0.5));
        assert_eq!(c.base.damping_bounds, Interval::new(0.1, 2.0));
        assert_eq!((c.ensemble.width, c.ensemble.hidden_layers), (512, 3));
        c.apply(&["supervisor.max_floor=auto".into()]).unwrap();
        assert_eq!(c.supervisor.max_floor, None);
        for bad in [
            "control_period=0",
            "control_period=-0.2",
            "control_period=NaN",
            "cem.samples=x",
            "no_such=1",
            "lead_gain",
            "actor.lr_min=-1e-4",
            "actor.lr_max=2",
            "train_nice=20",
            "actor.initial_damping_ratio=9",
            "supervisor.ceiling_decay=0",
            "supervisor.max_floor=0",
            "supervisor.max_floor=NaN",
            "learned_damping_max=0.1",
            "learned_damping_max=5.5",
            "replay_capacity=-1",
            "cem.optimism=-1",
            "critic.terminal_weight=-1",
            "damping_bounds.hi=0.05",
            "damping_bounds.lo=0",
            "ensemble.width=0",
            "ensemble.width=1000000",
            "ensemble.hidden_layers=0",
            "ensemble.hidden_layers=64",
            "cem.samples=100000000",
            "cem.horizon=0",
            "cem.iterations=21",
            "cem.elites=0",
            "train_threads=100000",
        ] {
            let mut c = QlmpcConfig::default();
            let e = c.apply(&[bad.into()]).expect_err(bad);
            assert!(e.contains(bad.split('=').next().unwrap()), "{bad}: {e}");
            assert_eq!(c, QlmpcConfig::default(), "{bad} changed the config");
        }
    }
}
