//! The Q-LMPVIC controller as an FMU model: measured [xdot, x, f_h] in, impedance
//! [setpoint, damping ratio] out, learning online.
//!
//! Step semantics: the controller acts at its own control period T at the times
//! t_k = t_start + k T. A communication step [t, t + h) runs every action whose t_k
//! lies in it, each on the inputs as set before the step (zero-order hold), so a long
//! step acts several times and a short one at most once; the outputs hold their last
//! action's value between actions.

pub mod variables;

use std::path::Path;

use qlmpvic_control::io::{Reader, Writer};
use qlmpvic_control::{HighLevelController, Interval, Measurement, Qlmpc, QlmpcConfig};

use crate::model::{instants_before, resource_file, Model, ModelInfo};
use crate::variables::{Causality, Value, Values, Variable};
pub use variables::{Field, DEFAULT_WEIGHTS, VARIABLES};

/// The controller FMU's model: the controller and the actions it has taken.
pub struct Controller {
    qlmpc: Qlmpc,
    /// Actions taken: the next one is due at start + actions * control_period.
    actions: u64,
}

/// The configuration described by the parameter values.
pub fn config_of(values: &Values<Field>) -> QlmpcConfig {
    let mut cfg = QlmpcConfig::default();
    for (v, value) in VARIABLES.iter().zip(&values.values) {
        if v.causality == Causality::Parameter {
            v.field.set(&mut cfg, value);
        }
    }
    cfg
}

impl Model for Controller {
    type Field = Field;
    const INFO: ModelInfo = ModelInfo {
        identifier: "qlmpvic",
        name: "Q-LMPVIC",
        description: "Q-learning-based model predictive variable impedance controller (Roveda, Testa et al., \
AI 2022), one Cartesian axis: measured [xdot, x, f_h] in, impedance [setpoint, damping ratio] out, learning online",
        stop_time: 20.0,
        step_size: 0.01,
    };
    const VARIABLES: &'static [Variable<Field>] = VARIABLES;

    fn start_values() -> Values<Field> {
        variables::start_values()
    }

    /// Before the first action the outputs say what the controller would hold: the
    /// setpoint at the measured position (clamped), the nominal damping ratio.
    fn preview(values: &mut Values<Field>) {
        let cfg = config_of(values);
        let sp = Interval::new(cfg.base.setpoint_bounds.lo.min(cfg.base.setpoint_bounds.hi), cfg.base.setpoint_bounds.hi);
        let x = values.real(Field::X);
        values.set(Field::Setpoint, Value::Real(sp.clamp(x)));
        values.set(Field::DampingRatio, Value::Real(cfg.base.damping_bounds.clamp(cfg.base.impedance.damping_ratio)));
    }

    fn build(values: &Values<Field>, resources: Option<&Path>, log: &dyn Fn(&str)) -> Result<Self, String> {
        let cfg = config_of(values);
        if !(cfg.base.setpoint_bounds.lo < cfg.base.setpoint_bounds.hi) {
            return Err(format!("setpoint_min {} must be below setpoint_max {}", cfg.base.setpoint_bounds.lo, cfg.base.setpoint_bounds.hi));
        }
        if !(cfg.base.damping_bounds.lo < cfg.base.damping_bounds.hi) {
            return Err(format!("damping_min {} must be below damping_max {}", cfg.base.damping_bounds.lo, cfg.base.damping_bounds.hi));
        }
        if let Some(top) = cfg.learned_damping_max {
            QlmpcConfig::check_learned_damping_max(top, cfg.base.damping_bounds).map_err(|e| format!("learned_damping_max {e}"))?;
        }
        if cfg.cem.elites > cfg.cem.samples {
            return Err(format!("cem_elites {} exceeds cem_samples {}", cfg.cem.elites, cfg.cem.samples));
        }
        let mut qlmpc = Qlmpc::new(cfg);
        if let Some(p) = resource_file(values.string(Field::WeightsFile), "weights_file", resources)? {
            let bytes = std::fs::read(&p).map_err(|e| format!("weights_file {}: {e}", p.display()))?;
            qlmpc.load_weights(&bytes).map_err(|e| format!("weights_file {}: {e}", p.display()))?;
            log(&format!("loaded weights from {}", p.display()));
        }
        Ok(Controller { qlmpc, actions: 0 })
    }

    fn step(&mut self, values: &mut Values<Field>, start: f64, _t: f64, end: f64) -> Result<(), String> {
        let period = config_of(values).base.control_period;
        let z = Measurement::new(values.real(Field::Xdot), values.real(Field::X), values.real(Field::Fh));
        let due = instants_before(start, period, end);
        let mut last = None;
        while self.actions < due {
            last = Some(self.qlmpc.act(z));
            self.actions += 1;
        }
        if let Some(u) = last {
            let st = self.qlmpc.stats();
            values.set(Field::Setpoint, Value::Real(u.setpoint));
            values.set(Field::DampingRatio, Value::Real(u.damping_ratio));
            values.set(Field::SontagH1, Value::Real(st.sontag_h[0]));
            values.set(Field::SontagH2, Value::Real(st.sontag_h[1]));
            values.set(Field::PredictedFh, Value::Real(st.predicted_f_h));
            values.set(Field::EnsembleDisagreement, Value::Real(st.ensemble_disagreement));
            values.set(Field::TrainEvents, Value::count(st.train_events));
            values.set(Field::UnsafeInputEvents, Value::count(st.unsafe_input_events));
            values.set(Field::ControlSteps, Value::count(st.control_steps));
        }
        Ok(())
    }

    fn tune(&mut self, field: Field, value: &Value) {
        if let (Field::Learning, Value::Boolean(on)) = (field, value) {
            self.qlmpc.set_learning(*on);
        }
    }

    /// The actions taken, then the controller's own state (`Qlmpc::save_state`).
    fn save(&mut self) -> Vec<u8> {
        let mut w = Writer::default();
        w.u64(self.actions);
        let mut bytes = w.into_bytes();
        bytes.extend_from_slice(&self.qlmpc.save_state());
        bytes
    }

    fn load(values: &Values<Field>, _resources: Option<&Path>, bytes: &[u8]) -> Result<Self, String> {
        let mut r = Reader::new(bytes);
        let actions = r.u64()?;
        let mut qlmpc = Qlmpc::new(config_of(values));
        qlmpc.load_state(r.rest())?;
        Ok(Controller { qlmpc, actions })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The learner's damping top reaches the controller, and one at or below the
    /// saturation's floor, or above its top, is refused with its name.
    #[test]
    fn learned_damping_max_is_passed_on_and_checked() {
        let mut values = variables::start_values();
        values.set(Field::WeightsFile, Value::String(String::new()));
        assert_eq!(config_of(&values).learned_damping().hi, 1.5);
        values.set(Field::LearnedDampingMax, Value::Real(5.0));
        let paper = config_of(&values);
        assert_eq!((paper.learned_damping().hi, paper.floor_cap()), (5.0, 5.0));
        assert!(Controller::build(&values, None, &|_| {}).is_ok());
        values.set(Field::LearnedDampingMax, Value::Real(0.1));
        let err = Controller::build(&values, None, &|_| {}).err().expect("refused");
        assert!(err.starts_with("learned_damping_max 0.1"), "{err}");
        values.set(Field::LearnedDampingMax, Value::Real(5.5));
        let err = Controller::build(&values, None, &|_| {}).err().expect("refused");
        assert!(err.starts_with("learned_damping_max 5.5 is not a damping ratio in (0.1, 5]"), "{err}");
    }

    /// The lead bound and the supervisor, ours, are parameters too: on at their
    /// defaults, and off or changed from the master.
    #[test]
    fn the_lead_bound_and_the_supervisor_are_parameters() {
        let mut values = variables::start_values();
        let shipped = config_of(&values);
        assert_eq!((shipped.max_lead_gain, shipped.supervisor.enabled), (1.5, true));
        values.set(Field::MaxLeadGain, Value::Real(3.0));
        values.set(Field::Supervisor, Value::Boolean(false));
        let changed = config_of(&values);
        assert_eq!((changed.max_lead_gain, changed.supervisor.enabled), (3.0, false));
        assert_eq!(QlmpcConfig { max_lead_gain: 1.5, supervisor: shipped.supervisor, ..changed }, shipped);
    }
}
