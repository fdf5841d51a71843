//! Training off the control path. A training event starts at the control period whose
//! state completes N_h pending states and runs on a worker thread while the controller
//! keeps acting with the policy it has; its result lands at a fixed later period
//! (`lands_at`, N_h periods on). Landing waits for the worker if it is late, so the
//! commands are a function of the seed and the measurements alone, whatever the thread
//! timing: the inline mode (no thread) gives the same numbers.

use std::thread::JoinHandle;
use std::time::Instant;

use super::learner::{Learner, Policy, TrainInput};
use crate::config::QlmpcConfig;

/// A finished training event.
pub struct Outcome {
    pub learner: Box<Learner>,
    /// The new policy; `None` when the event had nothing to learn from.
    pub policy: Option<Policy>,
    /// Wall time of the event on its thread [ms].
    pub ms: f64,
}

fn run(cfg: &QlmpcConfig, mut learner: Box<Learner>, input: &TrainInput) -> Outcome {
    let t0 = Instant::now();
    let trained = learner.train_event(cfg, input);
    let policy = trained.then(|| learner.policy());
    Outcome { learner, policy, ms: t0.elapsed().as_secs_f64() * 1e3 }
}

enum State {
    Idle(Box<Learner>),
    Running {
        handle: JoinHandle<Outcome>,
        lands_at: u64,
    },
    Finished {
        outcome: Outcome,
        lands_at: u64,
    },
    /// Only between taking a state apart and putting the next one in.
    Moving,
}

/// The learner, here or on its worker.
pub struct Training {
    state: State,
    /// Train on a worker thread (else inline, at the event's start).
    pub threaded: bool,
}

/// What landing a training event brought.
pub struct Landed {
    pub outcome_policy: Option<Policy>,
    pub ms: f64,
    /// The worker had not finished when its result was due.
    pub late: bool,
}

impl Training {
    pub fn new(learner: Learner, threaded: bool) -> Self {
        Training { state: State::Idle(Box::new(learner)), threaded }
    }

    /// The period at which the event in progress lands, if one is.
    pub fn lands_at(&self) -> Option<u64> {
        match &self.state {
            State::Running { lands_at, .. } | State::Finished { lands_at, .. } => Some(*lands_at),
            _ => None,
        }
    }

    /// Starts a training event whose result lands at period `lands_at`. An event still
    /// in progress is landed first by the caller (see `Qlmpc::act`); here it is waited for.
    /// `retired` (the policy the last landing replaced) is freed on the worker, not on
    /// the control thread.
    pub fn launch(&mut self, cfg: &QlmpcConfig, input: TrainInput, lands_at: u64, retired: Option<Policy>) -> Option<Landed> {
        let earlier = if self.lands_at().is_some() { self.land() } else { None };
        let State::Idle(learner) = std::mem::replace(&mut self.state, State::Moving) else {
            unreachable!("the learner is idle after landing");
        };
        self.state = if self.threaded {
            let cfg = cfg.clone();
            let handle = std::thread::Builder::new()
                .name("qlmpvic-train".into())
                .spawn(move || {
                    crate::priority::lower_this_thread(cfg.train_nice);
                    drop(retired);
                    run(&cfg, learner, &input)
                })
                .expect("spawning the training thread");
            State::Running { handle, lands_at }
        } else {
            drop(retired);
            State::Finished { outcome: run(cfg, learner, &input), lands_at }
        };
        earlier
    }

    /// Waits for the event in progress (it stays due at its period).
    pub fn wait(&mut self) {
        if let State::Running { .. } = self.state {
            let State::Running { handle, lands_at } = std::mem::replace(&mut self.state, State::Moving) else { unreachable!() };
            let outcome = handle.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
            self.state = State::Finished { outcome, lands_at };
        }
    }

    /// Takes the result of the event in progress (waiting for it) and keeps its learner.
    pub fn land(&mut self) -> Option<Landed> {
        let late = matches!(&self.state, State::Running { handle, .. } if !handle.is_finished());
        self.wait();
        match std::mem::replace(&mut self.state, State::Moving) {
            State::Finished { outcome, .. } => {
                self.state = State::Idle(outcome.learner);
                Some(Landed { outcome_policy: outcome.policy, ms: outcome.ms, late })
            }
            other => {
                self.state = other;
                None
            }
        }
    }

    /// The learner (waiting for an event in progress, which stays due at its period).
    pub fn learner(&mut self) -> &mut Learner {
        self.wait();
        match &mut self.state {
            State::Idle(l) => l,
            State::Finished { outcome, .. } => &mut outcome.learner,
            _ => unreachable!("no event is running after wait"),
        }
    }

    /// The learner and the policy an event has made but not landed yet, if any.
    pub fn parts(&mut self) -> (&Learner, Option<&Policy>) {
        self.wait();
        match &self.state {
            State::Idle(l) => (l, None),
            State::Finished { outcome, .. } => (&outcome.learner, outcome.policy.as_ref()),
            _ => unreachable!("no event is running after wait"),
        }
    }

    /// Replaces the learner, dropping any event in progress, and optionally makes
    /// `pending` (a policy with its landing period) due as if an event had made it.
    pub fn replace(&mut self, learner: Learner, pending: Option<(Option<Policy>, u64)>) {
        self.wait();
        let learner = Box::new(learner);
        self.state = match pending {
            Some((policy, lands_at)) => State::Finished { outcome: Outcome { learner, policy, ms: 0.0 }, lands_at },
            None => State::Idle(learner),
        };
    }
}

impl Drop for Training {
    /// A worker never outlives its controller (an FMU's library may be unloaded next).
    fn drop(&mut self) {
        if let State::Running { .. } = self.state {
            let State::Running { handle, .. } = std::mem::replace(&mut self.state, State::Moving) else { unreachable!() };
            let _ = handle.join();
        }
    }
}
