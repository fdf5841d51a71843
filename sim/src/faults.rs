//! Sensor faults for robustness tests and benchmarks: a controller wrapper that
//! corrupts the measurement it passes on, one field at a time, during a window of
//! control periods. The plant and the human never see the fault; only the controller's
//! input does, as after a broken cable or a sensor glitch.

use qlmpvic_control::safety::InputCheck;
use qlmpvic_control::{Action, ControllerStats, HighLevelController, Measurement, MeasurementLimits};

/// Every kind of bad value a sensor may deliver: non-finite, absurd, and subnormal.
pub const BAD_VALUES: [f64; 10] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, 1e6, -1e6, 5e-324, -2.5e-310, f64::MIN_POSITIVE / 2.0];

/// When and how often to corrupt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultSchedule {
    /// The first and the last control period (counted from 1) that may be corrupted.
    pub periods: (u64, u64),
    /// Corrupt every `every`-th period inside the window.
    pub every: u64,
}

/// `inner` with the faults of `schedule` on its input. Field and value cycle through
/// (x, xdot, f_h) x [`BAD_VALUES`], so every pair occurs once in 30 faults.
pub struct Faulty<'a> {
    inner: &'a mut dyn HighLevelController,
    schedule: FaultSchedule,
    limits: MeasurementLimits,
    check: InputCheck,
    period: u64,
    /// Faults injected so far.
    pub injected: u64,
    /// The measurements passed on that a controller must reject (what
    /// [`InputCheck`] refuses, faults or not).
    pub must_reject: u64,
}

impl<'a> Faulty<'a> {
    /// `limits` as the controller's configuration has them (its period it tells itself).
    pub fn new(inner: &'a mut dyn HighLevelController, schedule: FaultSchedule, limits: MeasurementLimits) -> Self {
        Faulty { inner, schedule, limits, check: InputCheck::default(), period: 0, injected: 0, must_reject: 0 }
    }

    fn corrupt(&mut self, z: Measurement) -> Measurement {
        let (from, to) = self.schedule.periods;
        if self.period < from || self.period > to || (self.period - from) % self.schedule.every.max(1) != 0 {
            return z;
        }
        let n = self.injected as usize;
        let bad = BAD_VALUES[(n / 3) % BAD_VALUES.len()];
        let z = match n % 3 {
            0 => Measurement { x: bad, ..z },
            1 => Measurement { xdot: bad, ..z },
            _ => Measurement { f_h: bad, ..z },
        };
        self.injected += 1;
        z
    }
}

impl HighLevelController for Faulty<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn control_period(&self) -> f64 {
        self.inner.control_period()
    }

    fn act(&mut self, z: Measurement) -> Action {
        self.period += 1;
        let z = self.corrupt(z);
        self.must_reject += self.check.check(z, &self.limits, self.inner.control_period()).is_none() as u64;
        self.inner.act(z)
    }

    fn set_learning(&mut self, on: bool) {
        self.inner.set_learning(on)
    }

    fn stats(&self) -> ControllerStats {
        self.inner.stats()
    }

    fn begin_episode(&mut self) {
        self.check.restart();
        self.inner.begin_episode()
    }

    fn weights(&self) -> Option<Vec<u8>> {
        self.inner.weights()
    }

    fn load_weights(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.inner.load_weights(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use qlmpvic_control::{ControllerKind, QlmpcConfig};

    #[test]
    fn every_field_meets_every_bad_value_inside_the_window_only() {
        let cfg = QlmpcConfig::default();
        let mut c = ControllerKind::Fixed.build(cfg.clone());
        let mut f = Faulty::new(c.as_mut(), FaultSchedule { periods: (11, 100), every: 3 }, cfg.base.limits);
        for k in 0..200 {
            f.act(Measurement::new(0.0, 0.5, 3.0 + k as f64 * 1e-3));
        }
        assert_eq!(f.injected, 30, "periods 11, 14, ..., 98");
        // x, xdot and f_h meet NaN, +-Inf, +-1e300, +-1e6 and three subnormals: all rejected.
        assert_eq!(f.must_reject, 30);
        assert_eq!(f.stats().unsafe_input_events, 30);
    }
}
