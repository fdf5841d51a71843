//! The critic (section 2.6, eq. 76-81): Q(z, u), a network 5 -> 128 -> 128 -> 1
//! (ReLU hidden, linear output), the cost-to-go that closes the MPC horizon.
//!
//! Trained by SGD (lr 1e-3) on the Bellman target (eq. 78-80)
//!   y_k = c(z_k+1) + gamma Q(z_k+1, pi(z_k+1)),   c(z) = (f_h / f_ref)^2,
//! computed with the current critic and actor (no target network: the paper has
//! none, and the small learning rate keeps the fixed point stable). The output is
//! scaled, Q = scale * net, so that the network works on values of order one.
//! Unlike the authors' code, the whole network is fitted: no term is dropped.

use crate::io::{Reader, Writer};
use crate::mlp::{mse_loss, Activation, Mlp, Scratch};
use crate::normalizer::InputMap;
use crate::optim::sgd_step;
use crate::replay::{minibatch, Ring, Transition};
use crate::rng::Rng;

#[derive(Clone, Debug)]
pub struct Critic {
    net: Mlp,
    s: Scratch,
    pub scale: f64,
    pub last_loss: f64,
}

impl Critic {
    pub fn new(scale: f64, rng: &mut Rng) -> Self {
        let net = Mlp::new(&[5, 128, 128, 1], Activation::Relu, Activation::Identity, rng);
        Critic { s: Scratch::for_net(&net), net, scale, last_loss: f64::NAN }
    }

    pub fn is_finite(&self) -> bool {
        self.net.is_finite()
    }

    /// Q for each [z, u] row.
    pub fn q_batch(&mut self, rows: &[[f64; 5]], norm: &InputMap, out: &mut [f64]) {
        self.s.x.clear();
        for r in rows {
            norm.push_row(r, &mut self.s.x);
        }
        self.net.forward(&self.s.x, rows.len(), &mut self.s.tape);
        for (o, &y) in out.iter_mut().zip(self.s.tape.output()) {
            *o = self.scale * y as f64;
        }
    }

    /// `steps` SGD steps on the Bellman target over random minibatches of `buffer`.
    #[allow(clippy::too_many_arguments)]
    pub fn train(
        &mut self,
        buffer: &Ring<Transition>,
        actor: &mut crate::actor::Actor,
        norm: &InputMap,
        stage_cost: &dyn Fn(&[f64; 3]) -> f64,
        discount: f64,
        steps: usize,
        batch: usize,
        lr: f32,
        rng: &mut Rng,
    ) -> f64 {
        if buffer.is_empty() {
            return f64::NAN;
        }
        let mut next_rows = Vec::with_capacity(batch);
        let mut next_states = Vec::with_capacity(batch);
        let mut next_u = vec![[0.0; 2]; batch];
        let mut q_next = vec![0.0; batch];
        let mut targets = Vec::with_capacity(batch);
        for _ in 0..steps {
            minibatch(buffer.len(), batch, 0, rng, &mut self.s.idx);
            let idx = std::mem::take(&mut self.s.idx);
            next_states.clear();
            next_states.extend(idx.iter().map(|&i| buffer.get(i).z_next));
            actor.act_batch(&next_states, norm, &mut next_u);
            next_rows.clear();
            next_rows.extend(next_states.iter().zip(&next_u).map(|(z, u)| [z[0], z[1], z[2], u[0], u[1]]));
            self.q_batch(&next_rows, norm, &mut q_next);
            targets.clear();
            for (k, &i) in idx.iter().enumerate() {
                let t = buffer.get(i);
                targets.push(stage_cost(&t.z_next) + discount * q_next[k]);
            }
            self.s.x.clear();
            for &i in &idx {
                // Q reads [z, u], not the model's history.
                norm.push_row(&buffer.get(i).input()[..5], &mut self.s.x);
            }
            self.s.y.clear();
            self.s.y.extend(targets.iter().map(|&y| (y / self.scale) as f32));
            self.net.forward(&self.s.x, idx.len(), &mut self.s.tape);
            let loss = mse_loss(self.s.tape.output(), &self.s.y, &mut self.s.d_out);
            self.s.idx = idx;
            if !loss.is_finite() {
                continue;
            }
            self.net.backward(&mut self.s.tape, &self.s.d_out, &mut self.s.grad);
            sgd_step(self.net.params_mut(), &self.s.grad, lr);
            self.last_loss = loss as f64;
        }
        self.last_loss
    }

    pub fn write(&self, w: &mut Writer) {
        self.net.write(w);
    }

    pub fn read_into(&mut self, r: &mut Reader) -> Result<(), String> {
        let net = Mlp::read(r)?;
        if net.sizes() != self.net.sizes() {
            return Err(format!("critic has sizes {:?}, expected {:?}", net.sizes(), self.net.sizes()));
        }
        self.net = net;
        Ok(())
    }
}
