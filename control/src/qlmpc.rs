//! The online Q-learning-based MPC of Algorithm 3 (section 2.8): Q-LMPVIC's high level.
//!
//! Every control period: the measured z is checked, the transition from the previous
//! period is stored, the actor proposes u = [setpoint, damping ratio], and the safety
//! guard clamps and rate-limits it. Every N_h = 5 transitions (when learning is on):
//! 1. the ensemble is updated on the replay buffer (section 2.3),
//! 2. the critic is updated on the Bellman target (eq. 78-81),
//! 3. the Lyapunov-bounded MPC (CEM, Algorithm 2) is solved at the 5 buffered states,
//!    all in one batched rollout, with U-bar from the ensemble's control-affine form
//!    at each state (eq. 11-13, 31, 85-87) bounding the first input,
//! 4. the actor regresses toward those answers (eq. 72-75).
//!
//! The executed setpoint is held on the human's side of the position
//! (`QlmpcConfig::force_sign_bound`, U-bar's setpoint case with the sign from the
//! plant's structure). Optionally (`QlmpcConfig::bound_actor`, off by default, see
//! there) the actor's executed command is held inside the learned U-bar too.
//!
//! The MPC cost of a sequence is sum_t gamma^t (f_h,t+1 / f_ref)^2 along the ensemble
//! rollout plus gamma^H Q(z_H, pi(z_H)) (section 2.7). If the actor's output is not
//! finite (diverged weights), the Sontag law h clipped to the bounds acts instead,
//! and if the ensemble is unusable too, the last safe command is held.

use std::time::Instant;

use crate::actor::{Actor, Label};
use crate::cem::{Cem, CemProblem};
use crate::config::{Interval, QlmpcConfig};
use crate::controller::{Action, ControllerStats, HighLevelController, Measurement};
use crate::critic::Critic;
use crate::ensemble::{input_prior, AffineModel, Ensemble};
use crate::io::{Reader, Writer};
use crate::lyapunov::{input_bounds, sontag, structural_setpoint_bound, LieDerivatives, Lyapunov};
use crate::replay::{Ring, Transition};
use crate::rng::Rng;
use crate::rollout::Rollout;
use crate::safety::{sanitize, OutputGuard};

mod snapshot;

/// Lyapunov analysis of one state under the learned model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LyapunovAnalysis {
    pub value: f64,
    pub lie: LieDerivatives,
    /// Sontag's law as absolute inputs, u0 + h (eq. 31).
    pub sontag_u: [f64; 2],
    /// U-bar intersected with the saturation (eq. 85-87).
    pub bounds: [Interval; 2],
}

/// Q-LMPVIC on one axis.
pub struct Qlmpc {
    cfg: QlmpcConfig,
    lyapunov: Lyapunov,
    ensemble: Ensemble,
    actor: Actor,
    critic: Critic,
    cem: Cem,
    rollout: Rollout,
    rng: Rng,
    buffer: Ring<Transition>,
    labels: Ring<Label>,
    /// States since the last training event with the command applied before each.
    pending: Vec<([f64; 3], [f64; 2])>,
    last: Option<([f64; 3], [f64; 2])>,
    guard: OutputGuard,
    stats: ControllerStats,
    /// Weights were loaded: the model already knows the inputs' effect, so the
    /// warm-up data collection (QlmpcConfig::warmup_transitions) is skipped.
    pretrained: bool,
}

impl Qlmpc {
    pub fn new(cfg: QlmpcConfig) -> Self {
        crate::linalg::enable_flush_to_zero();
        let mut rng = Rng::new(cfg.seed);
        // The prior's position follows the configured workspace; the setpoint feature
        // is the deflection u1 - x (see `InputMap`).
        let prior = input_prior(cfg.setpoint_bounds, (0.0, cfg.setpoint_reach / 2.0), cfg.damping_bounds);
        let ensemble = Ensemble::new(cfg.ensemble_members, cfg.ensemble_hidden_layers, cfg.ensemble_width, cfg.ensemble_lr, prior, true, &mut rng);
        let actor = Actor::new([cfg.setpoint_bounds, cfg.damping_bounds], Some(cfg.setpoint_reach), &mut rng);
        let critic = Critic::new(cfg.critic_scale, &mut rng);
        let initial = Action { setpoint: cfg.setpoint_bounds.mid(), damping_ratio: cfg.impedance.damping_ratio, stiffness: cfg.impedance.stiffness };
        let k = cfg.impedance.stiffness;
        let guard = OutputGuard::new(cfg.setpoint_bounds, cfg.damping_bounds, Interval::new(k, k), cfg.setpoint_rate_limit, initial);
        Qlmpc {
            lyapunov: Lyapunov { p1: cfg.p1, p2: cfg.p2 },
            buffer: Ring::new(cfg.replay_capacity),
            labels: Ring::new(cfg.label_capacity),
            pending: Vec::with_capacity(cfg.train_every),
            cem: Cem::default(),
            rollout: Rollout::default(),
            last: None,
            stats: ControllerStats::default(),
            pretrained: false,
            ensemble,
            actor,
            critic,
            rng,
            guard,
            cfg,
        }
    }

    pub fn config(&self) -> &QlmpcConfig {
        &self.cfg
    }
    pub fn ensemble(&self) -> &Ensemble {
        &self.ensemble
    }
    pub fn ensemble_mut(&mut self) -> &mut Ensemble {
        &mut self.ensemble
    }
    pub fn buffer(&self) -> &Ring<Transition> {
        &self.buffer
    }

    fn stage_cost(force_ref: f64) -> impl Fn(&[f64; 3]) -> f64 {
        move |z: &[f64; 3]| (z[2] / force_ref).powi(2)
    }

    /// The Lyapunov quantities at `z` given the affine model there.
    pub fn analyse(&self, z: [f64; 3], m: &AffineModel) -> LyapunovAnalysis {
        let dt = self.cfg.control_period;
        let rate = |v: [f64; 3]| [v[0] / dt, v[1] / dt, v[2] / dt];
        let lie = self.lyapunov.lie(z, rate(m.f), [rate(m.g[0]), rate(m.g[1])]);
        let h = sontag(lie);
        let sat = [self.cfg.setpoint_bounds, self.cfg.damping_bounds];
        let value = self.lyapunov.value(z);
        // Two-mode Lyapunov MPC: inside the level set V <= V(f_rho) the inputs are free.
        let rho = 0.5 * self.cfg.p2 * self.cfg.lyapunov_region_force.powi(2);
        let bounds = if value <= rho { sat } else { input_bounds(lie, m.u0, h, sat) };
        LyapunovAnalysis { value, lie, sontag_u: [m.u0[0] + h[0], m.u0[1] + h[1]], bounds }
    }

    /// The actor's proposal at `z` (eq. 69-71), without safety processing.
    pub fn actor_action(&mut self, z: [f64; 3]) -> [f64; 2] {
        self.actor.act(z, self.ensemble.input_map())
    }

    /// Solves the Lyapunov-bounded MPC at each (state, previous command) in one batch.
    pub fn plan(&mut self, states: &[([f64; 3], [f64; 2])]) -> Vec<[f64; 2]> {
        if states.is_empty() {
            return vec![];
        }
        let zs: Vec<[f64; 3]> = states.iter().map(|s| s.0).collect();
        let models = self.ensemble.affine_over(&zs, self.cfg.lie_periods);
        let mut warm = vec![[0.0; 2]; zs.len()];
        self.actor.act_batch(&zs, self.ensemble.input_map(), &mut warm);
        let sat = [self.cfg.setpoint_bounds, self.cfg.damping_bounds];
        let problems: Vec<CemProblem> = states
            .iter()
            .zip(&models)
            .zip(&warm)
            .map(|((&(z, prev), m), &w)| CemProblem {
                first_bounds: self.analyse(z, m).bounds,
                bounds: sat,
                rate_limit: [self.cfg.setpoint_rate_limit, f64::INFINITY],
                previous: prev,
                init_mean: w,
            })
            .collect();
        let Qlmpc { cfg, ensemble, actor, critic, cem, rng, rollout, .. } = self;
        let (s_n, h_n) = (cfg.cem.samples, cfg.cem.horizon);
        let rows = problems.len() * s_n;
        let mut terminal = vec![[0.0; 5]; rows];
        let mut u_end = vec![[0.0; 2]; rows];
        let mut q_end = vec![0.0; rows];
        let stage = Self::stage_cost(cfg.force_ref);
        let mut cost = |seqs: &[[f64; 2]], out: &mut [f64]| {
            let disc = rollout.run(ensemble, &zs, s_n, h_n, seqs, cfg.discount, &stage, &cfg.limits, out);
            let z_end = rollout.terminal_states();
            actor.act_batch(z_end, ensemble.input_map(), &mut u_end);
            for r in 0..rows {
                let (z, u) = (z_end[r], u_end[r]);
                terminal[r] = [z[0], z[1], z[2], u[0], u[1]];
            }
            critic.q_batch(&terminal, ensemble.input_map(), &mut q_end);
            for r in 0..rows {
                out[r] += disc * q_end[r].max(0.0);
            }
        };
        let sol = cem.solve(&cfg.cem, &problems, rng, &mut cost);
        sol.into_iter().map(|s| s.best[0]).collect()
    }

    /// One training event (Algorithm 3, lines "every N_h steps").
    pub fn train_event(&mut self) {
        if self.buffer.is_empty() || self.pending.is_empty() {
            self.pending.clear();
            return;
        }
        let t0 = Instant::now();
        crate::linalg::enable_flush_to_zero();
        let recent = self.cfg.train_every;
        self.ensemble.train(&self.buffer, self.cfg.ensemble_steps, self.cfg.batch_size, recent);
        let stage = Self::stage_cost(self.cfg.force_ref);
        self.critic.train(
            &self.buffer,
            &mut self.actor,
            self.ensemble.input_map(),
            &stage,
            self.cfg.discount,
            self.cfg.critic_steps,
            self.cfg.batch_size,
            self.cfg.critic_lr,
            &mut self.rng,
        );
        let pending = std::mem::take(&mut self.pending);
        let answers = self.plan(&pending);
        let mut f_abs = 0.0;
        for (&(z, _), &u) in pending.iter().zip(&answers) {
            self.labels.push(Label { z, u });
            f_abs += z[2].abs() / pending.len() as f64;
        }
        let lr = Actor::learning_rate(&self.cfg, f_abs);
        self.actor.train(&self.labels, self.ensemble.input_map(), self.cfg.actor_steps, self.cfg.batch_size, pending.len(), lr, &mut self.rng);
        self.pending = pending;
        self.pending.clear();
        self.stats.train_events += 1;
        self.stats.train_ms_total += t0.elapsed().as_secs_f64() * 1e3;
    }

    /// The warm-up damping ratio: log-uniform in the bounds, held for
    /// `warmup_damping_hold` control periods, so the data holds sustained low- and
    /// high-damping motion and not only one-period flickers. A function of the buffer
    /// length and the seed (no state of its own).
    fn warmup_damping(&self) -> f64 {
        let segment = (self.buffer.len() / self.cfg.warmup_damping_hold.max(1)) as u64;
        let mut r = Rng::new(self.cfg.seed ^ segment.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03);
        let b = self.cfg.damping_bounds;
        r.range(b.lo.max(1e-6).ln(), b.hi.max(b.lo.max(1e-6)).ln()).exp()
    }

    /// The proposal for `z` and the diagnostics that come with it.
    fn propose(&mut self, z: [f64; 3]) -> [f64; 2] {
        let actor_ok = self.actor.is_finite();
        let warmup = self.cfg.learning && !self.pretrained && self.buffer.len() < self.cfg.warmup_transitions;
        let u_actor = if warmup {
            let sp = self.cfg.setpoint_bounds;
            let law = crate::baselines::setpoint_law(z[1], z[2], self.cfg.impedance.stiffness, sp);
            [law + self.cfg.warmup_setpoint_std * self.rng.normal(), self.warmup_damping()]
        } else if actor_ok {
            self.actor_action(z)
        } else {
            [f64::NAN; 2]
        };
        // Diagnostics and fallback need the model at z: f, g (eq. 11-13) and the
        // prediction under the proposal (two small batches: 3 rows, then 1).
        let actor_finite = u_actor[0].is_finite() && u_actor[1].is_finite();
        let needed = self.cfg.diagnostics || !actor_finite || (!warmup && self.cfg.bound_actor);
        let a = if needed {
            let models = self.ensemble.affine_over(&[z], self.cfg.lie_periods);
            let a = self.analyse(z, &models[0]);
            self.stats.sontag_h = a.sontag_u;
            self.stats.lyapunov_value = a.value;
            Some(a)
        } else {
            self.stats.sontag_h = [f64::NAN; 2];
            self.stats.lyapunov_value = f64::NAN;
            None
        };
        let mut u = u_actor;
        if !actor_finite {
            let a = a.as_ref().expect("analysed when the actor is not finite");
            self.stats.fallback_events += 1;
            u = [a.bounds[0].clamp(a.sontag_u[0]), a.bounds[1].clamp(a.sontag_u[1])];
        } else if self.cfg.learning && !warmup {
            // Exploration while learning (our addition, see QlmpcConfig::exploration_std).
            // Scaled by the interaction: no jitter while the human holds still.
            let scale = (z[2].abs() / self.cfg.force_ref).min(1.0);
            for i in 0..2 {
                u[i] += scale * self.cfg.exploration_std[i] * self.rng.normal();
            }
        }
        if let (false, true, Some(a)) = (warmup, self.cfg.bound_actor, a.as_ref()) {
            // U-bar bounds the executed input too, not only the MPC's first input.
            u = [a.bounds[0].clamp(u[0]), a.bounds[1].clamp(u[1])];
        }
        if self.cfg.force_sign_bound {
            u[0] = structural_setpoint_bound(z[1], z[2], self.cfg.rest_force).clamp(u[0]);
        }
        if !self.cfg.diagnostics {
            self.stats.predicted_f_h = f64::NAN;
            self.stats.ensemble_disagreement = f64::NAN;
            return u;
        }
        let mut d = [[0.0; 3]];
        let mut dis = [0.0];
        self.ensemble.predict(&[[z[0], z[1], z[2], u[0], u[1]]], &mut d, Some(&mut dis));
        self.stats.predicted_f_h = z[2] + d[0][2];
        self.stats.ensemble_disagreement = dis[0];
        u
    }

    /// Saves the learned weights (ensemble with normalisers, actor, critic) without
    /// optimizer state. Format: `crate::io`, sections "QLMV" v1, "QLMP", ENS1, MLP1, MLP1.
    pub fn save_weights(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.tag(b"QLMV");
        w.u32(1);
        w.tag(b"QLMP");
        self.ensemble.write(&mut w, false);
        self.actor.write(&mut w, false);
        self.critic.write(&mut w);
        w.into_bytes()
    }

    /// Loads weights saved by [`Qlmpc::save_weights`]; on error nothing is changed.
    /// A controller with loaded weights skips the warm-up (it acts with its actor).
    pub fn load_weights(&mut self, bytes: &[u8]) -> Result<(), String> {
        let mut ens = self.ensemble.clone();
        let mut actor = self.actor.clone();
        let mut critic = self.critic.clone();
        let mut r = Reader::new(bytes);
        r.expect_tag(b"QLMV")?;
        let v = r.u32()?;
        if v != 1 {
            return Err(format!("weights format version {v}, this build reads 1"));
        }
        r.expect_tag(b"QLMP").map_err(|e| format!("not Q-LMPVIC weights: {e}"))?;
        ens.read_into(&mut r, false)?;
        actor.read_into(&mut r, false)?;
        critic.read_into(&mut r)?;
        if !r.at_end() {
            return Err("trailing bytes after the critic".into());
        }
        self.ensemble = ens;
        self.actor = actor;
        self.critic = critic;
        self.pretrained = true;
        Ok(())
    }
}

impl HighLevelController for Qlmpc {
    fn name(&self) -> &'static str {
        "qlmpvic"
    }

    fn act(&mut self, z: Measurement) -> Action {
        let t0 = Instant::now();
        self.stats.control_steps += 1;
        let Some(z) = sanitize(z, &self.cfg.limits) else {
            self.stats.unsafe_input_events += 1;
            // The interrupted transition is not learned from.
            self.last = None;
            return self.guard.last();
        };
        self.guard.start_at(z.x);
        let z = z.as_array();
        if let Some((zp, up)) = self.last {
            let t = Transition { z: zp, u: up, z_next: z };
            self.ensemble.observe(&t);
            self.buffer.push(t);
        }
        let prev = self.guard.last();
        let u = self.propose(z);
        let out = self.guard.apply(Action { setpoint: u[0], damping_ratio: u[1], stiffness: self.cfg.impedance.stiffness });
        self.last = Some((z, [out.setpoint, out.damping_ratio]));
        if self.cfg.learning {
            self.pending.push((z, [prev.setpoint, prev.damping_ratio]));
            if self.pending.len() >= self.cfg.train_every {
                self.train_event();
            }
        }
        self.stats.max_control_step_ms = self.stats.max_control_step_ms.max(t0.elapsed().as_secs_f64() * 1e3);
        out
    }

    fn set_learning(&mut self, on: bool) {
        self.cfg.learning = on;
        if !on {
            self.pending.clear();
        }
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }

    fn weights(&self) -> Option<Vec<u8>> {
        Some(self.save_weights())
    }

    fn load_weights(&mut self, bytes: &[u8]) -> Result<(), String> {
        Qlmpc::load_weights(self, bytes)
    }

    fn begin_episode(&mut self) {
        self.guard.restart();
        self.last = None;
        self.pending.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(seed: u64) -> QlmpcConfig {
        QlmpcConfig { ensemble_width: 32, ensemble_hidden_layers: 2, seed, ..QlmpcConfig::default() }
    }

    #[test]
    fn diagnostics_off_changes_no_action_and_leaves_the_stats_nan() {
        let cfg = QlmpcConfig { warmup_transitions: 20, train_every: 5, ..small(6) };
        let mut on = Qlmpc::new(cfg.clone());
        let mut off = Qlmpc::new(QlmpcConfig { diagnostics: false, ..cfg });
        for k in 0..90 {
            let t = k as f64 * 0.17;
            let z = Measurement::new(0.2 * t.cos(), 0.5 + 0.15 * t.sin(), 12.0 * (0.7 * t).sin());
            let (a, b) = (on.act(z), off.act(z));
            assert_eq!(a, b, "step {k}");
        }
        assert!(on.stats().train_events > 10, "{}", on.stats().train_events);
        assert!(on.stats().lyapunov_value.is_finite() && on.stats().predicted_f_h.is_finite());
        assert!(off.stats().lyapunov_value.is_nan() && off.stats().predicted_f_h.is_nan() && off.stats().sontag_h[0].is_nan());
    }

    #[test]
    fn warmup_damping_is_held_and_log_uniform_in_the_bounds() {
        let mut q = Qlmpc::new(small(4));
        let mut draws = Vec::new();
        for k in 0..600 {
            let d = q.warmup_damping();
            assert!(q.cfg.damping_bounds.contains(d), "{d}");
            if k % q.cfg.warmup_damping_hold == 0 {
                draws.push(d);
            } else {
                assert_eq!(d, *draws.last().unwrap(), "changed inside a hold");
            }
            q.buffer.push(Transition::default());
        }
        // Log-uniform on [0.1, 5]: the median is near the geometric mean 0.71, and a
        // quarter of the draws lie below 0.27.
        draws.sort_by(f64::total_cmp);
        let median = draws[draws.len() / 2];
        assert!((0.45..1.1).contains(&median), "median {median}");
        let low = draws.iter().filter(|&&d| d < 0.27).count() as f64 / draws.len() as f64;
        assert!((0.15..0.35).contains(&low), "share below 0.27: {low}");
    }

    #[test]
    fn lyapunov_bounds_apply_outside_the_region_only() {
        let q = Qlmpc::new(small(5));
        // A model in which a setpoint lead lowers the force and raising damping raises it.
        let m = AffineModel { u0: [0.5, 1.0], f: [0.01, 0.002, 3.0], g: [[2.0, 0.3, -150.0], [-0.02, 0.0, 2.0]] };
        let sat = [q.cfg.setpoint_bounds, q.cfg.damping_bounds];
        let inside = q.analyse([0.05, 0.5, 10.0], &m);
        assert_eq!(inside.bounds, sat, "|f_h| = 10 N < f_rho = 15 N: free");
        let outside = q.analyse([0.2, 0.5, 30.0], &m);
        assert!(outside.bounds[0].lo > 0.5, "pushed up hard: the setpoint must lead, {:?}", outside.bounds);
        assert!(outside.bounds[1].hi < sat[1].hi, "and the damping may not rise, {:?}", outside.bounds);
    }
}
