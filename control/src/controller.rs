//! The public face of every high-level controller: one measured state in, one
//! impedance command out, once per control period.

/// Measured pHRC state along one Cartesian axis, z = [xdot, x, f_h] (section 2.2, eq. 3).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Measurement {
    /// Compliant-frame velocity [m/s].
    pub xdot: f64,
    /// Compliant-frame position [m].
    pub x: f64,
    /// Human force along the axis, as seen by the force sensor [N].
    pub f_h: f64,
}

impl Measurement {
    pub fn new(xdot: f64, x: f64, f_h: f64) -> Self {
        Measurement { xdot, x, f_h }
    }
    pub fn as_array(&self) -> [f64; 3] {
        [self.xdot, self.x, self.f_h]
    }
    pub fn from_array(z: [f64; 3]) -> Self {
        Measurement { xdot: z[0], x: z[1], f_h: z[2] }
    }
}

/// Impedance command for one axis. Q-LMPVIC optimises u = [setpoint, damping_ratio]
/// (eq. 7) at the nominal stiffness; the MBRLC baseline also varies the stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Action {
    /// Impedance setpoint x~_d [m].
    pub setpoint: f64,
    /// Damping ratio zeta; D = 2 zeta sqrt(K M) (eq. 2).
    pub damping_ratio: f64,
    /// Stiffness K [N/m].
    pub stiffness: f64,
}

/// What a controller reports about itself, for run.json, the HUD and the FMU outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControllerStats {
    pub control_steps: u64,
    pub train_events: u64,
    /// Total wall time spent in training events [ms].
    pub train_ms_total: f64,
    /// Durations of the calls of `act` (a training event that ran inside one included).
    pub act_times: ActTimes,
    /// Training events whose result was not ready at the period it was due, so that
    /// `act` waited for it.
    pub late_train_events: u64,
    /// Measurements rejected by the safety layer (NaN, Inf or out of range).
    pub unsafe_input_events: u64,
    /// Steps where the networks were unusable and the Lyapunov law h acted instead.
    pub fallback_events: u64,
    /// Oscillations the supervisor saw (each raised the damping floor; `crate::supervisor`).
    pub oscillation_events: u64,
    /// Periods where the wall brake raised the damping ratio (`safety::wall_brake`).
    pub wall_brake_events: u64,
    /// Published diagnoses with |f_h| beyond the dead-band, and of those the executed
    /// commands inside U-bar (eq. 85-87): the share that met the Lyapunov condition.
    pub lyapunov_checked: u64,
    pub lyapunov_satisfied: u64,
    /// Periods where U-bar on the executed command changed it (`LyapunovConfig::bound_actor`).
    pub lyapunov_bound_events: u64,
    /// Sontag law h = [h1, h2] at the last state, as absolute inputs (eq. 31).
    pub sontag_h: [f64; 2],
    /// Lyapunov value V_L of the last state (eq. 32).
    pub lyapunov_value: f64,
    /// Ensemble-predicted f_h one control period ahead under the chosen action.
    pub predicted_f_h: f64,
    /// Ensemble disagreement at the last state (normalised units, section 2.3).
    pub ensemble_disagreement: f64,
}

/// A histogram of `act` durations: 8 buckets per octave from 1 us (12.5 % wide), the
/// longest kept exactly. Small and `Copy`, so stats stay a plain value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActTimes {
    counts: [u32; ActTimes::BUCKETS],
    max_ms: f64,
}

impl Default for ActTimes {
    fn default() -> Self {
        ActTimes { counts: [0; Self::BUCKETS], max_ms: 0.0 }
    }
}

impl ActTimes {
    /// 1 us to about 1 s.
    const BUCKETS: usize = 160;
    const PER_OCTAVE: f64 = 8.0;

    fn upper_ms(bucket: usize) -> f64 {
        1e-3 * ((bucket + 1) as f64 / Self::PER_OCTAVE).exp2()
    }

    pub fn record(&mut self, ms: f64) {
        let b = ((ms * 1e3).max(1.0).log2() * Self::PER_OCTAVE).floor() as usize;
        let c = &mut self.counts[b.min(Self::BUCKETS - 1)];
        *c = c.saturating_add(1);
        self.max_ms = self.max_ms.max(ms);
    }

    pub fn merge(&mut self, other: &ActTimes) {
        for (a, b) in self.counts.iter_mut().zip(other.counts) {
            *a = a.saturating_add(b);
        }
        self.max_ms = self.max_ms.max(other.max_ms);
    }

    pub fn count(&self) -> u64 {
        self.counts.iter().map(|&c| c as u64).sum()
    }

    /// Longest call [ms].
    pub fn max_ms(&self) -> f64 {
        self.max_ms
    }

    /// The duration that a share `q` (0..1) of the calls did not exceed [ms], to the
    /// bucket's upper edge (never above the longest call); 0 with no calls.
    pub fn quantile_ms(&self, q: f64) -> f64 {
        let n = self.count();
        if n == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += c as u64;
            if seen >= rank {
                return Self::upper_ms(b).min(self.max_ms);
            }
        }
        self.max_ms
    }
}

/// One call of `act` as every controller counts it: flush-to-zero on for its length
/// (`crate::linalg::flush_to_zero`), the call counted and its duration recorded.
pub(crate) struct ActTimer {
    t0: std::time::Instant,
    _mode: crate::linalg::FloatMode,
}

impl ActTimer {
    pub(crate) fn start(stats: &mut ControllerStats) -> Self {
        stats.control_steps += 1;
        ActTimer { t0: std::time::Instant::now(), _mode: crate::linalg::flush_to_zero() }
    }

    pub(crate) fn stop(self, stats: &mut ControllerStats) {
        stats.act_times.record(self.t0.elapsed().as_secs_f64() * 1e3);
    }
}

impl ControllerStats {
    /// Longest single call of `act` [ms].
    pub fn max_control_step_ms(&self) -> f64 {
        self.act_times.max_ms()
    }
    /// The share of checked commands inside U-bar (`None` before any was checked).
    pub fn lyapunov_satisfied_share(&self) -> Option<f64> {
        (self.lyapunov_checked > 0).then(|| self.lyapunov_satisfied as f64 / self.lyapunov_checked as f64)
    }

    pub fn mean_train_event_ms(&self) -> f64 {
        if self.train_events == 0 {
            0.0
        } else {
            self.train_ms_total / self.train_events as f64
        }
    }
}

/// When a high-level controller is due (Algorithm 3's period T, 6 Hz in the paper): the
/// one clock of every plant's loop, started at t = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlClock {
    period: f64,
    next: f64,
}

impl ControlClock {
    pub fn new(period: f64) -> Self {
        ControlClock { period, next: 0.0 }
    }

    /// Whether a period is due at `t` [s] (up to 1 ns early counts); moves on to the next
    /// period when it is.
    pub fn due(&mut self, t: f64) -> bool {
        let due = t + 1e-9 >= self.next;
        if due {
            self.next += self.period;
        }
        due
    }
}

/// A high-level impedance controller acting at its own control period.
pub trait HighLevelController: Send {
    /// Short name: `qlmpvic`, `mbrlc` or `fixed`.
    fn name(&self) -> &'static str;
    /// The period [s] a plant calls [`Self::act`] at (its configuration's).
    fn control_period(&self) -> f64;
    /// One control period: the measured state in, the command out. Never returns a
    /// non-finite or out-of-bounds command, whatever `z` holds.
    fn act(&mut self, z: Measurement) -> Action;
    /// Turns online learning on or off (acting continues either way).
    fn set_learning(&mut self, on: bool);
    fn stats(&self) -> ControllerStats;
    /// A new episode starts (the plant was reset): the next measurement does not
    /// continue the previous one, so no transition links them.
    fn begin_episode(&mut self) {}
    /// The learned weights in the format of [`crate::io`], for controllers that have them.
    fn weights(&self) -> Option<Vec<u8>> {
        None
    }
    /// The learned weights as safetensors (`crate::tensors`), for controllers that have them.
    fn weights_safetensors(&mut self) -> Option<Vec<u8>> {
        let w = self.weights()?;
        crate::tensors::Tensors::from_weights(&w).ok().map(|t| t.to_bytes())
    }
    /// The weights in the format a file's name asks for: safetensors for a
    /// `.safetensors` file, the format of [`crate::io`] otherwise.
    fn weights_for(&mut self, path: &std::path::Path) -> Option<Vec<u8>> {
        if path.extension().is_some_and(|e| e == "safetensors") {
            self.weights_safetensors()
        } else {
            self.weights()
        }
    }
    /// Replaces the learned weights by `bytes` (from [`HighLevelController::weights`]
    /// or [`HighLevelController::weights_safetensors`]);
    /// on error nothing changes.
    fn load_weights(&mut self, _bytes: &[u8]) -> Result<(), String> {
        Err(format!("the {} controller has no weights", self.name()))
    }
}

#[cfg(test)]
mod tests {
    use super::{ActTimes, ControlClock};

    #[test]
    fn the_clock_is_due_once_per_period_on_a_physics_grid() {
        // 1 ms steps for 10 s at 6 Hz: 60 periods, at the steps nearest k / 6 s from above.
        let mut clock = ControlClock::new(1.0 / 6.0);
        let due: Vec<u64> = (0..10_000u64).filter(|&k| clock.due(k as f64 * 1e-3)).collect();
        assert_eq!(due.len(), 60);
        assert_eq!(&due[..4], &[0, 167, 334, 500]);
        // A time a rounding error below the instant still counts (1 ns).
        let mut c = ControlClock::new(0.5);
        assert!(c.due(0.0) && !c.due(0.4999) && c.due(0.5 - 1e-12));
    }

    #[test]
    fn act_time_quantiles_bracket_the_recorded_durations() {
        let mut t = ActTimes::default();
        // 998 calls of 0.05 ms, one of 1.5 ms, one of 40 ms.
        for _ in 0..998 {
            t.record(0.05);
        }
        t.record(1.5);
        t.record(40.0);
        assert_eq!(t.count(), 1000);
        let median = t.quantile_ms(0.5);
        assert!((0.05..0.05 * 1.1).contains(&median), "{median}");
        let p999 = t.quantile_ms(0.999);
        assert!((1.5..1.5 * 1.1).contains(&p999), "{p999}");
        assert_eq!(t.quantile_ms(1.0), 40.0);
        let mut u = ActTimes::default();
        u.record(80.0);
        t.merge(&u);
        assert_eq!((t.count(), t.max_ms()), (1001, 80.0));
    }
}
