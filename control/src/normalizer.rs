//! Running input/output normalisation for the networks (section 2.3).
//!
//! Welford's running mean and variance, started from a prior (the authors'
//! published statistics, `ensemble::PRIOR_MEAN_ZU`) that counts as `prior_count`
//! pseudo-samples, so the first transitions do not blow the scale up. A floor on
//! the standard deviation keeps a constant channel (e.g. no force yet) finite.

use crate::io::{Reader, Writer};

#[derive(Clone, Debug, PartialEq)]
pub struct Normalizer {
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
    min_std: Vec<f64>,
    /// Cached 1/std and mean as f32 (refreshed on every update).
    inv_std32: Vec<f32>,
    std32: Vec<f32>,
    mean32: Vec<f32>,
}

impl Normalizer {
    /// A normaliser with prior mean and std counted as `prior_count` samples.
    pub fn with_prior(mean: &[f64], std: &[f64], prior_count: f64, min_std: &[f64]) -> Self {
        assert_eq!(mean.len(), std.len());
        assert_eq!(mean.len(), min_std.len());
        let m2 = std.iter().map(|s| s * s * prior_count).collect();
        let mut n = Normalizer { count: prior_count, mean: mean.to_vec(), m2, min_std: min_std.to_vec(), inv_std32: vec![], std32: vec![], mean32: vec![] };
        n.refresh();
        n
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    pub fn std(&self, i: usize) -> f64 {
        (self.m2[i] / self.count).sqrt().max(self.min_std[i])
    }

    fn refresh(&mut self) {
        let d = self.dim();
        self.std32 = (0..d).map(|i| self.std(i) as f32).collect();
        self.inv_std32 = self.std32.iter().map(|s| 1.0 / s).collect();
        self.mean32 = self.mean.iter().map(|&m| m as f32).collect();
    }

    /// Adds one sample; non-finite samples are ignored.
    pub fn update(&mut self, x: &[f64]) {
        assert_eq!(x.len(), self.dim());
        if !x.iter().all(|v| v.is_finite()) {
            return;
        }
        self.count += 1.0;
        for (i, &v) in x.iter().enumerate() {
            let d = v - self.mean[i];
            self.mean[i] += d / self.count;
            self.m2[i] += d * (v - self.mean[i]);
        }
        self.refresh();
    }

    /// (x - mean) / std, element `i` of a row.
    #[inline]
    pub fn normalize(&self, i: usize, x: f64) -> f32 {
        (x as f32 - self.mean32[i]) * self.inv_std32[i]
    }

    /// mean + std * y, element `i` of a row.
    #[inline]
    pub fn denormalize(&self, i: usize, y: f32) -> f64 {
        (self.mean32[i] + self.std32[i] * y) as f64
    }

    pub fn write(&self, w: &mut Writer) {
        w.tag(b"NRM1");
        w.u32(self.dim() as u32);
        w.f64(self.count);
        w.f64s(&self.mean);
        w.f64s(&self.m2);
        w.f64s(&self.min_std);
    }

    pub fn read(r: &mut Reader) -> Result<Self, String> {
        r.expect_tag(b"NRM1")?;
        let d = r.u32()? as usize;
        let count = r.f64()?;
        let mean = r.f64s()?;
        let m2 = r.f64s()?;
        let min_std = r.f64s()?;
        if mean.len() != d || m2.len() != d || min_std.len() != d || !(count > 0.0) {
            return Err("inconsistent normaliser section".into());
        }
        let mut n = Normalizer { count, mean, m2, min_std, inv_std32: vec![], std32: vec![], mean32: vec![] };
        n.refresh();
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn running_stats_converge_to_the_data() {
        let mut n = Normalizer::with_prior(&[0.0], &[1.0], 10.0, &[1e-6]);
        let mut r = crate::rng::Rng::new(2);
        for _ in 0..20000 {
            n.update(&[5.0 + 2.0 * r.normal()]);
        }
        n.update(&[f64::NAN]);
        assert!((n.mean()[0] - 5.0).abs() < 0.05, "{}", n.mean()[0]);
        assert!((n.std(0) - 2.0).abs() < 0.05, "{}", n.std(0));
        let y = n.normalize(0, 7.0);
        assert!((n.denormalize(0, y) - 7.0).abs() < 1e-5);
    }
}

/// The networks' view of a [z, u] row: optional re-expression of the setpoint
/// relative to the position, then normalisation.
///
/// Our choice (the paper feeds the absolute setpoint): with `relative_setpoint` the
/// networks see u1 - x, the spring deflection the impedance law (eq. 1) acts on.
/// The map is affine in u, so the control-affine form (eq. 11-13) and the Lyapunov
/// bounds are unchanged; it spares the networks learning that only the difference
/// matters from on-policy data in which setpoint and position move together.
#[derive(Clone, Debug, PartialEq)]
pub struct InputMap {
    pub norm: Normalizer,
    pub relative_setpoint: bool,
}

impl InputMap {
    /// The features of a row [z, u] or [z, u, history] (`row.len()` of them).
    pub fn features(&self, row: &[f64]) -> [f64; 7] {
        let mut r = [0.0; 7];
        r[..row.len()].copy_from_slice(row);
        if self.relative_setpoint {
            r[3] -= r[1];
        }
        r
    }

    /// Appends the normalised features of `row` ([z, u] or [z, u, history]) to `out`.
    pub fn push_row(&self, row: &[f64], out: &mut Vec<f32>) {
        for (i, &v) in self.features(row)[..row.len()].iter().enumerate() {
            out.push(self.norm.normalize(i, v));
        }
    }

    /// Appends the normalised state part of a row to `out`.
    pub fn push_state(&self, z: &[f64; 3], out: &mut Vec<f32>) {
        for (i, &v) in z.iter().enumerate() {
            out.push(self.norm.normalize(i, v));
        }
    }

    pub fn update(&mut self, row: &[f64]) {
        let f = self.features(row);
        self.norm.update(&f[..row.len()]);
    }

    /// The inputs at normalised feature 0 for state `z`, in absolute units.
    pub fn u0(&self, z: &[f64; 3]) -> [f64; 2] {
        let m = self.norm.mean();
        [m[3] + if self.relative_setpoint { z[1] } else { 0.0 }, m[4]]
    }

    /// The inputs' feature std (the unit input of eq. 11-13).
    pub fn u_std(&self) -> [f64; 2] {
        [self.norm.std(3), self.norm.std(4)]
    }

    pub fn write(&self, w: &mut Writer) {
        self.norm.write(w);
        w.u8(self.relative_setpoint as u8);
    }

    pub fn read(r: &mut Reader) -> Result<Self, String> {
        let norm = Normalizer::read(r)?;
        let relative_setpoint = r.u8()? != 0;
        Ok(InputMap { norm, relative_setpoint })
    }
}
