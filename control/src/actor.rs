//! The actor (section 2.6, eq. 67-75): a policy network 3 -> 64 -> 64 -> 2 with tanh
//! units, trained online to reproduce the Lyapunov-bounded MPC's answers.
//!
//! Denormalisation (eq. 69-71): the tanh output y_i in (-1, 1) maps to
//! u_i = lo_i + (y_i + 1) / 2 (hi_i - lo_i) on the saturation limits, so the actor can
//! never command an input outside them. Our choices for the setpoint (`SetpointOutput`):
//! the lead gain G of x_d = x + G f_h / K (the MPC's search under `CemConfig::lead_law`),
//! or the setpoint relative to the measured position, x + r y1 with reach r = 0.15 m; an
//! absolute output would have to learn the identity x -> x through a tanh at lr 1e-4
//! before it could do anything useful. Training (eq. 72-75) is a mean-squared
//! regression in the tanh space toward the CEM answers, with Adam at a learning rate
//! that scales with the interaction force (lr_max at strong interaction, lr_min at
//! weak, lr_idle with no interaction, so that idle periods do not erode the policy).
//! The regression runs several minibatch steps per training event over the recent
//! CEM answers (the newest always included), since one step of lr 1e-4 per event
//! would need hours to move the policy.

use crate::impedance::LeadLaw;
use crate::interval::Interval;
use crate::io::{Reader, Writer};
use crate::mlp::{mse_loss, Activation, Mlp, Scratch};
use crate::normalizer::InputMap;
use crate::optim::Adam;
use crate::replay::{minibatch, Ring};
use crate::rng::Rng;

/// A CEM answer for a state: the actor's regression target, in the actor's terms
/// ([lead gain or setpoint, damping ratio], see [`SetpointOutput`]).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Label {
    pub z: [f64; 3],
    pub u: [f64; 2],
}

/// What the actor's first output decides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetpointOutput {
    /// The setpoint on the walls (eq. 69-71).
    Walls,
    /// The setpoint relative to the measured position, x + r y (reach r [m]).
    Reach(f64),
    /// The lead gain G on the law's gains; the setpoint is the law's x + G f_h / K.
    Lead(LeadLaw),
}

#[derive(Clone, Debug)]
pub struct Actor {
    net: Mlp,
    adam: Adam,
    s: Scratch,
    pub bounds: [Interval; 2],
    pub setpoint: SetpointOutput,
    /// Map the damping output log-uniformly onto its bounds (ours; eq. 69-71 map it
    /// linearly): tanh 0 is then the geometric mean 0.71 of [0.1, 5], not 2.55, and a
    /// regression step moves the ratio by a factor.
    pub log_damping: bool,
    pub last_loss: f64,
}

impl Actor {
    /// tanh output `y` of output `i` at state `z` to the actor's decision (eq. 69-71):
    /// the lead gain or the setpoint, and the damping ratio.
    fn denormalize(&self, i: usize, y: f64, z: &[f64; 3]) -> f64 {
        let b = self.bounds[i];
        match (i, self.setpoint) {
            (0, SetpointOutput::Reach(reach)) => b.clamp(z[1] + reach * y),
            (0, SetpointOutput::Lead(law)) => law.gains.lo + 0.5 * (y + 1.0) * law.gains.width(),
            (1, _) if self.log_damping && b.lo > 0.0 => b.lo * (b.hi / b.lo).powf(0.5 * (y + 1.0)),
            _ => b.lo + 0.5 * (y + 1.0) * b.width(),
        }
    }

    /// Inverse of [`Actor::denormalize`] (unclamped).
    fn normalize(&self, i: usize, u: f64, z: &[f64; 3]) -> f64 {
        let b = self.bounds[i];
        match (i, self.setpoint) {
            (0, SetpointOutput::Reach(reach)) => (u - z[1]) / reach,
            (0, SetpointOutput::Lead(law)) => 2.0 * (u - law.gains.lo) / law.gains.width().max(1e-12) - 1.0,
            (1, _) if self.log_damping && b.lo > 0.0 => 2.0 * (u.max(1e-12) / b.lo).ln() / (b.hi / b.lo).ln().max(1e-12) - 1.0,
            _ => 2.0 * (u - b.lo) / b.width().max(1e-12) - 1.0,
        }
    }

    /// An actor for inputs saturated to `bounds`, its first output as `setpoint` says.
    pub fn new(bounds: [Interval; 2], setpoint: SetpointOutput, rng: &mut Rng) -> Self {
        let net = Mlp::new(&[3, 64, 64, 2], Activation::Tanh, Activation::Tanh, rng);
        Actor { adam: Adam::new(net.num_params()), s: Scratch::for_net(&net), net, bounds, setpoint, log_damping: false, last_loss: f64::NAN }
    }

    /// Sets the damping output's bias so that the untrained actor answers about `ratio`
    /// (the hidden units' spread around it stays the initialisation's).
    pub fn start_damping_at(&mut self, ratio: f64) {
        let y = self.normalize(1, ratio, &[0.0; 3]).clamp(-0.99, 0.99);
        self.net.output_bias_mut()[1] = y.atanh() as f32;
    }

    pub fn net(&self) -> &Mlp {
        &self.net
    }
    pub fn is_finite(&self) -> bool {
        self.net.is_finite()
    }

    /// The actor's decision for each state (eq. 69-71): [lead gain or setpoint, damping
    /// ratio], the terms of its labels.
    pub fn decide_batch(&mut self, zs: &[[f64; 3]], norm: &InputMap, out: &mut [[f64; 2]]) {
        self.s.x.clear();
        for z in zs {
            norm.push_state(z, &mut self.s.x);
        }
        self.net.forward(&self.s.x, zs.len(), &mut self.s.tape);
        let y = self.s.tape.output();
        for (r, o) in out.iter_mut().enumerate().take(zs.len()) {
            for i in 0..2 {
                o[i] = self.denormalize(i, y[r * 2 + i] as f64, &zs[r]);
            }
        }
    }

    /// The command [setpoint, damping ratio] for each state.
    pub fn act_batch(&mut self, zs: &[[f64; 3]], norm: &InputMap, out: &mut [[f64; 2]]) {
        self.decide_batch(zs, norm, out);
        if let SetpointOutput::Lead(law) = self.setpoint {
            for (o, z) in out.iter_mut().zip(zs) {
                o[0] = law.setpoint(z, o[0]);
            }
        }
    }

    /// One state's action.
    pub fn act(&mut self, z: [f64; 3], norm: &InputMap) -> [f64; 2] {
        let mut out = [[0.0; 2]];
        self.act_batch(&[z], norm, &mut out);
        out[0]
    }

    /// Learning rate for an interaction of mean absolute force `f_abs` (eq. 75 schedule).
    pub fn learning_rate(cfg: &crate::config::QlmpcConfig, f_abs: f64) -> f32 {
        if f_abs < cfg.deadband {
            return cfg.actor.lr_idle;
        }
        let w = ((f_abs - cfg.deadband) / (cfg.actor.lr_force - cfg.deadband).max(1e-9)).clamp(0.0, 1.0) as f32;
        cfg.actor.lr_min + w * (cfg.actor.lr_max - cfg.actor.lr_min)
    }

    /// Regression toward the labels (eq. 72-74); returns the last loss.
    #[allow(clippy::too_many_arguments)]
    pub fn train(&mut self, labels: &Ring<Label>, norm: &InputMap, steps: usize, batch: usize, recent: usize, lr: f32, rng: &mut Rng) -> f64 {
        if labels.is_empty() {
            return f64::NAN;
        }
        for _ in 0..steps {
            minibatch(labels.len(), batch, recent, rng, &mut self.s.idx);
            self.s.x.clear();
            self.s.y.clear();
            for &i in &self.s.idx {
                let l = labels.get(i);
                norm.push_state(&l.z, &mut self.s.x);
                for j in 0..2 {
                    let y = self.normalize(j, l.u[j], &l.z);
                    self.s.y.push(y.clamp(-0.995, 0.995) as f32);
                }
            }
            self.net.forward(&self.s.x, self.s.idx.len(), &mut self.s.tape);
            let loss = mse_loss(self.s.tape.output(), &self.s.y, &mut self.s.d_out);
            if !loss.is_finite() {
                continue;
            }
            self.net.backward(&mut self.s.tape, &self.s.d_out, &mut self.s.grad);
            self.adam.step(self.net.params_mut(), &self.s.grad, lr);
            self.last_loss = loss as f64;
        }
        self.last_loss
    }

    pub fn write(&self, w: &mut Writer, with_optimizer: bool) {
        self.net.write(w);
        if with_optimizer {
            self.adam.write(w);
        }
    }

    pub fn read_into(&mut self, r: &mut Reader, with_optimizer: bool) -> Result<(), String> {
        let net = Mlp::read(r)?;
        if net.sizes() != self.net.sizes() {
            return Err(format!("actor has sizes {:?}, expected {:?}", net.sizes(), self.net.sizes()));
        }
        self.adam = if with_optimizer { Adam::read(r, net.num_params())? } else { Adam::new(net.num_params()) };
        self.net = net;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::normalizer::Normalizer;

    /// An actor that outputs the lead gain commands the law's setpoint for any state,
    /// and regressed on one gain and damping ratio it commands them.
    #[test]
    fn a_lead_output_commands_the_law_and_learns_a_constant_gain() {
        let law = LeadLaw { stiffness: 500.0, walls: Interval::new(0.3, 0.7), gains: Interval::new(0.0, 1.5) };
        let bounds = [law.walls, Interval::new(0.1, 5.0)];
        let mut actor = Actor::new(bounds, SetpointOutput::Lead(law), &mut Rng::new(3));
        actor.log_damping = true;
        let norm =
            InputMap { norm: Normalizer::with_prior(&[0.0, 0.5, 0.0, 0.0, 0.7], &[0.1, 0.1, 10.0, 0.05, 1.0], 1.0, &[1e-3; 5]), relative_setpoint: true };
        let mut rng = Rng::new(4);
        let states: Vec<[f64; 3]> = (0..200).map(|_| [0.2 * rng.normal(), 0.5 + 0.1 * rng.normal(), 15.0 * rng.normal()]).collect();
        let mut labels = Ring::new(200);
        for &z in &states {
            labels.push(Label { z, u: [1.0, 0.3] });
        }
        for _ in 0..100 {
            actor.train(&labels, &norm, 20, 32, 0, 1e-3, &mut rng);
        }
        let mut decided = vec![[0.0; 2]; states.len()];
        let mut commanded = vec![[0.0; 2]; states.len()];
        actor.decide_batch(&states, &norm, &mut decided);
        actor.act_batch(&states, &norm, &mut commanded);
        for ((d, c), z) in decided.iter().zip(&commanded).zip(&states) {
            assert!((d[0] - 1.0).abs() < 0.1 && (d[1] / 0.3 - 1.0).abs() < 0.15, "decision {d:?} at {z:?}");
            assert!((c[0] - law.setpoint(z, d[0])).abs() < 1e-12 && c[1] == d[1]);
            // The setpoint is on the force's side of the position, as the law puts it.
            assert!((c[0] - z[1]) * z[2] >= 0.0 || c[0] == law.walls.lo || c[0] == law.walls.hi);
        }
    }

    /// The untrained actor answers about its configured damping ratio, and by default
    /// about the bounds' geometric mean 0.71.
    #[test]
    fn the_untrained_actor_starts_at_its_initial_damping_ratio() {
        let bounds = [Interval::new(0.3, 0.7), Interval::new(0.1, 5.0)];
        let norm =
            InputMap { norm: Normalizer::with_prior(&[0.0, 0.5, 0.0, 0.0, 0.7], &[0.1, 0.1, 10.0, 0.05, 1.0], 1.0, &[1e-3; 5]), relative_setpoint: true };
        let mut rng = Rng::new(5);
        let states: Vec<[f64; 3]> = (0..200).map(|_| [0.2 * rng.normal(), 0.5 + 0.1 * rng.normal(), 15.0 * rng.normal()]).collect();
        let median = |actor: &mut Actor| {
            let mut out = vec![[0.0; 2]; states.len()];
            actor.decide_batch(&states, &norm, &mut out);
            let mut d: Vec<f64> = out.iter().map(|o| o[1]).collect();
            d.sort_by(f64::total_cmp);
            d[d.len() / 2]
        };
        for seed in 0..4 {
            let mut actor = Actor::new(bounds, SetpointOutput::Reach(0.15), &mut Rng::new(seed));
            actor.log_damping = true;
            let neutral = median(&mut actor);
            assert!((neutral / 0.71 - 1.0).abs() < 0.35, "seed {seed}: {neutral}");
            actor.start_damping_at(0.3);
            let started = median(&mut actor);
            assert!((started / 0.3 - 1.0).abs() < 0.25, "seed {seed}: {started}");
        }
    }
}
