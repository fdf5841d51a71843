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
    /// Longest single call of `act` [ms] (a training event included).
    pub max_control_step_ms: f64,
    /// Measurements rejected by the safety layer (NaN, Inf or out of range).
    pub unsafe_input_events: u64,
    /// Steps where the networks were unusable and the Lyapunov law h acted instead.
    pub fallback_events: u64,
    /// Sontag law h = [h1, h2] at the last state, as absolute inputs (eq. 31).
    pub sontag_h: [f64; 2],
    /// Lyapunov value V_L of the last state (eq. 32).
    pub lyapunov_value: f64,
    /// Ensemble-predicted f_h one control period ahead under the chosen action.
    pub predicted_f_h: f64,
    /// Ensemble disagreement at the last state (normalised units, section 2.3).
    pub ensemble_disagreement: f64,
}

impl ControllerStats {
    pub fn mean_train_event_ms(&self) -> f64 {
        if self.train_events == 0 {
            0.0
        } else {
            self.train_ms_total / self.train_events as f64
        }
    }
}

/// A high-level impedance controller acting at its own control period.
pub trait HighLevelController: Send {
    /// Short name: `qlmpvic`, `mbrlc` or `fixed`.
    fn name(&self) -> &'static str;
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
    /// Replaces the learned weights by `bytes` (from [`HighLevelController::weights`]);
    /// on error nothing changes.
    fn load_weights(&mut self, _bytes: &[u8]) -> Result<(), String> {
        Err(format!("the {} controller has no weights", self.name()))
    }
}
