//! Single frames of a scene at a given simulated time, and the image comparison the
//! screenshot regression tests use (goldens in tests/golden/).
//!
//! The comparison tolerates what differs between Mesa's llvmpipe (GL) and lavapipe
//! (Vulkan), a few pixels by a level or two, and fails on what a user would see: a pose
//! off by a centimetre (hundreds of edge pixels), a missing light (everything darker), a
//! broken HUD.

use std::path::Path;

use qlmpvic_control::{ControllerKind, QlmpcConfig};
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::panda::closed_loop::LoopView;
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::plant::RunOptions;

use super::gpu::Gpu;
use super::offscreen::{Offscreen, FORMAT};
use super::renderer::{Antialias, Lighting, Renderer};
use super::stage::{look_of, OwnedControllers, Stage};

/// A channel difference above this counts a pixel as different.
pub const PIXEL_TOLERANCE: u8 = 24;
/// The share of different pixels that fails a comparison.
pub const MAX_DIFFERENT_SHARE: f64 = 0.002;
/// The mean absolute channel difference that fails a comparison.
pub const MAX_MEAN_DIFFERENCE: f64 = 1.0;
/// The HUD's text panel (the top left quarter of the width, a third of the height) is
/// held to a stricter count: a stale number there is a few dozen pixels.
pub const MAX_HUD_DIFFERENT_PIXELS: usize = 8;

fn in_hud_panel(i: usize, size: (usize, usize)) -> bool {
    let (x, y) = (i % size.0, i / size.0);
    4 * x < size.0 && 3 * y < size.1
}

/// What a comparison found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    pub different_pixels: usize,
    /// Of those, in the HUD's text panel.
    pub hud_different_pixels: usize,
    pub share: f64,
    pub mean_difference: f64,
}

impl Comparison {
    pub fn passes(&self) -> bool {
        self.share <= MAX_DIFFERENT_SHARE && self.mean_difference <= MAX_MEAN_DIFFERENCE && self.hud_different_pixels <= MAX_HUD_DIFFERENT_PIXELS
    }
}

/// Compares two RGBA8 images of `size`; also returns a diff image (differences amplified,
/// different pixels in red).
pub fn compare(expected: &[u8], actual: &[u8], size: (u32, u32)) -> (Comparison, Vec<u8>) {
    assert_eq!(expected.len(), actual.len(), "images of different sizes");
    assert_eq!(actual.len(), 4 * size.0 as usize * size.1 as usize, "not an image of {size:?}");
    let size = (size.0 as usize, size.1 as usize);
    let mut diff = Vec::with_capacity(actual.len());
    let (mut different, mut hud, mut sum) = (0usize, 0usize, 0u64);
    for (i, (e, a)) in expected.chunks_exact(4).zip(actual.chunks_exact(4)).enumerate() {
        let d = (0..3).map(|k| e[k].abs_diff(a[k])).max().unwrap_or(0);
        sum += (0..3).map(|k| e[k].abs_diff(a[k]) as u64).sum::<u64>();
        if d > PIXEL_TOLERANCE {
            different += 1;
            hud += usize::from(in_hud_panel(i, size));
            diff.extend_from_slice(&[255, 0, 0, 255]);
        } else {
            let g = (d as u32 * 8).min(255) as u8;
            diff.extend_from_slice(&[g, g, g, 255]);
        }
    }
    let n = (expected.len() / 4).max(1);
    (
        Comparison { different_pixels: different, hud_different_pixels: hud, share: different as f64 / n as f64, mean_difference: sum as f64 / (3 * n) as f64 },
        diff,
    )
}

/// One frame of `scene` (fixed impedance, the scene's task arm, `seed`) at simulated time
/// `t`, `size` pixels, smoothed by `antialias`;
/// `tweak` may change the loop's view and the lights before drawing (the tests shift the
/// pose or switch the key light off).
pub fn snapshot(
    gpu: &Gpu,
    assets: &Path,
    scene: &str,
    seed: u64,
    t: f64,
    size: (u32, u32),
    antialias: Antialias,
    tweak: impl FnOnce(&mut LoopView, &mut Lighting),
) -> Result<Vec<u8>, String> {
    let scene = PandaScene::load(assets, scene)?;
    let look = look_of(assets, &scene, None)?;
    let controllers: OwnedControllers = scene.axis_configs(&QlmpcConfig::default(), seed)?.into_iter().map(|cfg| ControllerKind::Fixed.build(cfg)).collect();
    let opts = RunOptions { seconds: t + 1.0, seed, subject: scene.task_subject(Subject::default()), ..RunOptions::default() };
    let mut renderer = Renderer::new(gpu, FORMAT, &look.meshes, antialias);
    let mut stage = Stage::new(assets, &scene, &opts, controllers, look)?;
    stage.advance_to(t)?;
    let mut view = stage.run.view();
    let mut lighting = stage.lighting;
    tweak(&mut view, &mut lighting);
    let list = stage.look.draw_list(&view, &stage.overlays);
    let hud = stage.hud.paint(&view, size, "");
    let mut frame = stage.frame(&list);
    frame.lighting = lighting;
    Offscreen::new(gpu, size, FORMAT).render(gpu, &mut renderer, &frame, Some(&hud))
}
