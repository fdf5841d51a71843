//! What the plant FMUs (the lab, the Panda) share: one variable vocabulary (the
//! impedance in, the measured and true interaction out, the subject as parameters)
//! and the impedance commands they take, held between changes and recorded so that
//! an FMU state restores by replaying the plant from its start, which is exact
//! because a plant is deterministic given its parameters and inputs.

use qlmpvic_control::io::{Reader, Writer};
use qlmpvic_control::{Action, AxisImpedance};
use qlmpvic_sim::human::Subject;

use crate::variables::{Causality, Type, Value, Values, Variability, Variable};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    Time,
    // inputs: the impedance the controller commands
    Setpoint,
    DampingRatio,
    Stiffness,
    // outputs
    X,
    Xdot,
    Fh,
    FhTrue,
    Xh,
    WallViolation,
    RefusedInputs,
    // parameters
    Scene,
    Seed,
    SampleSubject,
    HumanStiffness,
    HumanDamping,
    HumanMass,
    ReactionDelay,
    IntrinsicShare,
    FatiguePerMin,
    Tempo,
    DwellScale,
    PhysicsStep,
    WallStiffness,
}

pub(crate) const fn var(
    field: Field,
    vr: u32,
    name: &'static str,
    ty: Type,
    causality: Causality,
    unit: &'static str,
    range: (Option<f64>, Option<f64>),
    description: &'static str,
) -> Variable<Field> {
    let variability = match (causality, ty) {
        (Causality::Parameter, _) => Variability::Fixed,
        (_, Type::Real) => Variability::Continuous,
        _ => Variability::Discrete,
    };
    Variable { name, vr, ty, causality, variability, unit, min: range.0, max: range.1, field, description }
}

/// The subject the parameters describe (before `sample_subject`'s draw).
pub(crate) fn subject_of(values: &Values<Field>) -> Subject {
    Subject {
        stiffness: values.real(Field::HumanStiffness),
        damping: values.real(Field::HumanDamping),
        mass: values.real(Field::HumanMass),
        reaction_delay: values.real(Field::ReactionDelay),
        intrinsic_share: values.real(Field::IntrinsicShare),
        fatigue_per_min: values.real(Field::FatiguePerMin),
        tempo: values.real(Field::Tempo),
        dwell_scale: values.real(Field::DwellScale),
    }
}

/// The start value of a variable every plant shares (impedance inputs, measured and
/// true outputs, subject); `None` for the others.
pub(crate) fn shared_start(field: Field, start: f64) -> Option<Value> {
    let (s, imp) = (Subject::default(), AxisImpedance::default());
    Some(match field {
        Field::Time | Field::Xdot | Field::Fh | Field::FhTrue | Field::WallViolation => Value::Real(0.0),
        Field::Setpoint | Field::X | Field::Xh => Value::Real(start),
        Field::DampingRatio => Value::Real(imp.damping_ratio),
        Field::Stiffness => Value::Real(imp.stiffness),
        Field::RefusedInputs | Field::Seed => Value::Integer(0),
        Field::SampleSubject => Value::Boolean(true),
        Field::HumanStiffness => Value::Real(s.stiffness),
        Field::HumanDamping => Value::Real(s.damping),
        Field::HumanMass => Value::Real(s.mass),
        Field::ReactionDelay => Value::Real(s.reaction_delay),
        Field::IntrinsicShare => Value::Real(s.intrinsic_share),
        Field::FatiguePerMin => Value::Real(s.fatigue_per_min),
        Field::Tempo => Value::Real(s.tempo),
        Field::DwellScale => Value::Real(s.dwell_scale),
        _ => return None,
    })
}

/// The impedance a plant applies: the last valid command of its inputs.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Commands {
    pub held: Action,
    /// (physics step, impedance) at every change.
    pub changes: Vec<(u64, Action)>,
    /// Communication steps whose inputs were not usable.
    pub refused: u64,
}

impl Commands {
    pub fn new(held: Action) -> Self {
        Commands { held, changes: Vec::new(), refused: 0 }
    }

    /// Takes the inputs at physics step `step`: a change is recorded, a non-finite or
    /// non-positive command is counted and the last one held.
    pub fn take(&mut self, values: &Values<Field>, step: u64) {
        let u = Action { setpoint: values.real(Field::Setpoint), damping_ratio: values.real(Field::DampingRatio), stiffness: values.real(Field::Stiffness) };
        let usable = u.setpoint.is_finite() && u.damping_ratio.is_finite() && u.damping_ratio > 0.0 && u.stiffness.is_finite() && u.stiffness > 0.0;
        if !usable {
            self.refused += 1;
        } else if u != self.held {
            self.held = u;
            self.changes.push((step, u));
        }
    }

    /// Steps taken, refused inputs, then every change.
    pub fn write(&self, w: &mut Writer, steps: u64) {
        w.u64(steps);
        w.u64(self.refused);
        w.u64(self.changes.len() as u64);
        for (k, u) in &self.changes {
            w.u64(*k);
            for v in [u.setpoint, u.damping_ratio, u.stiffness] {
                w.f64(v);
            }
        }
    }

    /// (steps taken, the commands) from `write`'s bytes; `initial` is the command
    /// before the first change.
    pub fn read(bytes: &[u8], initial: Action) -> Result<(u64, Self), String> {
        let mut r = Reader::new(bytes);
        let (steps, refused, n) = (r.u64()?, r.u64()?, r.u64()? as usize);
        if n > bytes.len() / 32 {
            return Err("impedance change count does not match the state's length".into());
        }
        let mut changes = Vec::with_capacity(n);
        for _ in 0..n {
            let k = r.u64()?;
            changes.push((k, Action { setpoint: r.f64()?, damping_ratio: r.f64()?, stiffness: r.f64()? }));
        }
        if changes.windows(2).any(|w| w[0].0 > w[1].0) || changes.last().is_some_and(|c| c.0 > steps) {
            return Err("impedance changes out of order".into());
        }
        if !r.at_end() {
            return Err("trailing bytes after the impedance changes".into());
        }
        Ok((steps, Commands { held: initial, changes, refused }))
    }

    /// Replays: `run_to(k, held)` for each change, then to `steps`.
    pub fn replay(&mut self, steps: u64, mut run_to: impl FnMut(u64, &Action) -> Result<(), String>) -> Result<(), String> {
        for i in 0..self.changes.len() {
            let (k, u) = self.changes[i];
            run_to(k, &self.held)?;
            self.held = u;
        }
        run_to(steps, &self.held)
    }
}
