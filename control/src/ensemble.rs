//! The learned pHRC model: an ensemble of neural networks (section 2.3, eq. 8-13).
//!
//! Each member maps the normalised [z_k, u_k] to the normalised delta z_k+1 - z_k
//! through 5 hidden ReLU layers (256 units by default, the paper's 512 by choice:
//! `EnsembleConfig::width`). Predictions are the member mean;
//! the members' spread is reported as the model's uncertainty. Training is online
//! on the replay buffer: Adam (lr 1e-3) with moments kept across updates, each
//! member on its own random minibatches (always containing the newest transitions),
//! which keeps the members different as bootstrapping would.
//!
//! Control-affine form (eq. 11-13): z_k+1 = z_k + f(z_k) + g1(z_k) (u1 - u0_1) + g2(z_k) (u2 - u0_2),
//! with f = delta(z, u0) and g_i = (delta(z, u0 + s_i e_i) - delta(z, u0)) / s_i, where
//! u0 is the input normaliser's mean and s_i its std: the networks are evaluated at
//! normalised input 0 and at the unit inputs, as in the paper, and mapped back to
//! physical units.

use crate::bf16::Bf16Weights;
use crate::interval::Interval;
use crate::io::{Reader, Writer};
use crate::mlp::{mse_loss, Activation, Mlp, Scratch, Tape};
use crate::normalizer::{InputMap, Normalizer};
use crate::optim::Adam;
use crate::replay::{minibatch, model_row, History, ModelRow, Ring, Transition};
use crate::rng::Rng;
use std::ops::Range;

/// Discrete control-affine model at one state, in physical units per control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AffineModel {
    pub u0: [f64; 2],
    pub f: [f64; 3],
    pub g: [[f64; 3]; 2],
}

#[derive(Clone, Debug)]
pub struct Ensemble {
    members: Vec<Mlp>,
    /// The members' weights for bf16 inference (`crate::bf16`), rebuilt on the first
    /// prediction after the members change (`None` then).
    fast: Option<Vec<Vec<Option<Bf16Weights>>>>,
    /// One optimiser per member; empty in an inference copy.
    adams: Vec<Adam>,
    tapes: Vec<Tape>,
    /// Each member's training buffers and minibatch generator.
    work: Vec<MemberWork>,
    input_map: InputMap,
    output_norm: Normalizer,
    x_buf: Vec<f32>,
    /// Input width: 5 ([z, u]) or 7 (with the history).
    inputs: usize,
    pub lr: f32,
    /// Threads the members are trained and evaluated on (1: in turn on the caller's).
    /// The results do not depend on it: each member has its own data and generator.
    pub threads: usize,
    /// Mean training loss of the last update (normalised MSE).
    pub last_loss: f64,
}

/// What one member's training step changes besides its weights.
#[derive(Clone, Debug)]
struct MemberWork {
    rng: Rng,
    s: Scratch,
}

/// Runs `f` on every item, on up to `threads` threads (the caller's among them).
fn for_each_parallel<T: Send>(items: &mut [T], threads: usize, f: impl Fn(&mut T) + Sync) {
    if threads <= 1 || items.len() <= 1 {
        items.iter_mut().for_each(f);
        return;
    }
    let per = items.len().div_ceil(threads.min(items.len()));
    std::thread::scope(|s| {
        let mut chunks = items.chunks_mut(per);
        let mine = chunks.next();
        for c in chunks {
            let f = &f;
            s.spawn(move || {
                let _mode = crate::linalg::flush_to_zero();
                c.iter_mut().for_each(f)
            });
        }
        if let Some(c) = mine {
            c.iter_mut().for_each(&f);
        }
    });
}

/// The authors' published normalisation of [z, u] (mean and std of xdot, x, f_h,
/// setpoint, damping ratio), used as the prior.
pub const PRIOR_MEAN_ZU: [f64; 5] = [0.0064, 0.495, 0.458, 0.5, 2.55];
pub const PRIOR_STD_ZU: [f64; 5] = [0.103, 0.065, 2.48, 0.2, 2.45];

/// The prior of the input features: the authors' statistics for velocity and force,
/// the position spread over the workspace `position`, u1 as (mean, std) and u2
/// spread over its bounds.
pub fn input_prior(position: Interval, u1: (f64, f64), u2: Interval) -> ([f64; 5], [f64; 5]) {
    let mut mean = PRIOR_MEAN_ZU;
    let mut std = PRIOR_STD_ZU;
    mean[1] = position.mid();
    std[1] = (position.width() / 4.0).max(1e-3);
    (mean[3], std[3]) = u1;
    mean[4] = u2.mid();
    std[4] = u2.width() / 2.0;
    (mean, std)
}

/// One member's layer widths: inputs [z (3), u (2)] and with `history` the state's
/// [`History`] (2), `hidden` layers of `width` units, the delta z (3).
pub fn member_sizes(hidden: usize, width: usize, history: bool) -> Vec<usize> {
    let inputs = if history { 7 } else { 5 };
    std::iter::once(inputs).chain(std::iter::repeat_n(width, hidden)).chain([3]).collect()
}

impl Ensemble {
    /// `members` networks with `hidden` layers of `width` units, inputs [z (3), u (2)]
    /// and with `history` the state's [`History`] (2). `input_prior` gives the prior
    /// mean/std of the [z, u] features (see [`InputMap`]; the history's are z's); the
    /// delta-z prior is derived from it.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        members: usize,
        hidden: usize,
        width: usize,
        lr: f32,
        input_prior: ([f64; 5], [f64; 5]),
        relative_setpoint: bool,
        history: bool,
        rng: &mut Rng,
    ) -> Self {
        let sizes = member_sizes(hidden, width, history);
        let inputs = sizes[0];
        let members_v: Vec<Mlp> = (0..members.max(1)).map(|_| Mlp::new(&sizes, Activation::Relu, Activation::Identity, rng)).collect();
        let n = members_v[0].num_params();
        let (pm5, ps5) = input_prior;
        let pm = [pm5[0], pm5[1], pm5[2], pm5[3], pm5[4], pm5[0], pm5[2]];
        let ps = [ps5[0], ps5[1], ps5[2], ps5[3], ps5[4], ps5[0], ps5[2]];
        let min_in = [1e-3, 1e-3, 0.1, 1e-3, 1e-2, 1e-3, 0.1];
        let out_std = [ps[0] * 0.5, ps[0] * 0.1, ps[2] * 0.5];
        let mut base = rng.fork();
        Ensemble {
            adams: members_v.iter().map(|_| Adam::new(n)).collect(),
            tapes: members_v.iter().map(|_| Tape::default()).collect(),
            work: members_v.iter().map(|_| MemberWork { rng: base.fork(), s: Scratch::for_net(&members_v[0]) }).collect(),
            members: members_v,
            fast: None,
            input_map: InputMap { norm: Normalizer::with_prior(&pm[..inputs], &ps[..inputs], 50.0, &min_in[..inputs]), relative_setpoint },
            inputs,
            output_norm: Normalizer::with_prior(&[0.0; 3], &out_std, 50.0, &[1e-4, 1e-5, 0.05]),
            x_buf: Vec::new(),
            lr,
            threads: 1,
            last_loss: f64::NAN,
        }
    }

    /// The members and normalisers for prediction only, with their bf16 weights built:
    /// no optimiser and no training buffers (about a third of the memory), one thread.
    /// Not trainable.
    pub fn inference_copy(&self) -> Ensemble {
        let fast = self.fast.clone().unwrap_or_else(|| self.members.iter().map(Mlp::bf16_weights).collect());
        Ensemble {
            members: self.members.clone(),
            fast: Some(fast),
            adams: vec![],
            tapes: self.members.iter().map(|_| Tape::default()).collect(),
            work: vec![],
            input_map: self.input_map.clone(),
            output_norm: self.output_norm.clone(),
            x_buf: vec![],
            inputs: self.inputs,
            lr: self.lr,
            threads: 1,
            last_loss: self.last_loss,
        }
    }

    pub fn num_members(&self) -> usize {
        self.members.len()
    }
    pub fn input_map(&self) -> &InputMap {
        &self.input_map
    }
    pub fn is_finite(&self) -> bool {
        self.members.iter().all(|m| m.is_finite())
    }

    /// Updates the normalisation statistics with a new transition.
    pub fn observe(&mut self, t: &Transition) {
        self.input_map.update(&t.input()[..self.inputs]);
        self.output_norm.update(&t.delta());
    }

    fn fill_inputs(&mut self, rows: &[ModelRow]) {
        self.x_buf.clear();
        for r in rows {
            self.input_map.push_row(&r[..self.inputs], &mut self.x_buf);
        }
    }

    /// Mean predicted delta z for each [z, u, history] row; optionally the members'
    /// disagreement per row (mean over the 3 outputs of the members' std, normalised units).
    pub fn predict(&mut self, rows: &[ModelRow], delta: &mut [[f64; 3]], disagreement: Option<&mut [f64]>) {
        self.predict_members(rows, delta, disagreement, 0..self.members.len());
    }

    /// `predict` by the members in `members` alone.
    fn predict_members(&mut self, rows: &[ModelRow], delta: &mut [[f64; 3]], mut disagreement: Option<&mut [f64]>, members: Range<usize>) {
        let _mode = crate::linalg::flush_to_zero();
        let n = rows.len();
        assert!(delta.len() >= n);
        self.fill_inputs(rows);
        let fast = self.fast.get_or_insert_with(|| self.members.iter().map(Mlp::bf16_weights).collect());
        let x = &self.x_buf;
        let mut jobs: Vec<_> = self.members.iter().zip(fast.iter()).zip(self.tapes.iter_mut()).skip(members.start).take(members.len()).collect();
        // Below a few rows a member's pass is too short to pay for a thread.
        let threads = if n >= 8 { self.threads } else { 1 };
        for_each_parallel(&mut jobs, threads, |((m, f), tape)| m.forward_bf16(f, x, n, tape));
        let k = members.len() as f32;
        for r in 0..n {
            for o in 0..3 {
                let mut s = 0.0f32;
                let mut s2 = 0.0f32;
                for tape in &self.tapes[members.clone()] {
                    let y = tape.output()[r * 3 + o];
                    s += y;
                    s2 += y * y;
                }
                let mean = s / k;
                delta[r][o] = self.output_norm.denormalize(o, mean);
                if let Some(d) = disagreement.as_deref_mut() {
                    let var = (s2 / k - mean * mean).max(0.0);
                    if o == 0 {
                        d[r] = 0.0;
                    }
                    d[r] += var.sqrt() as f64 / 3.0;
                }
            }
        }
    }

    /// Control-affine decomposition (eq. 11-13) at each state, from one control period.
    pub fn affine(&mut self, states: &[[f64; 3]], histories: &[History]) -> Vec<AffineModel> {
        self.affine_over(states, histories, 1)
    }

    /// Control-affine decomposition from the model's response over `periods` control
    /// periods with the input held: f and g are the mean per-period drift and input
    /// sensitivities along that rollout (`periods` = 1 is eq. 11-13 as written). Over
    /// one period the inputs' effect on f_h is small against the hidden intent's and
    /// its learned sign is unreliable; over a few periods it is the effect that the
    /// velocity change carries into the force (see `QlmpcConfig::lie_periods`). With
    /// the relative setpoint feature the setpoint input is held as a lead over the
    /// rolled-out position.
    pub fn affine_over(&mut self, states: &[[f64; 3]], histories: &[History], periods: usize) -> Vec<AffineModel> {
        self.affine_over_members(states, histories, periods, 0..self.members.len())
    }

    /// `affine_over` of each member on its own: one model per member at one state, for
    /// bounds that hold only where the members agree (`QlmpcConfig`'s U-bar on the
    /// executed command).
    pub fn member_affine_over(&mut self, z: [f64; 3], h: History, periods: usize) -> Vec<AffineModel> {
        (0..self.members.len()).map(|j| self.affine_over_members(&[z], &[h], periods, j..j + 1)[0]).collect()
    }

    fn affine_over_members(&mut self, states: &[[f64; 3]], histories: &[History], periods: usize, members: Range<usize>) -> Vec<AffineModel> {
        let s = self.input_map.u_std();
        let u0s: Vec<[f64; 2]> = states.iter().map(|z| self.input_map.u0(z)).collect();
        let mut rows = Vec::with_capacity(states.len() * 3);
        for ((z, &u0), h) in states.iter().zip(&u0s).zip(histories) {
            rows.push(model_row(z, &u0, h));
            rows.push(model_row(z, &[u0[0] + s[0], u0[1]], h));
            rows.push(model_row(z, &[u0[0], u0[1] + s[1]], h));
        }
        let periods = periods.max(1);
        // The setpoint is held relative to the rolled-out position (a held lead), as the
        // actor and the model's feature express it; an absolute setpoint held while the
        // robot moves leaves the data the model was fit on within a period or two.
        let relative = self.input_map.relative_setpoint;
        let mut d = vec![[0.0; 3]; rows.len()];
        for _ in 0..periods {
            self.predict_members(&rows, &mut d, None, members.clone());
            for (r, dz) in rows.iter_mut().zip(&d) {
                // The history shifts to the state before this step (`replay::history_of`).
                (r[5], r[6]) = (r[0], r[2]);
                for j in 0..3 {
                    r[j] += dz[j];
                }
                if relative {
                    r[3] += dz[1];
                }
            }
        }
        let n = periods as f64;
        (0..states.len())
            .map(|i| {
                let z = states[i];
                let end = |k: usize| [rows[3 * i + k][0], rows[3 * i + k][1], rows[3 * i + k][2]];
                let (e0, e1, e2) = (end(0), end(1), end(2));
                let f = [(e0[0] - z[0]) / n, (e0[1] - z[1]) / n, (e0[2] - z[2]) / n];
                let g1 = [(e1[0] - e0[0]) / (n * s[0]), (e1[1] - e0[1]) / (n * s[0]), (e1[2] - e0[2]) / (n * s[0])];
                let g2 = [(e2[0] - e0[0]) / (n * s[1]), (e2[1] - e0[1]) / (n * s[1]), (e2[2] - e0[2]) / (n * s[1])];
                AffineModel { u0: u0s[i], f, g: [g1, g2] }
            })
            .collect()
    }

    /// `steps` Adam minibatch steps per member on `buffer` (the `recent` newest always
    /// in the batch). Steps with a non-finite loss are skipped, so one bad batch cannot
    /// poison the weights. Returns the mean loss.
    pub fn train(&mut self, buffer: &Ring<Transition>, steps: usize, batch: usize, recent: usize) -> f64 {
        if buffer.is_empty() {
            return f64::NAN;
        }
        assert!(self.adams.len() == self.members.len() && self.work.len() == self.members.len(), "an inference copy is not trainable");
        let _mode = crate::linalg::flush_to_zero();
        let (input_map, output_norm, lr, inputs) = (&self.input_map, &self.output_norm, self.lr, self.inputs);
        let mut jobs: Vec<_> = self.members.iter_mut().zip(&mut self.adams).zip(&mut self.work).map(|((m, a), w)| (m, a, w, 0.0, 0)).collect();
        for_each_parallel(&mut jobs, self.threads, |(net, adam, w, total, count)| {
            let s = &mut w.s;
            for _ in 0..steps {
                minibatch(buffer.len(), batch, recent, &mut w.rng, &mut s.idx);
                s.x.clear();
                s.y.clear();
                for &i in &s.idx {
                    let t = buffer.get(i);
                    input_map.push_row(&t.input()[..inputs], &mut s.x);
                    for (j, &v) in t.delta().iter().enumerate() {
                        s.y.push(output_norm.normalize(j, v));
                    }
                }
                net.forward(&s.x, s.idx.len(), &mut s.tape);
                let loss = mse_loss(s.tape.output(), &s.y, &mut s.d_out);
                if !loss.is_finite() {
                    continue;
                }
                net.backward(&mut s.tape, &s.d_out, &mut s.grad);
                if !s.grad.iter().all(|g| g.is_finite()) {
                    continue;
                }
                adam.step(net.params_mut(), &s.grad, lr);
                *total += loss as f64;
                *count += 1;
            }
        });
        let (total, count) = jobs.iter().fold((0.0, 0), |(t, c), j| (t + j.3, c + j.4));
        self.fast = None;
        self.last_loss = if count > 0 { total / count as f64 } else { f64::NAN };
        self.last_loss
    }

    /// Mean squared one-step prediction error of z_k+1 over `data`, per state component
    /// divided by `scale` (so components of different units can be summed).
    pub fn prediction_error(&mut self, data: &[Transition], scale: [f64; 3]) -> f64 {
        let rows: Vec<ModelRow> = data.iter().map(|t| t.input()).collect();
        let mut d = vec![[0.0; 3]; rows.len()];
        self.predict(&rows, &mut d, None);
        let mut e = 0.0;
        for (t, p) in data.iter().zip(&d) {
            let real = t.delta();
            for o in 0..3 {
                e += ((p[o] - real[o]) / scale[o]).powi(2);
            }
        }
        e / data.len().max(1) as f64
    }

    /// Weights and normalisers (format in [`crate::io`]); `with_optimizer` adds the
    /// Adam moments and the minibatch generator (a full state snapshot).
    pub fn write(&self, w: &mut Writer, with_optimizer: bool) {
        w.tag(b"ENS1");
        w.u32(self.members.len() as u32);
        self.input_map.write(w);
        self.output_norm.write(w);
        let with_optimizer = with_optimizer && self.adams.len() == self.members.len();
        for (i, m) in self.members.iter().enumerate() {
            m.write(w);
            if with_optimizer {
                self.adams[i].write(w);
            }
        }
        if with_optimizer {
            self.work.iter().for_each(|m| w.rng(&m.rng));
        }
    }

    /// Replaces weights and normalisers by those read from `r` (same architecture).
    pub fn read_into(&mut self, r: &mut Reader, with_optimizer: bool) -> Result<(), String> {
        r.expect_tag(b"ENS1")?;
        let n = r.u32()? as usize;
        if n != self.members.len() {
            return Err(format!("weights hold {n} ensemble members, the controller has {}", self.members.len()));
        }
        let input_map = InputMap::read(r)?;
        let output_norm = Normalizer::read(r)?;
        if input_map.norm.dim() != self.inputs || output_norm.dim() != 3 {
            let history = |n: usize| if n == 7 { "with" } else { "without" };
            return Err(format!(
                "the weights' model reads {} inputs ({} the history), the controller's {} (ensemble.history)",
                input_map.norm.dim(),
                history(input_map.norm.dim()),
                self.inputs
            ));
        }
        let mut members = Vec::with_capacity(n);
        let mut adams = Vec::with_capacity(n);
        for i in 0..n {
            let m = Mlp::read(r)?;
            if m.sizes() != self.members[i].sizes() {
                return Err(format!("ensemble member {i} has sizes {:?}, expected {:?}", m.sizes(), self.members[i].sizes()));
            }
            let a = if with_optimizer { Adam::read(r, m.num_params())? } else { Adam::new(m.num_params()) };
            members.push(m);
            adams.push(a);
        }
        if with_optimizer {
            let rngs = (0..n).map(|_| r.rng()).collect::<Result<Vec<_>, _>>()?;
            for (w, g) in self.work.iter_mut().zip(rngs) {
                w.rng = g;
            }
        }
        self.members = members;
        self.fast = None;
        self.adams = adams;
        self.input_map = input_map;
        self.output_norm = output_norm;
        Ok(())
    }
}

/// The error [`Ensemble::prediction_error`] measures, for the baseline that predicts no
/// change (delta z = 0): what a learned model must beat.
pub fn no_change_error(data: &[Transition], scale: [f64; 3]) -> f64 {
    let e: f64 = data.iter().map(|t| t.delta()).map(|d| (0..3).map(|i| (d[i] / scale[i]).powi(2)).sum::<f64>()).sum();
    e / data.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Transitions whose force change is the velocity one period back (a reflex delay):
    /// nothing in [z, u] predicts it.
    fn delayed(n: usize, rng: &mut Rng) -> Vec<Transition> {
        (0..n)
            .map(|_| {
                let z = [rng.range(-0.2, 0.2), rng.range(0.3, 0.7), rng.range(-10.0, 10.0)];
                let h = [rng.range(-0.2, 0.2), rng.range(-10.0, 10.0)];
                let u = [z[1] + rng.range(-0.05, 0.05), rng.range(0.1, 2.0)];
                Transition { z, u, z_next: [z[0], z[1] + 0.1 * z[0], z[2] - 30.0 * h[0]], h }
            })
            .collect()
    }

    fn fitted_error(history: bool) -> f64 {
        let mut rng = Rng::new(5);
        let prior = input_prior(Interval::new(0.3, 0.7), (0.0, 0.05), Interval::new(0.1, 2.0));
        let mut e = Ensemble::new(2, 2, 32, 3e-3, prior, true, history, &mut rng);
        let mut buffer = Ring::new(4000);
        for t in delayed(3000, &mut rng) {
            e.observe(&t);
            buffer.push(t);
        }
        for _ in 0..40 {
            e.train(&buffer, 25, 64, 0);
        }
        e.prediction_error(&delayed(500, &mut rng), [0.1, 0.05, 5.0])
    }

    #[test]
    fn a_model_with_history_learns_a_delayed_response_one_without_cannot() {
        let (with, without) = (fitted_error(true), fitted_error(false));
        // The delayed term's variance is (30 * 0.115 / 5)^2 = 0.48 in these units.
        assert!(without > 0.3, "without history: {without}");
        assert!(with < 0.25 * without, "with history {with}, without {without}");
    }
}
