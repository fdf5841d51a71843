//! The online Q-learning-based MPC of Algorithm 3 (section 2.8): Q-LMPVIC's high level.
//!
//! Every control period: the measured z is checked, the transition from the previous
//! period is kept, the actor proposes u = [setpoint, damping ratio], and the safety
//! guard clamps and rate-limits it. Every N_h = 5 transitions (when learning is on) a
//! training event starts (`learner`): the ensemble update (section 2.3), the critic's
//! Bellman fit (eq. 78-81), the Lyapunov-bounded MPC (CEM, Algorithm 2) at the 5
//! buffered states with U-bar bounding the first input (eq. 11-13, 31, 85-87), and the
//! actor's regression toward those answers (eq. 72-75).
//!
//! The event runs off the control path (`training`): the controller keeps acting with
//! the policy it has, and the new networks take over N_h periods after the event
//! began, at a fixed period whatever the thread timing, so a seed gives the same run.
//!
//! The executed setpoint is held on the human's side of the position
//! (`QlmpcConfig::force_sign_bound`, U-bar's setpoint case with the sign from the
//! plant's structure). Optionally (`LyapunovConfig::bound_actor`, off by default, see
//! there) the actor's executed command is held inside the learned U-bar too, where the
//! ensemble's members agree (`LyapunovConfig::agreement`).
//!
//! The MPC cost of a sequence is sum_t gamma^t (f_h,t+1 / f_ref)^2 along the ensemble
//! rollout plus gamma^H Q(z_H, pi(z_H)) (section 2.7). If the actor's output is not
//! finite (diverged weights), the Sontag law h clipped to the bounds acts instead,
//! and if the ensemble is unusable too, the last safe command is held.

use crate::config::QlmpcConfig;
use crate::controller::{ActTimer, Action, ControllerStats, HighLevelController, Measurement};
use crate::ensemble::{AffineModel, Ensemble};
use crate::interval::Interval;
use crate::io::{Reader, Writer};
use crate::lyapunov::{input_bounds, sontag, LieDerivatives};
use crate::replay::{history_of, model_row, step_from, Acted, History, Ring, Transition};
use crate::rng::Rng;
use crate::safety::{wall_brake, InputCheck, OutputGuard};
use crate::supervisor::Supervisor;

mod learner;
mod monitor;
mod snapshot;
mod training;

pub use learner::{Learner, PlanState, Policy, TrainInput};
use monitor::{Diagnosis, Monitor};
use training::{Landed, Training};

/// Lyapunov analysis of one state under the learned model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LyapunovAnalysis {
    pub value: f64,
    pub lie: LieDerivatives,
    /// Sontag's law as absolute inputs, u0 + h (eq. 31).
    pub sontag_u: [f64; 2],
    /// U-bar intersected with the saturation (eq. 85-87), as applied: the saturation
    /// alone inside the Lyapunov region.
    pub bounds: [Interval; 2],
    /// U-bar intersected with the saturation wherever z is (eq. 85-87 as written).
    pub ubar: [Interval; 2],
}

/// The MPC's stage cost (f_h / f_ref)^2.
pub(crate) fn stage_cost(force_ref: f64) -> impl Fn(&[f64; 3]) -> f64 {
    move |z: &[f64; 3]| (z[2] / force_ref).powi(2)
}

/// The Lyapunov quantities at `z` given the affine model there.
pub(crate) fn analyse(cfg: &QlmpcConfig, z: [f64; 3], m: &AffineModel) -> LyapunovAnalysis {
    let lyapunov = cfg.lyapunov.function();
    let dt = cfg.base.control_period;
    let rate = |v: [f64; 3]| [v[0] / dt, v[1] / dt, v[2] / dt];
    let lie = lyapunov.lie(z, rate(m.f), [rate(m.g[0]), rate(m.g[1])]);
    let h = sontag(lie);
    let sat = cfg.learned_saturation();
    let value = lyapunov.value(z);
    // Two-mode Lyapunov MPC: inside the level set V <= V(f_rho) the inputs are free.
    let rho = cfg.lyapunov.region_value();
    let ubar = input_bounds(lie, m.u0, h, sat);
    let bounds = if value <= rho { sat } else { ubar };
    LyapunovAnalysis { value, lie, sontag_u: [m.u0[0] + h[0], m.u0[1] + h[1]], bounds, ubar }
}

/// Q-LMPVIC on one axis.
pub struct Qlmpc {
    cfg: QlmpcConfig,
    /// The networks acted with: the last landed training event's.
    policy: Policy,
    /// The learner, here or on its worker thread.
    training: Training,
    /// The policy the last landing replaced, to be freed by the next training event.
    retired: Option<Policy>,
    /// The acting side's draws (warm-up perturbation, exploration).
    rng: Rng,
    /// Transitions since the last training event started.
    fresh: Vec<Transition>,
    /// States since the last training event started with the command applied before each.
    pending: Vec<PlanState>,
    /// Transitions observed so far (the warm-up's clock).
    observed: u64,
    /// The last acted-on measurement, the command and the measurement's history.
    last: Option<Acted>,
    input: InputCheck,
    guard: OutputGuard,
    /// The last action's diagnosis, in progress.
    monitor: Monitor,
    /// The damping floor raised by oscillation.
    supervisor: Supervisor,
    stats: ControllerStats,
    /// Weights were loaded: the model already knows the inputs' effect, so the
    /// warm-up data collection (QlmpcConfig::warmup_transitions) is skipped.
    pretrained: bool,
}

impl Qlmpc {
    pub fn new(cfg: QlmpcConfig) -> Self {
        let _mode = crate::linalg::flush_to_zero();
        let mut rng = Rng::new(cfg.base.seed);
        let learner = Learner::new(&cfg, &mut rng);
        let k = cfg.base.impedance.stiffness;
        let guard = OutputGuard::for_config(&cfg.base, Interval::new(k, k));
        Qlmpc {
            policy: learner.policy(),
            training: Training::new(learner, cfg.train_threads > 0),
            retired: None,
            fresh: Vec::with_capacity(cfg.train_every),
            pending: Vec::with_capacity(cfg.train_every),
            observed: 0,
            last: None,
            input: InputCheck::default(),
            monitor: Monitor::default(),
            supervisor: Supervisor::new(),
            stats: ControllerStats {
                sontag_h: [f64::NAN; 2],
                lyapunov_value: f64::NAN,
                predicted_f_h: f64::NAN,
                ensemble_disagreement: f64::NAN,
                ..ControllerStats::default()
            },
            pretrained: false,
            rng,
            guard,
            cfg,
        }
    }

    pub fn config(&self) -> &QlmpcConfig {
        &self.cfg
    }
    /// The model the controller acts with (waits for a diagnosis that uses it).
    pub fn ensemble_mut(&mut self) -> impl std::ops::DerefMut<Target = Ensemble> + '_ {
        self.policy.model()
    }
    /// The learner's replay buffer, up to the last training event that started
    /// (waits for an event in progress).
    pub fn buffer(&mut self) -> &Ring<Transition> {
        &self.training.learner().buffer
    }

    /// The Lyapunov quantities at `z` given the affine model there.
    pub fn analyse(&self, z: [f64; 3], m: &AffineModel) -> LyapunovAnalysis {
        analyse(&self.cfg, z, m)
    }

    /// U-bar for an executed command at `z` at rest before (`LyapunovConfig::bound_actor`).
    pub fn executed_bounds(&mut self, z: [f64; 3]) -> [Interval; 2] {
        let _mode = crate::linalg::flush_to_zero();
        monitor::executed_bounds(&self.cfg, &mut self.policy.model(), z, history_of(&z))
    }

    /// The actor's proposal at `z` (eq. 69-71), without safety processing.
    pub fn actor_action(&mut self, z: [f64; 3]) -> [f64; 2] {
        let _mode = crate::linalg::flush_to_zero();
        let Policy { actor, input_map, .. } = &mut self.policy;
        actor.act(z, input_map)
    }

    /// Solves the Lyapunov-bounded MPC at each (state, previous command) in one batch,
    /// with the learner's networks (waits for an event in progress); see `Learner::plan`.
    pub fn plan(&mut self, states: &[PlanState]) -> Vec<[f64; 2]> {
        let cfg = self.cfg.clone();
        self.training.learner().plan(&cfg, states)
    }

    /// The warm-up damping ratio: log-uniform in the bounds, held for
    /// `warmup_damping_hold` control periods, so the data holds sustained low- and
    /// high-damping motion and not only one-period flickers. A function of the
    /// transition count and the seed (no state of its own).
    fn warmup_damping(&self) -> f64 {
        let segment = self.warmup_clock() / self.cfg.warmup_damping_hold.max(1) as u64;
        let mut r = Rng::new(self.cfg.base.seed ^ segment.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03);
        let b = self.cfg.learned_damping();
        r.range(b.lo.max(1e-6).ln(), b.hi.max(b.lo.max(1e-6)).ln()).exp()
    }

    /// Transitions observed, as the replay buffer counts them (it stops at its capacity).
    fn warmup_clock(&self) -> u64 {
        self.observed.min(self.cfg.replay_capacity as u64)
    }

    fn in_warmup(&self) -> bool {
        self.cfg.base.learning && !self.pretrained && self.warmup_clock() < self.cfg.warmup_transitions as u64
    }

    /// The proposal for `z`, its lead bound scaled by `lead_factor`.
    fn propose(&mut self, z: [f64; 3], h: History, lead_factor: f64) -> [f64; 2] {
        let warmup = self.in_warmup();
        let u_actor = if warmup {
            let sp = self.cfg.base.setpoint_bounds;
            let law = crate::impedance::setpoint_law(z[1], z[2], self.cfg.base.impedance.stiffness, sp, self.cfg.base.lead_gain);
            [law + self.cfg.warmup_setpoint_std * self.rng.normal(), self.warmup_damping()]
        } else if self.policy.actor.is_finite() {
            self.actor_action(z)
        } else {
            [f64::NAN; 2]
        };
        let actor_finite = u_actor[0].is_finite() && u_actor[1].is_finite();
        // The fallback needs the model at z now.
        let mut u = u_actor;
        if !actor_finite {
            let a = monitor::analysis(&self.cfg, &mut self.policy.model(), z, h);
            self.stats.fallback_events += 1;
            u = [a.bounds[0].clamp(a.sontag_u[0]), a.bounds[1].clamp(a.sontag_u[1])];
        } else if self.cfg.base.learning && !warmup {
            // Exploration while learning (our addition, see QlmpcConfig::exploration_std).
            // Scaled by the interaction: no jitter while the human holds still.
            let scale = (z[2].abs() / self.cfg.force_ref).min(1.0);
            for i in 0..2 {
                u[i] += scale * self.cfg.exploration_std[i] * self.rng.normal();
            }
        }
        let on = self.cfg.lyapunov.bound_actor;
        if actor_finite && !warmup && on.contains(&true) {
            // U-bar bounds the executed input too, not only the MPC's first input.
            let b = monitor::executed_bounds(&self.cfg, &mut self.policy.model(), z, h);
            let bounded: [f64; 2] = std::array::from_fn(|i| if on[i] { b[i].clamp(u[i]) } else { u[i] });
            self.stats.lyapunov_bound_events += (bounded != u) as u64;
            u = bounded;
        }
        u[0] = self.cfg.setpoint_window().at(&z, lead_factor).clamp(u[0]);
        u
    }

    /// Publishes the previous action's diagnosis in the stats.
    fn publish(&mut self, d: Diagnosis) {
        self.stats.sontag_h = d.sontag_u;
        self.stats.lyapunov_value = d.lyapunov_value;
        self.stats.predicted_f_h = d.predicted_f_h;
        self.stats.ensemble_disagreement = d.disagreement;
        if !d.lyapunov_satisfied.is_nan() {
            self.stats.lyapunov_checked += 1;
            self.stats.lyapunov_satisfied += (d.lyapunov_satisfied > 0.5) as u64;
        }
    }

    /// Takes over what a training event brought.
    fn take(&mut self, landed: Option<Landed>) {
        let Some(l) = landed else { return };
        if let Some(p) = l.outcome_policy {
            self.retired = Some(std::mem::replace(&mut self.policy, p));
            self.stats.train_events += 1;
            self.stats.train_ms_total += l.ms;
        }
        if l.late {
            self.stats.late_train_events += 1;
        }
    }

    /// Starts a training event on the states and transitions gathered since the last.
    fn start_training(&mut self) {
        let input = TrainInput { transitions: std::mem::take(&mut self.fresh), states: std::mem::take(&mut self.pending) };
        let lands_at = self.stats.control_steps + self.cfg.train_every as u64;
        let earlier = self.training.launch(&self.cfg, input, lands_at, self.retired.take());
        self.take(earlier);
    }

    /// Lands the training event in progress now and hands the learner the transitions
    /// no event has taken yet (learning stops, or weights are read).
    fn finish_training(&mut self) {
        let landed = self.training.land();
        self.take(landed);
        let fresh = std::mem::take(&mut self.fresh);
        self.training.learner().observe(&fresh);
        self.pending.clear();
    }

    /// Saves the weights acted with (ensemble with normalisers, actor, critic) without
    /// optimizer state. Format: `crate::io`, sections "QLMV" v1, "QLMP", ENS1, MLP1, MLP1.
    pub fn save_weights(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.tag(b"QLMV");
        w.u32(1);
        w.tag(b"QLMP");
        self.policy.write(&mut w);
        w.into_bytes()
    }

    /// The weights as safetensors (`crate::tensors`): what [`Qlmpc::save_weights`]
    /// holds, plus the learner's Adam moments (waiting for a training event in progress).
    pub fn save_safetensors(&mut self) -> Vec<u8> {
        let mut t = crate::tensors::Tensors::from_weights(&self.save_weights()).expect("a weights stream of this build");
        let learner = self.training.learner();
        let (mut e, mut a) = (Writer::default(), Writer::default());
        learner.ensemble.write(&mut e, true);
        learner.actor.write(&mut a, true);
        t.add_moments(&e.into_bytes(), &a.into_bytes()).expect("streams of this build");
        t.metadata.insert("config".into(), format!("{:?}", self.cfg));
        t.to_bytes()
    }

    /// Loads weights saved by [`Qlmpc::save_weights`] or [`Qlmpc::save_safetensors`];
    /// on error nothing is changed.
    /// A controller with loaded weights skips the warm-up (it acts with its actor). A
    /// training event in progress is dropped.
    pub fn load_weights(&mut self, bytes: &[u8]) -> Result<(), String> {
        if crate::tensors::is_safetensors(bytes) {
            let stream = crate::tensors::Tensors::from_bytes(bytes)?.to_weights()?;
            return self.load_weights(&stream);
        }
        let mut learner = self.training.learner().clone();
        let mut r = Reader::new(bytes);
        r.expect_tag(b"QLMV")?;
        let v = r.u32()?;
        if v != 1 {
            return Err(format!("weights format version {v}, this build reads 1"));
        }
        r.expect_tag(b"QLMP").map_err(|e| format!("not Q-LMPVIC weights: {e}"))?;
        learner.ensemble.read_into(&mut r, false)?;
        learner.actor.read_into(&mut r, false)?;
        learner.critic.read_into(&mut r)?;
        if !r.at_end() {
            return Err("trailing bytes after the critic".into());
        }
        if !(learner.ensemble.is_finite() && learner.actor.is_finite() && learner.critic.is_finite()) {
            return Err("the weights hold NaN or infinite numbers".into());
        }
        // Normalisers too: one prediction and one action at rest must be finite.
        let _mode = crate::linalg::flush_to_zero();
        let (z, u) = ([0.0, self.cfg.base.setpoint_bounds.mid(), 0.0], [self.cfg.base.setpoint_bounds.mid(), self.cfg.base.impedance.damping_ratio]);
        let mut d = [[0.0; 3]];
        learner.ensemble.predict(&[model_row(&z, &u, &history_of(&z))], &mut d, None);
        let a = learner.actor.act(z, learner.ensemble.input_map());
        if !(d[0].iter().chain(&a).all(|v| v.is_finite())) {
            return Err("the weights' normalisers give non-finite predictions".into());
        }
        self.policy = learner.policy();
        self.training.replace(learner, None);
        self.pretrained = true;
        Ok(())
    }
}

impl HighLevelController for Qlmpc {
    fn act(&mut self, z: Measurement) -> Action {
        let timer = ActTimer::start(&mut self.stats);
        if self.training.lands_at().is_some_and(|p| p <= self.stats.control_steps) {
            let landed = self.training.land();
            self.take(landed);
        }
        if let Some(d) = self.monitor.take() {
            self.publish(d);
        }
        let out = self.act_on(z);
        timer.stop(&mut self.stats);
        out
    }

    fn name(&self) -> &'static str {
        "qlmpvic"
    }

    fn control_period(&self) -> f64 {
        self.cfg.base.control_period
    }

    fn set_learning(&mut self, on: bool) {
        if !on && self.cfg.base.learning {
            self.finish_training();
        }
        self.cfg.base.learning = on;
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }

    fn weights(&self) -> Option<Vec<u8>> {
        Some(self.save_weights())
    }

    fn weights_safetensors(&mut self) -> Option<Vec<u8>> {
        Some(self.save_safetensors())
    }

    fn load_weights(&mut self, bytes: &[u8]) -> Result<(), String> {
        Qlmpc::load_weights(self, bytes)
    }

    fn begin_episode(&mut self) {
        self.supervisor.begin_episode(&self.cfg.supervisor);
        self.guard.restart();
        self.input.restart();
        self.last = None;
        self.pending.clear();
    }
}

impl Qlmpc {
    fn act_on(&mut self, z: Measurement) -> Action {
        let z = match self.input.admit(z, &self.cfg.base, &mut self.guard, &mut self.stats) {
            Ok(z) => z,
            Err(held) => {
                // The interrupted transition is not learned from.
                self.last = None;
                self.supervisor.interrupt();
                return held;
            }
        };
        let z = z.as_array();
        let (h, done) = step_from(self.last, z);
        if let (Some(t), true) = (done, self.cfg.base.learning) {
            self.fresh.push(t);
            self.observed += 1;
        }
        let prev = self.guard.last();
        let floor = self.supervisor.observe(&self.cfg.supervisor, z[0], self.cfg.base.damping_bounds, self.cfg.floor_cap());
        self.stats.oscillation_events = self.supervisor.oscillations;
        let mut u = self.propose(z, h, self.cfg.supervisor.lead_factor(floor));
        u[1] = u[1].min(self.supervisor.ceiling(&self.cfg.supervisor, self.cfg.base.damping_bounds));
        if self.cfg.supervisor.damping_floor {
            u[1] = u[1].max(floor);
        }
        if self.cfg.wall_brake_periods > 0.0 && u[0].is_finite() && u[1].is_finite() {
            let braked = wall_brake(&self.cfg, z, self.guard.setpoint_for(u[0]), u[1]);
            self.stats.wall_brake_events += (braked > u[1]) as u64;
            u[1] = braked;
        }
        let out = self.guard.apply(Action { setpoint: u[0], damping_ratio: u[1], stiffness: self.cfg.base.impedance.stiffness });
        self.last = Some((z, [out.setpoint, out.damping_ratio], h));
        if self.cfg.diagnostics {
            self.monitor.start(&self.cfg, &self.policy.ensemble, z, h, [out.setpoint, out.damping_ratio], self.training.threaded);
        }
        if self.cfg.base.learning {
            self.pending.push(PlanState { z, previous: [prev.setpoint, prev.damping_ratio], h });
            if self.pending.len() >= self.cfg.train_every {
                self.start_training();
            }
        }
        out
    }
}

#[cfg(test)]
mod tests;
