//! The Panda lift as a plant FMU: the rapier Panda closed loop of `qlmpvic run --plant
//! panda` (admittance at 1 kHz, IK, the scripted human's force on the hand, the force
//! sensor, the walls) along the one axis its scene controls, with the impedance of that
//! axis as the FMU's inputs. The URDF and the scenes travel in the FMU's resources/
//! folder (`panda/panda.urdf`, `scenes/*.toml`).
//!
//! The inputs apply from the start of each communication step, as in the lab plant (the
//! loop reads its controller slot every physics step, so a controller FMU decides its
//! own instants, as `qlmpvic run`'s controller does at 1/6 s); the outputs are those of
//! the last physics step of each communication step. A reflex stop of the arm is an
//! error of the step. States replay the loop from its start (`crate::plant::Commands`):
//! restoring a state of t seconds costs a run of t seconds.

use std::path::Path;
use std::sync::{Arc, Mutex};

use qlmpvic_control::{Action, ControllerStats, HighLevelController, Measurement};
use qlmpvic_sim::panda::closed_loop::ClosedLoop;
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::plant::RunOptions;

use crate::model::{instants_before, Model, ModelInfo};
pub use crate::plant::Field;
use crate::plant::{preview_at, shared_start, subject_of, Commands};
use crate::variables::{Value, Values, Variable};

/// Every variable, value references ascending (those of the lab plant, without its
/// physics step and wall stiffness).
pub const VARIABLES: &[Variable<Field>] = crate::plant_variables!("A one-axis scene in resources/scenes (lift, sealing-gun)",);

/// The controller of the loop's axis: whatever impedance the FMU's inputs hold, read at
/// every physics step (its period is the step).
struct Relay(Arc<Mutex<Action>>, f64);

impl HighLevelController for Relay {
    fn name(&self) -> &'static str {
        "fmu-inputs"
    }
    fn control_period(&self) -> f64 {
        self.1
    }
    fn act(&mut self, _z: Measurement) -> Action {
        *self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
    fn set_learning(&mut self, _on: bool) {}
    fn stats(&self) -> ControllerStats {
        ControllerStats::default()
    }
}

type Loop = ClosedLoop<Vec<Box<dyn HighLevelController>>>;

/// The Panda plant FMU's model.
pub struct PandaPlantModel {
    lp: Loop,
    axis: usize,
    dt: f64,
    relay: Arc<Mutex<Action>>,
    commands: Commands,
}

impl PandaPlantModel {
    fn new(values: &Values<Field>, resources: Option<&Path>) -> Result<Self, String> {
        let assets = resources.ok_or("the master gave no resource location (the URDF and scenes are there)")?;
        let name = values.string(Field::Scene);
        if name.contains(['/', '\\']) || name.ends_with(".toml") {
            return Err(format!("scene '{name}': a scene name of resources/scenes, not a path"));
        }
        let scene = PandaScene::load(assets, name)?;
        let axes = scene.axis_indices()?;
        let [axis] = axes[..] else {
            return Err(format!("scene {name} controls {} axes; this FMU takes one axis's impedance", axes.len()));
        };
        let opts = RunOptions {
            seconds: 0.0,
            seed: values.count(Field::Seed),
            // The task's arm values win where the scene sets them, as in `qlmpvic run`.
            subject: scene.task_subject(subject_of(values)),
            vary_subject: values.boolean(Field::SampleSubject),
            trace_every: 1000,
            ..RunOptions::default()
        };
        let imp = qlmpvic_control::AxisImpedance::default();
        let initial = Action { setpoint: scene.start.position[axis], damping_ratio: imp.damping_ratio, stiffness: imp.stiffness };
        let relay = Arc::new(Mutex::new(initial));
        let lp = ClosedLoop::new(assets, &scene, &opts, vec![Box::new(Relay(relay.clone(), opts.dt)) as Box<dyn HighLevelController>])?;
        Ok(PandaPlantModel { lp, axis, dt: opts.dt, relay, commands: Commands::new(initial) })
    }

    /// Physics steps until `n` have been taken under `u`; the largest wall violation.
    fn run_to(lp: &mut Loop, relay: &Mutex<Action>, n: u64, u: &Action) -> Result<f64, String> {
        *relay.lock().unwrap_or_else(|p| p.into_inner()) = *u;
        let mut violation = 0.0f64;
        while lp.steps_taken() < n {
            lp.step()?;
            violation = violation.max(lp.measured(0).1);
        }
        Ok(violation)
    }
}

impl Model for PandaPlantModel {
    type Field = Field;
    const INFO: ModelInfo = ModelInfo {
        identifier: "qlmpvic_panda",
        name: "qlmpvic Panda lift",
        description: "A Franka Emika Panda (rapier multibody, position motors, gravity compensation) under a 6-DoF \
admittance at 1 kHz, guided by a scripted human along one axis (the lift scene of Q-LMPVIC, Roveda, Testa et al., \
AI 2022): that axis's impedance [setpoint, damping_ratio, stiffness] in, measured [x, xdot, f_h] and the truth out",
        stop_time: 120.0,
        step_size: 1.0 / 60.0,
    };
    const VARIABLES: &'static [Variable<Field>] = VARIABLES;

    fn start_values() -> Values<Field> {
        let start = 0.32;
        let values = VARIABLES
            .iter()
            .map(|v| match v.field {
                Field::Scene => Value::String("lift".into()),
                f => shared_start(f, start).expect("a shared variable"),
            })
            .collect();
        Values { table: VARIABLES, values }
    }

    /// At rest at the setpoint input (the scene's start by default).
    fn preview(values: &mut Values<Field>) {
        preview_at(values, values.real(Field::Setpoint));
    }

    fn build(values: &Values<Field>, resources: Option<&Path>, log: &dyn Fn(&str)) -> Result<Self, String> {
        let m = Self::new(values, resources)?;
        log(&format!("loaded the Panda and scene {}", values.string(Field::Scene)));
        Ok(m)
    }

    fn step(&mut self, values: &mut Values<Field>, start: f64, _t: f64, end: f64) -> Result<(), String> {
        self.commands.take(values, self.lp.steps_taken());
        let violation = Self::run_to(&mut self.lp, &self.relay, instants_before(start, self.dt, end), &self.commands.held)?;
        let ([x, xdot, f_s, f_h, x_h], _) = self.lp.measured(self.axis);
        for (f, v) in [(Field::X, x), (Field::Xdot, xdot), (Field::Fh, f_s), (Field::FhTrue, f_h), (Field::Xh, x_h), (Field::WallViolation, violation)] {
            values.set(f, Value::Real(v));
        }
        values.set(Field::RefusedInputs, Value::count(self.commands.refused));
        Ok(())
    }

    fn save(&mut self) -> Vec<u8> {
        self.commands.to_bytes(self.lp.steps_taken())
    }

    /// Replays the loop from its start through the saved impedance changes.
    fn load(values: &Values<Field>, resources: Option<&Path>, bytes: &[u8]) -> Result<Self, String> {
        let mut m = Self::new(values, resources)?;
        let (steps, mut commands) = Commands::read(bytes, m.commands.held)?;
        let (lp, relay) = (&mut m.lp, &m.relay);
        commands.replay(steps, |k, u| Self::run_to(lp, relay, k, u).map(|_| ()))?;
        m.commands = commands;
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assets() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    #[test]
    fn table_is_consistent() {
        crate::variables::check_table(VARIABLES, &PandaPlantModel::start_values().values).unwrap();
    }

    /// Pushed by the scripted human with a held impedance, the arm rises; a state saved
    /// at 3 s and restored into a new model continues bit for bit.
    #[test]
    fn the_arm_follows_the_human_and_a_restored_state_continues_bit_for_bit() {
        let mut values = PandaPlantModel::start_values();
        let mut m = PandaPlantModel::build(&values, Some(&assets()), &|_| {}).unwrap();
        let go = |m: &mut PandaPlantModel, values: &mut Values<Field>, k: usize| {
            let t = k as f64 * 0.05;
            let x = values.real(Field::X);
            let f = values.real(Field::Fh);
            values.set(Field::Setpoint, Value::Real((x + 0.1 * f / 500.0).clamp(0.3, 0.7)));
            m.step(values, 0.0, t, t + 0.05).unwrap();
            (values.real(Field::X), values.real(Field::FhTrue))
        };
        for k in 0..60 {
            go(&mut m, &mut values, k);
        }
        assert!(values.real(Field::X) > 0.4, "the arm did not rise: x = {}", values.real(Field::X));
        let bytes = m.save();
        let mut restored = PandaPlantModel::load(&values, Some(&assets()), &bytes).unwrap();
        let mut v2 = values.clone();
        let a: Vec<_> = (60..80).map(|k| go(&mut m, &mut values, k)).collect();
        let b: Vec<_> = (60..80).map(|k| go(&mut restored, &mut v2, k)).collect();
        assert_eq!(a, b);
        assert!(PandaPlantModel::build(&values, None, &|_| {}).err().is_some_and(|e| e.contains("resource")));
    }
}
