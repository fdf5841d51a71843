//! The subcommands, one module each; what they share lives beside this folder (`args`,
//! `setup`, `results`, `output`, the renderer in `render`).

pub mod bench;
pub mod compare;
pub mod demo;
pub mod fmu;
pub mod render;
pub mod run;
pub mod soak;
pub mod train;
pub mod video;
