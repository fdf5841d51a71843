//! One FMU instance, apart from the C ABI: the FMI state machine, the variable
//! values, the controller, the communication-step logic and the state snapshots.
//! `fmi2` and `fmi3` only translate C calls into calls of this type (the way the
//! Modelica Reference-FMUs keep one shared glue apart from each model's equations).
//!
//! Step semantics (`do_step`): the controller acts at its own control period T at the
//! times t_k = t_start + k T. A communication step [t, t + h) runs every action whose
//! t_k lies in it, each on the inputs as set before the step (zero-order hold), so a
//! long step acts several times and a short one acts at most once; the outputs hold
//! their last action's value between actions. Wrong calls (wrong state, unknown value
//! reference, type mismatch, NaN or out-of-range parameters) return an error status
//! with a log message and leave everything as it was. A measurement input takes any
//! value, NaN included: it is a sensor's reading, and the controller's safety layer
//! rejects it at the next action (held command, `unsafe_input_events`), as in process.
//! An error inside the controller puts the instance in the Error state, from which
//! only reset, get, set-state and free are allowed.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use super::variables::{index_of, start_values, token, Causality, Field, Type, Value, Variability, VARIABLES};
use crate::config::{Interval, QlmpcConfig};
use crate::controller::{HighLevelController, Measurement};
use crate::io::{Reader, Writer};
use crate::qlmpc::Qlmpc;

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

pub struct Instance {
    pub name: String,
    resources: Option<PathBuf>,
    pub mode: Mode,
    values: Vec<Value>,
    controller: Option<Qlmpc>,
    start_time: f64,
    time: f64,
    /// Actions taken: the next one is due at start_time + actions * control_period.
    actions: u64,
    /// Strings handed out by get_string live here until the next call for the same variable.
    strings: Vec<CString>,
    logger: Logger,
    /// Which of [`LOG_CATEGORIES`] are logged.
    logging: [bool; 3],
    /// FMU states handed out (addresses of boxed snapshots), so a stale or foreign
    /// pointer given back is refused instead of dereferenced.
    pub states: std::collections::HashSet<usize>,
}

/// The configuration described by the parameter values in `values` (one per variable).
fn config_of(values: &[Value]) -> QlmpcConfig {
    let mut cfg = QlmpcConfig::default();
    for (v, value) in VARIABLES.iter().zip(values) {
        if v.causality == Causality::Parameter {
            v.field.set(&mut cfg, value);
        }
    }
    cfg
}

fn time_tolerance(t: f64) -> f64 {
    1e-9 * t.abs().max(1.0)
}

impl Instance {
    pub fn new(name: &str, resources: Option<PathBuf>, logger: Logger, logging_on: bool) -> Self {
        Instance {
            name: name.to_string(),
            resources,
            mode: Mode::Instantiated,
            values: start_values(),
            controller: None,
            start_time: 0.0,
            time: 0.0,
            actions: 0,
            strings: VARIABLES.iter().map(|_| CString::default()).collect(),
            logger,
            logging: [logging_on, true, true],
            states: Default::default(),
        }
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

    /// Logs a failure and gives back its status; an Error from inside the controller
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

    /// The configuration the parameters describe.
    pub fn config(&self) -> QlmpcConfig {
        config_of(&self.values)
    }

    fn value_of(&self, field: Field) -> &Value {
        let i = VARIABLES.iter().position(|v| v.field == field).expect("field in table");
        &self.values[i]
    }

    fn real(&self, field: Field) -> f64 {
        match self.value_of(field) {
            Value::Real(r) => *r,
            _ => f64::NAN,
        }
    }

    fn set_output(&mut self, field: Field, v: Value) {
        let i = VARIABLES.iter().position(|x| x.field == field).expect("field in table");
        self.values[i] = v;
    }

    /// The current communication time.
    pub fn time(&self) -> f64 {
        self.time
    }

    // ---- values -------------------------------------------------------------

    fn variable(&self, vr: u32, ty: Type) -> Outcome<usize> {
        let Some(i) = index_of(vr) else {
            return error(format!("unknown value reference {vr}"));
        };
        let v = &VARIABLES[i];
        if v.ty != ty {
            return error(format!("value reference {vr} ({}) is a {:?}, not a {ty:?}", v.name, v.ty));
        }
        Ok(i)
    }

    pub fn get(&mut self, vr: u32, ty: Type) -> Outcome<Value> {
        self.require(&[Mode::Initialization, Mode::Step, Mode::Terminated, Mode::Error], "getting a value")?;
        let i = self.variable(vr, ty)?;
        if self.mode == Mode::Initialization && VARIABLES[i].causality == Causality::Output {
            self.preview_outputs();
        }
        if VARIABLES[i].field == Field::Time {
            return Ok(Value::Real(self.time));
        }
        Ok(self.values[i].clone())
    }

    /// A C string of variable `vr`, valid until the next get of the same variable.
    pub fn get_string(&mut self, vr: u32) -> Outcome<*const std::ffi::c_char> {
        let Value::String(s) = self.get(vr, Type::String)? else { unreachable!("checked type") };
        let i = index_of(vr).expect("checked reference");
        self.strings[i] = CString::new(s.replace('\0', "")).unwrap_or_default();
        Ok(self.strings[i].as_ptr())
    }

    /// Sets several values at once: all are checked first, so a refused call sets none.
    pub fn set_many(&mut self, items: Vec<(u32, Value)>) -> Outcome<()> {
        for (vr, v) in &items {
            self.check_set(*vr, v)?;
        }
        for (vr, v) in items {
            let i = index_of(vr).expect("checked reference");
            if let (Field::Learning, Value::Boolean(on), Some(c)) = (VARIABLES[i].field, &v, self.controller.as_mut()) {
                c.set_learning(*on);
            }
            self.values[i] = v;
        }
        Ok(())
    }

    fn check_set(&self, vr: u32, value: &Value) -> Outcome<()> {
        let i = self.variable(vr, value.ty())?;
        let v = VARIABLES[i];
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

    /// Before the first action the outputs say what the controller would hold: the
    /// setpoint at the measured position (clamped), the nominal damping ratio.
    fn preview_outputs(&mut self) {
        let cfg = self.config();
        let sp = Interval::new(cfg.setpoint_bounds.lo.min(cfg.setpoint_bounds.hi), cfg.setpoint_bounds.hi);
        let x = self.real(Field::X);
        self.set_output(Field::Setpoint, Value::Real(sp.clamp(x)));
        self.set_output(Field::DampingRatio, Value::Real(cfg.damping_bounds.clamp(cfg.impedance.damping_ratio)));
    }

    fn weights_path(&self) -> Outcome<Option<PathBuf>> {
        let Value::String(w) = self.value_of(Field::WeightsFile) else { unreachable!("string parameter") };
        if w.is_empty() {
            return Ok(None);
        }
        let p = Path::new(w);
        if p.is_absolute() {
            return Ok(Some(p.to_path_buf()));
        }
        match &self.resources {
            Some(r) => Ok(Some(r.join(p))),
            None => error(format!("weights_file '{w}' is relative but the master gave no resource location")),
        }
    }

    /// Builds the controller from the parameters (and the weights file).
    fn build_controller(&self) -> Outcome<Qlmpc> {
        let cfg = self.config();
        if !(cfg.setpoint_bounds.lo < cfg.setpoint_bounds.hi) {
            return error(format!("setpoint_min {} must be below setpoint_max {}", cfg.setpoint_bounds.lo, cfg.setpoint_bounds.hi));
        }
        if !(cfg.damping_bounds.lo < cfg.damping_bounds.hi) {
            return error(format!("damping_min {} must be below damping_max {}", cfg.damping_bounds.lo, cfg.damping_bounds.hi));
        }
        if cfg.cem.elites > cfg.cem.samples {
            return error(format!("cem_elites {} exceeds cem_samples {}", cfg.cem.elites, cfg.cem.samples));
        }
        let mut c = Qlmpc::new(cfg);
        if let Some(p) = self.weights_path()? {
            let bytes = std::fs::read(&p).or_else(|e| error(format!("weights_file {}: {e}", p.display())))?;
            c.load_weights(&bytes).or_else(|e| error(format!("weights_file {}: {e}", p.display())))?;
            self.log(Status::Ok, &format!("{}: loaded weights from {}", self.name, p.display()));
        }
        Ok(c)
    }

    pub fn exit_initialization(&mut self) -> Outcome<()> {
        self.require(&[Mode::Initialization], "exiting initialization mode")?;
        let c = self.build_controller()?;
        self.controller = Some(c);
        self.actions = 0;
        self.time = self.start_time;
        self.preview_outputs();
        self.mode = Mode::Step;
        Ok(())
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Outcome<()> {
        self.require(&[Mode::Step], "doStep")?;
        if !(h > 0.0 && h.is_finite() && t.is_finite()) {
            return error(format!("doStep({t}, {h}): the step size must be positive and finite"));
        }
        if (t - self.time).abs() > time_tolerance(t) {
            return error(format!("doStep at t = {t}, but the instance is at t = {}", self.time));
        }
        let period = self.config().control_period;
        let z = Measurement::new(self.real(Field::Xdot), self.real(Field::X), self.real(Field::Fh));
        let end = t + h;
        let Some(c) = self.controller.as_mut() else {
            return error("no controller in step mode");
        };
        let mut last = None;
        while self.start_time + self.actions as f64 * period < end - time_tolerance(end) {
            last = Some(c.act(z));
            self.actions += 1;
        }
        if let Some(u) = last {
            let st = c.stats();
            let count = |n: u64| Value::Integer(n.min(i32::MAX as u64) as i32);
            self.set_output(Field::Setpoint, Value::Real(u.setpoint));
            self.set_output(Field::DampingRatio, Value::Real(u.damping_ratio));
            self.set_output(Field::SontagH1, Value::Real(st.sontag_h[0]));
            self.set_output(Field::SontagH2, Value::Real(st.sontag_h[1]));
            self.set_output(Field::PredictedFh, Value::Real(st.predicted_f_h));
            self.set_output(Field::EnsembleDisagreement, Value::Real(st.ensemble_disagreement));
            self.set_output(Field::TrainEvents, count(st.train_events));
            self.set_output(Field::UnsafeInputEvents, count(st.unsafe_input_events));
            self.set_output(Field::ControlSteps, count(st.control_steps));
        }
        self.time = end;
        Ok(())
    }

    pub fn terminate(&mut self) -> Outcome<()> {
        self.transition(Mode::Step, Mode::Terminated, "terminate")
    }

    /// Back to the state right after instantiation, start values included.
    pub fn reset(&mut self) {
        self.mode = Mode::Instantiated;
        self.values = start_values();
        self.controller = None;
        self.start_time = 0.0;
        self.time = 0.0;
        self.actions = 0;
    }

    /// A call failed inside the controller: only reset, get, set-state and free remain.
    pub fn fail(&mut self) {
        self.mode = Mode::Error;
    }

    // ---- state snapshots -----------------------------------------------------

    /// The whole instance state as bytes (format "QFMU" v1: token, mode, times,
    /// values, then the controller's own state, see `Qlmpc::save_state`).
    pub fn save_state(&mut self) -> Outcome<Vec<u8>> {
        self.require(&[Mode::Instantiated, Mode::Initialization, Mode::Step, Mode::Terminated], "getting the FMU state")?;
        let mut w = Writer::default();
        w.tag(b"QFMU");
        w.u32(1);
        let tok = token();
        w.u64(tok.len() as u64);
        for b in tok.bytes() {
            w.u8(b);
        }
        w.u8(self.mode as u8);
        for t in [self.start_time, self.time] {
            w.f64(t);
        }
        w.u64(self.actions);
        for v in &self.values {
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
        let state = self.controller.as_mut().map(|c| c.save_state()).unwrap_or_default();
        w.bool(self.controller.is_some());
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
        if r.u32()? != 1 {
            return Err("unknown state version".into());
        }
        if Self::read_string(&mut r, 256)? != token() {
            return Err("the state was saved by another build of this FMU".into());
        }
        let mode = Mode::from_u8(r.u8()?).ok_or("bad mode")?;
        let (start_time, time, actions) = (r.f64()?, r.f64()?, r.u64()?);
        let mut values = Vec::with_capacity(VARIABLES.len());
        for v in VARIABLES {
            values.push(match v.ty {
                Type::Real => Value::Real(r.f64()?),
                Type::Integer => Value::Integer(r.u64()? as i64 as i32),
                Type::Boolean => Value::Boolean(r.bool()?),
                Type::String => Value::String(Self::read_string(&mut r, 1 << 16)?),
            });
        }
        let has_controller = r.bool()?;
        let n = r.u64()? as usize;
        let rest = r.rest();
        if rest.len() != n || has_controller != (n > 0) {
            return Err("controller state length does not match".into());
        }
        let controller = if has_controller {
            let mut c = Qlmpc::new(config_of(&values));
            c.load_state(rest)?;
            Some(c)
        } else {
            None
        };
        self.values = values;
        self.controller = controller;
        self.mode = mode;
        self.start_time = start_time;
        self.time = time;
        self.actions = actions;
        Ok(())
    }
}
