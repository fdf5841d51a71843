//! # qlmpvic-control
//!
//! The Q-Learning-based Model Predictive Variable Impedance Controller (Q-LMPVIC) of
//! Roveda, Testa et al., "Q-Learning-based model predictive variable impedance control
//! for physical human-robot collaboration", Artificial Intelligence 312 (2022), and its
//! baselines. Pure math: no physics engine, no graphics.
//!
//! | paper | module |
//! |---|---|
//! | 2.1, eq. 1-2 Cartesian impedance (admittance form) | [`impedance`] |
//! | 2.3, eq. 8-13 ensemble model, control-affine form | [`ensemble`], [`mlp`], [`optim`], [`normalizer`] |
//! | 2.4, eq. 26-36 Lyapunov function, Sontag law; 2.7 eq. 85-87 bounds | [`lyapunov`] |
//! | 2.6, eq. 67-81 actor and critic | [`actor`], [`critic`] |
//! | 2.7, Alg. 2 cross-entropy MPC | [`cem`], [`rollout`] |
//! | 2.8, Alg. 3 online Q-LMPC | [`qlmpc`] |
//! | reference [20] and fixed impedance | [`baselines`] |
//!
//! A controller takes the measured state z = [xdot, x, f_h] of one axis per control
//! period and returns u = [setpoint, damping ratio] ([`HighLevelController::act`]).

pub mod actor;
pub mod baselines;
pub mod bf16;
pub mod cem;
pub mod config;
pub mod controller;
pub mod critic;
pub mod ensemble;
pub mod impedance;
pub mod interval;
pub mod io;
pub mod linalg;
pub mod lyapunov;
pub mod mlp;
pub mod normalizer;
pub mod optim;
pub mod priority;
pub mod qlmpc;
pub mod replay;
pub mod rng;
pub mod rollout;
pub mod safety;
pub mod supervisor;
pub mod tensors;

pub use baselines::{FixedImpedance, Mbrlc, MbrlcConfig};
pub use config::{ActorConfig, AxisImpedance, ControllerConfig, CriticConfig, EnsembleConfig, LyapunovConfig, MeasurementLimits, QlmpcConfig};
pub use controller::{Action, ControlClock, ControllerStats, HighLevelController, Measurement};
pub use interval::Interval;
pub use qlmpc::Qlmpc;

/// The three high-level controllers by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    Qlmpvic,
    Mbrlc,
    Fixed,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 3] = [ControllerKind::Qlmpvic, ControllerKind::Mbrlc, ControllerKind::Fixed];

    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Qlmpvic => "qlmpvic",
            ControllerKind::Mbrlc => "mbrlc",
            ControllerKind::Fixed => "fixed",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }

    /// A controller of this kind on Q-LMPVIC's configuration: the fixed impedance takes its
    /// shared part, MBRLC that and the model's settings (`MbrlcConfig::like`).
    pub fn build(self, cfg: QlmpcConfig) -> Box<dyn HighLevelController> {
        match self {
            ControllerKind::Qlmpvic => Box::new(Qlmpc::new(cfg)),
            ControllerKind::Fixed => Box::new(FixedImpedance::new(cfg.base)),
            ControllerKind::Mbrlc => Box::new(Mbrlc::new(MbrlcConfig::like(&cfg))),
        }
    }
}
