//! `qlmpvic render`: the Panda scene simulated and drawn offscreen into an image
//! sequence, with run.json and trace.csv as `run` writes them.
//!
//! Frames are written as frame_NNNNN.png.tmp and renamed, by a pool of encoder threads
//! that overlaps the rendering; an interrupted render leaves only whole frames, and
//! `--resume` re-simulates (the same seed gives the same loop) and draws only the frames
//! that are missing.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use clap::Args;

use crate::args::{RunArgs, ViewArgs};
use crate::output::progress_bar;
use crate::output::write_png;
use crate::render::gpu::Gpu;
use crate::render::offscreen::{Offscreen, FORMAT};
use crate::render::renderer::Renderer;
use crate::render::stage::{look_of, Stage};
use qlmpvic_sim::panda::scene::PandaScene;

use crate::results::{run_json, write_outputs};
use crate::setup::{panda_failed, panda_of, plant_of, prepare_on, Setup};
use crate::{bounded_f64, CliError};

use super::video;

#[derive(Args, Clone, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Video frames per simulated second.
    #[arg(long, default_value_t = 30.0, value_parser = bounded_f64(0.1, 240.0))]
    pub fps: f64,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Continue an interrupted render in the same folder: keep its whole frames, draw the rest.
    #[arg(long)]
    pub resume: bool,
    /// Also encode DIR/<scene>/<scene>.mp4 with ffmpeg when it is installed (the main job,
    /// without --scene, always does).
    #[arg(long)]
    pub mp4: bool,
    /// PNG encoder threads (default: the number of cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub encoders: Option<u32>,
}

pub fn frame_name(i: usize) -> String {
    format!("frame_{i:05}.png")
}

/// The number of whole frames at the start of `dir` (frame_00000.png, ... without gaps).
fn whole_frames(dir: &Path) -> usize {
    (0..).take_while(|&i| dir.join(frame_name(i)).is_file()).count()
}

/// Deletes frames and leftovers of an earlier render in `dir`.
fn clear_frames(dir: &Path) -> Result<(), CliError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if name.starts_with("frame_") && (name.ends_with(".png") || name.ends_with(".png.tmp")) {
            std::fs::remove_file(e.path()).map_err(|err| CliError::io(format!("{}: cannot remove: {err}", e.path().display())))?;
        }
    }
    Ok(())
}

/// A pool of PNG encoders fed through a bounded queue.
struct Encoders {
    tx: Option<mpsc::SyncSender<(PathBuf, Vec<u8>)>>,
    workers: Vec<std::thread::JoinHandle<Result<(), CliError>>>,
}

impl Encoders {
    fn new(n: usize, size: (u32, u32)) -> Self {
        let (tx, rx) = mpsc::sync_channel::<(PathBuf, Vec<u8>)>(2 * n);
        let rx = std::sync::Arc::new(std::sync::Mutex::new(rx));
        let workers = (0..n)
            .map(|_| {
                let rx = rx.clone();
                std::thread::spawn(move || loop {
                    let job = rx.lock().map_err(|_| CliError::io("PNG encoder: poisoned queue"))?.recv();
                    match job {
                        Ok((path, pixels)) => write_png(&path, size, &pixels)?,
                        Err(_) => return Ok(()),
                    }
                })
            })
            .collect();
        Encoders { tx: Some(tx), workers }
    }

    fn send(&self, path: PathBuf, pixels: Vec<u8>) -> Result<(), CliError> {
        self.tx.as_ref().expect("open").send((path, pixels)).map_err(|_| CliError::io("PNG encoder stopped (see the error above)"))
    }

    fn finish(mut self) -> Result<(), CliError> {
        drop(self.tx.take());
        for w in self.workers.drain(..) {
            w.join().map_err(|_| CliError::io("PNG encoder panicked"))??;
        }
        Ok(())
    }
}

/// Which of the run's options the user gave (the rest take the use-cases' defaults when
/// no scene is named).
#[derive(Clone, Copy, Debug, Default)]
pub struct Given {
    pub scene: bool,
    pub seconds: bool,
    pub pretrain: bool,
}

/// The main job: the two use-cases of the paper's section 3.6.
pub const USE_CASES: [&str; 2] = ["gear-assembly", "deposition"];

/// `qlmpvic render`: one scene, or with no `--scene` both use-cases; each with its scene
/// file's `[defaults]` (duration, pre-training on its own task) where the command line
/// gives none, so a use-case rendered alone is the main job's; the frames of each scene
/// into `<--out>/<scene>/` (default `out/<scene>/`).
pub fn render_main(a: RenderArgs, given: Given) -> Result<(), CliError> {
    check_plant(&a)?;
    let scenes: Vec<String> = if given.scene { vec![a.run.scene.clone()] } else { USE_CASES.map(String::from).to_vec() };
    for scene in scenes {
        let mut b = a.clone();
        b.run.scene = scene.clone();
        b.mp4 |= !given.scene;
        let assets = crate::setup::assets_dir(b.run.assets.as_deref())?;
        let defaults = PandaScene::load(&assets, &scene).ok().and_then(|s| s.defaults);
        if let Some(d) = defaults {
            if !given.seconds {
                b.run.seconds = d.seconds;
            }
            if !given.pretrain {
                b.run.pretrain_seconds = d.pretrain_seconds;
            }
            eprintln!("{scene}: {} s of pre-training, {} s rendered", b.run.pretrain_seconds, b.run.seconds);
        }
        render(b)?;
    }
    Ok(())
}

fn check_plant(a: &RenderArgs) -> Result<(), CliError> {
    if a.run.plant != "panda" {
        return Err(CliError::usage(format!("--plant {}: render draws the Panda only", a.run.plant)));
    }
    Ok(())
}

pub fn render(a: RenderArgs) -> Result<(), CliError> {
    check_plant(&a)?;
    let backend = a.view.backend;
    let size = (a.view.width, a.view.height);
    // Bad scene or meshes are reported before any pre-training.
    let plant = plant_of(&a.run.plant, &a.run.scene, a.run.assets.as_deref())?;
    let (assets, scene) = panda_of(&plant)?;
    let look = look_of(assets, scene, a.view.mesh_root.as_deref()).map_err(CliError::usage)?;
    let gpu = Gpu::headless(backend).map_err(CliError::io)?;
    let bar = progress_bar(a.run.pretrain_seconds + a.run.seconds);
    let dir = a.run.out.join(&scene.name);
    let setup = prepare_on(plant, &a.run, &bar, false, Some(&dir))?;
    let done_before = if a.resume { whole_frames(&dir) } else { clear_frames(&dir).map(|_| 0)? };
    let frames = ((a.run.seconds * a.fps) - 1e-9).ceil().max(1.0) as usize;
    let mut renderer = Renderer::new(&gpu, FORMAT, &look.meshes, a.view.antialias);
    let mut target = Offscreen::new(&gpu, size, FORMAT);
    let (assets, scene) = setup.panda().map(|(a, s)| (a.to_path_buf(), s.clone()))?;
    let Setup { plant, controllers, opts } = setup;
    let mut stage = Stage::new(&assets, &scene, &opts, controllers, look).map_err(panda_failed)?;
    let threads = a.encoders.map(|n| n as usize).unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));
    let encoders = Encoders::new(threads, size);
    bar.set_message("render");
    let base = a.run.pretrain_seconds;
    let wall0 = Instant::now();
    // The video is encoded while the frames are drawn (a resumed render: from its PNGs, below).
    let mut pipe = if a.mp4 && done_before == 0 { video::VideoPipe::start(&dir, &scene.name, size, a.fps)? } else { None };
    let mut drawn = 0usize;
    let mut render_wall = 0.0;
    for i in 0..frames {
        stage.advance_to(i as f64 / a.fps).map_err(panda_failed)?;
        bar.set_position((base + stage.run.time()) as u64);
        if i < done_before {
            continue;
        }
        let t0 = Instant::now();
        let (_, list, hud) = stage.draw(size, "");
        let pixels = target.render(&gpu, &mut renderer, &stage.frame(&list), Some(&hud)).map_err(CliError::io)?;
        if let Some(pipe) = pipe.as_mut() {
            pipe.send(&pixels)?;
        }
        encoders.send(dir.join(frame_name(i)), pixels)?;
        render_wall += t0.elapsed().as_secs_f64();
        drawn += 1;
    }
    encoders.finish()?;
    let frames_wall = wall0.elapsed().as_secs_f64();
    let (out, controllers) = stage.finish().map_err(panda_failed)?;
    bar.finish_and_clear();
    let mut setup = Setup { plant, controllers, opts };
    let mut json = run_json(&a.run, &setup, &out);
    json["frames"] = serde_json::json!(frames);
    json["frames_drawn"] = serde_json::json!(drawn);
    json["fps"] = serde_json::json!(a.fps);
    json["width"] = serde_json::json!(a.view.width);
    json["height"] = serde_json::json!(a.view.height);
    json["backend"] = serde_json::json!(gpu.info.backend);
    json["adapter"] = serde_json::json!(gpu.info.name);
    json["driver"] = serde_json::json!(gpu.info.driver);
    json["antialias"] = serde_json::json!(renderer.antialias().name());
    // Frames drawn per second of wall time, readback and PNG writing included.
    json["render_fps"] = serde_json::json!(if frames_wall > 0.0 { drawn as f64 / frames_wall } else { 0.0 });
    json["render_ms_per_frame"] = serde_json::json!(if drawn > 0 { 1e3 * render_wall / drawn as f64 } else { 0.0 });
    if a.mp4 {
        // A resumed render has frames it did not draw: its video is read from the PNGs.
        let video = match pipe {
            Some(pipe) => Some(pipe.finish()?),
            None if done_before > 0 => video::encode_frames(&dir, &scene.name, a.fps)?,
            None => None,
        };
        json["video"] = match video {
            Some(p) => serde_json::json!(p.file_name().map(|f| f.to_string_lossy().to_string())),
            None => serde_json::Value::Null,
        };
    }
    write_outputs(&a.run, &mut setup, &out, &json, &dir)?;
    eprintln!("{drawn} frames ({frames} in all) at {}x{} on {} -> {}", a.view.width, a.view.height, gpu.info, dir.display());
    Ok(())
}
