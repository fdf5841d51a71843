//! The evaluation's objective criteria, one per item of the paper's questionnaire
//! (section 3.5: naturalness, smoothness, effort, motion, stability, detection of
//! intention, performance), computed from a run's trace along the controlled axis.
//!
//! * effort: RMS of f_h [N] and its impulse, the integral of |f_h| [N s];
//! * smoothness: RMS jerk of the compliant reference [m/s^3];
//! * motion: peak velocity [m/s] and acceleration [m/s^2] of the reference, and the
//!   peak velocity against the human intent's (1 = the robot moves as fast as meant);
//! * stability: velocity reversals in dwells (`metrics::sign_changes`), the largest
//!   overshoot past the intent on arriving at a dwell [m], and wall contacts (entries
//!   within 1 mm of a virtual wall);
//! * detection of intention: the lag maximising the cross-correlation of the sensed
//!   force with the setpoint's velocity (how soon the setpoint answers a push) [s];
//! * performance: the time by which the robot has arrived (within 1 cm of the intent,
//!   while the human dwells) at the end of 10 motions [s] (NaN when fewer were done),
//!   and the RMS distance to the intent while dwelling [m];
//! * naturalness (our composite; the paper asked it as one question): 1 / (1 + effort
//!   RMS / 10 N + reversals per minute / 10 + overshoot / 1 cm), so 1 is effortless,
//!   still and exact, and each term counts as much as 10 N of effort.

use qlmpvic_control::Interval;

use crate::metrics::{rms, rms_jerk, sign_changes, xcorr_lag, TraceRow, OSCILLATION_SPEED};

/// Distance to a wall that counts as contact [m].
pub const WALL_CONTACT_M: f64 = 0.001;
/// Motions that make the performance task (the paper's 10 up-and-down motions).
pub const TASK_MOTIONS: usize = 10;

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Criteria {
    pub effort_rms_n: f64,
    pub effort_impulse_ns: f64,
    pub smoothness_rms_jerk: f64,
    pub motion_peak_velocity: f64,
    pub motion_peak_acceleration: f64,
    pub motion_velocity_ratio: f64,
    pub stability_reversals: f64,
    pub stability_overshoot_m: f64,
    pub stability_wall_contacts: f64,
    pub intention_lag_s: f64,
    pub performance_cycle_time_s: f64,
    pub performance_dwell_error_m: f64,
    pub naturalness: f64,
}

impl Criteria {
    /// Every criterion undefined (NaN): a run that did not finish, left out of means and
    /// of the paired test.
    pub fn undefined() -> Self {
        let n = f64::NAN;
        Criteria {
            effort_rms_n: n,
            effort_impulse_ns: n,
            smoothness_rms_jerk: n,
            motion_peak_velocity: n,
            motion_peak_acceleration: n,
            motion_velocity_ratio: n,
            stability_reversals: n,
            stability_overshoot_m: n,
            stability_wall_contacts: n,
            intention_lag_s: n,
            performance_cycle_time_s: n,
            performance_dwell_error_m: n,
            naturalness: n,
        }
    }

    /// (name, value, lower is better) for tables and figures, in a fixed order.
    pub fn named(&self) -> [(&'static str, f64, bool); 13] {
        [
            ("effort_rms_n", self.effort_rms_n, true),
            ("effort_impulse_ns", self.effort_impulse_ns, true),
            ("smoothness_rms_jerk", self.smoothness_rms_jerk, true),
            ("motion_peak_velocity", self.motion_peak_velocity, false),
            ("motion_peak_acceleration", self.motion_peak_acceleration, true),
            ("motion_velocity_ratio", self.motion_velocity_ratio, false),
            ("stability_reversals", self.stability_reversals, true),
            ("stability_overshoot_m", self.stability_overshoot_m, true),
            ("stability_wall_contacts", self.stability_wall_contacts, true),
            ("intention_lag_s", self.intention_lag_s, true),
            ("performance_cycle_time_s", self.performance_cycle_time_s, true),
            ("performance_dwell_error_m", self.performance_dwell_error_m, true),
            ("naturalness", self.naturalness, false),
        ]
    }
}

/// Peak of |d/dt v| by central differences.
fn peak_rate(v: &[f64], dt: f64) -> f64 {
    v.windows(3).map(|w| ((w[2] - w[0]) / (2.0 * dt)).abs()).fold(0.0, f64::max)
}

/// The largest excursion past the intent on arriving at each dwell, in the direction of
/// the move that led there.
pub fn overshoot(rows: &[TraceRow]) -> f64 {
    let mut worst: f64 = 0.0;
    let mut start = 0;
    for i in 1..rows.len() {
        if rows[i].dwelling && !rows[i - 1].dwelling {
            // The move that ended here went from rows[start].x_h to rows[i].x_h.
            let dir = (rows[i].x_h - rows[start].x_h).signum();
            let end = rows[i..].iter().position(|r| !r.dwelling).map_or(rows.len(), |k| i + k);
            for r in &rows[i..end] {
                worst = worst.max(dir * (r.x - r.x_h));
            }
        }
        if !rows[i].dwelling && rows[i - 1].dwelling {
            start = i;
        }
    }
    worst
}

/// Entries of `x` into the band within `WALL_CONTACT_M` of either wall.
pub fn wall_contacts(x: &[f64], walls: Interval) -> u64 {
    let near = |v: f64| v <= walls.lo + WALL_CONTACT_M || v >= walls.hi - WALL_CONTACT_M;
    let mut count = 0;
    let mut was = false;
    for &v in x {
        let now = near(v);
        if now && !was {
            count += 1;
        }
        was = now;
    }
    count
}

/// How near the intent the robot must come for a motion to count as done [m].
pub const ARRIVAL_M: f64 = 0.01;

/// The time at which the robot completes its `n`-th motion: it comes within `ARRIVAL_M`
/// of the intent while the human dwells there (a motion it never completes does not
/// count). NaN when fewer were done.
pub fn motions_done_at(rows: &[TraceRow], n: usize) -> f64 {
    let mut seen = 0;
    let mut waiting = false;
    for (i, r) in rows.iter().enumerate() {
        if r.dwelling && (i == 0 || !rows[i - 1].dwelling) {
            waiting = true;
        }
        if !r.dwelling {
            waiting = false;
        }
        if waiting && (r.x - r.x_h).abs() < ARRIVAL_M {
            waiting = false;
            seen += 1;
            if seen == n {
                return r.t;
            }
        }
    }
    f64::NAN
}

/// Every criterion of a trace sampled every `dt` with the virtual walls `walls`.
pub fn criteria(rows: &[TraceRow], dt: f64, walls: Interval) -> Criteria {
    let x: Vec<f64> = rows.iter().map(|r| r.x).collect();
    let v: Vec<f64> = rows.iter().map(|r| r.xdot).collect();
    let xh: Vec<f64> = rows.iter().map(|r| r.x_h).collect();
    let dwell: Vec<bool> = rows.iter().map(|r| r.dwelling).collect();
    let f: Vec<f64> = rows.iter().map(|r| r.f_sensed).collect();
    let sp_rate: Vec<f64> = rows.windows(2).map(|w| (w[1].setpoint - w[0].setpoint) / dt).collect();
    let minutes = (rows.len() as f64 * dt / 60.0).max(1e-9);
    let peak_v = v.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    let peak_intent_v = peak_rate(&xh, dt);
    let effort = rms(rows.iter().map(|r| r.f_h));
    let reversals = sign_changes(&v, &dwell, OSCILLATION_SPEED) as f64;
    let over = overshoot(rows);
    Criteria {
        effort_rms_n: effort,
        effort_impulse_ns: rows.iter().map(|r| r.f_h.abs()).sum::<f64>() * dt,
        smoothness_rms_jerk: rms_jerk(&x, dt),
        motion_peak_velocity: peak_v,
        motion_peak_acceleration: peak_rate(&v, dt),
        motion_velocity_ratio: if peak_intent_v > 1e-9 { peak_v / peak_intent_v } else { f64::NAN },
        stability_reversals: reversals,
        stability_overshoot_m: over,
        stability_wall_contacts: wall_contacts(&x, walls) as f64,
        intention_lag_s: xcorr_lag(&f[..sp_rate.len().min(f.len())], &sp_rate, dt, 2.0),
        performance_cycle_time_s: motions_done_at(rows, TASK_MOTIONS),
        performance_dwell_error_m: rms(rows.iter().filter(|r| r.dwelling).map(|r| r.x - r.x_h)),
        naturalness: 1.0 / (1.0 + effort / 10.0 + reversals / minutes / 10.0 + over / 0.01),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, x: f64, x_h: f64, dwelling: bool) -> TraceRow {
        TraceRow { t, x, x_h, dwelling, ..TraceRow::default() }
    }

    #[test]
    fn a_pure_sine_gives_its_rms_impulse_and_peaks() {
        let dt = 0.01;
        let w = std::f64::consts::TAU * 0.25;
        // 8 s of x = 0.1 sin(w t) with the intent equal, and f_h = 10 sin(w t).
        let rows: Vec<TraceRow> = (0..800)
            .map(|i| {
                let t = i as f64 * dt;
                TraceRow {
                    t,
                    x: 0.1 * (w * t).sin(),
                    xdot: 0.1 * w * (w * t).cos(),
                    x_h: 0.1 * (w * t).sin(),
                    f_h: 10.0 * (w * t).sin(),
                    ..TraceRow::default()
                }
            })
            .collect();
        let c = criteria(&rows, dt, Interval::new(-1.0, 1.0));
        assert!((c.effort_rms_n - 10.0 / 2f64.sqrt()).abs() < 0.01, "{}", c.effort_rms_n);
        // The impulse of |10 sin| over two periods: 4 half-waves of 2 * 10 / w.
        assert!((c.effort_impulse_ns - 4.0 * 20.0 / w).abs() < 0.05, "{}", c.effort_impulse_ns);
        assert!((c.motion_peak_velocity - 0.1 * w).abs() < 1e-4);
        assert!((c.motion_peak_acceleration - 0.1 * w * w).abs() < 1e-3);
        assert!((c.motion_velocity_ratio - 1.0).abs() < 1e-3, "{}", c.motion_velocity_ratio);
        assert_eq!(c.stability_wall_contacts, 0.0);
    }

    #[test]
    fn a_step_with_a_known_lag_and_a_known_oscillation_are_found() {
        let dt = 0.01;
        // The sensed force steps up at 1 s; the setpoint ramps from 1.3 s: lag 0.3 s.
        let rows: Vec<TraceRow> = (0..400)
            .map(|i| {
                let t = i as f64 * dt;
                let f = if t >= 1.0 && t < 2.0 { 10.0 } else { 0.0 };
                let sp = ((t - 1.3).clamp(0.0, 1.0)) * 0.1;
                TraceRow { t, f_sensed: f, setpoint: sp, ..TraceRow::default() }
            })
            .collect();
        let c = criteria(&rows, dt, Interval::new(-1.0, 1.0));
        assert!((c.intention_lag_s - 0.3).abs() < 0.011, "{}", c.intention_lag_s);
        // Move up 0.1 m, then dwell while ringing: 1 cm overshoot, 4 reversals at 2 Hz.
        let mut rows = Vec::new();
        for i in 0..100 {
            rows.push(row(i as f64 * dt, 0.001 * i as f64, 0.001 * i as f64, false));
        }
        for i in 0..200 {
            let t = 1.0 + i as f64 * dt;
            let ring = 0.01 * (-(t - 1.0) / 0.5).exp() * (std::f64::consts::TAU * 2.0 * (t - 1.0) + std::f64::consts::FRAC_PI_2).sin();
            let mut r = row(t, 0.1 + ring, 0.1, true);
            r.xdot = -0.01 * std::f64::consts::TAU * 2.0 * (-(t - 1.0) / 0.5).exp() * (std::f64::consts::TAU * 2.0 * (t - 1.0)).sin();
            rows.push(r);
        }
        let c = criteria(&rows, dt, Interval::new(0.0, 0.1005));
        assert!((c.stability_overshoot_m - 0.01).abs() < 1e-9, "{}", c.stability_overshoot_m);
        assert_eq!(c.stability_reversals, 5.0, "velocity reversals above 5 mm/s");
        // It touched the upper wall (within 1 mm of 0.1005) at each ring peak: 3 entries above 0.0995.
        assert!(c.stability_wall_contacts >= 2.0, "{}", c.stability_wall_contacts);
        assert!(c.performance_cycle_time_s.is_nan(), "one motion is not ten");
        assert!(c.naturalness < 0.5);
    }

    #[test]
    fn ten_motions_are_timed_by_the_robot_s_arrival() {
        let dt = 0.1;
        // Dwells start at 2.0, 6.0, 10.0, ... s; the robot arrives 0.5 s into each.
        let rows: Vec<TraceRow> = (0..400)
            .map(|i| {
                let dwelling = (i / 20) % 2 == 1;
                let late = dwelling && i % 20 < 5;
                row(i as f64 * dt, if late { 0.05 } else { 0.0 }, 0.0, dwelling)
            })
            .collect();
        assert!((motions_done_at(&rows, 10) - 38.5).abs() < 1e-9, "{}", motions_done_at(&rows, 10));
        // A robot that never arrives has done nothing.
        let away: Vec<TraceRow> = rows.iter().map(|r| TraceRow { x: 0.05, ..*r }).collect();
        assert!(motions_done_at(&away, 1).is_nan());
    }
}
