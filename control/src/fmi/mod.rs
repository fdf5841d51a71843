//! The controller as an FMI co-simulation plugin (FMI 2.0 and FMI 3.0), apart from
//! the controller: nothing outside this module knows of FMI.
//!
//! | file | what |
//! |---|---|
//! | [`variables`] | the one variable table (names, value references, units, start values) |
//! | [`description`] | both modelDescription.xml files, written from the table |
//! | [`instance`] | one instance: state machine, values, control-period stepping, snapshots |
//! | `ffi` | what both C APIs share: panic guard, NULL checks, FMU state handles |
//! | `fmi2`, `fmi3` | the 34 fmi2* and 75 fmi3* C functions |
//!
//! The same shared library (this crate's cdylib, renamed qlmpvic.so) serves both
//! versions: the fmi2* and fmi3* symbols do not collide. There is no global state;
//! every instance owns its controller, and several may run at once.

pub mod description;
mod ffi;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod variables;

pub use description::MODEL_IDENTIFIER;
pub use variables::{token, DEFAULT_WEIGHTS};
