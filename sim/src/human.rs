//! The scripted human: an intent that follows minimum-jerk
//! segments between task waypoints with dwell times, and a hand that pulls the
//! robot toward it through a spring-damper, f = K_h (x_h - x) + D_h (xdot_h - xdot),
//! reacting to the robot's motion with a delay and tiring slowly.
//!
//! Written in 3-D so the Panda simulator can reuse it; the 1-DoF lab uses one axis.
//! The arm's own mass M_h is not part of this force: the plant couples it, since the
//! hand moves with the robot's handle (f_h = f_muscle - M_h a, see `lab`).

use std::sync::Arc;

use qlmpvic_control::rng::Rng;

pub use crate::polyline::Polyline;

/// x0 + (xf - x0) s(tau): the minimum-jerk profile 10 tau^3 - 15 tau^4 + 6 tau^5 and its rate.
pub fn minimum_jerk(tau: f64) -> (f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
    let ds = 30.0 * t * t * (1.0 - t) * (1.0 - t);
    (s, ds)
}

/// `f` scaled down to length `max` when longer (a human's force limit).
pub fn limit_norm(f: [f64; 3], max: f64) -> [f64; 3] {
    let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    if n > max {
        f.map(|v| v * max / n)
    } else {
        f
    }
}

/// One subject's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Subject {
    /// Arm stiffness K_h [N/m].
    pub stiffness: f64,
    /// Arm damping D_h [N s/m].
    pub damping: f64,
    /// Arm mass M_h moving with the handle [kg].
    pub mass: f64,
    /// Reaction delay of the hand's feedback [s].
    pub reaction_delay: f64,
    /// Share of K_h and D_h that is the muscles' intrinsic impedance, acting on the
    /// hand's present state; the rest (reflexes, voluntary correction) acts on the state
    /// `reaction_delay` ago. 0 (the default): the whole feedback is delayed, the
    /// pessimistic model the lab and lift scenes are tuned on. A person who stiffens the
    /// arm for a precise task does it by co-contraction, which raises the intrinsic part:
    /// a feed-forward impedance that does not wait for the reflexes (Burdet et al. 2001,
    /// Nature 414: people stabilize unstable dynamics by learned co-contraction, feedback
    /// being too slow). A scene sets it (`human.intrinsic_share`).
    pub intrinsic_share: f64,
    /// Fraction of stiffness and damping lost per minute of work (fatigue).
    pub fatigue_per_min: f64,
    /// Multiplies every motion duration (1 = the task's nominal speed).
    pub tempo: f64,
    /// Multiplies every dwell time.
    pub dwell_scale: f64,
}

impl Default for Subject {
    /// The default operator: K_h 400 N/m, D_h 25 N s/m, M_h 1.5 kg.
    fn default() -> Self {
        Subject { stiffness: 400.0, damping: 25.0, mass: 1.5, reaction_delay: 0.12, intrinsic_share: 0.0, fatigue_per_min: 0.01, tempo: 1.0, dwell_scale: 1.0 }
    }
}

/// The seed of the other subject a controller pre-trains with before it meets the
/// subject of `seed` (the same rule in `run`, `compare` and the tests).
pub fn pretrain_seed(seed: u64) -> u64 {
    seed.wrapping_add(7919)
}

impl Subject {
    /// A subject drawn around `base` from `seed` (the evaluation's population generator):
    /// +-15 % on K_h, D_h, M_h, delay 0.08-0.18 s, fatigue 0-2 %/min, tempo and dwell
    /// +-10 %.
    ///
    /// Where the ranges come from: the base values (400 N/m, 25 N s/m, 1.5 kg) are a
    /// moderate operator; hand stiffness of a few hundred N/m for a relaxed arm guiding a handle is
    /// the order measured in arm-stiffness studies (Mussa-Ivaldi, Hogan and Bizzi 1985
    /// report hundreds of N/m at the hand); 1.5 kg is the forearm and hand of a 70 kg adult
    /// in the usual anthropometric tables (about 2.2 % of body mass, Winter); 80-180 ms
    /// spans human reaction latencies to a felt or seen change; the +-15 % spread,
    /// fatigue and tempo ranges are our choice, not measured. A task may stiffen the arm
    /// (the scenes' `human.stiffness`, `human.intrinsic_share`); the share is the base's.
    pub fn sample(base: &Subject, seed: u64) -> Subject {
        Self::sample_with(base, seed)
    }

    /// A subject of the evaluation's wide population, drawn from `seed` (what `compare`
    /// judges controllers on): K_h 200-1000 N/m (log-uniform), D_h 10-50 N s/m, M_h
    /// 1.2-1.8 kg, reaction delay 0.08-0.2 s, intrinsic share 0-0.6, fatigue 0-2 %/min,
    /// tempo 0.85-1.2, dwell 0.7-1.4.
    ///
    /// Where the ranges come from: endpoint stiffness of the arm holding a posture is a
    /// few hundred N/m relaxed and rises past 1000 N/m with co-contraction (Mussa-Ivaldi,
    /// Hogan and Bizzi 1985; Perreault, Kirsch and Crago 2004, who also report endpoint
    /// damping of tens of N s/m); co-contraction acts as intrinsic, undelayed impedance
    /// (Burdet et al. 2001), up to the 0.6 share the use-case scenes take; 80-200 ms
    /// spans the long-latency reflexes to voluntary corrections; the tempo, dwell and
    /// fatigue spreads are our choice. Stiffness and damping are drawn independently, so
    /// the arm's own damping ratio D_h / (2 sqrt(K_h M_h)) spans about 0.1 to 1.5.
    pub fn population(seed: u64) -> Subject {
        let mut r = Rng::new(seed ^ 0x504F_5055);
        Subject {
            stiffness: r.range(200f64.ln(), 1000f64.ln()).exp(),
            damping: r.range(10.0, 50.0),
            mass: r.range(1.2, 1.8),
            reaction_delay: r.range(0.08, 0.2),
            intrinsic_share: r.range(0.0, 0.6),
            fatigue_per_min: r.range(0.0, 0.02),
            tempo: r.range(0.85, 1.2),
            dwell_scale: r.range(0.7, 1.4),
        }
    }

    fn sample_with(base: &Subject, seed: u64) -> Subject {
        let mut r = Rng::new(seed ^ 0x5355_424A);
        let j = |r: &mut Rng, v: f64, f: f64| v * r.range(1.0 - f, 1.0 + f);
        Subject {
            stiffness: j(&mut r, base.stiffness, 0.15),
            damping: j(&mut r, base.damping, 0.15),
            mass: j(&mut r, base.mass, 0.15),
            reaction_delay: r.range(0.08, 0.18),
            intrinsic_share: base.intrinsic_share,
            fatigue_per_min: r.range(0.0, 0.02),
            tempo: j(&mut r, base.tempo, 0.1),
            dwell_scale: j(&mut r, base.dwell_scale, 0.1),
        }
    }
}

/// A task waypoint: go there in `move_time` seconds, then stay `dwell` seconds. With
/// `via`, the move follows that path (from its start, where the previous waypoint
/// should be, to its end, which is `position`) with minimum-jerk timing of its arc
/// length, instead of the straight line.
#[derive(Clone, Debug, PartialEq)]
pub struct Waypoint {
    pub position: [f64; 3],
    pub move_time: f64,
    pub dwell: f64,
    pub via: Option<Arc<Polyline>>,
}

impl Waypoint {
    pub fn new(position: [f64; 3], move_time: f64, dwell: f64) -> Self {
        Waypoint { position, move_time, dwell, via: None }
    }
}

#[derive(Clone, Debug, PartialEq)]
struct Segment {
    from: [f64; 3],
    to: [f64; 3],
    start: f64,
    move_end: f64,
    end: f64,
    via: Option<Arc<Polyline>>,
}

/// The intent x_h(t): minimum-jerk moves between waypoints, each followed by a dwell;
/// with `repeat` the waypoint list starts over when it ends.
#[derive(Clone, Debug, PartialEq)]
pub struct IntentPath {
    segments: Vec<Segment>,
    repeat: bool,
}

/// Intent at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intent {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// True while the human holds still at a waypoint.
    pub dwelling: bool,
    /// Index of the current segment since the start (counts on over repeats).
    pub segment: usize,
    /// True while moving along a `via` path (the deposition's trigger is pulled).
    pub following: bool,
}

impl IntentPath {
    /// Path from `start` through `waypoints`, durations scaled by the subject's tempo and dwell scale.
    pub fn new(start: [f64; 3], waypoints: &[Waypoint], subject: &Subject, repeat: bool) -> Self {
        let mut segments = Vec::with_capacity(waypoints.len());
        let mut t = 0.0;
        let mut from = start;
        for w in waypoints {
            let mv = (w.move_time * subject.tempo).max(1e-3);
            let dw = (w.dwell * subject.dwell_scale).max(0.0);
            segments.push(Segment { from, to: w.position, start: t, move_end: t + mv, end: t + mv + dw, via: w.via.clone() });
            t += mv + dw;
            from = w.position;
        }
        IntentPath { segments, repeat }
    }

    /// Length of one pass through the waypoints [s].
    pub fn duration(&self) -> f64 {
        self.segments.last().map(|s| s.end).unwrap_or(0.0)
    }

    pub fn at(&self, t: f64) -> Intent {
        let n = self.segments.len();
        if n == 0 {
            return Intent { position: [0.0; 3], velocity: [0.0; 3], dwelling: true, segment: 0, following: false };
        }
        let d = self.duration();
        let (pass, local) = if self.repeat && d > 0.0 && t >= d {
            let p = (t / d).floor();
            (p as usize, t - p * d)
        } else {
            (0, t)
        };
        let idx = self.segments.iter().position(|s| local < s.end).unwrap_or(n - 1);
        let s = &self.segments[idx];
        let seg_no = pass * n + idx;
        if local >= s.move_end || (local >= s.end && idx == n - 1) {
            // After the last segment of a non-repeating path the hand stays.
            let end_path = !self.repeat && t >= d;
            let to = if end_path { self.segments[n - 1].to } else { s.to };
            // The dwell after a path move still follows it (the nozzle catches up to the
            // seam's end with the trigger pulled).
            let following = s.via.is_some() && local < s.end;
            return Intent { position: to, velocity: [0.0; 3], dwelling: true, segment: seg_no, following };
        }
        let tm = s.move_end - s.start;
        let (p, dp) = minimum_jerk((local - s.start) / tm);
        if let Some(via) = &s.via {
            let len = via.length();
            let (position, tangent) = via.at(p * len);
            let speed = len * dp / tm;
            let velocity = tangent.map(|u| u * speed);
            return Intent { position, velocity, dwelling: false, segment: seg_no, following: true };
        }
        let mut position = [0.0; 3];
        let mut velocity = [0.0; 3];
        for i in 0..3 {
            position[i] = s.from[i] + (s.to[i] - s.from[i]) * p;
            velocity[i] = (s.to[i] - s.from[i]) * dp / tm;
        }
        Intent { position, velocity, dwelling: false, segment: seg_no, following: false }
    }
}

/// The human: a subject following an intent path with delayed spring-damper feedback.
#[derive(Clone, Debug)]
pub struct ScriptedHuman {
    pub subject: Subject,
    pub path: IntentPath,
    /// Robot hand states seen so far, newest last, for the reaction delay.
    history: std::collections::VecDeque<([f64; 3], [f64; 3])>,
    delay_steps: usize,
    /// The most force the human applies [N] (a delicate tool is not yanked); none by default.
    pub max_force: f64,
    /// Visual correction (a precise task): see [`Aim`]; none by default.
    pub aim: Option<Aim>,
    /// The aim's current offset of the hand's target from the intent [m].
    aim_offset: [f64; 3],
    dt: f64,
}

/// A person placing a tool precisely looks at it and corrects: the hand's target x_h is
/// moved by the integral of the (delayed) position error, `offset' = (intent - x) / time`,
/// so a robot that stops short is pushed on until it gets there, at the price of more
/// force. While the intent moves only the cross-track error is integrated (pushing a gear
/// down, the person keeps it over the shaft) and the offset's along-track part decays
/// with the same time constant (lagging a moving intent is the person's own timing). The
/// offset is capped at `max_offset` and does not grow while the force is at the human's
/// limit (no wind-up). Our model, not the paper's: its subjects did this by themselves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aim {
    /// Time constant of the correction [s].
    pub time: f64,
    /// Largest offset [m].
    pub max_offset: f64,
}

impl ScriptedHuman {
    pub fn new(subject: Subject, path: IntentPath, dt: f64) -> Self {
        let delay_steps = (subject.reaction_delay / dt).round().max(0.0) as usize;
        ScriptedHuman {
            subject,
            path,
            history: std::collections::VecDeque::with_capacity(delay_steps + 2),
            delay_steps,
            max_force: f64::INFINITY,
            aim: None,
            aim_offset: [0.0; 3],
            dt,
        }
    }

    /// Stiffness and damping after `t` seconds of work (fatigue), floored at 70 %.
    pub fn gains(&self, t: f64) -> (f64, f64) {
        let f = (1.0 - self.subject.fatigue_per_min * t / 60.0).max(0.7);
        (self.subject.stiffness * f, self.subject.damping * f)
    }

    /// Muscle force at time `t` given the robot hand's position and velocity now; the
    /// human reacts to the state `reaction_delay` ago, except for the intrinsic share of
    /// the impedance (`Subject::intrinsic_share`), which acts on the state now. The aim
    /// sees the delayed state. Call once per physics step.
    pub fn force(&mut self, t: f64, x: [f64; 3], xdot: [f64; 3]) -> ([f64; 3], Intent) {
        self.history.push_back((x, xdot));
        while self.history.len() > self.delay_steps + 1 {
            self.history.pop_front();
        }
        let (xs, vs) = self.history[0];
        let intent = self.path.at(t);
        let (k, d) = self.gains(t);
        let o = self.aim_offset;
        let mut f = [0.0; 3];
        let s = self.subject.intrinsic_share;
        for i in 0..3 {
            let (x_felt, v_felt) = ((1.0 - s) * xs[i] + s * x[i], (1.0 - s) * vs[i] + s * xdot[i]);
            f[i] = k * (intent.position[i] + o[i] - x_felt) + d * (intent.velocity[i] - v_felt);
        }
        let limited = limit_norm(f, self.max_force);
        if let Some(aim) = self.aim {
            let a = self.dt / aim.time.max(self.dt);
            let saturated = limited != f;
            let e = [0, 1, 2].map(|i| intent.position[i] - xs[i]);
            let speed = intent.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
            if intent.dwelling || speed < 1e-6 {
                if !saturated {
                    (0..3).for_each(|i| self.aim_offset[i] += a * e[i]);
                }
            } else {
                // Moving: the cross-track error is corrected, the along-track part of the
                // offset decays (the lag behind a moving intent is the person's timing).
                let u = intent.velocity.map(|v| v / speed);
                let (e_along, o_along) = ((0..3).map(|i| e[i] * u[i]).sum::<f64>(), (0..3).map(|i| o[i] * u[i]).sum::<f64>());
                for i in 0..3 {
                    let cross = if saturated { 0.0 } else { e[i] - e_along * u[i] };
                    self.aim_offset[i] += a * (cross - o_along * u[i]);
                }
            }
            let n = self.aim_offset.iter().map(|v| v * v).sum::<f64>().sqrt();
            if n > aim.max_offset {
                self.aim_offset = self.aim_offset.map(|v| v * aim.max_offset / n);
            }
        }
        (limited, intent)
    }

    /// The aim's offset of the hand's target from the intent now [m].
    pub fn aim_offset(&self) -> [f64; 3] {
        self.aim_offset
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_jerk_starts_and_ends_at_rest() {
        assert_eq!(minimum_jerk(0.0), (0.0, 0.0));
        assert_eq!(minimum_jerk(1.0), (1.0, 0.0));
        let (s, ds) = minimum_jerk(0.5);
        assert!((s - 0.5).abs() < 1e-12 && (ds - 1.875).abs() < 1e-12);
    }

    #[test]
    fn path_moves_dwells_and_repeats() {
        let wp = [Waypoint::new([0.0, 0.0, 1.0], 2.0, 1.0), Waypoint::new([0.0, 0.0, 0.0], 2.0, 1.0)];
        let p = IntentPath::new([0.0; 3], &wp, &Subject::default(), true);
        assert_eq!(p.duration(), 6.0);
        let mid = p.at(1.0);
        assert!((mid.position[2] - 0.5).abs() < 1e-12 && !mid.dwelling);
        assert!((mid.velocity[2] - 1.875 / 2.0).abs() < 1e-12);
        let dw = p.at(2.5);
        assert!(dw.dwelling && dw.position[2] == 1.0);
        let again = p.at(7.0);
        assert!((again.position[2] - 0.5).abs() < 1e-12 && again.segment == 2);
    }

    #[test]
    fn a_via_move_follows_the_path_by_arc_length() {
        let via = Arc::new(Polyline::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]).unwrap());
        let wp = [Waypoint { position: [1.0, 1.0, 0.0], move_time: 4.0, dwell: 1.0, via: Some(via) }];
        let s = Subject { tempo: 1.0, dwell_scale: 1.0, ..Subject::default() };
        let p = IntentPath::new([0.0; 3], &wp, &s, false);
        let mid = p.at(2.0);
        // Half the arc length at half time: the corner, moving along +y then.
        assert!((mid.position[0] - 1.0).abs() < 1e-9 && mid.position[1].abs() < 1e-9 && mid.following);
        assert!((mid.velocity[0].hypot(mid.velocity[1]) - 2.0 * 1.875 / 4.0).abs() < 1e-9);
        let q = p.at(3.0);
        assert!((q.position[0] - 1.0).abs() < 1e-12 && q.position[1] > 0.0 && q.velocity[0] == 0.0);
        let dwell = p.at(4.5);
        assert!(dwell.dwelling && dwell.following && dwell.position == [1.0, 1.0, 0.0]);
        assert!(!p.at(5.5).following);
    }

    #[test]
    fn delayed_spring_damper_force() {
        let s = Subject { reaction_delay: 0.01, fatigue_per_min: 0.0, ..Subject::default() };
        let wp = [Waypoint::new([0.0, 0.0, 0.1], 1e-3, 100.0)];
        let mut h = ScriptedHuman::new(s, IntentPath::new([0.0; 3], &wp, &s, false), 1e-3);
        let mut f = [0.0; 3];
        for _ in 0..5 {
            f = h.force(1.0, [0.0; 3], [0.0; 3]).0;
        }
        assert!((f[2] - 40.0).abs() < 1e-9);
        // The robot jumps to the target: the human only notices 10 steps later.
        for _ in 0..5 {
            f = h.force(1.0, [0.0, 0.0, 0.1], [0.0; 3]).0;
        }
        assert!((f[2] - 40.0).abs() < 1e-9);
        for _ in 0..6 {
            f = h.force(1.0, [0.0, 0.0, 0.1], [0.0; 3]).0;
        }
        assert!(f[2].abs() < 1e-9);
        let a = Subject::sample(&Subject::default(), 3);
        assert_eq!(a, Subject::sample(&Subject::default(), 3));
        assert!(a != Subject::sample(&Subject::default(), 4));
    }

    #[test]
    fn the_intrinsic_share_acts_at_once_and_the_rest_after_the_delay() {
        let s = Subject { reaction_delay: 0.01, fatigue_per_min: 0.0, intrinsic_share: 0.6, ..Subject::default() };
        let wp = [Waypoint::new([0.0, 0.0, 0.1], 1e-3, 100.0)];
        let mut h = ScriptedHuman::new(s, IntentPath::new([0.0; 3], &wp, &s, false), 1e-3);
        for _ in 0..20 {
            h.force(1.0, [0.0; 3], [0.0; 3]);
        }
        // The robot jumps 5 cm toward the target: 60 % of the spring's answer at once
        // (400 N/m x 0.05 m x 0.6 = 12 N less), the rest 10 steps later.
        let now = h.force(1.0, [0.0, 0.0, 0.05], [0.0; 3]).0[2];
        assert!((now - 28.0).abs() < 1e-9, "{now}");
        let mut later = now;
        for _ in 0..10 {
            later = h.force(1.0, [0.0, 0.0, 0.05], [0.0; 3]).0[2];
        }
        assert!((later - 20.0).abs() < 1e-9, "{later}");
        // A sampled subject keeps the task's share.
        assert_eq!(Subject::sample(&s, 5).intrinsic_share, 0.6);
    }

    #[test]
    fn the_aim_pushes_a_robot_that_stops_short_on_to_the_target() {
        let s = Subject { reaction_delay: 0.0, fatigue_per_min: 0.0, ..Subject::default() };
        let wp = [Waypoint::new([0.0, 0.0, 0.1], 1e-3, 100.0)];
        let path = IntentPath::new([0.0; 3], &wp, &s, false);
        // A robot spring of 400 N/m at z = 0 against the human: it stops halfway without aim.
        let settle = |aim: Option<Aim>| {
            let mut h = ScriptedHuman::new(s, path.clone(), 1e-3);
            h.aim = aim;
            let mut z = 0.0;
            for _ in 0..20000 {
                let f = h.force(1.0, [0.0, 0.0, z], [0.0; 3]).0;
                z = 0.5 * z + 0.5 * f[2] / 400.0;
            }
            (z, h.aim_offset()[2])
        };
        let (z0, o0) = settle(None);
        assert!((z0 - 0.05).abs() < 1e-6 && o0 == 0.0, "{z0}");
        let (z1, o1) = settle(Some(Aim { time: 0.5, max_offset: 0.2 }));
        assert!((z1 - 0.1).abs() < 1e-3, "aimed hand at {z1}");
        assert!((o1 - 0.1).abs() < 2e-3, "offset {o1}");
        // While the intent moves along z, a sideways error is corrected, the lag is not.
        let wp = [Waypoint::new([0.0, 0.0, 1.0], 100.0, 0.0)];
        let mut h = ScriptedHuman::new(s, IntentPath::new([0.0; 3], &wp, &s, false), 1e-3);
        h.aim = Some(Aim { time: 0.5, max_offset: 0.2 });
        for k in 0..3000 {
            let t = 40.0 + k as f64 * 1e-3;
            let z = h.path.at(t).position[2] - 0.01;
            h.force(t, [0.005, 0.0, z], [0.0; 3]);
        }
        let o = h.aim_offset();
        // (the test robot does not respond: the sideways offset keeps growing, 5 mm / 0.5 s)
        assert!((o[0] + 0.03).abs() < 1e-3 && o[2].abs() < 1e-3, "{o:?}");
        // Capped: a 3 cm offset leaves the hand at (0.1 + 0.03) / 2.
        let (z2, _) = settle(Some(Aim { time: 0.5, max_offset: 0.03 }));
        assert!((z2 - 0.065).abs() < 1e-3, "{z2}");
    }
}
