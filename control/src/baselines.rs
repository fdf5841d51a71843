//! The paper's comparison controllers, behind the same [`HighLevelController`] trait.
//!
//! * [`FixedImpedance`]: constant damping ratio (`AxisImpedance::damping_ratio`, 0.7)
//!   and stiffness, with the setpoint law of the paper's reference [20]; the tuned
//!   constant baseline is this controller with another damping ratio and lead gain.
//! * [`Mbrlc`]: reference [20], model-based RL variable impedance control: a CEM-MPC
//!   solved every control step over stiffness in [50, 1000] N/m and damping ratio in
//!   [0.1, 5] on its own ensemble, cost 3 |f_h| per step, horizon 7, 16 samples,
//!   5 iterations, 8 elites, no terminal cost, and the same setpoint law.
//!
//! Setpoint law of [20]: at each control step the setpoint is put just ahead of the
//! current compliant position along the human force, x_d = x + G f_h / K with G = 0.1,
//! clamped to the virtual walls.

use std::time::Instant;

use crate::cem::{Cem, CemConfig, CemProblem};
use crate::config::{ControllerConfig, EnsembleConfig, QlmpcConfig};
use crate::controller::{ActTimer, Action, ControllerStats, HighLevelController, Measurement};
use crate::ensemble::{input_prior, Ensemble};
use crate::interval::Interval;
use crate::replay::{step_from, Acted, History, Ring, Transition};
use crate::rng::Rng;
use crate::rollout::{Batch, Rollout};
use crate::safety::{InputCheck, OutputGuard};

pub use crate::impedance::setpoint_law;

/// Constant impedance with the setpoint law: the shared config's bounds, impedance and
/// limits; it does not learn.
pub struct FixedImpedance {
    cfg: ControllerConfig,
    input: InputCheck,
    guard: OutputGuard,
    stats: ControllerStats,
}

impl FixedImpedance {
    pub fn new(cfg: ControllerConfig) -> Self {
        let k = cfg.impedance.stiffness;
        FixedImpedance { guard: OutputGuard::for_config(&cfg, Interval::new(k, k)), input: InputCheck::default(), cfg, stats: ControllerStats::default() }
    }
}

impl HighLevelController for FixedImpedance {
    fn name(&self) -> &'static str {
        "fixed"
    }
    fn control_period(&self) -> f64 {
        self.cfg.control_period
    }
    fn act(&mut self, z: Measurement) -> Action {
        let timer = ActTimer::start(&mut self.stats);
        let out = match self.input.admit(z, &self.cfg, &mut self.guard, &mut self.stats) {
            Ok(z) => {
                let k = self.cfg.impedance.stiffness;
                let setpoint = setpoint_law(z.x, z.f_h, k, self.cfg.setpoint_bounds, self.cfg.lead_gain);
                self.guard.apply(Action { setpoint, damping_ratio: self.cfg.impedance.damping_ratio, stiffness: k })
            }
            Err(held) => held,
        };
        timer.stop(&mut self.stats);
        out
    }
    fn set_learning(&mut self, _on: bool) {}
    fn begin_episode(&mut self) {
        self.guard.restart();
        self.input.restart();
    }
    fn stats(&self) -> ControllerStats {
        self.stats
    }
}

/// Parameters of the MBRLC baseline.
#[derive(Clone, Debug, PartialEq)]
pub struct MbrlcConfig {
    /// Shared parameters (period, bounds, impedance, limits, seed, learning).
    pub base: ControllerConfig,
    /// The model and its training, as Q-LMPVIC's (`MbrlcConfig::like`).
    pub ensemble: EnsembleConfig,
    pub train_every: usize,
    pub batch_size: usize,
    pub replay_capacity: usize,
    /// Force scale of the stage cost [N].
    pub force_ref: f64,
    pub cem: CemConfig,
    pub stiffness_bounds: Interval,
    /// Weight of |f_h| in the stage cost.
    pub force_weight: f64,
}

impl MbrlcConfig {
    /// MBRLC's own parts (reference [20]) with Q-LMPVIC's shared part, model and
    /// training: a comparison of the two differs only in what is their own.
    pub fn like(q: &QlmpcConfig) -> Self {
        MbrlcConfig {
            base: q.base.clone(),
            ensemble: q.ensemble,
            train_every: q.train_every,
            batch_size: q.batch_size,
            replay_capacity: q.replay_capacity,
            force_ref: q.force_ref,
            cem: CemConfig {
                samples: 16,
                horizon: 7,
                iterations: 5,
                elites: 8,
                smoothing: 0.9,
                init_std_fraction: 0.35,
                min_std_fraction: 0.05,
                ..CemConfig::default()
            }
            .plain(),
            stiffness_bounds: Interval::new(50.0, 1000.0),
            force_weight: 3.0,
        }
    }
}

impl Default for MbrlcConfig {
    fn default() -> Self {
        MbrlcConfig::like(&QlmpcConfig::default())
    }
}

/// Reference [20]'s model-based RL variable impedance controller.
pub struct Mbrlc {
    cfg: MbrlcConfig,
    ensemble: Ensemble,
    cem: Cem,
    rollout: Rollout,
    rng: Rng,
    buffer: Ring<Transition>,
    since_train: usize,
    /// The last acted-on measurement, the command and the measurement's history.
    last: Option<Acted>,
    plan: Vec<[f64; 2]>,
    input: InputCheck,
    guard: OutputGuard,
    stats: ControllerStats,
}

impl Mbrlc {
    pub fn new(cfg: MbrlcConfig) -> Self {
        let _mode = crate::linalg::flush_to_zero();
        let b = &cfg.base;
        let mut rng = Rng::new(b.seed ^ 0x4D42_524C_43);
        let k = cfg.stiffness_bounds;
        let prior = input_prior(b.setpoint_bounds, (k.mid(), k.width() / 2.0), b.damping_bounds);
        let e = cfg.ensemble;
        let ensemble = Ensemble::new(e.members, e.hidden_layers, e.width, e.lr, prior, false, e.history, &mut rng);
        let k0 = cfg.stiffness_bounds.clamp(b.impedance.stiffness);
        Mbrlc {
            input: InputCheck::default(),
            guard: OutputGuard::for_config(b, cfg.stiffness_bounds),
            buffer: Ring::new(cfg.replay_capacity),
            plan: vec![[k0, b.impedance.damping_ratio]; cfg.cem.horizon.max(1)],
            ensemble,
            cem: Cem::default(),
            rollout: Rollout::default(),
            rng,
            since_train: 0,
            last: None,
            stats: ControllerStats::default(),
            cfg,
        }
    }

    /// One CEM solve over [K, zeta] at `z`, warm-started from the previous plan shifted by one.
    fn solve(&mut self, z: [f64; 3], h: History) -> [f64; 2] {
        let b = &self.cfg.base;
        let sat = [self.cfg.stiffness_bounds, b.damping_bounds];
        let warm = if self.plan.len() > 1 { self.plan[1] } else { self.plan[0] };
        let prob = CemProblem { first_bounds: sat, bounds: sat, rate_limit: [f64::INFINITY; 2], previous: self.plan[0], init_mean: warm };
        let Mbrlc { cfg, ensemble, cem, rollout, rng, .. } = self;
        let (w, f_ref) = (cfg.force_weight, cfg.force_ref);
        let stage = move |z: &[f64; 3]| w * z[2].abs() / f_ref;
        let (s_n, h_n) = (cfg.cem.samples, cfg.cem.horizon);
        let starts = [z];
        let batch = Batch { starts: &starts, histories: &[h], samples: s_n, horizon: h_n, discount: 1.0, limits: &cfg.base.limits, lead: None, optimism: 0.0 };
        let mut cost = |seqs: &[[f64; 2]], out: &mut [f64]| {
            rollout.run(ensemble, &batch, seqs, &stage, out);
        };
        let sol = cem.solve(&cfg.cem, &[prob], rng, &mut cost);
        self.plan = sol[0].best.clone();
        self.plan[0]
    }
}

impl HighLevelController for Mbrlc {
    fn act(&mut self, z: Measurement) -> Action {
        let timer = ActTimer::start(&mut self.stats);
        let out = self.act_on(z);
        timer.stop(&mut self.stats);
        out
    }

    fn name(&self) -> &'static str {
        "mbrlc"
    }

    fn control_period(&self) -> f64 {
        self.cfg.base.control_period
    }

    fn set_learning(&mut self, on: bool) {
        self.cfg.base.learning = on;
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }

    fn begin_episode(&mut self) {
        self.guard.restart();
        self.input.restart();
        self.last = None;
        self.since_train = 0;
    }
}

impl Mbrlc {
    fn act_on(&mut self, z: Measurement) -> Action {
        let z = match self.input.admit(z, &self.cfg.base, &mut self.guard, &mut self.stats) {
            Ok(z) => z,
            Err(held) => {
                self.last = None;
                return held;
            }
        };
        let za = z.as_array();
        let (h, done) = step_from(self.last, za);
        if let Some(t) = done {
            self.ensemble.observe(&t);
            self.buffer.push(t);
            self.since_train += 1;
        }
        let u = if self.ensemble.is_finite() {
            self.solve(za, h)
        } else {
            self.stats.fallback_events += 1;
            [self.cfg.base.impedance.stiffness, self.cfg.base.impedance.damping_ratio]
        };
        let walls = self.cfg.base.setpoint_bounds;
        let out = self.guard.apply(Action { setpoint: setpoint_law(z.x, z.f_h, u[0], walls, self.cfg.base.lead_gain), damping_ratio: u[1], stiffness: u[0] });
        self.last = Some((za, [out.stiffness, out.damping_ratio], h));
        let c = &self.cfg;
        if c.base.learning && self.since_train >= c.train_every {
            let t1 = Instant::now();
            self.ensemble.train(&self.buffer, c.ensemble.steps, c.batch_size, c.train_every);
            self.since_train = 0;
            self.stats.train_events += 1;
            self.stats.train_ms_total += t1.elapsed().as_secs_f64() * 1e3;
        }
        out
    }
}
