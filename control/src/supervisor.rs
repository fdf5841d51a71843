//! A damping floor raised by observed oscillation (ours, not in the paper).
//!
//! The learned model's state z = [xdot, x, f_h] (eq. 3-7) cannot represent the human's
//! reflex delay, so the MPC does not foresee the oscillation a stiff, delayed arm and a
//! low damping ratio make together; it only sees the force it saves. The supervisor
//! watches the measured velocity: two sign reversals beyond `speed` within
//! `window` periods are an oscillation, and each raises the floor of the executed
//! damping ratio by `raise` (at least to `start`); the floor decays by `decay` per period
//! otherwise, so it returns to the learner's choice once the oscillation is gone. A
//! function of the measurements only: deterministic, and cheap on the control path.
//!
//! Optionally (`ceiling_decay` < 1) it also holds a ceiling on the executed damping
//! ratio: from `ceiling_start` it falls by `ceiling_decay` each period the arm moves
//! without an oscillation, and an oscillation raises it by `ceiling_raise` (never below
//! the floor): the lowest damping the loop tolerates, found online, as the tuned constant
//! finds it offline. With `ceiling_memory` the ceiling no longer falls below a factor of
//! the one an oscillation happened at. Off: with the episode reset it lowered the
//! relaxed arms' force and raised a stiff one's (docs/decisions.md).

use crate::interval::Interval;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupervisorConfig {
    pub enabled: bool,
    /// Velocity beyond which a sign counts [m/s].
    pub speed: f64,
    /// Periods within which two reversals are an oscillation.
    pub window: u32,
    /// The floor after the first oscillation.
    pub start: f64,
    /// Factor on the floor at each further oscillation.
    pub raise: f64,
    /// Factor on the floor per period without one.
    pub decay: f64,
    /// The lead bound is scaled by min(1, lead_cut / floor) (0: not at all): an
    /// oscillation cuts the loop gain as well as raising the damping.
    pub lead_cut: f64,
    /// The floor bounds the executed damping ratio (off: it only cuts the lead).
    pub damping_floor: bool,
    /// A new episode (the plant reset; in the protocol, another subject) clears the
    /// floor and the watch: the oscillation belonged to the previous loop.
    pub episode_reset: bool,
    /// Factor on the damping ceiling per moving period without an oscillation (1: no
    /// ceiling).
    pub ceiling_decay: f64,
    /// The ceiling before its first fall.
    pub ceiling_start: f64,
    /// Factor on the ceiling at an oscillation.
    pub ceiling_raise: f64,
    /// After an oscillation the ceiling never again falls below this factor times the
    /// ceiling it happened at (0: no such memory): one probe of the loop's limit per
    /// episode (with `episode_reset`), not one per fall.
    pub ceiling_memory: f64,
    /// The highest an oscillation raises the floor. None (the default; `auto` by name):
    /// the top of the learner's damping range (`QlmpcConfig::floor_cap`); a floor of 2-3
    /// after a stiff arm's first swing held whole minutes damped (docs/decisions.md).
    /// Infinite: the damping bounds' top.
    pub max_floor: Option<f64>,
}

impl SupervisorConfig {
    /// The floor's cap for a learner whose damping range ends at `learned_top`.
    pub fn floor_cap(&self, learned_top: f64) -> f64 {
        self.max_floor.unwrap_or(learned_top)
    }

    /// The factor on the lead bound at damping floor `floor`.
    pub fn lead_factor(&self, floor: f64) -> f64 {
        if self.lead_cut > 0.0 && floor > self.lead_cut {
            self.lead_cut / floor
        } else {
            1.0
        }
    }
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            enabled: true,
            speed: 0.005,
            window: 6,
            start: 0.7,
            raise: 1.4,
            decay: 0.999,
            lead_cut: 0.0,
            damping_floor: true,
            episode_reset: false,
            ceiling_decay: 1.0,
            ceiling_start: 1.0,
            ceiling_raise: 1.4,
            ceiling_memory: 0.0,
            max_floor: None,
        }
    }
}

/// What the supervisor remembers between periods.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Supervisor {
    /// The sign of the last velocity beyond `speed` (0 before one).
    sign: i8,
    /// Periods since the last reversal (`u32::MAX` before one).
    since_reversal: u32,
    /// The current floor of the damping ratio (0: none).
    pub floor: f64,
    /// Oscillations seen.
    pub oscillations: u64,
    /// The current ceiling of the damping ratio (0: not started).
    pub ceiling: f64,
    /// The lowest the ceiling may fall now (`ceiling_memory`; 0: no limit).
    pub ceiling_min: f64,
}

impl Supervisor {
    pub fn new() -> Self {
        Supervisor { since_reversal: u32::MAX, ..Supervisor::default() }
    }

    /// A measurement was rejected and the last command held: the watch starts again, so
    /// reversals the hold causes are not taken for the loop's oscillation (one that goes
    /// on is seen again within a window of valid periods). The floor stays.
    pub fn interrupt(&mut self) {
        self.sign = 0;
        self.since_reversal = u32::MAX;
    }

    /// A new episode (`episode_reset`: everything forgotten, the ceiling's memory too).
    pub fn begin_episode(&mut self, cfg: &SupervisorConfig) {
        if cfg.episode_reset {
            *self = Supervisor::new();
        }
    }

    /// One period's measured velocity; returns the damping floor to apply now, within
    /// `bounds` and at most `cap` (`cfg.max_floor` resolved, see there).
    pub fn observe(&mut self, cfg: &SupervisorConfig, xdot: f64, bounds: Interval, cap: f64) -> f64 {
        if !cfg.enabled {
            return bounds.lo;
        }
        self.since_reversal = self.since_reversal.saturating_add(1);
        self.floor *= cfg.decay;
        let mut oscillation = false;
        let s = if xdot > cfg.speed {
            1
        } else if xdot < -cfg.speed {
            -1
        } else {
            0
        };
        if s != 0 {
            if self.sign != 0 && s != self.sign {
                if self.since_reversal <= cfg.window {
                    self.oscillations += 1;
                    self.floor = (self.floor * cfg.raise).max(cfg.start).min(cap);
                    oscillation = true;
                }
                self.since_reversal = 0;
            }
            self.sign = s;
        }
        self.floor = bounds.clamp(self.floor);
        if cfg.ceiling_decay < 1.0 {
            if self.ceiling <= 0.0 {
                self.ceiling = cfg.ceiling_start;
            }
            if oscillation {
                self.ceiling_min = self.ceiling_min.max(cfg.ceiling_memory * self.ceiling);
                self.ceiling *= cfg.ceiling_raise;
            } else if s != 0 {
                self.ceiling *= cfg.ceiling_decay;
            }
            self.ceiling = bounds.clamp(self.ceiling.max(self.ceiling_min)).max(self.floor);
        }
        self.floor
    }

    /// The ceiling of the executed damping ratio after the last `observe` (the upper
    /// bound where there is none).
    pub fn ceiling(&self, cfg: &SupervisorConfig, bounds: Interval) -> f64 {
        if cfg.enabled && cfg.ceiling_decay < 1.0 && self.ceiling > 0.0 {
            self.ceiling
        } else {
            bounds.hi
        }
    }

    /// Serialised: sign, periods since the last reversal, floor, oscillations, ceiling,
    /// the ceiling's lower limit.
    pub fn to_parts(&self) -> (i8, u32, f64, u64, [f64; 2]) {
        (self.sign, self.since_reversal, self.floor, self.oscillations, [self.ceiling, self.ceiling_min])
    }

    pub fn from_parts(sign: i8, since_reversal: u32, floor: f64, oscillations: u64, [ceiling, ceiling_min]: [f64; 2]) -> Self {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        Supervisor { sign: sign.signum(), since_reversal, floor: finite(floor), oscillations, ceiling: finite(ceiling), ceiling_min: finite(ceiling_min) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const B: Interval = Interval::new(0.1, 5.0);

    #[test]
    fn an_oscillation_raises_the_floor_and_steady_motion_lets_it_decay() {
        let cfg = SupervisorConfig::default();
        let mut s = Supervisor::new();
        // Steady motion up, one reversal (a turn at a wall), then down: no oscillation.
        for k in 0..40 {
            let v = if k < 20 { 0.2 } else { -0.2 };
            assert_eq!(s.observe(&cfg, v, B, B.hi), B.lo, "period {k}");
        }
        // A 1.5 Hz wobble sampled at 6 Hz: reversals every 2 periods.
        let mut floor = 0.0;
        for k in 0..12 {
            let v = if (k / 2) % 2 == 0 { 0.03 } else { -0.03 };
            floor = s.observe(&cfg, v, B, B.hi);
        }
        assert!(floor >= 1.0, "floor after a wobble: {floor}");
        assert!(s.oscillations >= 4);
        // Holding still: the floor decays below half in two minutes.
        let raised = floor;
        for _ in 0..720 {
            floor = s.observe(&cfg, 0.0, B, B.hi);
        }
        assert!(floor < 0.5 * raised, "floor {floor} from {raised}");
        let off = SupervisorConfig { enabled: false, ..cfg };
        assert_eq!(Supervisor::new().observe(&off, 0.03, B, B.hi), B.lo);
    }

    #[test]
    fn reversals_across_a_rejected_measurement_are_not_an_oscillation() {
        let cfg = SupervisorConfig::default();
        let mut s = Supervisor::new();
        // The same wobble, but a rejected measurement (a held command) every other period.
        for k in 0..12 {
            let v = if (k / 2) % 2 == 0 { 0.03 } else { -0.03 };
            if k % 2 == 0 {
                s.interrupt();
            }
            assert_eq!(s.observe(&cfg, v, B, B.hi), B.lo, "period {k}");
        }
        assert_eq!(s.oscillations, 0);
        // A wobble that goes on after the faults is seen again.
        for k in 0..12 {
            s.observe(&cfg, if (k / 2) % 2 == 0 { 0.03 } else { -0.03 }, B, B.hi);
        }
        assert!(s.oscillations >= 3, "{}", s.oscillations);
    }

    #[test]
    fn the_ceiling_falls_while_the_arm_moves_calmly_and_an_oscillation_lifts_it() {
        let cfg = SupervisorConfig { ceiling_decay: 0.99, ceiling_start: 1.0, ..SupervisorConfig::default() };
        let mut s = Supervisor::new();
        assert_eq!(s.ceiling(&cfg, B), B.hi, "before the first period");
        // Holding still: no fall.
        for _ in 0..50 {
            s.observe(&cfg, 0.0, B, B.hi);
        }
        assert_eq!(s.ceiling(&cfg, B), 1.0);
        // 100 calm moving periods: 0.99^100 = 0.37.
        for _ in 0..100 {
            s.observe(&cfg, 0.1, B, B.hi);
        }
        let low = s.ceiling(&cfg, B);
        assert!((low - 0.366).abs() < 0.01, "{low}");
        // A wobble: the floor rises, and the ceiling with it, never below the floor.
        for k in 0..12 {
            let floor = s.observe(&cfg, if (k / 2) % 2 == 0 { 0.03 } else { -0.03 }, B, B.hi);
            assert!(s.ceiling(&cfg, B) >= floor);
        }
        assert!(s.ceiling(&cfg, B) > 2.0 * low, "{}", s.ceiling(&cfg, B));
        // Off by default.
        let off = SupervisorConfig::default();
        let mut s = Supervisor::new();
        for _ in 0..100 {
            s.observe(&off, 0.1, B, B.hi);
        }
        assert_eq!(s.ceiling(&off, B), B.hi);
    }

    #[test]
    fn with_a_memory_the_ceiling_stops_above_where_the_loop_oscillated() {
        let cfg = SupervisorConfig { ceiling_decay: 0.99, ceiling_start: 1.0, ceiling_raise: 25.0, ceiling_memory: 1.5, ..SupervisorConfig::default() };
        let mut s = Supervisor::new();
        for _ in 0..100 {
            s.observe(&cfg, 0.1, B, B.hi);
        }
        let at = s.ceiling(&cfg, B);
        // One wobble at a ceiling of 0.37, then long calm motion: the floor decays away
        // and the ceiling falls again, but not below 1.5 x 0.37 (without memory: to 0.1).
        for k in 0..6 {
            s.observe(&cfg, if (k / 2) % 2 == 0 { 0.03 } else { -0.03 }, B, B.hi);
        }
        assert!(s.oscillations >= 1);
        for _ in 0..3000 {
            s.observe(&cfg, 0.1, B, B.hi);
        }
        let low = s.ceiling(&cfg, B);
        // (The ceiling fell a little more in the wobble's first periods.)
        assert!(s.floor < 0.2 && low > 1.35 * at && low <= 1.5 * at, "ceiling {low} after one at {at}, floor {}", s.floor);
        let mut forgets = Supervisor::new();
        let cfg0 = SupervisorConfig { ceiling_memory: 0.0, ..cfg };
        for k in 0..3106 {
            let v = if (100..106).contains(&k) {
                if ((k - 100) / 2) % 2 == 0 {
                    0.03
                } else {
                    -0.03
                }
            } else {
                0.1
            };
            forgets.observe(&cfg0, v, B, B.hi);
        }
        assert!(forgets.ceiling(&cfg0, B) < 0.15, "{}", forgets.ceiling(&cfg0, B));
    }

    #[test]
    fn the_floor_stops_at_its_cap_and_the_cut_lead_bound_with_it() {
        let wobble = |cfg: &SupervisorConfig, learned_top: f64| {
            let mut s = Supervisor::new();
            let mut floor = 0.0;
            for k in 0..60 {
                floor = s.observe(cfg, if (k / 2) % 2 == 0 { 0.03 } else { -0.03 }, B, cfg.floor_cap(learned_top));
            }
            (floor, s.oscillations)
        };
        let uncapped = SupervisorConfig { max_floor: Some(f64::INFINITY), lead_cut: 0.0, ..SupervisorConfig::default() };
        let (high, n) = wobble(&uncapped, 1.5);
        assert!(n >= 20 && high > 4.0, "uncapped: floor {high} after {n} oscillations");
        // By default the cap is the learner's top.
        let (floor, n) = wobble(&SupervisorConfig::default(), 1.2);
        assert!(n >= 20 && (floor - 1.2).abs() < 0.01, "default: floor {floor} after {n} oscillations");
        let capped = SupervisorConfig { max_floor: Some(1.4), lead_cut: 0.7, ..SupervisorConfig::default() };
        let (floor, n) = wobble(&capped, 5.0);
        assert!(n >= 20 && (floor - 1.4).abs() < 0.01, "capped: floor {floor} after {n} oscillations");
        // At the cap the lead bound is halved; at the first floor it is whole.
        assert!((capped.lead_factor(floor) - 0.5).abs() < 0.01);
        assert_eq!(capped.lead_factor(capped.start), 1.0);
    }
}
