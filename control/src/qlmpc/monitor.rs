//! The per-action diagnostics (Sontag's law h, V of eq. 32, the predicted f_h and the
//! ensemble's disagreement) off the control path. They cost a `lie_periods`-period model
//! rollout (milliseconds) and change no command, so the diagnosis of period k runs on its
//! own thread while the command goes out, and is published at period k + 1 (the stats
//! and an FMU's outputs show the previous action's diagnosis). Waiting for it there
//! keeps the published values independent of thread timing.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use super::{analyse, LyapunovAnalysis};
use crate::config::QlmpcConfig;
use crate::ensemble::Ensemble;
use crate::interval::Interval;
use crate::replay::{model_row, History};

/// The diagnosis of one action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diagnosis {
    /// Sontag's law as absolute inputs (eq. 31).
    pub sontag_u: [f64; 2],
    pub lyapunov_value: f64,
    pub predicted_f_h: f64,
    pub disagreement: f64,
    /// 1 when the executed command lies in U-bar (eq. 85-87, outside any region), 0 when
    /// not, NaN while |f_h| is within the dead-band (no force to decrease).
    pub lyapunov_satisfied: f64,
}

impl Diagnosis {
    pub const NAN: Diagnosis =
        Diagnosis { sontag_u: [f64::NAN; 2], lyapunov_value: f64::NAN, predicted_f_h: f64::NAN, disagreement: f64::NAN, lyapunov_satisfied: f64::NAN };

    pub fn to_array(self) -> [f64; 6] {
        [self.sontag_u[0], self.sontag_u[1], self.lyapunov_value, self.predicted_f_h, self.disagreement, self.lyapunov_satisfied]
    }

    pub fn from_array(a: [f64; 6]) -> Self {
        Diagnosis { sontag_u: [a[0], a[1]], lyapunov_value: a[2], predicted_f_h: a[3], disagreement: a[4], lyapunov_satisfied: a[5] }
    }
}

/// The Lyapunov analysis at `z` under the model (eq. 11-13, 31, 85-87).
pub fn analysis(cfg: &QlmpcConfig, model: &mut Ensemble, z: [f64; 3], h: History) -> LyapunovAnalysis {
    let m = model.affine_over(&[z], &[h], cfg.lyapunov.lie_periods);
    analyse(cfg, z, &m[0])
}

/// U-bar for the executed command at `z` (`LyapunovConfig::bound_actor`): the mean
/// model's, or with `agreement` the hull of the members' own bounds, so an input is
/// bounded only as far as every member bounds it, and is free where their Lie
/// derivatives differ in sign.
pub fn executed_bounds(cfg: &QlmpcConfig, model: &mut Ensemble, z: [f64; 3], h: History) -> [Interval; 2] {
    let sat = cfg.learned_saturation();
    // Inside the Lyapunov region the inputs are free: no rollout needed.
    if cfg.lyapunov.function().value(z) <= cfg.lyapunov.region_value() {
        return sat;
    }
    if !cfg.lyapunov.agreement {
        return analysis(cfg, model, z, h).bounds;
    }
    let members = model.member_affine_over(z, h, cfg.lyapunov.lie_periods);
    let mut hull: Option<[Interval; 2]> = None;
    for m in &members {
        let b = analyse(cfg, z, m).bounds;
        hull = Some(match hull {
            None => b,
            Some(o) => [o[0].hull(b[0]), o[1].hull(b[1])],
        });
    }
    hull.unwrap_or(sat)
}

/// The diagnosis of command `u` at `z`.
pub fn diagnose(cfg: &QlmpcConfig, model: &mut Ensemble, z: [f64; 3], h: History, u: [f64; 2]) -> Diagnosis {
    let _mode = crate::linalg::flush_to_zero();
    let a = analysis(cfg, model, z, h);
    let mut d = [[0.0; 3]];
    let mut dis = [0.0];
    model.predict(&[model_row(&z, &u, &h)], &mut d, Some(&mut dis));
    let inside = a.ubar[0].contains(u[0]) && a.ubar[1].contains(u[1]);
    let lyapunov_satisfied = if z[2].abs() > cfg.deadband { f64::from(u8::from(inside)) } else { f64::NAN };
    Diagnosis { sontag_u: a.sontag_u, lyapunov_value: a.value, predicted_f_h: z[2] + d[0][2], disagreement: dis[0], lyapunov_satisfied }
}

enum Job {
    Running(JoinHandle<Diagnosis>),
    Done(Diagnosis),
}

/// The diagnosis in progress.
#[derive(Default)]
pub struct Monitor {
    job: Option<Job>,
}

impl Monitor {
    /// Starts the diagnosis of `u` at `z` (on a thread when `threaded`).
    pub fn start(&mut self, cfg: &QlmpcConfig, model: &Arc<Mutex<Ensemble>>, z: [f64; 3], h: History, u: [f64; 2], threaded: bool) {
        self.take();
        let (cfg, model) = (cfg.clone(), Arc::clone(model));
        let run = move || diagnose(&cfg, &mut model.lock().unwrap_or_else(|p| p.into_inner()), z, h, u);
        self.job = Some(if threaded {
            Job::Running(std::thread::Builder::new().name("qlmpvic-diagnose".into()).spawn(run).expect("spawning the diagnosis thread"))
        } else {
            Job::Done(run())
        });
    }

    /// The diagnosis started last (waiting for it), if any.
    pub fn take(&mut self) -> Option<Diagnosis> {
        match self.job.take()? {
            Job::Done(d) => Some(d),
            Job::Running(h) => Some(h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))),
        }
    }

    /// Waits for the diagnosis in progress and keeps it for `take`; returns it.
    pub fn peek(&mut self) -> Option<Diagnosis> {
        let d = self.take();
        self.job = d.map(Job::Done);
        d
    }

    /// Makes `d` the diagnosis the next `take` returns.
    pub fn set(&mut self, d: Option<Diagnosis>) {
        self.take();
        self.job = d.map(Job::Done);
    }
}

impl Drop for Monitor {
    /// A diagnosis never outlives its controller (an FMU's library may be unloaded next).
    fn drop(&mut self) {
        if let Some(Job::Running(h)) = self.job.take() {
            let _ = h.join();
        }
    }
}
