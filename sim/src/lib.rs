//! # qlmpvic-sim
//!
//! Plants for the Q-LMPVIC controller: the 1-DoF pHRC lab ([`lab`]) and the rapier
//! Panda ([`panda`]) behind one interface ([`plant`]), the scripted human ([`human`]),
//! the force sensor ([`sensor`]) and the objective measures of a run ([`metrics`]).

/// The nalgebra the simulator's poses are in.
pub use nalgebra;

pub mod criteria;
pub mod faults;
pub mod human;
pub mod lab;
pub mod metrics;
pub mod panda;
pub mod plant;
pub mod polyline;
pub mod run;
pub mod sensor;
