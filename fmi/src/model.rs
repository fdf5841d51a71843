//! What a model gives the shared glue: its table, its start values and its
//! equations. The glue ([`crate::Instance`], the descriptions, the C APIs) does the
//! rest: states, value checks, logging, snapshots (the Reference-FMUs' split of each
//! model's equations from one shared FMI layer).

use std::path::Path;

use crate::variables::{Value, Values, Variable};

/// The model-level facts a description states.
#[derive(Clone, Copy, Debug)]
pub struct ModelInfo {
    /// modelIdentifier: the binary is binaries/<platform>/<identifier>.so.
    pub identifier: &'static str,
    pub name: &'static str,
    pub description: &'static str,
    /// The default experiment's stop time [s] (a suggestion only).
    pub stop_time: f64,
    /// The default communication step [s] (a suggestion only: any step is accepted).
    pub step_size: f64,
}

pub trait Model: Sized {
    /// The model's own names for its variables.
    type Field: Copy + PartialEq + std::fmt::Debug + 'static;
    const INFO: ModelInfo;
    /// Every variable, value references ascending.
    const VARIABLES: &'static [Variable<Self::Field>];

    /// Start values of every variable, in table order.
    fn start_values() -> Values<Self::Field>;

    /// Sets the outputs to what they read before the first step (initialization mode).
    fn preview(values: &mut Values<Self::Field>);

    /// Checks the parameters and builds the model (exit initialization mode); `log`
    /// takes event messages (logEvents).
    fn build(values: &Values<Self::Field>, resources: Option<&Path>, log: &dyn Fn(&str)) -> Result<Self, String>;

    /// Advances the model from `t` to `end`, reading its inputs from `values` and
    /// writing its outputs there; `start` is the experiment's start time.
    fn step(&mut self, values: &mut Values<Self::Field>, start: f64, t: f64, end: f64) -> Result<(), String>;

    /// A tunable parameter took `value` in step mode.
    fn tune(&mut self, _field: Self::Field, _value: &Value) {}

    /// The model's state as bytes (everything `step` depends on besides `values`).
    fn save(&mut self) -> Vec<u8>;

    /// The model from `save`'s bytes, with the parameters in `values` (and the FMU's
    /// resources, as at `build`).
    fn load(values: &Values<Self::Field>, resources: Option<&Path>, bytes: &[u8]) -> Result<Self, String>;

    /// The FMU token of this model's table.
    fn token() -> String {
        crate::variables::token(Self::INFO.identifier, Self::VARIABLES)
    }
}

/// The number of a model's fixed-period instants t_k = start + k period before `end`.
/// An instant up to a thousandth of the period before `end` belongs to the next step:
/// masters with an integer time base (libcosim counts nanoseconds) reach 1/60 s
/// multiples a fraction of a nanosecond late each step, and a step ending at t_k must
/// not take it.
pub fn instants_before(start: f64, period: f64, end: f64) -> u64 {
    let tol = time_tolerance(end).max(1e-3 * period);
    let n = ((end - tol - start) / period).ceil();
    if n > 0.0 {
        n as u64
    } else {
        0
    }
}

/// The tolerance with which two communication times are the same.
pub fn time_tolerance(t: f64) -> f64 {
    1e-9 * t.abs().max(1.0)
}

/// Resolves a file parameter: absolute paths as they are, relative ones inside the
/// FMU's resources/ folder; "" is none.
pub fn resource_file(name: &str, what: &str, resources: Option<&Path>) -> Result<Option<std::path::PathBuf>, String> {
    if name.is_empty() {
        return Ok(None);
    }
    let p = Path::new(name);
    if p.is_absolute() {
        return Ok(Some(p.to_path_buf()));
    }
    match resources {
        Some(r) => Ok(Some(r.join(p))),
        None => Err(format!("{what} '{name}' is relative but the master gave no resource location")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instants_before_counts_the_periods_a_step_contains() {
        assert_eq!(instants_before(0.0, 0.5, 0.0), 0);
        assert_eq!(instants_before(0.0, 0.5, 0.1), 1, "t = 0 is due in [0, 0.1)");
        assert_eq!(instants_before(0.0, 0.5, 0.5), 1, "a step ending at 0.5 does not take t = 0.5");
        assert_eq!(instants_before(0.0, 0.5, 0.5 + 1e-6), 1, "a step ending just past t_k leaves it to the next");
        assert_eq!(instants_before(0.0, 0.5, 0.5 + 1e-3), 2);
        assert_eq!(instants_before(0.0, 1.0 / 6.0, 10.0 * 16_666_667e-9), 1, "libcosim's 10th 1/60 s point");
        assert_eq!(instants_before(1.0, 1.0 / 6.0, 2.0), 6);
        assert_eq!(instants_before(0.0, 1e-3, 1.0), 1000);
    }
}
