//! A small batched multilayer perceptron on flat `Vec<f32>` with its own backprop.
//!
//! Used for every network of the paper: the model ensemble (section 2.3, 5 x 512
//! ReLU in the paper, 5 x 256 by default), the actor (eq. 67-71, 3-64-64-2 tanh) and the critic (eq. 76-81,
//! 5-128-128-1). Activations are row-major `batch x width`. Layer `l` stores its
//! weights `W_l` as a row-major `in x out` block followed by its bias `b_l`, all in
//! one flat parameter vector, so optimizers ([`crate::optim`]) run one fused loop
//! over every parameter and a snapshot is a single copy.

use crate::bf16::{self, Bf16Weights};
use crate::io::{Reader, Writer};
use crate::linalg::{matmul, Strides};
use crate::rng::Rng;

/// Element-wise nonlinearity applied after a layer's affine map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    Identity,
    Relu,
    Tanh,
}

impl Activation {
    fn code(self) -> u8 {
        match self {
            Activation::Identity => 0,
            Activation::Relu => 1,
            Activation::Tanh => 2,
        }
    }
    fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(Activation::Identity),
            1 => Some(Activation::Relu),
            2 => Some(Activation::Tanh),
            _ => None,
        }
    }
}

/// Network architecture and parameters (what is loaded; activations live in a [`Tape`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    acts: Vec<Activation>,
    offsets: Vec<usize>,
    params: Vec<f32>,
}

/// What fitting a network reuses between steps: the tape, the gradient, the output's
/// loss gradient, the input and target rows and the minibatch's indices.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    pub tape: Tape,
    pub grad: Vec<f32>,
    pub d_out: Vec<f32>,
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub idx: Vec<usize>,
}

impl Scratch {
    /// Empty buffers, the gradient sized for `net`.
    pub fn for_net(net: &Mlp) -> Self {
        Scratch { grad: vec![0.0; net.num_params()], ..Scratch::default() }
    }
}

/// Per-batch activations kept for the backward pass (what changes each step).
#[derive(Clone, Debug, Default)]
pub struct Tape {
    batch: usize,
    /// `layers[0]` is the input, `layers[l + 1]` the output of layer `l` after its activation.
    layers: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
    bf16: bf16::Scratch,
}

impl Tape {
    pub fn batch(&self) -> usize {
        self.batch
    }
    /// The network output of the last forward pass (`batch x out`).
    pub fn output(&self) -> &[f32] {
        self.layers.last().map(|v| &v[..]).unwrap_or(&[])
    }
}

impl Mlp {
    /// A network with layer widths `sizes` (input first), hidden activation `hidden` and
    /// output activation `output`, initialised from `rng`: He-uniform for ReLU layers,
    /// Glorot-uniform otherwise; biases zero.
    pub fn new(sizes: &[usize], hidden: Activation, output: Activation, rng: &mut Rng) -> Self {
        assert!(sizes.len() >= 2 && sizes.iter().all(|&s| s > 0), "bad MLP sizes {sizes:?}");
        let nl = sizes.len() - 1;
        let acts: Vec<Activation> = (0..nl).map(|l| if l + 1 == nl { output } else { hidden }).collect();
        let mut offsets = Vec::with_capacity(nl);
        let mut total = 0;
        for l in 0..nl {
            offsets.push(total);
            total += sizes[l] * sizes[l + 1] + sizes[l + 1];
        }
        let mut params = vec![0.0f32; total];
        for l in 0..nl {
            let (fan_in, fan_out) = (sizes[l], sizes[l + 1]);
            let limit = if acts[l] == Activation::Relu { (6.0 / fan_in as f64).sqrt() } else { (6.0 / (fan_in + fan_out) as f64).sqrt() };
            let w = &mut params[offsets[l]..offsets[l] + fan_in * fan_out];
            for v in w.iter_mut() {
                *v = rng.range(-limit, limit) as f32;
            }
        }
        Mlp { sizes: sizes.to_vec(), acts, offsets, params }
    }

    pub fn input_size(&self) -> usize {
        self.sizes[0]
    }
    pub fn output_size(&self) -> usize {
        *self.sizes.last().unwrap()
    }
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }
    pub fn params(&self) -> &[f32] {
        &self.params
    }
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    pub fn num_params(&self) -> usize {
        self.params.len()
    }
    /// True when every parameter is finite (divergence check of the safety layer).
    pub fn is_finite(&self) -> bool {
        self.params.iter().all(|v| v.is_finite())
    }

    /// The output layer's biases, one per output.
    pub fn output_bias_mut(&mut self) -> &mut [f32] {
        let l = self.sizes.len() - 2;
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        let off = self.offsets[l] + i * o;
        &mut self.params[off..off + o]
    }

    fn layer(&self, l: usize) -> (&[f32], &[f32]) {
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        let off = self.offsets[l];
        (&self.params[off..off + i * o], &self.params[off + i * o..off + i * o + o])
    }

    /// Forward pass of `batch` rows of `input` (`batch x in`, row-major); the result is
    /// `tape.output()`. The tape keeps every activation for [`Mlp::backward`].
    pub fn forward(&self, input: &[f32], batch: usize, tape: &mut Tape) {
        self.forward_with(input, batch, tape, None);
    }

    /// The weights of the layers that [`Mlp::forward_bf16`] multiplies in bf16 (both
    /// widths multiples of 32: the ensemble's hidden layers), `None` for
    /// the others. Rebuild after the parameters change.
    pub fn bf16_weights(&self) -> Vec<Option<Bf16Weights>> {
        (0..self.acts.len())
            .map(|l| {
                let (i, o) = (self.sizes[l], self.sizes[l + 1]);
                Bf16Weights::supports(i, o).then(|| Bf16Weights::new(self.layer(l).0, i, o))
            })
            .collect()
    }

    /// Inference: as [`Mlp::forward`], with the layers `fast` holds multiplied in bf16
    /// (`crate::bf16`). Not for training: the tape's activations are the bf16 path's.
    pub fn forward_bf16(&self, fast: &[Option<Bf16Weights>], input: &[f32], batch: usize, tape: &mut Tape) {
        assert_eq!(fast.len(), self.acts.len(), "bf16 weights of another network");
        self.forward_with(input, batch, tape, Some(fast));
    }

    fn forward_with(&self, input: &[f32], batch: usize, tape: &mut Tape, fast: Option<&[Option<Bf16Weights>]>) {
        let nl = self.acts.len();
        assert_eq!(input.len(), batch * self.sizes[0], "MLP input has the wrong length");
        tape.batch = batch;
        tape.layers.resize_with(nl + 1, Vec::new);
        tape.layers[0].clear();
        tape.layers[0].extend_from_slice(input);
        for l in 0..nl {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(l);
            let (before, after) = tape.layers.split_at_mut(l + 1);
            let x = &before[l];
            let y = &mut after[0];
            y.resize(batch * o, 0.0);
            for row in y.chunks_exact_mut(o) {
                row.copy_from_slice(b);
            }
            match fast.and_then(|f| f[l].as_ref()) {
                Some(w16) => w16.matmul_acc(batch, x, y, &mut tape.bf16),
                None => matmul(batch, o, i, y, true, x, Strides::row_major(i), w, Strides::row_major(o)),
            }
            activate(self.acts[l], y);
        }
    }

    /// Backward pass for the last forward pass on `tape`: given dL/d(output)
    /// (`batch x out`), writes dL/d(params) into `grad` (overwritten, same layout
    /// as the parameters).
    pub fn backward(&self, tape: &mut Tape, d_output: &[f32], grad: &mut [f32]) {
        let nl = self.acts.len();
        let batch = tape.batch;
        assert_eq!(grad.len(), self.params.len());
        assert_eq!(d_output.len(), batch * self.output_size());
        let mut delta = std::mem::take(&mut tape.delta);
        let mut delta_prev = std::mem::take(&mut tape.delta_prev);
        delta.clear();
        delta.extend_from_slice(d_output);
        for l in (0..nl).rev() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let y = &tape.layers[l + 1];
            activation_backward(self.acts[l], y, &mut delta);
            let x = &tape.layers[l];
            let off = self.offsets[l];
            let (gw, gb) = grad[off..off + i * o + o].split_at_mut(i * o);
            gb.fill(0.0);
            for row in delta.chunks_exact(o) {
                for (g, d) in gb.iter_mut().zip(row) {
                    *g += d;
                }
            }
            // dW = X^T delta : (i x batch) * (batch x o)
            matmul(i, o, batch, gw, false, x, Strides::transposed(i), &delta, Strides::row_major(o));
            if l > 0 {
                // dX = delta W^T : (batch x o) * (o x i)
                let (w, _) = self.layer(l);
                delta_prev.resize(batch * i, 0.0);
                matmul(batch, i, o, &mut delta_prev, false, &delta, Strides::row_major(o), w, Strides::transposed(o));
                std::mem::swap(&mut delta, &mut delta_prev);
            }
        }
        tape.delta = delta;
        tape.delta_prev = delta_prev;
    }

    /// Convenience: forward one row and return the output (allocates; not for hot loops).
    pub fn predict(&self, input: &[f32]) -> Vec<f32> {
        let mut tape = Tape::default();
        self.forward(input, 1, &mut tape);
        tape.output().to_vec()
    }

    /// Appends this network to a weights stream (format in [`crate::io`]).
    pub fn write(&self, w: &mut Writer) {
        w.tag(b"MLP1");
        w.u32(self.sizes.len() as u32);
        for &s in &self.sizes {
            w.u32(s as u32);
        }
        for a in &self.acts {
            w.u8(a.code());
        }
        w.f32s(&self.params);
    }

    /// Reads a network written by [`Mlp::write`].
    pub fn read(r: &mut Reader) -> Result<Self, String> {
        r.expect_tag(b"MLP1")?;
        let n = r.u32()? as usize;
        if !(2..=64).contains(&n) {
            return Err(format!("network with {n} layer sizes"));
        }
        let mut sizes = Vec::with_capacity(n);
        for _ in 0..n {
            let s = r.u32()? as usize;
            if s == 0 || s > 1 << 16 {
                return Err(format!("layer width {s}"));
            }
            sizes.push(s);
        }
        let mut acts = Vec::with_capacity(n - 1);
        for _ in 0..n - 1 {
            let c = r.u8()?;
            acts.push(Activation::from_code(c).ok_or_else(|| format!("unknown activation code {c}"))?);
        }
        let mut offsets = Vec::with_capacity(n - 1);
        let mut total = 0;
        for l in 0..n - 1 {
            offsets.push(total);
            total += sizes[l] * sizes[l + 1] + sizes[l + 1];
        }
        let params = r.f32s()?;
        if params.len() != total {
            return Err(format!("network has {} parameters, its sizes need {total}", params.len()));
        }
        Ok(Mlp { sizes, acts, offsets, params })
    }
}

fn activate(a: Activation, y: &mut [f32]) {
    match a {
        Activation::Identity => {}
        Activation::Relu => y.iter_mut().for_each(|v| *v = v.max(0.0)),
        Activation::Tanh => y.iter_mut().for_each(|v| *v = v.tanh()),
    }
}

/// Multiplies `delta` (dL/dy) in place by dy/d(pre-activation), expressed through the output `y`.
fn activation_backward(a: Activation, y: &[f32], delta: &mut [f32]) {
    match a {
        Activation::Identity => {}
        Activation::Relu => delta.iter_mut().zip(y).for_each(|(d, &v)| {
            if v <= 0.0 {
                *d = 0.0
            }
        }),
        Activation::Tanh => delta.iter_mut().zip(y).for_each(|(d, &v)| *d *= 1.0 - v * v),
    }
}

/// Mean squared error over all elements; writes dL/d(output) into `grad`.
pub fn mse_loss(output: &[f32], target: &[f32], grad: &mut Vec<f32>) -> f32 {
    assert_eq!(output.len(), target.len());
    grad.resize(output.len(), 0.0);
    let n = output.len().max(1) as f32;
    let mut loss = 0.0;
    for ((g, &o), &t) in grad.iter_mut().zip(output).zip(target) {
        let e = o - t;
        loss += e * e;
        *g = 2.0 * e / n;
    }
    loss / n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loss_of(net: &Mlp, x: &[f32], t: &[f32], batch: usize) -> f64 {
        let mut tape = Tape::default();
        net.forward(x, batch, &mut tape);
        let mut g = Vec::new();
        mse_loss(tape.output(), t, &mut g) as f64
    }

    #[test]
    fn gradients_match_finite_differences() {
        for (hidden, out) in [(Activation::Tanh, Activation::Tanh), (Activation::Relu, Activation::Identity)] {
            let mut rng = Rng::new(11);
            let mut net = Mlp::new(&[3, 7, 6, 2], hidden, out, &mut rng);
            // Biases away from zero so ReLU kinks are not hit by the probes.
            let batch = 4;
            let x: Vec<f32> = (0..batch * 3).map(|_| rng.normal() as f32).collect();
            let t: Vec<f32> = (0..batch * 2).map(|_| 0.5 * rng.normal() as f32).collect();
            let mut tape = Tape::default();
            net.forward(&x, batch, &mut tape);
            let mut dout = Vec::new();
            mse_loss(tape.output(), &t, &mut dout);
            let mut grad = vec![0.0; net.num_params()];
            net.backward(&mut tape, &dout, &mut grad);
            let eps = 1e-2f32;
            let mut worst = 0.0f64;
            for p in 0..net.num_params() {
                let orig = net.params()[p];
                net.params_mut()[p] = orig + eps;
                let lp = loss_of(&net, &x, &t, batch);
                net.params_mut()[p] = orig - eps;
                let lm = loss_of(&net, &x, &t, batch);
                net.params_mut()[p] = orig;
                let fd = (lp - lm) / (2.0 * eps as f64);
                let err = (fd - grad[p] as f64).abs() / (1e-3 + fd.abs().max(grad[p].abs() as f64));
                worst = worst.max(if (fd - grad[p] as f64).abs() < 2e-4 { 0.0 } else { err });
            }
            assert!(worst < 0.05, "{hidden:?}: worst relative gradient error {worst}");
        }
    }

    #[test]
    fn save_load_round_trips_bit_exactly() {
        let mut rng = Rng::new(5);
        let net = Mlp::new(&[5, 16, 16, 3], Activation::Relu, Activation::Identity, &mut rng);
        let mut w = Writer::default();
        net.write(&mut w);
        let bytes = w.into_bytes();
        let back = Mlp::read(&mut Reader::new(&bytes)).unwrap();
        assert_eq!(net, back);
        assert!(net.params().iter().zip(back.params()).all(|(a, b)| a.to_bits() == b.to_bits()));
        // A truncated stream is an error, not a panic.
        assert!(Mlp::read(&mut Reader::new(&bytes[..bytes.len() - 3])).is_err());
    }
}
