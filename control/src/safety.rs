//! The safety layer between sensors, networks and the robot: NaN or absurd sensor
//! values never reach the robot.
//!
//! * [`sanitize`] rejects a measurement with a NaN/Inf or a value outside the
//!   plausibility limits; the controller then holds its last safe command and counts
//!   the event.
//! * [`InputCheck`] adds what one measurement alone cannot show: a position that
//!   disagrees with the last accepted one and the measured velocities.
//! * [`OutputGuard`] is the last stage of every controller: a non-finite command is
//!   replaced by the last safe one, every command is clamped to its bounds, and the
//!   setpoint moves at most `rate_limit` per control step.
//! * [`wall_brake`] raises the damping ratio where the commanded impedance would carry
//!   the arm through a virtual wall before the next periods can act (ours).

use crate::config::{ControllerConfig, MeasurementLimits, QlmpcConfig};
use crate::controller::{Action, ControllerStats, Measurement};
use crate::impedance::axis_acceleration;
use crate::interval::Interval;

/// `Some(z)` when every component is a normal number or zero and inside `limits`.
///
/// A subnormal (below 2.2e-308 in magnitude, not 0) is never a sensor's reading but a
/// corrupted word: read as the 0 it nearly is, a velocity of 0 while the arm moves or a
/// force of 0 while the human pushes is learned from and misleads the model (measured:
/// 12 such readings among 60 faults raised the next minute's effort by 20 %, rejected
/// they do not; docs/decisions.md).
pub fn sanitize(z: Measurement, limits: &MeasurementLimits) -> Option<Measurement> {
    // On the bits, kept from being turned back into float compares (black_box): with
    // denormals-are-zero on (the learner's mode, or a host's) a subnormal equals 0.0.
    let number = |v: f64| {
        let raw = std::hint::black_box(v.to_bits());
        let (bits, exponent) = (raw << 1, (raw >> 52) & 0x7FF);
        bits == 0 || (exponent != 0 && exponent != 0x7FF)
    };
    let ok =
        number(z.xdot) && number(z.x) && number(z.f_h) && z.xdot.abs() <= limits.max_speed && limits.position.contains(z.x) && z.f_h.abs() <= limits.max_force;
    ok.then_some(z)
}

/// [`sanitize`] plus the consistency of consecutive measurements: x must have moved
/// by what the measured velocities say, within `max_jump` per control period since the
/// last accepted measurement (so a lasting offset is accepted again after a few periods).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InputCheck {
    /// The last accepted (xdot, x) and the periods since.
    last: Option<(f64, f64)>,
    elapsed: u32,
}

impl InputCheck {
    /// `Some(z)` when `z` is safe to act on and learn from.
    pub fn check(&mut self, z: Measurement, limits: &MeasurementLimits, period: f64) -> Option<Measurement> {
        self.elapsed = self.elapsed.saturating_add(1);
        let n = self.elapsed as f64;
        let consistent = |z: &Measurement| match self.last {
            Some((v, x)) => (z.x - x - n * period * 0.5 * (v + z.xdot)).abs() <= n * limits.max_jump,
            None => true,
        };
        let z = sanitize(z, limits).filter(consistent)?;
        self.last = Some((z.xdot, z.x));
        self.elapsed = 0;
        Some(z)
    }

    /// The way in of every controller: `Ok(z)` to act on, with `guard` started at its
    /// position; or the command to hold (the guard's last), the rejection counted.
    pub fn admit(&mut self, z: Measurement, cfg: &ControllerConfig, guard: &mut OutputGuard, stats: &mut ControllerStats) -> Result<Measurement, Action> {
        match self.check(z, &cfg.limits, cfg.control_period) {
            Some(z) => {
                guard.start_at(z.x);
                Ok(z)
            }
            None => {
                stats.unsafe_input_events += 1;
                Err(guard.last())
            }
        }
    }

    /// A new episode: nothing to compare the next measurement with.
    pub fn restart(&mut self) {
        *self = InputCheck::default();
    }

    /// What changes: the last accepted (xdot, x) and the periods since.
    pub fn state(&self) -> (Option<(f64, f64)>, u32) {
        (self.last, self.elapsed)
    }

    pub fn set_state(&mut self, last: Option<(f64, f64)>, elapsed: u32) {
        *self = InputCheck { last, elapsed };
    }
}

/// Clamps, rate-limits and remembers commands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutputGuard {
    pub setpoint: Interval,
    pub damping_ratio: Interval,
    pub stiffness: Interval,
    pub rate_limit: f64,
    last: Action,
    initialised: bool,
}

impl OutputGuard {
    pub fn new(setpoint: Interval, damping_ratio: Interval, stiffness: Interval, rate_limit: f64, initial: Action) -> Self {
        let mut g = OutputGuard { setpoint, damping_ratio, stiffness, rate_limit, last: initial, initialised: false };
        g.last = g.clamp(initial);
        g
    }

    /// The guard of a controller on `cfg` with stiffness in `stiffness`, starting at the
    /// walls' middle with the reference impedance.
    pub fn for_config(cfg: &ControllerConfig, stiffness: Interval) -> Self {
        let initial =
            Action { setpoint: cfg.setpoint_bounds.mid(), damping_ratio: cfg.impedance.damping_ratio, stiffness: stiffness.clamp(cfg.impedance.stiffness) };
        OutputGuard::new(cfg.setpoint_bounds, cfg.damping_bounds, stiffness, cfg.setpoint_rate_limit, initial)
    }

    fn clamp(&self, a: Action) -> Action {
        Action {
            setpoint: self.setpoint.clamp(a.setpoint),
            damping_ratio: self.damping_ratio.clamp(a.damping_ratio),
            stiffness: self.stiffness.clamp(a.stiffness),
        }
    }

    /// The last command that went out.
    pub fn last(&self) -> Action {
        self.last
    }

    /// On the first valid measurement, start the setpoint where the robot is, so the
    /// first command does not pull the arm toward an arbitrary initial setpoint.
    pub fn start_at(&mut self, x: f64) {
        if !self.initialised {
            self.last.setpoint = self.setpoint.clamp(x);
            self.initialised = true;
        }
    }

    /// What changes as commands go out: the last command and whether it was placed.
    pub fn state(&self) -> (Action, bool) {
        (self.last, self.initialised)
    }

    /// Restores [`OutputGuard::state`]; the command is clamped to this guard's bounds.
    pub fn set_state(&mut self, last: Action, initialised: bool) {
        self.last = self.clamp(last);
        self.initialised = initialised;
    }

    /// A new episode: the next valid measurement places the setpoint again.
    pub fn restart(&mut self) {
        self.initialised = false;
    }

    /// The setpoint that goes out for a proposed (finite) one: clamped, rate-limited.
    pub fn setpoint_for(&self, proposed: f64) -> f64 {
        let prev = self.last.setpoint;
        self.setpoint.clamp(self.setpoint.clamp(proposed).clamp(prev - self.rate_limit, prev + self.rate_limit))
    }

    /// The command that may go out for the proposal `a`.
    pub fn apply(&mut self, a: Action) -> Action {
        let finite = a.setpoint.is_finite() && a.damping_ratio.is_finite() && a.stiffness.is_finite();
        if !finite {
            return self.last;
        }
        let out = Action { setpoint: self.setpoint_for(a.setpoint), ..self.clamp(a) };
        self.last = out;
        self.initialised = true;
        out
    }
}

/// The least damping ratio from `proposed` up (by factors of 1.25, at most the damping
/// bound) at which the impedance of eq. 1-2 with `setpoint` and the force f_h = z[2]
/// held keeps the arm's position inside the walls (the setpoint bounds) for
/// `wall_brake_periods` control periods from z and one period more at the most damping
/// (what the next period can command); the most damping when none does. The force held
/// is the pessimistic case: a human's force falls as the arm catches up with the
/// intent. The setpoint never lies outside the walls (u1's saturation), but a low
/// damping ratio can carry the arm past one while the human pulls toward it.
pub fn wall_brake(cfg: &QlmpcConfig, z: [f64; 3], setpoint: f64, proposed: f64) -> f64 {
    let (imp, walls, bounds) = (&cfg.base.impedance, cfg.base.setpoint_bounds, cfg.base.damping_bounds);
    let steps = |periods: f64| (periods * cfg.base.control_period / BRAKE_DT).ceil().max(0.0) as usize;
    let at_proposed = steps(cfg.wall_brake_periods);
    let total = at_proposed + steps(1.0);
    let stays_inside = |zeta: f64| {
        let (mut xdot, mut x) = (z[0], z[1]);
        for k in 0..total {
            let d = if k < at_proposed { zeta } else { bounds.hi };
            xdot += BRAKE_DT * axis_acceleration(imp.mass, imp.stiffness, d, x, xdot, setpoint, 0.0, z[2]);
            x += BRAKE_DT * xdot;
            if !walls.contains(x) {
                return false;
            }
        }
        true
    };
    let mut zeta = bounds.clamp(proposed);
    while zeta < bounds.hi && !stays_inside(zeta) {
        zeta = (zeta * 1.25).min(bounds.hi);
    }
    zeta
}

/// The prediction's integration step [s] (semi-implicit Euler; the admittance's
/// period is 1/omega_n = 0.14 s at the default impedance).
const BRAKE_DT: f64 = 0.005;

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn a_position_that_jumps_is_rejected_and_a_lasting_offset_accepted_again() {
        let (l, t) = (MeasurementLimits::default(), 1.0 / 6.0);
        let mut c = InputCheck::default();
        assert!(c.check(Measurement::new(0.3, 0.50, 5.0), &l, t).is_some());
        assert!(c.check(Measurement::new(0.3, 0.55, 5.0), &l, t).is_some(), "moved as the velocity says");
        assert!(c.check(Measurement::new(0.3, 5e-324, 5.0), &l, t).is_none(), "a subnormal x, 0.6 m away");
        assert!(c.check(Measurement::new(0.3, 0.65, 5.0), &l, t).is_some(), "two periods on, consistent again");
        // An offset of 0.35 m that stays: rejected while it exceeds 0.1 m per period since.
        let accepted: Vec<bool> = (1..=6).map(|k| c.check(Measurement::new(0.0, 0.30, 5.0 + k as f64), &l, t).is_some()).collect();
        assert_eq!(accepted, [false, false, false, false, true, true]);
        c.restart();
        assert!(c.check(Measurement::new(0.0, -1.5, 0.0), &l, t).is_some(), "a new episode starts anywhere");
    }

    #[test]
    fn guard_clamps_rate_limits_and_holds_on_nan() {
        let a0 = Action { setpoint: 0.5, damping_ratio: 0.7, stiffness: 500.0 };
        let mut g = OutputGuard::new(Interval::new(0.3, 0.7), Interval::new(0.1, 5.0), Interval::new(500.0, 500.0), 0.04, a0);
        let out = g.apply(Action { setpoint: 0.9, damping_ratio: 9.0, stiffness: 1e9 });
        assert_eq!(out, Action { setpoint: 0.54, damping_ratio: 5.0, stiffness: 500.0 });
        let held = g.apply(Action { setpoint: f64::NAN, damping_ratio: 1.0, stiffness: 500.0 });
        assert_eq!(held, out);
        assert!(sanitize(Measurement::new(0.0, 0.5, f64::INFINITY), &MeasurementLimits::default()).is_none());
        assert!(sanitize(Measurement::new(0.0, 0.5, 1e6), &MeasurementLimits::default()).is_none());
        assert!(sanitize(Measurement::new(0.1, 0.5, 10.0), &MeasurementLimits::default()).is_some());
        assert!(sanitize(Measurement::new(0.0, 0.5, 0.0), &MeasurementLimits::default()).is_some(), "zero is a reading");
        assert!(sanitize(Measurement::new(5e-324, 0.5, 10.0), &MeasurementLimits::default()).is_none(), "a subnormal is not");
        // At run time under DAZ (black_box: not folded at compile time).
        let _daz = crate::linalg::flush_to_zero();
        let z = std::hint::black_box(Measurement::new(0.1, 0.5, -2.5e-310));
        assert!(sanitize(z, &MeasurementLimits::default()).is_none(), "nor with DAZ on");
        assert!(sanitize(Measurement::new(-0.0, 0.5, f64::NAN), &MeasurementLimits::default()).is_none());
    }

    #[test]
    fn the_wall_brake_damps_a_pull_toward_a_near_wall_and_leaves_the_middle_alone() {
        // The defaults: walls (setpoint bounds) 0.3-0.7 m, damping 0.1-5, M 10 kg, K 500 N/m.
        let cfg = QlmpcConfig::default();
        let brake = |z: [f64; 3], sp: f64, d: f64| wall_brake(&cfg, z, sp, d);
        // The lab's subject 70 at 14.17 s, warm-up damping 0.1: 62 mm from the wall at
        // 0.88 m/s, pulled with 30 N (it went 8 mm past the wall).
        let z = [-0.88, 0.362, -30.0];
        let d = brake(z, 0.336, 0.103);
        assert!(d > 0.5 && d <= 5.0, "braked to {d}");
        assert_eq!(brake(z, 0.336, d), d, "a ratio that holds stays");
        // The same pull in the middle of the walls, or away from the wall: no change.
        assert_eq!(brake([-0.118, 0.60, -55.0], 0.53, 0.103), 0.103);
        assert_eq!(brake([0.118, 0.461, 55.0], 0.53, 0.103), 0.103);
        // Pushed into the wall from 5 mm: nothing holds, the most damping.
        assert_eq!(brake([-0.05, 0.305, -80.0], 0.3, 0.7), 5.0);
    }
}
