//! Objective measures of a run, computed from its trace (sampled every `dt` seconds).
//!
//! * effort: RMS, mean absolute and peak human force,
//! * smoothness: RMS jerk, the third finite difference of position,
//! * safety: the largest excursion past the virtual walls,
//! * intention detection: the lag that maximises the cross-correlation between the
//!   human's intent x_h and the setpoint (0 to 2 s),
//! * stability: velocity sign changes while the human dwells (the intent at rest),
//!   counting only velocities beyond 5 mm/s, so sensor noise is not an oscillation.

use qlmpvic_control::Interval;

/// One sample of a run's time series.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TraceRow {
    pub t: f64,
    pub x: f64,
    pub xdot: f64,
    /// True interaction force the human exerts [N].
    pub f_h: f64,
    /// The force the controller sees (noise, filter, dead-band) [N].
    pub f_sensed: f64,
    pub x_h: f64,
    pub setpoint: f64,
    pub damping_ratio: f64,
    pub stiffness: f64,
    pub dwelling: bool,
}

/// The run.json measures of one run.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Metrics {
    pub rms_force_n: f64,
    pub mean_abs_force_n: f64,
    pub peak_force_n: f64,
    pub rms_jerk_m_s3: f64,
    pub max_wall_violation_m: f64,
    pub setpoint_lag_s: f64,
    pub oscillations: u64,
}

/// Velocity beyond which a sign counts for the oscillation measure [m/s].
pub const OSCILLATION_SPEED: f64 = 0.005;

pub fn rms(v: impl IntoIterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    if n == 0 {
        0.0
    } else {
        (s / n as f64).sqrt()
    }
}

/// RMS of the third finite difference of `x` sampled every `dt`.
pub fn rms_jerk(x: &[f64], dt: f64) -> f64 {
    if x.len() < 4 {
        return 0.0;
    }
    rms(x.windows(4).map(|w| (w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]) / (dt * dt * dt)))
}

/// Sign changes of `v` among samples where `mask` holds, a sign being defined only
/// where |v| > `threshold`; the remembered sign is forgotten whenever the mask drops,
/// so every dwell is counted on its own.
pub fn sign_changes(v: &[f64], mask: &[bool], threshold: f64) -> u64 {
    let mut count = 0;
    let mut last = 0i8;
    for (&x, &m) in v.iter().zip(mask) {
        if !m {
            last = 0;
            continue;
        }
        let s = if x > threshold {
            1
        } else if x < -threshold {
            -1
        } else {
            0
        };
        if s != 0 {
            if last != 0 && s != last {
                count += 1;
            }
            last = s;
        }
    }
    count
}

/// The lag in [0, max_lag] (seconds) maximising the correlation of `response(t + lag)`
/// with `reference(t)`, both sampled every `dt`, means removed.
pub fn xcorr_lag(reference: &[f64], response: &[f64], dt: f64, max_lag: f64) -> f64 {
    let n = reference.len().min(response.len());
    if n < 2 {
        return 0.0;
    }
    let mr = reference[..n].iter().sum::<f64>() / n as f64;
    let ms = response[..n].iter().sum::<f64>() / n as f64;
    let max_k = ((max_lag / dt).round() as usize).min(n - 1);
    let mut best = (f64::NEG_INFINITY, 0);
    for k in 0..=max_k {
        let m = n - k;
        let c: f64 = (0..m).map(|i| (reference[i] - mr) * (response[i + k] - ms)).sum::<f64>() / m as f64;
        if c > best.0 {
            best = (c, k);
        }
    }
    best.1 as f64 * dt
}

/// Every measure of a trace sampled every `dt`, with the virtual walls `walls`.
pub fn compute(rows: &[TraceRow], dt: f64, walls: Interval) -> Metrics {
    let xs: Vec<f64> = rows.iter().map(|r| r.x).collect();
    let vs: Vec<f64> = rows.iter().map(|r| r.xdot).collect();
    let mask: Vec<bool> = rows.iter().map(|r| r.dwelling).collect();
    let xh: Vec<f64> = rows.iter().map(|r| r.x_h).collect();
    let sp: Vec<f64> = rows.iter().map(|r| r.setpoint).collect();
    let n = rows.len().max(1) as f64;
    Metrics {
        rms_force_n: rms(rows.iter().map(|r| r.f_h)),
        mean_abs_force_n: rows.iter().map(|r| r.f_h.abs()).sum::<f64>() / n,
        peak_force_n: rows.iter().map(|r| r.f_h.abs()).fold(0.0, f64::max),
        rms_jerk_m_s3: rms_jerk(&xs, dt),
        max_wall_violation_m: xs.iter().map(|&x| (x - walls.hi).max(walls.lo - x).max(0.0)).fold(0.0, f64::max),
        setpoint_lag_s: xcorr_lag(&xh, &sp, dt, 2.0),
        oscillations: sign_changes(&vs, &mask, OSCILLATION_SPEED),
    }
}

/// RMS human force over the rows with `t0 <= t < t1`.
pub fn rms_force_between(rows: &[TraceRow], t0: f64, t1: f64) -> f64 {
    rms(rows.iter().filter(|r| r.t >= t0 && r.t < t1).map(|r| r.f_h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measures_return_known_answers_on_synthetic_signals() {
        let dt = 0.01;
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * dt).collect();
        let w = std::f64::consts::TAU * 0.5;
        // RMS of a sine of amplitude 2 is sqrt(2); the jerk of A sin(wt) has RMS A w^3 / sqrt(2).
        let sine: Vec<f64> = t.iter().map(|&t| 2.0 * (w * t).sin()).collect();
        assert!((rms(sine.iter().copied()) - 2f64.sqrt()).abs() < 1e-3);
        let jerk = rms_jerk(&sine, dt);
        assert!((jerk - 2.0 * w.powi(3) / 2f64.sqrt()).abs() / jerk < 0.01, "{jerk}");
        // A delayed copy is found at its delay.
        let delayed: Vec<f64> = t.iter().map(|&t| 2.0 * (w * (t - 0.37)).sin()).collect();
        assert!((xcorr_lag(&sine, &delayed, dt, 1.5) - 0.37).abs() < 1e-9);
        // 3 full periods of a 10 mm/s oscillation: + - + - + -, 5 changes; under 5 mm/s: none.
        let osc: Vec<f64> = (0..300).map(|i| 0.01 * (std::f64::consts::TAU * i as f64 / 100.0).sin()).collect();
        let on = vec![true; 300];
        assert_eq!(sign_changes(&osc, &on, OSCILLATION_SPEED), 5);
        let small: Vec<f64> = osc.iter().map(|v| v * 0.4).collect();
        assert_eq!(sign_changes(&small, &on, OSCILLATION_SPEED), 0);
        let mut off = on.clone();
        off[150] = false;
        assert!(sign_changes(&osc, &off, OSCILLATION_SPEED) <= 5);
    }
}
