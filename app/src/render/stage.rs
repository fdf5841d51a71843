//! A scene ready to show: the closed loop (what changes), its look and HUD (what is
//! drawn), the camera. The offscreen writer and the window both hold one.

use std::path::Path;

use qlmpvic_control::HighLevelController;
use qlmpvic_sim::panda::closed_loop::{ClosedLoop, LoopView};
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::panda::visuals::{load_visuals, with_franka_meshes};
use qlmpvic_sim::plant::{RunOptions, RunOutput};

use super::camera::Camera;
use super::hud::{Hud, HudPaint, Sample};
use super::look::{DrawList, Look, Overlays};
use super::renderer::{Frame, Lighting};

pub type OwnedControllers = Vec<Box<dyn HighLevelController>>;

pub struct Stage {
    pub run: ClosedLoop<OwnedControllers>,
    pub look: Look,
    pub hud: Hud,
    pub camera: Camera,
    /// The scene's shots (`[[camera]]`): the first is `camera`'s start, a second the inset.
    pub shots: Vec<(String, Camera)>,
    /// The view drawn in the image's corner (offscreen: the scene's second shot).
    pub inset: Option<Camera>,
    pub overlays: Overlays,
    pub lighting: Lighting,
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
    pub fn new(assets: &Path, scene: &PandaScene, opts: &RunOptions, controllers: OwnedControllers, look: Look) -> Result<Self, String> {
        let name = controllers.first().map(|c| c.name().to_string()).unwrap_or_default();
        let run = ClosedLoop::new(assets, scene, opts, controllers)?;
        let shots: Vec<(String, Camera)> =
            scene.cameras.iter().enumerate().map(|(i, c)| (c.name.clone().unwrap_or_else(|| format!("camera {}", i + 1)), Camera::from_scene(c))).collect();
        let mut hud = Hud::new(&name, &scene.name, &scene.axis_indices()?, (scene.walls.min, scene.walls.max));
        let inset = shots.get(1).map(|s| s.1);
        hud.set_inset(shots.get(1).map(|s| s.0.clone()));
        Ok(Stage { run, look, hud, camera: shots[0].1, shots, inset, overlays: Overlays::default(), lighting: Lighting::default() })
    }

    /// Steps the loop until its time reaches `t` (or its end), feeding the HUD's plot.
    pub fn advance_to(&mut self, t: f64) -> Result<(), String> {
        while self.run.time() < t - 1e-9 && !self.run.done() {
            self.run.step()?;
            if self.hud.sample_due(self.run.time()) {
                let (t, f_h, setpoint, damping) = self.run.view_axes();
                let lyapunov = self.run.controllers().first().map_or(f64::NAN, |c| c.stats().lyapunov_value);
                let f32s = |v: [f64; 3]| v.map(|x| x as f32);
                self.hud.record(Sample { t, f_h: f32s(f_h), setpoint: f32s(setpoint), damping_ratio: f32s(damping), lyapunov: lyapunov as f32 });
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
        Frame { camera: self.camera, inset: self.inset, draw: list, lighting: self.lighting }
    }

    /// Switches the view to the scene's next shot (the window's C key).
    pub fn next_shot(&mut self) {
        let now = self.shots.iter().position(|s| s.1.eye() == self.camera.eye() && s.1.target == self.camera.target);
        let next = now.map_or(0, |k| (k + 1) % self.shots.len());
        let shift = self.camera.ndc_shift_x;
        self.camera = Camera { ndc_shift_x: shift, ..self.shots[next].1 };
    }

    /// Shows no inset (the window: it switches between the shots instead).
    pub fn without_inset(&mut self) {
        self.inset = None;
        self.hud.set_inset(None);
    }

    /// Runs the loop to its end and returns its outputs and the controllers.
    pub fn finish(mut self) -> Result<(RunOutput, OwnedControllers), String> {
        self.advance_to(f64::INFINITY)?;
        self.run.finish()
    }
}
