//! A scene ready to show: the closed loop (what changes), its look and HUD (what is
//! drawn), the camera. The offscreen writer and the window both hold one.

use std::path::Path;

use qlmpvic_control::HighLevelController;
use qlmpvic_sim::panda::closed_loop::{ClosedLoop, LoopView};
use qlmpvic_sim::panda::plant::{PandaOptions, PandaRunOutput};
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::panda::visuals::{load_visuals, with_franka_meshes};

use super::camera::Camera;
use super::hud::{Hud, HudPaint, Sample};
use super::look::{DrawList, Look, Overlays};
use super::renderer::{Frame, Lighting};

pub type Controllers = Vec<Box<dyn HighLevelController>>;

pub struct Stage {
    pub run: ClosedLoop<Controllers>,
    pub look: Look,
    pub hud: Hud,
    pub camera: Camera,
    pub overlays: Overlays,
    pub lighting: Lighting,
    /// The first controlled axis (the HUD's).
    pub axis: usize,
}

/// The robot's look for `scene`: our URDF's visuals, or the franka_description meshes
/// under `mesh_root`.
pub fn look_of(assets: &Path, scene: &PandaScene, mesh_root: Option<&Path>) -> Result<Look, String> {
    let mut visuals = load_visuals(&assets.join("panda/panda.urdf"), mesh_root)?;
    if let Some(root) = mesh_root {
        visuals = with_franka_meshes(visuals, root)?;
    }
    Look::new(&visuals, scene).map_err(|e| format!("scene {}: {e}", scene.name))
}

impl Stage {
    pub fn new(assets: &Path, scene: &PandaScene, opts: &PandaOptions, controllers: Controllers, look: Look) -> Result<Self, String> {
        let name = controllers.first().map(|c| c.name().to_string()).unwrap_or_default();
        let run = ClosedLoop::new(assets, scene, opts, controllers)?;
        let axis = scene.axis_indices()?[0];
        let hud = Hud::new(&name, &scene.name, (scene.walls.min[axis], scene.walls.max[axis]));
        Ok(Stage { run, look, hud, camera: Camera::from_scene(&scene.camera), overlays: Overlays::default(), lighting: Lighting::default(), axis })
    }

    /// Steps the loop until its time reaches `t` (or its end), feeding the HUD's plot.
    pub fn advance_to(&mut self, t: f64) -> Result<(), String> {
        while self.run.time() < t - 1e-9 && !self.run.done() {
            self.run.step()?;
            if self.hud.sample_due(self.run.time()) {
                let (t, f_h, setpoint, damping) = self.run.view_scalars(self.axis);
                let lyapunov = self.run.controllers().first().map_or(f64::NAN, |c| c.stats().lyapunov_value);
                self.hud.record(Sample { t, f_h: f_h as f32, setpoint: setpoint as f32, damping_ratio: damping as f32, lyapunov: lyapunov as f32 });
            }
        }
        Ok(())
    }

    /// The loop's state now, its drawables and its HUD for an image of `size`.
    pub fn draw(&mut self, size: (u32, u32), status: &str) -> (LoopView, DrawList, HudPaint) {
        let view = self.run.view();
        let list = self.look.draw_list(&view, &self.overlays);
        let hud = self.hud.paint(&view, size, status);
        (view, list, hud)
    }

    pub fn frame<'a>(&self, list: &'a DrawList) -> Frame<'a> {
        Frame { camera: self.camera, draw: list, lighting: self.lighting }
    }

    /// Runs the loop to its end and returns its outputs and the controllers.
    pub fn finish(mut self) -> Result<(PandaRunOutput, Controllers), String> {
        self.advance_to(f64::INFINITY)?;
        self.run.finish()
    }
}
