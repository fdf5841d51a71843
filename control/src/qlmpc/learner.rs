//! Q-LMPVIC's learning half (Algorithm 3, "every N_h steps"): the networks with their
//! optimisers, the replay buffer, the actor's labels and the planner. A training event
//! is a function of this state and of the event's input alone, so it may run on a
//! worker thread while the controller acts (see `super::training`).

use super::{analyse, stage_cost};
use crate::actor::{Actor, Label, SetpointOutput};
use crate::cem::{Cem, CemProblem};
use crate::config::QlmpcConfig;
use crate::critic::Critic;
use crate::ensemble::{input_prior, Ensemble};
use crate::io::Writer;
use crate::normalizer::InputMap;
use crate::replay::{history_of, History, Ring, Transition};
use crate::rng::Rng;
use crate::rollout::{Batch, Rollout};
use std::sync::{Arc, Mutex};

/// The networks, their data and their optimisers.
#[derive(Clone, Debug)]
pub struct Learner {
    pub ensemble: Ensemble,
    pub actor: Actor,
    pub critic: Critic,
    pub buffer: Ring<Transition>,
    pub labels: Ring<Label>,
    /// Minibatches, the CEM's draws: everything random in a training event.
    pub rng: Rng,
    cem: Cem,
    rollout: Rollout,
}

/// A state to plan at: the measurement, the command applied before it, its history.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlanState {
    pub z: [f64; 3],
    pub previous: [f64; 2],
    pub h: History,
}

impl PlanState {
    /// A state with no measurement before it (its history its own).
    pub fn new(z: [f64; 3], previous: [f64; 2]) -> Self {
        PlanState { z, previous, h: history_of(&z) }
    }
}

/// What one training event learns from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrainInput {
    /// The transitions observed since the previous event, oldest first.
    pub transitions: Vec<Transition>,
    /// The states to plan at.
    pub states: Vec<PlanState>,
}

/// The networks a controller acts with: inference copies of a learner's, taken after
/// a training event. Nothing the controller does while acting changes them. The model
/// is shared with the diagnosis thread (`super::monitor`); the actor acts alone.
#[derive(Debug)]
pub struct Policy {
    pub ensemble: Arc<Mutex<Ensemble>>,
    /// The model's input normalisation, which the actor's inputs use too.
    pub input_map: InputMap,
    pub actor: Actor,
    pub critic: Critic,
}

impl Policy {
    pub fn new(ensemble: Ensemble, actor: Actor, critic: Critic) -> Self {
        Policy { input_map: ensemble.input_map().clone(), ensemble: Arc::new(Mutex::new(ensemble)), actor, critic }
    }

    /// The model (waiting for a diagnosis that uses it).
    pub fn model(&self) -> std::sync::MutexGuard<'_, Ensemble> {
        self.ensemble.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Weights and normalisers without optimiser state ("QLMV" v1, see `Qlmpc::save_weights`).
    pub fn write(&self, w: &mut Writer) {
        self.model().write(w, false);
        self.actor.write(w, false);
        self.critic.write(w);
    }
}

impl Learner {
    pub fn new(cfg: &QlmpcConfig, rng: &mut Rng) -> Self {
        // The prior's position follows the configured workspace; the setpoint feature
        // is the deflection u1 - x (see `InputMap`).
        let prior = input_prior(cfg.base.setpoint_bounds, (0.0, cfg.setpoint_reach / 2.0), cfg.learned_damping());
        let e = &cfg.ensemble;
        let ensemble = Ensemble::new(e.members, e.hidden_layers, e.width, e.lr, prior, true, e.history, rng);
        let setpoint = match cfg.lead_law() {
            Some(law) if cfg.actor.lead_output => SetpointOutput::Lead(law),
            _ => SetpointOutput::Reach(cfg.setpoint_reach),
        };
        let mut actor = Actor::new(cfg.learned_saturation(), setpoint, rng);
        actor.log_damping = cfg.actor.log_damping;
        if let Some(ratio) = cfg.actor.initial_damping_ratio {
            actor.start_damping_at(ratio);
        }
        let critic = Critic::new(cfg.critic.scale, rng);
        let mut ensemble = ensemble;
        ensemble.threads = cfg.train_threads;
        Learner {
            ensemble,
            actor,
            critic,
            buffer: Ring::new(cfg.replay_capacity),
            labels: Ring::new(cfg.actor.label_capacity),
            rng: rng.fork(),
            cem: Cem::default(),
            rollout: Rollout::default(),
        }
    }

    /// The inference copies the controller acts with.
    pub fn policy(&self) -> Policy {
        Policy::new(self.ensemble.inference_copy(), self.actor.clone(), self.critic.clone())
    }

    /// Stores transitions and updates the model's normalisers with them.
    pub fn observe(&mut self, transitions: &[Transition]) {
        for t in transitions {
            self.ensemble.observe(t);
            self.buffer.push(*t);
        }
    }

    /// Solves the Lyapunov-bounded MPC at each (state, previous command) in one batch;
    /// the answers are in the actor's terms (`Label`): [lead gain, damping ratio] for an
    /// actor that outputs the lead gain, [setpoint, damping ratio] otherwise.
    pub fn plan(&mut self, cfg: &QlmpcConfig, states: &[PlanState]) -> Vec<[f64; 2]> {
        let _mode = crate::linalg::flush_to_zero();
        if states.is_empty() {
            return vec![];
        }
        let zs: Vec<[f64; 3]> = states.iter().map(|s| s.z).collect();
        let hs: Vec<History> = states.iter().map(|s| s.h).collect();
        let models = self.ensemble.affine_over(&zs, &hs, cfg.lyapunov.lie_periods);
        let mut warm = vec![[0.0; 2]; zs.len()];
        self.actor.decide_batch(&zs, self.ensemble.input_map(), &mut warm);
        let sat = cfg.learned_saturation();
        let lead = cfg.lead_law();
        // An actor that outputs the setpoint under the lead law: its gains, and its labels'
        // setpoints, through the law.
        let convert = lead.filter(|_| !matches!(self.actor.setpoint, SetpointOutput::Lead(_)));
        if let Some(law) = convert {
            for (w, z) in warm.iter_mut().zip(&zs) {
                w[0] = law.gains.clamp(law.gain(z, w[0]).unwrap_or(cfg.base.lead_gain));
            }
        }
        let problems: Vec<CemProblem> = states
            .iter()
            .zip(&models)
            .zip(&warm)
            .map(|((&PlanState { z, previous: prev, .. }, m), &w)| {
                let first_bounds = analyse(cfg, z, m).bounds;
                match lead {
                    None => CemProblem { first_bounds, bounds: sat, rate_limit: [cfg.base.setpoint_rate_limit, f64::INFINITY], previous: prev, init_mean: w },
                    Some(law) => CemProblem {
                        // The rate limit is the guard's, on the executed setpoint.
                        first_bounds: [law.gains_within(&z, first_bounds[0]), first_bounds[1]],
                        bounds: [law.gains, sat[1]],
                        rate_limit: [f64::INFINITY; 2],
                        previous: prev,
                        init_mean: w,
                    },
                }
            })
            .collect();
        let Learner { ensemble, actor, critic, cem, rng, rollout, .. } = self;
        let (s_n, h_n) = (cfg.cem.samples, cfg.cem.horizon);
        let rows = problems.len() * s_n;
        let mut terminal = vec![[0.0; 5]; rows];
        let mut u_end = vec![[0.0; 2]; rows];
        let mut q_end = vec![0.0; rows];
        let stage = stage_cost(cfg.force_ref);
        let batch = Batch {
            starts: &zs,
            histories: &hs,
            samples: s_n,
            horizon: h_n,
            discount: cfg.discount,
            limits: &cfg.base.limits,
            lead,
            optimism: cfg.cem.optimism,
        };
        let mut cost = |seqs: &[[f64; 2]], out: &mut [f64]| {
            let disc = rollout.run(ensemble, &batch, seqs, &stage, out);
            let z_end = rollout.terminal_states();
            actor.act_batch(z_end, ensemble.input_map(), &mut u_end);
            for r in 0..rows {
                let (z, u) = (z_end[r], u_end[r]);
                terminal[r] = [z[0], z[1], z[2], u[0], u[1]];
            }
            critic.q_batch(&terminal, ensemble.input_map(), &mut q_end);
            for r in 0..rows {
                out[r] += cfg.critic.terminal_weight * disc * q_end[r].max(0.0);
            }
        };
        let sol = cem.solve(&cfg.cem, &problems, rng, &mut cost);
        sol.into_iter().zip(&zs).map(|(s, z)| [convert.map_or(s.best[0][0], |law| law.setpoint(z, s.best[0][0])), s.best[0][1]]).collect()
    }

    /// One training event: stores the new transitions, then the ensemble update, the
    /// critic's Bellman fit, the CEM answers at the event's states and the actor's
    /// regression toward them. Returns false when there was nothing to learn from.
    pub fn train_event(&mut self, cfg: &QlmpcConfig, input: &TrainInput) -> bool {
        let _mode = crate::linalg::flush_to_zero();
        self.observe(&input.transitions);
        if self.buffer.is_empty() || input.states.is_empty() {
            return false;
        }
        self.ensemble.train(&self.buffer, cfg.ensemble.steps, cfg.batch_size, cfg.train_every);
        let stage = stage_cost(cfg.force_ref);
        let Learner { critic, actor, ensemble, buffer, rng, .. } = self;
        critic.train(buffer, actor, ensemble.input_map(), &stage, cfg.discount, cfg.critic.steps, cfg.batch_size, cfg.critic.lr, rng);
        let answers = self.plan(cfg, &input.states);
        let mut f_abs = 0.0;
        for (s, &u) in input.states.iter().zip(&answers) {
            let z = s.z;
            self.labels.push(Label { z, u });
            f_abs += z[2].abs() / input.states.len() as f64;
        }
        let lr = Actor::learning_rate(cfg, f_abs);
        let n = input.states.len();
        self.actor.train(&self.labels, self.ensemble.input_map(), cfg.actor.steps, cfg.batch_size, n, lr, &mut self.rng);
        true
    }
}
