//! What a run of either plant is asked ([`RunOptions`]) and gives back ([`RunOutput`]).

use qlmpvic_control::ControllerStats;

use crate::human::Subject;
use crate::metrics::{Metrics, TraceRow};
use crate::sensor::SensorSpec;

/// How to run a plant.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    pub seconds: f64,
    pub seed: u64,
    /// The subject before per-seed variation.
    pub subject: Subject,
    /// Draw the run's subject around `subject` from the seed (`Subject::sample`); when
    /// false, `subject` is the run's subject as it is (the seed then only varies the
    /// sensor noise).
    pub vary_subject: bool,
    pub sensor: SensorSpec,
    /// Physics step [s].
    pub dt: f64,
    /// Trace sample period in physics steps.
    pub trace_every: usize,
    /// Panda: apply the human's force to the hand body in rapier (against the position
    /// motors); off, the force only reaches the controller through the sensor.
    pub human_force_on_arm: bool,
    /// Panda: repeat the human's task for as long as the run lasts even where the scene
    /// does it once (pre-training on a use-case). The lab's task always repeats.
    pub repeat_task: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            seconds: 60.0,
            seed: 0,
            subject: Subject::default(),
            vary_subject: true,
            sensor: SensorSpec::default(),
            dt: 1e-3,
            trace_every: 10,
            human_force_on_arm: true,
            repeat_task: false,
        }
    }
}

impl RunOptions {
    /// The trace's sample period [s].
    pub fn trace_period(&self) -> f64 {
        self.dt * self.trace_every as f64
    }
}

/// What a run gives back.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// Along the (first) controlled axis.
    pub trace: Vec<TraceRow>,
    /// The Panda's measured TCP and joints beside each trace row; empty on the lab.
    pub arm: Vec<ArmSample>,
    pub metrics: Metrics,
    /// One per controlled axis.
    pub stats: Vec<ControllerStats>,
    pub subject: Subject,
    pub sim_seconds: f64,
    pub wall_seconds: f64,
    /// The use-case's own measures (deposition: path error, coverage, ...), by name.
    pub task: Vec<(String, f64)>,
}

/// One trace sample of the arm beyond the controlled axis's [`TraceRow`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmSample {
    /// Measured TCP position [m].
    pub tcp: [f64; 3],
    /// Measured joint positions [rad].
    pub q: [f64; 7],
}
