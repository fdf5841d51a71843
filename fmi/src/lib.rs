//! FMI 2.0 and 3.0 co-simulation for qlmpvic: one shared glue, and the models it
//! serves. Nothing outside this crate knows of FMI; the C APIs themselves are only
//! compiled into the FMU binaries (`fmu/controller`, `fmu/lab`), by
//! [`export_fmi2!`] and [`export_fmi3!`].
//!
//! | file | what |
//! |---|---|
//! | [`model`] | what a model gives the glue: table, start values, equations, state |
//! | [`variables`] | what a table is made of; the FMU token |
//! | [`description`] | both modelDescription.xml files, written from a model's table |
//! | [`instance`] | one instance: state machine, values, snapshots |
//! | `ffi` | what both C APIs share: panic guard, float mode, NULL checks, FMU state handles |
//! | [`fmi2`], [`fmi3`] | the 34 fmi2* and 75 fmi3* C functions, as export macros |
//! | [`controller`] | the Q-LMPVIC controller as a model |
//! | `plant` | what the plant models share: their variables, the impedance commands |
//! | [`lab`] | the pHRC lab plant as a model |
//! | [`panda`] | the rapier Panda lift as a model, along its scene's one axis |
//! | [`master`] | a master that runs the controller FMU in `qlmpvic run` |
//! | [`ssp`] | SSP 1.0 archives that wire the controller FMU to a plant FMU |
//!
//! One binary serves both FMI versions (the fmi2* and fmi3* symbols do not collide).
//! There is no global state: every instance owns its model, and several may run at once.

pub mod controller;
pub mod description;
#[doc(hidden)]
pub mod ffi;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod lab;
pub mod master;
pub mod model;
pub mod panda;
#[doc(hidden)]
pub mod plant;
pub mod ssp;
pub mod variables;

pub use instance::Instance;
pub use model::{Model, ModelInfo};
