//! Optimizers over a network's flat parameter vector: Adam (ensemble, actor) and
//! plain SGD (critic, eq. 81). Each optimizer owns its state and lives as long as its
//! network, so Adam's moments survive across online updates (the authors' code
//! re-created the optimizer each update and lost them).

/// Adam (Kingma & Ba) with bias correction, one fused loop over all parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
}

impl Adam {
    pub fn new(num_params: usize) -> Self {
        Adam { beta1: 0.9, beta2: 0.999, eps: 1e-8, m: vec![0.0; num_params], v: vec![0.0; num_params], t: 0 }
    }

    /// Number of steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One Adam step with learning rate `lr`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32], lr: f32) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grad.len(), self.m.len());
        self.t += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let bc1 = 1.0 - b1.powi(self.t.min(i32::MAX as u64) as i32);
        let bc2 = 1.0 - b2.powi(self.t.min(i32::MAX as u64) as i32);
        let step = lr * bc2.sqrt() / bc1;
        let eps = self.eps * bc2.sqrt();
        for (((p, &g), m), v) in params.iter_mut().zip(grad).zip(self.m.iter_mut()).zip(self.v.iter_mut()) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step * *m / (v.sqrt() + eps);
        }
    }

    pub fn write(&self, w: &mut crate::io::Writer) {
        w.tag(b"ADM1");
        w.u64(self.t);
        w.f32s(&self.m);
        w.f32s(&self.v);
    }

    pub fn read(r: &mut crate::io::Reader, num_params: usize) -> Result<Self, String> {
        r.expect_tag(b"ADM1")?;
        let t = r.u64()?;
        let m = r.f32s()?;
        let v = r.f32s()?;
        if m.len() != num_params || v.len() != num_params {
            return Err("Adam state does not match its network".into());
        }
        Ok(Adam { beta1: 0.9, beta2: 0.999, eps: 1e-8, m, v, t })
    }
}

/// Plain stochastic gradient descent.
pub fn sgd_step(params: &mut [f32], grad: &[f32], lr: f32) {
    for (p, g) in params.iter_mut().zip(grad) {
        *p -= lr * g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn adam_minimises_a_quadratic_and_keeps_its_moments() {
        let mut p = vec![3.0f32, -2.0];
        let mut adam = Adam::new(2);
        for _ in 0..2000 {
            let g = vec![2.0 * (p[0] - 1.0), 2.0 * (p[1] + 0.5)];
            adam.step(&mut p, &g, 1e-2);
        }
        assert!((p[0] - 1.0).abs() < 1e-2 && (p[1] + 0.5).abs() < 1e-2, "{p:?}");
        assert_eq!(adam.steps(), 2000);
    }
}
