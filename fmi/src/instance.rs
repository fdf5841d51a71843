//! One FMU instance of a [`Model`], apart from the C ABI: the FMI state machine, the
//! variable values, the model and the state snapshots. `fmi2` and `fmi3` only
//! translate C calls into calls of this type (the way the Modelica Reference-FMUs
//! keep one shared glue apart from each model's equations).
//!
//! Wrong calls (wrong state, unknown value reference, type mismatch, NaN or
//! out-of-range parameters) return an error status with a log message and leave
//! everything as it was. An input takes any value, NaN included: what it means is
//! the model's business (the controller rejects a NaN measurement at its next
//! action, as in process). An error inside the model puts the instance in the Error
//! state, from which only reset, get, set-state and free are allowed.

use std::ffi::CString;
use std::path::PathBuf;

use qlmpvic_control::io::{Reader, Writer};

use crate::model::{time_tolerance, Model};
use crate::variables::{Causality, Type, Value, Values, Variability};

/// Status codes, numerically the same in FMI 2.0 and 3.0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i32)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
}

/// The log categories, as the model descriptions declare them: events (training,
/// weights loaded) are off unless logging is on; warnings and errors are on from
/// instantiation (FMI 2.0 section 2.1.5; FMI 3.0 section 2.4.1).
pub const LOG_CATEGORIES: [&str; 3] = ["logEvents", "logStatusWarning", "logStatusError"];

/// A refused or failed call: the status to return and the message to log.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    pub status: Status,
    pub message: String,
}

pub type Outcome<T> = Result<T, Failure>;

/// The longest communication step taken [s]: an hour, 21600 control periods and 3.6e6
/// plant steps at 1 kHz. A longer one is a master's mistake (1e9 s would run for days)
/// and is refused with fmiError instead of hanging the host.
pub const MAX_STEP: f64 = 3600.0;

fn error<T>(message: impl Into<String>) -> Outcome<T> {
    Err(Failure { status: Status::Error, message: message.into() })
}

/// The FMI co-simulation states (FMI 3 names; FMI 2's stepComplete is `Step`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Instantiated = 0,
    Initialization = 1,
    Step = 2,
    Terminated = 3,
    Error = 4,
}

impl Mode {
    fn from_u8(v: u8) -> Option<Mode> {
        [Mode::Instantiated, Mode::Initialization, Mode::Step, Mode::Terminated, Mode::Error].into_iter().find(|m| *m as u8 == v)
    }
}

/// Logging sink: (status, category, message).
pub type Logger = Box<dyn Fn(Status, &str, &str)>;

pub struct Instance<M: Model> {
    pub name: String,
    resources: Option<PathBuf>,
    pub mode: Mode,
    values: Values<M::Field>,
    model: Option<M>,
    start_time: f64,
    time: f64,
    /// Strings handed out by get_string live here until the next call for the same variable.
    strings: Vec<CString>,
    logger: Logger,
    /// Which of [`LOG_CATEGORIES`] are logged.
    logging: [bool; 3],
    /// FMU states handed out (addresses of boxed snapshots), so a stale or foreign
    /// pointer given back is refused instead of dereferenced.
    pub states: std::collections::HashSet<usize>,
}

impl<M: Model> Instance<M> {
    pub fn new(name: &str, resources: Option<PathBuf>, logger: Logger, logging_on: bool) -> Self {
        Instance {
            name: name.to_string(),
            resources,
            mode: Mode::Instantiated,
            values: M::start_values(),
            model: None,
            start_time: 0.0,
            time: 0.0,
            strings: M::VARIABLES.iter().map(|_| CString::default()).collect(),
            logger,
            logging: [logging_on, true, true],
            states: Default::default(),
        }
    }

    /// A silent instance of the same name and resources (to check a state on).
    pub fn probe(&self) -> Self {
        Instance::new(&self.name, self.resources.clone(), Box::new(|_, _, _| {}), false)
    }

    pub fn log(&self, status: Status, message: &str) {
        let k = match status {
            Status::Ok => 0,
            Status::Warning => 1,
            _ => 2,
        };
        if self.logging[k] {
            (self.logger)(status, LOG_CATEGORIES[k], message);
        }
    }

    /// fmiXSetDebugLogging: `on` for the named categories, or all of them when none is named.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Outcome<()> {
        if categories.is_empty() {
            self.logging = [on; 3];
        }
        for c in categories {
            let Some(k) = LOG_CATEGORIES.iter().position(|d| d == c) else {
                return Err(Failure { status: Status::Error, message: format!("unknown log category {c:?}; this FMU has {}", LOG_CATEGORIES.join(", ")) });
            };
            self.logging[k] = on;
        }
        Ok(())
    }

    /// Logs a failure and gives back its status; an Error from inside the model
    /// (not a refused call) is also where the instance goes to the Error state.
    pub fn report(&self, f: &Failure) -> Status {
        self.log(f.status, &format!("{}: {}", self.name, f.message));
        f.status
    }

    fn require(&self, allowed: &[Mode], what: &str) -> Outcome<()> {
        if allowed.contains(&self.mode) {
            Ok(())
        } else {
            error(format!("{what} is not allowed in the {:?} state", self.mode))
        }
    }

    /// The values of every variable.
    pub fn values(&self) -> &Values<M::Field> {
        &self.values
    }

    /// The current communication time.
    pub fn time(&self) -> f64 {
        self.time
    }

    // ---- values -------------------------------------------------------------

    fn variable(&self, vr: u32, ty: Type) -> Outcome<usize> {
        let Some(i) = self.values.index_of(vr) else {
            return error(format!("unknown value reference {vr}"));
        };
        let v = &M::VARIABLES[i];
        if v.ty != ty {
            return error(format!("value reference {vr} ({}) is a {:?}, not a {ty:?}", v.name, v.ty));
        }
        Ok(i)
    }

    pub fn get(&mut self, vr: u32, ty: Type) -> Outcome<Value> {
        self.require(&[Mode::Initialization, Mode::Step, Mode::Terminated, Mode::Error], "getting a value")?;
        let i = self.variable(vr, ty)?;
        if self.mode == Mode::Initialization && M::VARIABLES[i].causality == Causality::Output {
            M::preview(&mut self.values);
        }
        if M::VARIABLES[i].causality == Causality::Independent {
            return Ok(Value::Real(self.time));
        }
        Ok(self.values.values[i].clone())
    }

    /// A C string of variable `vr`, valid until the next get of the same variable.
    pub fn get_string(&mut self, vr: u32) -> Outcome<*const std::ffi::c_char> {
        let Value::String(s) = self.get(vr, Type::String)? else { unreachable!("checked type") };
        let i = self.values.index_of(vr).expect("checked reference");
        self.strings[i] = CString::new(s.replace('\0', "")).unwrap_or_default();
        Ok(self.strings[i].as_ptr())
    }

    /// Sets several values at once: all are checked first, so a refused call sets none.
    pub fn set_many(&mut self, items: Vec<(u32, Value)>) -> Outcome<()> {
        for (vr, v) in &items {
            self.check_set(*vr, v)?;
        }
        for (vr, v) in items {
            let i = self.values.index_of(vr).expect("checked reference");
            if let (Causality::Parameter, Some(m)) = (M::VARIABLES[i].causality, self.model.as_mut()) {
                m.tune(M::VARIABLES[i].field, &v);
            }
            self.values.values[i] = v;
        }
        Ok(())
    }

    fn check_set(&self, vr: u32, value: &Value) -> Outcome<()> {
        let i = self.variable(vr, value.ty())?;
        let v = M::VARIABLES[i];
        match (v.causality, v.variability) {
            (Causality::Output | Causality::Independent, _) => return error(format!("{} is an {:?} variable and cannot be set", v.name, v.causality)),
            (Causality::Parameter, Variability::Fixed) => {
                self.require(&[Mode::Instantiated, Mode::Initialization], &format!("setting the fixed parameter {}", v.name))?
            }
            _ => self.require(&[Mode::Instantiated, Mode::Initialization, Mode::Step], &format!("setting {}", v.name))?,
        }
        let number = match value {
            Value::Real(r) => Some(*r),
            Value::Integer(n) => Some(*n as f64),
            _ => None,
        };
        if let (Some(x), false) = (number, v.causality == Causality::Input) {
            if !x.is_finite() {
                return error(format!("{} = {x} is not a finite number; value not taken", v.name));
            }
            if v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m) {
                return error(format!("{} = {x} is outside [{:?}, {:?}]; value not taken", v.name, v.min, v.max));
            }
        }
        Ok(())
    }

    // ---- state machine ------------------------------------------------------

    /// FMI 2 setupExperiment / the start time of FMI 3 enterInitializationMode.
    pub fn set_start_time(&mut self, start: f64) -> Outcome<()> {
        self.require(&[Mode::Instantiated], "setting up the experiment")?;
        if !start.is_finite() {
            return error(format!("start time {start} is not finite"));
        }
        self.start_time = start;
        self.time = start;
        Ok(())
    }

    fn transition(&mut self, from: Mode, to: Mode, what: &str) -> Outcome<()> {
        self.require(&[from], what)?;
        self.mode = to;
        Ok(())
    }

    pub fn enter_initialization(&mut self) -> Outcome<()> {
        self.transition(Mode::Instantiated, Mode::Initialization, "entering initialization mode")
    }

    pub fn exit_initialization(&mut self) -> Outcome<()> {
        self.require(&[Mode::Initialization], "exiting initialization mode")?;
        let log = |m: &str| self.log(Status::Ok, &format!("{}: {m}", self.name));
        let model = M::build(&self.values, self.resources.as_deref(), &log).or_else(error)?;
        self.model = Some(model);
        self.time = self.start_time;
        M::preview(&mut self.values);
        self.mode = Mode::Step;
        Ok(())
    }

    /// Advances the model over the communication step [t, t + h).
    pub fn do_step(&mut self, t: f64, h: f64) -> Outcome<()> {
        self.require(&[Mode::Step], "doStep")?;
        if !(h > 0.0 && h.is_finite() && t.is_finite()) {
            return error(format!("doStep({t}, {h}): the step size must be positive and finite"));
        }
        if h > MAX_STEP {
            return error(format!("doStep({t}, {h}): a step over {MAX_STEP} s is refused (split it: one call would not return for hours)"));
        }
        if (t - self.time).abs() > time_tolerance(t) {
            return error(format!("doStep at t = {t}, but the instance is at t = {}", self.time));
        }
        let Some(m) = self.model.as_mut() else {
            return error("no model in step mode");
        };
        m.step(&mut self.values, self.start_time, t, t + h).or_else(error)?;
        self.time = t + h;
        Ok(())
    }

    pub fn terminate(&mut self) -> Outcome<()> {
        self.transition(Mode::Step, Mode::Terminated, "terminate")
    }

    /// Back to the state right after instantiation, start values included.
    pub fn reset(&mut self) {
        self.mode = Mode::Instantiated;
        self.values = M::start_values();
        self.model = None;
        self.start_time = 0.0;
        self.time = 0.0;
    }

    /// A call failed inside the model: only reset, get, set-state and free remain.
    pub fn fail(&mut self) {
        self.mode = Mode::Error;
    }

    // ---- state snapshots -----------------------------------------------------

    /// The whole instance state as bytes (format "QFMU" v2: token, mode, times,
    /// values, then the model's own state, see [`Model::save`]).
    pub fn save_state(&mut self) -> Outcome<Vec<u8>> {
        self.require(&[Mode::Instantiated, Mode::Initialization, Mode::Step, Mode::Terminated], "getting the FMU state")?;
        let mut w = Writer::default();
        w.tag(b"QFMU");
        w.u32(2);
        let tok = M::token();
        w.u64(tok.len() as u64);
        for b in tok.bytes() {
            w.u8(b);
        }
        w.u8(self.mode as u8);
        for t in [self.start_time, self.time] {
            w.f64(t);
        }
        for v in &self.values.values {
            match v {
                Value::Real(r) => w.f64(*r),
                Value::Integer(i) => w.u64(*i as i64 as u64),
                Value::Boolean(b) => w.bool(*b),
                Value::String(s) => {
                    w.u64(s.len() as u64);
                    s.bytes().for_each(|b| w.u8(b));
                }
            }
        }
        let state = self.model.as_mut().map(|m| m.save()).unwrap_or_default();
        w.bool(self.model.is_some());
        w.u64(state.len() as u64);
        let mut bytes = w.into_bytes();
        bytes.extend_from_slice(&state);
        Ok(bytes)
    }

    fn read_string(r: &mut Reader, max: usize) -> Result<String, String> {
        let n = r.u64()? as usize;
        if n > max {
            return Err(format!("string of {n} bytes is too long"));
        }
        let bytes = (0..n).map(|_| r.u8()).collect::<Result<Vec<u8>, String>>()?;
        String::from_utf8(bytes).map_err(|_| "string is not UTF-8".to_string())
    }

    /// Restores a state from [`Instance::save_state`] of an instance of the same FMU.
    /// On error nothing changes.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Outcome<()> {
        self.parse_state(bytes).or_else(|e| error(format!("FMU state refused: {e}")))
    }

    fn parse_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let mut r = Reader::new(bytes);
        r.expect_tag(b"QFMU")?;
        if r.u32()? != 2 {
            return Err("unknown state version".into());
        }
        if Self::read_string(&mut r, 256)? != M::token() {
            return Err("the state was saved by another build of this FMU".into());
        }
        let mode = Mode::from_u8(r.u8()?).ok_or("bad mode")?;
        let (start_time, time) = (r.f64()?, r.f64()?);
        let mut values = Vec::with_capacity(M::VARIABLES.len());
        for v in M::VARIABLES {
            values.push(match v.ty {
                Type::Real => Value::Real(r.f64()?),
                Type::Integer => Value::Integer(r.u64()? as i64 as i32),
                Type::Boolean => Value::Boolean(r.bool()?),
                Type::String => Value::String(Self::read_string(&mut r, 1 << 16)?),
            });
        }
        let values = Values { table: M::VARIABLES, values };
        let has_model = r.bool()?;
        let n = r.u64()? as usize;
        let rest = r.rest();
        if rest.len() != n || has_model != (n > 0) {
            return Err("model state length does not match".into());
        }
        let model = if has_model { Some(M::load(&values, self.resources.as_deref(), rest)?) } else { None };
        self.values = values;
        self.model = model;
        self.mode = mode;
        self.start_time = start_time;
        self.time = time;
        Ok(())
    }
}
