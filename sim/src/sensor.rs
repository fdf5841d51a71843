//! The force sensor between the human and the controller: additive Gaussian noise,
//! a first-order low-pass filter, then the 2 N dead-band.
//!
//! The dead-band is a shrinkage, f -> sign(f) max(|f| - 2 N, 0), rather than a hard
//! cut: it removes the same small forces but has no 2 N jump when the force crosses
//! the threshold, which would otherwise show up as jerk of the admittance.

use qlmpvic_control::rng::Rng;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSpec {
    /// Std of the additive noise [N].
    pub noise_std: f64,
    /// Low-pass cut-off frequency [Hz].
    pub cutoff_hz: f64,
    /// Dead-band [N].
    pub deadband: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec { noise_std: 0.3, cutoff_hz: 30.0, deadband: 2.0 }
    }
}

/// Sensor state for one channel.
#[derive(Clone, Debug)]
pub struct ForceSensor {
    pub spec: SensorSpec,
    filtered: f64,
    rng: Rng,
}

/// sign(f) max(|f| - band, 0).
pub fn deadband(f: f64, band: f64) -> f64 {
    f.signum() * (f.abs() - band).max(0.0)
}

impl ForceSensor {
    pub fn new(spec: SensorSpec, seed: u64) -> Self {
        ForceSensor { spec, filtered: 0.0, rng: Rng::new(seed ^ 0x5345_4E53) }
    }

    /// One sample of the true force `f`, `dt` after the previous one.
    pub fn measure(&mut self, f: f64, dt: f64) -> f64 {
        let noisy = f + self.spec.noise_std * self.rng.normal();
        let alpha = 1.0 - (-std::f64::consts::TAU * self.spec.cutoff_hz * dt).exp();
        self.filtered += alpha * (noisy - self.filtered);
        deadband(self.filtered, self.spec.deadband)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn filters_noise_and_removes_small_forces() {
        let mut s = ForceSensor::new(SensorSpec::default(), 1);
        let mut v = 0.0;
        for _ in 0..2000 {
            v = s.measure(12.0, 1e-3);
        }
        assert!((v - 10.0).abs() < 0.3, "{v}");
        let mut quiet = ForceSensor::new(SensorSpec::default(), 2);
        assert!((0..2000).all(|_| quiet.measure(1.0, 1e-3) == 0.0));
        assert_eq!(deadband(-5.0, 2.0), -3.0);
    }
}
