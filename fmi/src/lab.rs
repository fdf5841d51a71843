//! The 1-DoF pHRC lab as a plant FMU ([`qlmpvic_sim::lab::LabPlant`]: admittance of
//! eq. 1-2, the scripted human, the force sensor, the walls), stepped at its physics
//! step (1 kHz) inside any communication step.
//!
//! Inputs: the impedance [setpoint, damping_ratio, stiffness]; a non-finite or
//! non-positive one is not applied (the last valid one is held and counted). Outputs
//! at the end of each communication step: the measured x, xdot and sensed f_h (what a
//! controller sees; the force is the last physics step's reading), and the truth:
//! f_h_true, the intent x_h, and the largest wall violation over the step.
//!
//! FMU states hold the physics steps taken and every impedance change: restoring one
//! replays the plant from its start (`crate::plant::Commands`).

use std::path::Path;

use qlmpvic_control::Action;
use qlmpvic_sim::lab::{initial_action, LabPlant, LabScene};
use qlmpvic_sim::plant::RunOptions;

use crate::model::{instants_before, Model, ModelInfo};
pub use crate::plant::Field;
use crate::plant::{preview_at, shared_start, subject_of, Commands};
use crate::variables::{var, Causality, Type, Value, Values, Variable};

/// Every variable, value references ascending.
pub const VARIABLES: &[Variable<Field>] = crate::plant_variables!(
    "Lab task (lift: up-and-down between walls at 0.3 and 0.7 m)",
    var(Field::PhysicsStep, 111, "physics_step", Type::Real, Causality::Parameter, "s", (Some(1e-5), Some(1e-2)), "Physics step inside a communication step"),
    var(Field::WallStiffness, 112, "wall_stiffness", Type::Real, Causality::Parameter, "N/m", (Some(1.0), Some(1e7)), "Stiffness of the virtual walls"),
);

/// The run's options as the parameters describe them.
fn options_of(values: &Values<Field>) -> RunOptions {
    let d = RunOptions::default();
    RunOptions {
        seed: values.count(Field::Seed),
        subject: subject_of(values),
        vary_subject: values.boolean(Field::SampleSubject),
        dt: values.real(Field::PhysicsStep),
        ..d
    }
}

/// The plant FMU's model.
pub struct LabPlantModel {
    plant: LabPlant,
    dt: f64,
    commands: Commands,
}

impl LabPlantModel {
    fn new(values: &Values<Field>) -> Result<Self, String> {
        let scene = LabScene { wall_stiffness: values.real(Field::WallStiffness), ..LabScene::by_name(values.string(Field::Scene))? };
        let opts = options_of(values);
        Ok(LabPlantModel { plant: LabPlant::new(&scene, &opts), dt: opts.dt, commands: Commands::new(initial_action(&scene)) })
    }

    /// Physics steps until `n` have been taken; the largest wall violation seen.
    fn run_to(plant: &mut LabPlant, n: u64, u: &Action) -> (Option<qlmpvic_sim::metrics::TraceRow>, f64) {
        let (mut last, mut violation) = (None, 0.0f64);
        while plant.steps < n {
            let s = plant.sense();
            plant.advance(&s, u);
            violation = violation.max(plant.wall_violation());
            last = Some(s);
        }
        (last, violation)
    }
}

impl Model for LabPlantModel {
    type Field = Field;
    const INFO: ModelInfo = ModelInfo {
        identifier: "qlmpvic_lab",
        name: "qlmpvic pHRC lab",
        description: "The 1-DoF physical human-robot collaboration lab of Q-LMPVIC (Roveda, Testa et al., AI 2022): \
admittance-controlled axis (eq. 1-2), scripted human with arm impedance and reaction delay, force sensor, virtual walls; \
impedance [setpoint, damping_ratio, stiffness] in, measured [x, xdot, f_h] and the truth out",
        stop_time: 120.0,
        step_size: 1.0 / 60.0,
    };
    const VARIABLES: &'static [Variable<Field>] = VARIABLES;

    fn start_values() -> Values<Field> {
        let (scene, opts) = (LabScene::lift(), RunOptions::default());
        let values = VARIABLES
            .iter()
            .map(|v| match v.field {
                Field::Scene => Value::String(scene.name.clone()),
                Field::PhysicsStep => Value::Real(opts.dt),
                Field::WallStiffness => Value::Real(scene.wall_stiffness),
                f => shared_start(f, scene.start).expect("a shared variable"),
            })
            .collect();
        Values { table: VARIABLES, values }
    }

    /// At rest at the scene's start.
    fn preview(values: &mut Values<Field>) {
        preview_at(values, LabScene::by_name(values.string(Field::Scene)).map(|s| s.start).unwrap_or(f64::NAN));
    }

    fn build(values: &Values<Field>, _resources: Option<&Path>, _log: &dyn Fn(&str)) -> Result<Self, String> {
        Self::new(values)
    }

    fn step(&mut self, values: &mut Values<Field>, start: f64, _t: f64, end: f64) -> Result<(), String> {
        self.commands.take(values, self.plant.steps);
        let (last, violation) = Self::run_to(&mut self.plant, instants_before(start, self.dt, end), &self.commands.held);
        if let Some(s) = last {
            values.set(Field::Fh, Value::Real(s.f_sensed));
            values.set(Field::FhTrue, Value::Real(s.f_h));
            values.set(Field::Xh, Value::Real(s.x_h));
        }
        values.set(Field::X, Value::Real(self.plant.x));
        values.set(Field::Xdot, Value::Real(self.plant.xdot));
        values.set(Field::WallViolation, Value::Real(violation));
        values.set(Field::RefusedInputs, Value::count(self.commands.refused));
        Ok(())
    }

    /// Physics steps taken, refused inputs, then every impedance change.
    fn save(&mut self) -> Vec<u8> {
        self.commands.to_bytes(self.plant.steps)
    }

    /// Replays the plant from its start through the saved impedance changes.
    fn load(values: &Values<Field>, _resources: Option<&Path>, bytes: &[u8]) -> Result<Self, String> {
        let mut m = Self::new(values)?;
        let (steps, mut commands) = Commands::read(bytes, m.commands.held)?;
        let plant = &mut m.plant;
        commands.replay(steps, |k, u| {
            Self::run_to(plant, k, u);
            Ok(())
        })?;
        m.commands = commands;
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use qlmpvic_control::{FixedImpedance, HighLevelController, Measurement};

    #[test]
    fn table_is_consistent() {
        crate::variables::check_table(VARIABLES, &LabPlantModel::start_values().values).unwrap();
    }

    /// The plant model driven at the control period with the controller acting on its
    /// outputs is `lab::simulate` up to the force sensor's one-step lag.
    #[test]
    fn stepping_the_model_follows_the_lab_run() {
        let scene = LabScene::lift();
        let mut values = LabPlantModel::start_values();
        values.set(Field::Seed, Value::Integer(3));
        let mut m = LabPlantModel::build(&values, None, &|_| {}).unwrap();
        let cfg = scene.controller_config(3).base;
        let mut c = FixedImpedance::new(cfg.clone());
        let period = cfg.control_period;
        let (mut t, mut sum, mut n) = (0.0, 0.0, 0);
        for _ in 0..(30.0 / period) as usize {
            let u = c.act(Measurement::new(values.real(Field::Xdot), values.real(Field::X), values.real(Field::Fh)));
            values.set(Field::Setpoint, Value::Real(u.setpoint));
            values.set(Field::DampingRatio, Value::Real(u.damping_ratio));
            values.set(Field::Stiffness, Value::Real(u.stiffness));
            m.step(&mut values, 0.0, t, t + period).unwrap();
            t += period;
            sum += values.real(Field::FhTrue).powi(2);
            n += 1;
        }
        let rms = (sum / n as f64).sqrt();
        let opts = RunOptions { seconds: 30.0, seed: 3, ..RunOptions::default() };
        let out = qlmpvic_sim::lab::simulate(&scene, &opts, &mut FixedImpedance::new(cfg), &mut |_| {});
        let rel = (rms / out.metrics.rms_force_n - 1.0).abs();
        assert!(rel < 0.05, "FMU model {rms:.3} N vs lab run {:.3} N", out.metrics.rms_force_n);
        assert_eq!(m.plant.steps, 30_000);
    }

    #[test]
    fn a_restored_state_continues_bit_for_bit() {
        let mut values = LabPlantModel::start_values();
        let mut m = LabPlantModel::build(&values, None, &|_| {}).unwrap();
        let go = |m: &mut LabPlantModel, values: &mut Values<Field>, k: usize| {
            let t = k as f64 * 0.05;
            values.set(Field::Setpoint, Value::Real(0.32 + 0.01 * (k % 7) as f64));
            m.step(values, 0.0, t, t + 0.05).unwrap();
            (values.real(Field::X), values.real(Field::Fh))
        };
        for k in 0..40 {
            go(&mut m, &mut values, k);
        }
        let bytes = m.save();
        let mut restored = LabPlantModel::load(&values, None, &bytes).unwrap();
        let mut v2 = values.clone();
        let a: Vec<_> = (40..80).map(|k| go(&mut m, &mut values, k)).collect();
        let b: Vec<_> = (40..80).map(|k| go(&mut restored, &mut v2, k)).collect();
        assert_eq!(a, b);
        assert!(LabPlantModel::load(&values, None, &bytes[..bytes.len() - 3]).is_err());
    }
}
