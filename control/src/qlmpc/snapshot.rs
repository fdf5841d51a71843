//! The whole changing state of a [`Qlmpc`] as bytes: what an FMU master saves and
//! restores (fmi2GetFMUstate / fmi3SerializeFMUState) to roll back and replay exactly.
//!
//! Unlike a weights file it holds everything a later step depends on: the learner's
//! networks with their Adam moments, normalisers and generators, the replay buffer and
//! the actor's labels; a training event in progress, as the policy it makes and the
//! period it lands at (saving waits for it); the policy acted with; the last action's
//! diagnosis, not yet published; the acting side's
//! generator, the transitions and states gathered for the next event, the last command
//! and the counters. The configuration is not in it: it is what was loaded, and a state
//! is restored into a controller built from the same configuration. Scratch buffers and
//! the `act` timing histogram are not either.

use super::monitor::Diagnosis;
use super::{Learner, PlanState, Policy, Qlmpc};
use crate::actor::Label;
use crate::controller::{Action, ControllerStats};
use crate::io::{Reader, Writer};
use crate::replay::{History, Ring, Transition};
use crate::supervisor::Supervisor;

/// 3: the input check's last accepted measurement; 4: the wall brake's count and the
/// Lyapunov condition's; 5: the model's history input with every transition and state;
/// 6: the count of commands U-bar changed.
const VERSION: u32 = 7;

fn write_stats(w: &mut Writer, s: &ControllerStats) {
    for v in [
        s.control_steps,
        s.train_events,
        s.unsafe_input_events,
        s.fallback_events,
        s.late_train_events,
        s.oscillation_events,
        s.wall_brake_events,
        s.lyapunov_checked,
        s.lyapunov_satisfied,
        s.lyapunov_bound_events,
    ] {
        w.u64(v);
    }
    for v in [s.train_ms_total, s.sontag_h[0], s.sontag_h[1], s.lyapunov_value, s.predicted_f_h, s.ensemble_disagreement] {
        w.f64(v);
    }
}

fn read_stats(r: &mut Reader) -> Result<ControllerStats, String> {
    let [control_steps, train_events, unsafe_input_events, fallback_events, late_train_events, oscillation_events, wall_brake_events, lyapunov_checked, lyapunov_satisfied, lyapunov_bound_events] =
        [r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?];
    let [train_ms_total, h1, h2, lyapunov_value, predicted_f_h, ensemble_disagreement] = r.f64_array::<6>()?;
    Ok(ControllerStats {
        control_steps,
        train_events,
        train_ms_total,
        late_train_events,
        oscillation_events,
        wall_brake_events,
        lyapunov_checked,
        lyapunov_satisfied,
        lyapunov_bound_events,
        unsafe_input_events,
        fallback_events,
        sontag_h: [h1, h2],
        lyapunov_value,
        predicted_f_h,
        ensemble_disagreement,
        ..ControllerStats::default()
    })
}

/// A ring as its items oldest first (the ring's capacity comes from the configuration).
fn write_ring<T: Clone>(w: &mut Writer, ring: &Ring<T>, item: impl Fn(&mut Writer, &T)) {
    w.u64(ring.len() as u64);
    for t in ring.iter() {
        item(w, t);
    }
}

fn read_ring<T: Clone>(r: &mut Reader, capacity: usize, item: impl Fn(&mut Reader) -> Result<T, String>) -> Result<Ring<T>, String> {
    let n = r.u64()? as usize;
    if n > capacity {
        return Err(format!("state holds {n} items for a buffer of {capacity}"));
    }
    let mut ring = Ring::new(capacity);
    for _ in 0..n {
        ring.push(item(r)?);
    }
    Ok(ring)
}

fn write_pair(w: &mut Writer, z: &[f64; 3], u: &[f64; 2]) {
    for v in z.iter().chain(u) {
        w.f64(*v);
    }
}

fn read_pair(r: &mut Reader) -> Result<([f64; 3], [f64; 2]), String> {
    let [a, b, c, d, e] = r.f64_array::<5>()?;
    Ok(([a, b, c], [d, e]))
}

fn write_transition(w: &mut Writer, t: &Transition) {
    write_pair(w, &t.z, &t.u);
    for v in t.z_next.into_iter().chain(t.h) {
        w.f64(v);
    }
}

fn read_transition(r: &mut Reader) -> Result<Transition, String> {
    let (z, u) = read_pair(r)?;
    Ok(Transition { z, u, z_next: r.f64_array::<3>()?, h: r.f64_array::<2>()? })
}

/// A state with the command before it and its history.
fn write_state(w: &mut Writer, z: &[f64; 3], u: &[f64; 2], h: &History) {
    write_pair(w, z, u);
    h.iter().for_each(|&v| w.f64(v));
}

fn read_state(r: &mut Reader) -> Result<PlanState, String> {
    let (z, previous) = read_pair(r)?;
    Ok(PlanState { z, previous, h: r.f64_array::<2>()? })
}

/// A policy's networks, read on the learner's architecture.
fn read_policy(r: &mut Reader, like: &Learner) -> Result<Policy, String> {
    let mut ensemble = like.ensemble.clone();
    ensemble.read_into(r, false)?;
    let mut actor = like.actor.clone();
    actor.read_into(r, false)?;
    let mut critic = like.critic.clone();
    critic.read_into(r)?;
    Ok(Policy::new(ensemble.inference_copy(), actor, critic))
}

impl Qlmpc {
    /// Serialises the whole changing state (format "QLMS" in [`crate::io`]); waits for
    /// a training event in progress, which stays due at its period.
    pub fn save_state(&mut self) -> Vec<u8> {
        let mut w = Writer::default();
        w.tag(b"QLMS");
        w.u32(VERSION);
        w.bool(self.cfg.base.learning);
        w.bool(self.pretrained);
        let lands_at = self.training.lands_at();
        let (learner, made) = self.training.parts();
        learner.ensemble.write(&mut w, true);
        learner.actor.write(&mut w, true);
        learner.critic.write(&mut w);
        w.rng(&learner.rng);
        write_ring(&mut w, &learner.buffer, write_transition);
        write_ring(&mut w, &learner.labels, |w, l| write_pair(w, &l.z, &l.u));
        w.bool(lands_at.is_some());
        if let Some(p) = lands_at {
            w.u64(p);
            w.bool(made.is_some());
            if let Some(policy) = made {
                policy.write(&mut w);
            }
        }
        self.policy.write(&mut w);
        w.rng(&self.rng);
        let (last, placed) = self.guard.state();
        for v in [last.setpoint, last.damping_ratio, last.stiffness] {
            w.f64(v);
        }
        w.bool(placed);
        let (input, since) = self.input.state();
        w.bool(input.is_some());
        let (v, x) = input.unwrap_or_default();
        w.f64(v);
        w.f64(x);
        w.u64(since as u64);
        w.u64(self.fresh.len() as u64);
        self.fresh.iter().for_each(|t| write_transition(&mut w, t));
        w.u64(self.pending.len() as u64);
        for s in &self.pending {
            write_state(&mut w, &s.z, &s.previous, &s.h);
        }
        w.bool(self.last.is_some());
        let (z, u, h) = self.last.unwrap_or_default();
        write_state(&mut w, &z, &u, &h);
        w.u64(self.observed);
        let (sign, since, floor, oscillations, limits) = self.supervisor.to_parts();
        w.u8(sign as u8);
        w.u64(since as u64);
        w.f64(floor);
        w.u64(oscillations);
        limits.into_iter().for_each(|v| w.f64(v));
        let diagnosis = self.monitor.peek();
        w.bool(diagnosis.is_some());
        diagnosis.unwrap_or(Diagnosis::NAN).to_array().into_iter().for_each(|v| w.f64(v));
        write_stats(&mut w, &self.stats);
        w.into_bytes()
    }

    /// Restores a state saved by [`Qlmpc::save_state`] from a controller of the same
    /// configuration. On error nothing changes.
    pub fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let mut r = Reader::new(bytes);
        r.expect_tag(b"QLMS").map_err(|e| format!("not a Q-LMPVIC state: {e}"))?;
        let v = r.u32()?;
        if v != VERSION {
            return Err(format!("state format version {v}, this build reads {VERSION}"));
        }
        let learning = r.bool()?;
        let pretrained = r.bool()?;
        let mut learner = self.training.learner().clone();
        learner.ensemble.read_into(&mut r, true)?;
        learner.actor.read_into(&mut r, true)?;
        learner.critic.read_into(&mut r)?;
        learner.rng = r.rng()?;
        learner.buffer = read_ring(&mut r, self.cfg.replay_capacity, read_transition)?;
        learner.labels = read_ring(&mut r, self.cfg.actor.label_capacity, |r| read_pair(r).map(|(z, u)| Label { z, u }))?;
        let landing = if r.bool()? {
            let at = r.u64()?;
            let made = if r.bool()? { Some(read_policy(&mut r, &learner)?) } else { None };
            Some((made, at))
        } else {
            None
        };
        let policy = read_policy(&mut r, &learner)?;
        let rng = r.rng()?;
        let [setpoint, damping_ratio, stiffness] = r.f64_array::<3>()?;
        let placed = r.bool()?;
        let has_input = r.bool()?;
        let [v, x] = r.f64_array::<2>()?;
        let since = r.u64()?.min(u32::MAX as u64) as u32;
        let limit = self.cfg.train_every as u64;
        let n = r.u64()?;
        if n > limit {
            return Err(format!("state holds {n} fresh transitions, more than N_h = {limit}"));
        }
        let fresh = (0..n).map(|_| read_transition(&mut r)).collect::<Result<Vec<_>, _>>()?;
        let n = r.u64()?;
        if n > limit {
            return Err(format!("state holds {n} pending states, more than N_h = {limit}"));
        }
        let pending = (0..n).map(|_| read_state(&mut r)).collect::<Result<Vec<_>, _>>()?;
        let has_last = r.bool()?;
        let last = read_state(&mut r).map(|s| (s.z, s.previous, s.h))?;
        let observed = r.u64()?;
        let supervisor = Supervisor::from_parts(r.u8()? as i8, r.u64()?.min(u32::MAX as u64) as u32, r.f64()?, r.u64()?, r.f64_array::<2>()?);
        let has_diagnosis = r.bool()?;
        let diagnosis = Diagnosis::from_array(r.f64_array::<6>()?);
        let stats = read_stats(&mut r)?;
        if !r.at_end() {
            return Err("trailing bytes after the controller state".into());
        }
        self.cfg.base.learning = learning;
        self.pretrained = pretrained;
        self.training.replace(learner, landing);
        self.policy = policy;
        self.rng = rng;
        self.guard.set_state(Action { setpoint, damping_ratio, stiffness }, placed);
        self.input.set_state(has_input.then_some((v, x)), since);
        self.fresh = fresh;
        self.pending = pending;
        self.last = has_last.then_some(last);
        self.observed = observed;
        self.monitor.set(has_diagnosis.then_some(diagnosis));
        self.supervisor = supervisor;
        self.stats = stats;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::config::{EnsembleConfig, QlmpcConfig};
    use crate::controller::{ControllerStats, HighLevelController, Measurement};
    use crate::qlmpc::Qlmpc;

    fn small() -> QlmpcConfig {
        QlmpcConfig { warmup_transitions: 12, ensemble: EnsembleConfig { width: 32, hidden_layers: 2, ..EnsembleConfig::default() }, ..QlmpcConfig::default() }
            .with_seed(3)
    }

    /// A made-up but smooth measurement sequence that triggers training events.
    fn z(k: usize) -> Measurement {
        let t = k as f64 / 6.0;
        Measurement::new(0.1 * (t * 0.7).cos(), 0.5 + 0.1 * (t * 0.7).sin(), 15.0 * (t * 0.9).sin())
    }

    #[test]
    fn restored_state_replays_the_same_commands_bit_for_bit() {
        let mut a = Qlmpc::new(small());
        for k in 0..23 {
            a.act(z(k));
        }
        let saved = a.save_state();
        let later: Vec<_> = (23..48).map(|k| a.act(z(k))).collect();
        assert!(a.stats().train_events >= 8, "{:?}", a.stats());
        // A fresh controller of the same configuration but another seed, given the state.
        let mut b = Qlmpc::new(small().with_seed(99));
        b.load_state(&saved).unwrap();
        let replay: Vec<_> = (23..48).map(|k| b.act(z(k))).collect();
        assert_eq!(later, replay);
        // Everything but the timings continues identically (how many events the control
        // thread waited for depends on how the threads ran).
        let untimed = |c: &Qlmpc| ControllerStats { train_ms_total: 0.0, act_times: Default::default(), late_train_events: 0, ..c.stats() };
        assert_eq!(untimed(&a), untimed(&b));
        let (sa, sb) = (a.save_state(), b.save_state());
        // The stats end the state: 10 counters (the fifth, late_train_events, timing), then
        // train_ms_total (timing) and 5 reals.
        let head = sa.len() - 16 * 8;
        assert!(sa.len() == sb.len() && sa[..head] == sb[..head], "states differ before the stats");
        let untimed_bytes = |s: &[u8]| {
            let mut v = s[head..].to_vec();
            v[4 * 8..5 * 8].fill(0);
            v[10 * 8..11 * 8].fill(0);
            v
        };
        assert!(untimed_bytes(&sa) == untimed_bytes(&sb), "non-timing stats differ");
    }

    #[test]
    fn broken_states_are_refused_and_change_nothing() {
        let mut a = Qlmpc::new(small());
        for k in 0..7 {
            a.act(z(k));
        }
        let good = a.save_state();
        let before = a.save_state();
        assert!(a.load_state(&good[..good.len() - 3]).is_err());
        assert!(a.load_state(b"QLMS").is_err());
        let mut wrong = Qlmpc::new(QlmpcConfig { ensemble: EnsembleConfig { width: 16, ..small().ensemble }, ..small() });
        assert!(wrong.load_state(&good).is_err());
        assert!(a.save_state() == before, "a refused state changed the controller");
    }
}
