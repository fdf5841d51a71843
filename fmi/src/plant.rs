//! What the plant FMUs (the lab, the Panda) share: one variable vocabulary (the
//! impedance in, the measured and true interaction out, the subject as parameters)
//! and the impedance commands they take, held between changes and recorded so that
//! an FMU state restores by replaying the plant from its start, which is exact
//! because a plant is deterministic given its parameters and inputs.

use qlmpvic_control::io::{Reader, Writer};
use qlmpvic_control::{Action, AxisImpedance};
use qlmpvic_sim::human::Subject;

use crate::variables::{Value, Values};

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

/// A plant's variable table: the shared rows (time, the impedance inputs, the measured
/// and true outputs, the scene with description `$scene`, the seed and the subject),
/// then the plant's own rows (value references above 110).
#[macro_export]
#[doc(hidden)]
macro_rules! plant_variables {
    ($scene:expr, $($own:expr),* $(,)?) => {{
        use $crate::variables::Causality::{Independent, Input, Output, Parameter};
        use $crate::variables::Type::{Boolean, Integer, Real};
        use $crate::variables::ANY;
        &[
    $crate::variables::var($crate::plant::Field::Time, 0, "time", Real, Independent, "s", ANY, "Simulation time"),
    $crate::variables::var($crate::plant::Field::Setpoint, 1, "setpoint", Real, Input, "m", ANY, "Impedance setpoint x_d (eq. 1)"),
    $crate::variables::var($crate::plant::Field::DampingRatio, 2, "damping_ratio", Real, Input, "1", ANY, "Damping ratio zeta; D = 2 zeta sqrt(K M) (eq. 2)"),
    $crate::variables::var($crate::plant::Field::Stiffness, 3, "stiffness", Real, Input, "N/m", ANY, "Impedance stiffness K (eq. 1)"),
    $crate::variables::var($crate::plant::Field::X, 10, "x", Real, Output, "m", ANY, "Measured compliant position along the axis"),
    $crate::variables::var($crate::plant::Field::Xdot, 11, "xdot", Real, Output, "m/s", ANY, "Measured compliant velocity along the axis"),
    $crate::variables::var($crate::plant::Field::Fh, 12, "f_h", Real, Output, "N", ANY, "Sensed human force (noise, 30 Hz low-pass, dead-band): what a controller sees"),
    $crate::variables::var($crate::plant::Field::FhTrue, 13, "f_h_true", Real, Output, "N", ANY, "True interaction force the human exerts"),
    $crate::variables::var($crate::plant::Field::Xh, 14, "x_h", Real, Output, "m", ANY, "The human's intended position"),
    $crate::variables::var($crate::plant::Field::WallViolation, 15, "wall_violation", Real, Output, "m", ANY, "Largest distance beyond a virtual wall over the last communication step"),
    $crate::variables::var(
        $crate::plant::Field::RefusedInputs,
        16,
        "refused_inputs",
        Integer,
        Output,
        "",
        ANY,
        "Communication steps whose impedance input was non-finite or non-positive (held)",
    ),
            $crate::variables::var($crate::plant::Field::Scene, 100, "scene", $crate::variables::Type::String, Parameter, "", ANY, $scene),
    $crate::variables::var($crate::plant::Field::Seed, 101, "seed", Integer, Parameter, "", (Some(0.0), None), "Seed of the sensor noise and, with sample_subject, of the subject"),
    $crate::variables::var(
        $crate::plant::Field::SampleSubject,
        102,
        "sample_subject",
        Boolean,
        Parameter,
        "",
        ANY,
        "Draw the subject around the parameters below from the seed, as `qlmpvic run` does",
    ),
    $crate::variables::var($crate::plant::Field::HumanStiffness, 103, "human_stiffness", Real, Parameter, "N/m", (Some(1.0), Some(1e5)), "Arm stiffness K_h (eq. 4)"),
    $crate::variables::var($crate::plant::Field::HumanDamping, 104, "human_damping", Real, Parameter, "N.s/m", (Some(0.0), Some(1e4)), "Arm damping D_h (eq. 4)"),
    $crate::variables::var($crate::plant::Field::HumanMass, 105, "human_mass", Real, Parameter, "kg", (Some(0.0), Some(100.0)), "Arm mass M_h moving with the handle"),
    $crate::variables::var($crate::plant::Field::ReactionDelay, 106, "reaction_delay", Real, Parameter, "s", (Some(0.0), Some(1.0)), "Delay of the hand's feedback"),
    $crate::variables::var($crate::plant::Field::IntrinsicShare, 107, "intrinsic_share", Real, Parameter, "1", (Some(0.0), Some(1.0)), "Share of K_h, D_h acting without the delay"),
    $crate::variables::var($crate::plant::Field::FatiguePerMin, 108, "fatigue_per_min", Real, Parameter, "1", (Some(0.0), Some(1.0)), "Fraction of K_h and D_h lost per minute of work"),
    $crate::variables::var($crate::plant::Field::Tempo, 109, "tempo", Real, Parameter, "1", (Some(0.1), Some(10.0)), "Multiplies every motion duration"),
    $crate::variables::var($crate::plant::Field::DwellScale, 110, "dwell_scale", Real, Parameter, "1", (Some(0.0), Some(10.0)), "Multiplies every dwell time"),
            $($own,)*
        ]
    }};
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

/// The outputs of a plant at rest at `x` (initialization mode).
pub(crate) fn preview_at(values: &mut Values<Field>, x: f64) {
    for (f, v) in [(Field::X, x), (Field::Xh, x), (Field::Xdot, 0.0), (Field::Fh, 0.0), (Field::FhTrue, 0.0), (Field::WallViolation, 0.0)] {
        values.set(f, Value::Real(v));
    }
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

    /// An FMU state of a plant at `steps`: steps taken, refused inputs, then every change.
    pub fn to_bytes(&self, steps: u64) -> Vec<u8> {
        let mut w = Writer::default();
        self.write(&mut w, steps);
        w.into_bytes()
    }

    fn write(&self, w: &mut Writer, steps: u64) {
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
