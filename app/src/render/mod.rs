//! The renderer: one render path ([`renderer::Renderer`]) used by
//! the offscreen writer (`qlmpvic render`), the window (`qlmpvic demo`) and the image
//! tests. The simulation is never driven by the renderer: a [`stage::Stage`] steps the
//! closed loop to each frame's time and the renderer draws what the loop reports.

pub mod camera;
pub mod geometry;
pub mod gpu;
pub mod hud;
pub mod look;
pub mod mesh_file;
pub mod offscreen;
pub mod operator;
pub mod post;
pub mod renderer;
#[cfg(test)]
pub mod snapshot;
pub mod stage;
pub mod views;

#[cfg(test)]
mod golden_tests;
