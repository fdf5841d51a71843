//! The Franka Emika Panda: the arm model read from assets/panda/panda.urdf and its
//! kinematics, the rapier world, the 1 kHz impedance loop, the scenes and their tasks.

mod assembly;
pub mod closed_loop;
pub mod deposition;
pub mod gear;
pub mod gear_fit;
pub mod kinematics;
pub mod model;
pub mod plant;
mod plausible;
pub mod scene;
mod scene_file;
pub mod visuals;
pub mod world;

pub use model::{ArmModel, JointKind, Limits};

/// The ready pose q = [0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4] [rad].
pub const READY_POSE: [f64; 7] =
    [0.0, -std::f64::consts::FRAC_PI_4, 0.0, -3.0 * std::f64::consts::FRAC_PI_4, 0.0, std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_4];
