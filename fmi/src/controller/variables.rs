//! The controller FMU's variable table.
//!
//! Parameter start values are read from [`QlmpcConfig::default`] (the paper's
//! values) through [`Field::get`], and [`Field::set`] writes them back into the
//! configuration the controller is built from: one match, no second copy.

use qlmpvic_control::QlmpcConfig;

use crate::variables::{var, Causality, Type, Value, Values, Variability, Variable, ANY, POS};

/// What a variable stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    Time,
    // inputs: the measured state z = [xdot, x, f_h] (eq. 3)
    X,
    Xdot,
    Fh,
    // outputs: u = [setpoint, damping ratio] (eq. 7) and diagnostics
    Setpoint,
    DampingRatio,
    SontagH1,
    SontagH2,
    PredictedFh,
    EnsembleDisagreement,
    TrainEvents,
    UnsafeInputEvents,
    ControlSteps,
    // parameters
    ControlPeriod,
    SetpointMin,
    SetpointMax,
    DampingMin,
    DampingMax,
    SetpointRateLimit,
    Stiffness,
    Mass,
    P1,
    P2,
    Discount,
    CemSamples,
    CemHorizon,
    CemIterations,
    CemElites,
    TrainEvery,
    EnsembleLr,
    ActorLrMax,
    ActorLrMin,
    CriticLr,
    Learning,
    Seed,
    WeightsFile,
    LearnedDampingMax,
    MaxLeadGain,
    Supervisor,
}

/// The default weights file, inside the FMU's resources/ folder.
pub const DEFAULT_WEIGHTS: &str = "qlmpvic.weights";

/// The controller's rules on top of [`var`]'s: it is sampled, so every output is
/// discrete (it changes only when a control period is due), and `learning` may be
/// switched between steps (tunable).
const fn sampled<const N: usize>(mut rows: [Variable<Field>; N]) -> [Variable<Field>; N] {
    let mut i = 0;
    while i < N {
        if matches!(rows[i].causality, Causality::Output) {
            rows[i].variability = Variability::Discrete;
        }
        if matches!(rows[i].field, Field::Learning) {
            rows[i].variability = Variability::Tunable;
        }
        i += 1;
    }
    rows
}

use Causality::{Independent, Input, Output, Parameter};
use Type::{Boolean, Integer, Real};

/// Every variable, value references ascending.
pub const VARIABLES: &[Variable<Field>] = &sampled([
    var(Field::Time, 0, "time", Real, Independent, "s", ANY, "Simulation time"),
    var(Field::X, 1, "x", Real, Input, "m", ANY, "Measured compliant position along the axis"),
    var(Field::Xdot, 2, "xdot", Real, Input, "m/s", ANY, "Measured compliant velocity along the axis"),
    var(Field::Fh, 3, "f_h", Real, Input, "N", ANY, "Measured human force along the axis"),
    var(Field::Setpoint, 10, "setpoint", Real, Output, "m", ANY, "Impedance setpoint u1 (eq. 7)"),
    var(Field::DampingRatio, 11, "damping_ratio", Real, Output, "1", ANY, "Damping ratio u2; D = 2 zeta sqrt(K M) (eq. 2)"),
    var(Field::SontagH1, 12, "sontag_h1", Real, Output, "m", ANY, "Sontag law h, setpoint component, absolute (eq. 31)"),
    var(Field::SontagH2, 13, "sontag_h2", Real, Output, "1", ANY, "Sontag law h, damping component, absolute (eq. 31)"),
    var(Field::PredictedFh, 14, "predicted_f_h", Real, Output, "N", ANY, "Ensemble-predicted f_h one control period ahead"),
    var(Field::EnsembleDisagreement, 15, "ensemble_disagreement", Real, Output, "1", ANY, "Ensemble disagreement (normalised, section 2.3)"),
    var(Field::TrainEvents, 16, "train_events", Integer, Output, "", ANY, "Training events so far (every N_h transitions)"),
    var(Field::UnsafeInputEvents, 17, "unsafe_input_events", Integer, Output, "", ANY, "Measurements rejected as NaN, Inf or out of range"),
    var(Field::ControlSteps, 18, "control_steps", Integer, Output, "", ANY, "Control periods acted so far"),
    var(Field::ControlPeriod, 100, "control_period", Real, Parameter, "s", (Some(1e-3), Some(10.0)), "High-level control period (paper: 1/6 s)"),
    var(Field::SetpointMin, 101, "setpoint_min", Real, Parameter, "m", ANY, "Lower saturation of the setpoint (virtual wall)"),
    var(Field::SetpointMax, 102, "setpoint_max", Real, Parameter, "m", ANY, "Upper saturation of the setpoint (virtual wall)"),
    var(Field::DampingMin, 103, "damping_min", Real, Parameter, "1", (Some(0.01), None), "Lower saturation of the damping ratio"),
    var(Field::DampingMax, 104, "damping_max", Real, Parameter, "1", (Some(0.01), None), "Upper saturation of the damping ratio"),
    var(Field::SetpointRateLimit, 105, "setpoint_rate_limit", Real, Parameter, "m", (Some(0.0), None), "Largest setpoint change per control step"),
    var(Field::Stiffness, 106, "stiffness", Real, Parameter, "N/m", (Some(1.0), None), "Nominal impedance stiffness K (eq. 1)"),
    var(Field::Mass, 107, "mass", Real, Parameter, "kg", (Some(0.01), None), "Apparent impedance mass M (eq. 1)"),
    var(Field::P1, 108, "P1", Real, Parameter, "", POS, "Lyapunov velocity weight (eq. 32)"),
    var(Field::P2, 109, "P2", Real, Parameter, "", POS, "Lyapunov force weight (eq. 32)"),
    var(Field::Discount, 110, "discount", Real, Parameter, "1", (Some(0.0), Some(1.0)), "Discount gamma of the MPC cost and the Bellman target (eq. 78)"),
    var(Field::CemSamples, 111, "cem_samples", Integer, Parameter, "", (Some(2.0), Some(4096.0)), "CEM samples (Algorithm 2)"),
    var(Field::CemHorizon, 112, "cem_horizon", Integer, Parameter, "", (Some(1.0), Some(100.0)), "CEM horizon in control periods"),
    var(Field::CemIterations, 113, "cem_iterations", Integer, Parameter, "", (Some(1.0), Some(100.0)), "CEM iterations"),
    var(Field::CemElites, 114, "cem_elites", Integer, Parameter, "", (Some(1.0), Some(4096.0)), "CEM elites"),
    var(Field::TrainEvery, 115, "train_every", Integer, Parameter, "", (Some(1.0), Some(1000.0)), "Transitions between training events N_h (Algorithm 3)"),
    var(Field::EnsembleLr, 116, "ensemble_lr", Real, Parameter, "1", POS, "Ensemble Adam learning rate"),
    var(Field::ActorLrMax, 117, "actor_lr_max", Real, Parameter, "1", POS, "Actor Adam learning rate at strong interaction"),
    var(Field::ActorLrMin, 118, "actor_lr_min", Real, Parameter, "1", POS, "Actor Adam learning rate at weak interaction"),
    var(Field::CriticLr, 119, "critic_lr", Real, Parameter, "1", POS, "Critic SGD learning rate"),
    var(Field::Learning, 120, "learning", Boolean, Parameter, "", ANY, "Online learning on (true) or frozen networks (false)"),
    var(Field::Seed, 121, "seed", Integer, Parameter, "", (Some(0.0), None), "Seed of the networks and of the exploration"),
    var(
        Field::WeightsFile,
        122,
        "weights_file",
        Type::String,
        Parameter,
        "",
        ANY,
        "Weights to start from: a path, relative ones inside the FMU's resources/ folder; empty for untrained networks",
    ),
    var(
        Field::LearnedDampingMax,
        123,
        "learned_damping_max",
        Real,
        Parameter,
        "1",
        (Some(0.01), None),
        "Top of the damping ratios the learner chooses from (actor, MPC, warm-up; the oscillation supervisor's floor stops there), above damping_min and at most damping_max (refused otherwise); damping_max gives the paper's range",
    ),
    var(
        Field::MaxLeadGain,
        124,
        "max_lead_gain",
        Real,
        Parameter,
        "1",
        (Some(0.0), None),
        "Lead bound of the executed setpoint, |setpoint - x| <= max_lead_gain |f_h| / stiffness (not in the paper); a huge value leaves the lead unbounded",
    ),
    var(Field::Supervisor, 125, "supervisor", Boolean, Parameter, "", ANY, "Oscillation supervisor on: observed oscillation raises a floor of the damping ratio (not in the paper)"),
]);

impl Field {
    /// The parameter's value in `cfg` (its start value when `cfg` is the default).
    /// Inputs and outputs have no configuration value: `None`.
    pub fn get(self, cfg: &QlmpcConfig, weights: &str) -> Option<Value> {
        use Value::{Boolean as B, Integer as I, Real as R};
        let int = |v: usize| I(v.min(i32::MAX as usize) as i32);
        Some(match self {
            Field::ControlPeriod => R(cfg.base.control_period),
            Field::SetpointMin => R(cfg.base.setpoint_bounds.lo),
            Field::SetpointMax => R(cfg.base.setpoint_bounds.hi),
            Field::DampingMin => R(cfg.base.damping_bounds.lo),
            Field::DampingMax => R(cfg.base.damping_bounds.hi),
            Field::SetpointRateLimit => R(cfg.base.setpoint_rate_limit),
            Field::Stiffness => R(cfg.base.impedance.stiffness),
            Field::Mass => R(cfg.base.impedance.mass),
            Field::P1 => R(cfg.lyapunov.p1),
            Field::P2 => R(cfg.lyapunov.p2),
            Field::Discount => R(cfg.discount),
            Field::CemSamples => int(cfg.cem.samples),
            Field::CemHorizon => int(cfg.cem.horizon),
            Field::CemIterations => int(cfg.cem.iterations),
            Field::CemElites => int(cfg.cem.elites),
            Field::TrainEvery => int(cfg.train_every),
            Field::EnsembleLr => R(decimal(cfg.ensemble.lr)),
            Field::ActorLrMax => R(decimal(cfg.actor.lr_max)),
            Field::ActorLrMin => R(decimal(cfg.actor.lr_min)),
            Field::CriticLr => R(decimal(cfg.critic.lr)),
            Field::Learning => B(cfg.base.learning),
            Field::Seed => I(cfg.base.seed.min(i32::MAX as u64) as i32),
            Field::WeightsFile => Value::String(weights.to_string()),
            Field::LearnedDampingMax => R(cfg.learned_damping().hi),
            Field::MaxLeadGain => R(cfg.max_lead_gain),
            Field::Supervisor => B(cfg.supervisor.enabled),
            _ => return None,
        })
    }

    /// Writes a parameter value into `cfg` (the weights file is kept by the caller).
    /// The value's type has been checked against the table.
    pub fn set(self, cfg: &mut QlmpcConfig, v: &Value) {
        let r = || if let Value::Real(r) = v { *r } else { f64::NAN };
        let n = || {
            if let Value::Integer(i) = v {
                (*i).max(0) as usize
            } else {
                0
            }
        };
        match self {
            Field::ControlPeriod => cfg.base.control_period = r(),
            Field::SetpointMin => cfg.base.setpoint_bounds.lo = r(),
            Field::SetpointMax => cfg.base.setpoint_bounds.hi = r(),
            Field::DampingMin => cfg.base.damping_bounds.lo = r(),
            Field::DampingMax => cfg.base.damping_bounds.hi = r(),
            Field::SetpointRateLimit => cfg.base.setpoint_rate_limit = r(),
            Field::Stiffness => cfg.base.impedance.stiffness = r(),
            Field::Mass => cfg.base.impedance.mass = r(),
            Field::P1 => cfg.lyapunov.p1 = r(),
            Field::P2 => cfg.lyapunov.p2 = r(),
            Field::Discount => cfg.discount = r(),
            Field::CemSamples => cfg.cem.samples = n(),
            Field::CemHorizon => cfg.cem.horizon = n(),
            Field::CemIterations => cfg.cem.iterations = n(),
            Field::CemElites => cfg.cem.elites = n(),
            Field::TrainEvery => cfg.train_every = n(),
            Field::EnsembleLr => cfg.ensemble.lr = r() as f32,
            Field::ActorLrMax => cfg.actor.lr_max = r() as f32,
            Field::ActorLrMin => cfg.actor.lr_min = r() as f32,
            Field::CriticLr => cfg.critic.lr = r() as f32,
            Field::Learning => cfg.base.learning = matches!(v, Value::Boolean(true)),
            Field::Seed => cfg.base.seed = n() as u64,
            Field::LearnedDampingMax => cfg.learned_damping_max = Some(r()),
            Field::MaxLeadGain => cfg.max_lead_gain = r(),
            Field::Supervisor => cfg.supervisor.enabled = matches!(v, Value::Boolean(true)),
            _ => {}
        }
    }
}

/// The f64 of an f32's shortest decimal (0.001, not 0.0010000000474974513): it is the
/// text a description shows and it converts back to the same f32.
fn decimal(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

/// Start values of every variable: parameters from the default configuration,
/// inputs at rest in the middle of the default workspace, outputs as before the
/// first action.
pub fn start_values() -> Values<Field> {
    let cfg = QlmpcConfig::default();
    let values = VARIABLES
        .iter()
        .map(|v| match v.field {
            Field::X => Value::Real(cfg.base.setpoint_bounds.mid()),
            Field::Time | Field::Xdot | Field::Fh => Value::Real(0.0),
            f => f.get(&cfg, DEFAULT_WEIGHTS).unwrap_or(match v.ty {
                Type::Integer => Value::Integer(0),
                _ => Value::Real(0.0),
            }),
        })
        .collect();
    Values { table: VARIABLES, values }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_sorted_unique_and_round_trips_the_default_configuration() {
        let starts = start_values();
        crate::variables::check_table(VARIABLES, &starts.values).unwrap();
        let def = QlmpcConfig::default();
        let mut cfg = QlmpcConfig::default().with_seed(5).with_learning(false);
        cfg.base.control_period = 1.0;
        for (v, start) in VARIABLES.iter().zip(starts.values.clone()) {
            if v.causality == Causality::Parameter {
                v.field.set(&mut cfg, &start);
            }
        }
        assert_eq!(cfg, def);
        assert_eq!(starts.index_of(122), Some(VARIABLES.len() - 4));
        assert_eq!(starts.index_of(4), None);
        assert_eq!(starts.index_of(0), Some(0));
        let token = <crate::controller::Controller as crate::model::Model>::token();
        assert!(token.starts_with('{') && token.len() == 38, "{token}");
    }
}
