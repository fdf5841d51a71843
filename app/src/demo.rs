//! `qlmpvic demo`: a Panda scene in a window in real time, through the same renderer as
//! `render`. Drag to orbit, wheel to zoom, space pauses, R resets the scene (the
//! controllers keep what they learned), P writes a screenshot. `--screenshot PATH
//! --exit-after SECONDS` runs to that simulated time, writes the image and exits, for
//! scripted use (it works under Xvfb).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use clap::Args;
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use qlmpvic_sim::panda::scene::PandaScene;

use crate::render::gpu::{Backend, Gpu};
use crate::render::look::Look;
use crate::render::offscreen::Offscreen;
use crate::render::renderer::Renderer;
use crate::render::stage::{look_of, Stage};
use crate::render_cmd::write_png;
use crate::run::{progress_bar, RunArgs};
use crate::run_panda::{assets_dir, panda_failed, prepare, PandaSetup};
use crate::{bounded_f64, CliError};

#[derive(Args, Clone, Debug)]
pub struct DemoArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Window width and height [px].
    #[arg(long, default_value_t = 1280, value_parser = clap::value_parser!(u32).range(64..=8192))]
    pub width: u32,
    #[arg(long, default_value_t = 720, value_parser = clap::value_parser!(u32).range(64..=8192))]
    pub height: u32,
    /// Graphics backend: auto, vulkan or gl.
    #[arg(long, default_value = "auto")]
    pub backend: String,
    /// Draw the robot with the franka_description meshes under DIR.
    #[arg(long)]
    pub mesh_root: Option<PathBuf>,
    /// Write the window's image here when exiting (with --exit-after) or on P.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Exit when the simulation reaches this time [s].
    #[arg(long, value_parser = bounded_f64(0.0, 1e6))]
    pub exit_after: Option<f64>,
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    gpu: Gpu,
    renderer: Renderer,
}

struct Demo {
    args: DemoArgs,
    backend: Backend,
    setup: Option<PandaSetup>,
    look: Option<Look>,
    stage: Option<Stage>,
    gfx: Option<Gfx>,
    paused: bool,
    last: Option<Instant>,
    drag: Option<(f64, f64)>,
    cursor: (f64, f64),
    shots: u32,
    error: Option<CliError>,
}

impl Demo {
    fn fail(&mut self, el: &ActiveEventLoop, e: CliError) {
        self.error = Some(e);
        el.exit();
    }

    fn start(&mut self, el: &ActiveEventLoop) -> Result<(), CliError> {
        let attrs = Window::default_attributes()
            .with_title("qlmpvic demo")
            .with_inner_size(PhysicalSize::new(self.args.width, self.args.height));
        let window = Arc::new(el.create_window(attrs).map_err(|e| CliError::io(format!("cannot open a window: {e} (is DISPLAY set?)")))?);
        let instance = Gpu::instance(self.backend, Some(el.owned_display_handle()));
        let surface = instance.create_surface(window.clone()).map_err(|e| CliError::io(format!("cannot draw into the window: {e}")))?;
        let gpu = Gpu::new(self.backend, instance, Some(&surface)).map_err(CliError::io)?;
        let caps = surface.get_capabilities(&gpu.adapter);
        // The shaders encode sRGB themselves: a plain 8-bit format.
        let format = [wgpu::TextureFormat::Bgra8Unorm, wgpu::TextureFormat::Rgba8Unorm]
            .into_iter()
            .find(|f| caps.formats.contains(f))
            .ok_or_else(|| CliError::io(format!("{}: the window offers no Bgra8Unorm/Rgba8Unorm format ({:?})", gpu.info, caps.formats)))?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::Fifo,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes[0],
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&gpu.device, &config);
        let look = self.look.take().expect("loaded before the window");
        let renderer = Renderer::new(&gpu, format, &look.meshes);
        let setup = self.setup.take().expect("prepared before the window");
        self.stage = Some(Stage::new(&setup.assets, &setup.scene, &setup.opts, setup.controllers, look).map_err(panda_failed)?);
        self.setup = Some(PandaSetup { controllers: Vec::new(), ..setup });
        self.gfx = Some(Gfx { window, surface, config, gpu, renderer });
        Ok(())
    }

    /// Back to the start of the scene with the same (learned) controllers.
    fn reset(&mut self) -> Result<(), CliError> {
        let (Some(stage), Some(setup)) = (self.stage.take(), self.setup.as_ref()) else { return Ok(()) };
        let (look, controllers) = stage.into_parts();
        self.stage = Some(Stage::new(&setup.assets, &setup.scene, &setup.opts, controllers, look).map_err(panda_failed)?);
        self.last = None;
        Ok(())
    }

    fn screenshot(&mut self, path: &std::path::Path) -> Result<(), CliError> {
        let (Some(gfx), Some(stage)) = (self.gfx.as_mut(), self.stage.as_mut()) else { return Ok(()) };
        let size = (gfx.config.width, gfx.config.height);
        let mut target = Offscreen::new(&gfx.gpu, size, gfx.config.format);
        let (_, list, hud) = stage.draw(size, "");
        let pixels = target.render(&gfx.gpu, &mut gfx.renderer, &stage.frame(&list), Some(&hud)).map_err(CliError::io)?;
        write_png(path, size, &pixels)?;
        eprintln!("screenshot at t = {:.2} s -> {}", stage.run.time(), path.display());
        Ok(())
    }

    fn redraw(&mut self, el: &ActiveEventLoop) -> Result<(), CliError> {
        let now = Instant::now();
        let dt = self.last.map_or(0.0, |l| now.duration_since(l).as_secs_f64()).min(0.1);
        self.last = Some(now);
        let Some(stage) = self.stage.as_mut() else { return Ok(()) };
        if !self.paused {
            let mut t = stage.run.time() + dt;
            if let Some(e) = self.args.exit_after {
                t = t.min(e);
            }
            stage.advance_to(t).map_err(panda_failed)?;
        }
        if let Some(e) = self.args.exit_after {
            if stage.run.time() + 1e-9 >= e {
                if let Some(p) = self.args.screenshot.clone() {
                    self.screenshot(&p)?;
                }
                el.exit();
                return Ok(());
            }
        }
        if stage.run.done() {
            self.reset()?;
        }
        let (Some(gfx), Some(stage)) = (self.gfx.as_mut(), self.stage.as_mut()) else { return Ok(()) };
        let frame = match gfx.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                gfx.window.request_redraw();
                return Ok(());
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                gfx.surface.configure(&gfx.gpu.device, &gfx.config);
                gfx.window.request_redraw();
                return Ok(());
            }
            other => return Err(CliError::io(format!("{}: no frame from the window: {other:?}", gfx.gpu.info))),
        };
        let view = frame.texture.create_view(&Default::default());
        let size = (gfx.config.width, gfx.config.height);
        let status = if self.paused { "paused (space)" } else { "drag orbit, wheel zoom, R reset, P shot" };
        let (_, list, hud) = stage.draw(size, status);
        let mut encoder = gfx.gpu.device.create_command_encoder(&Default::default());
        gfx.renderer.encode(&gfx.gpu, &mut encoder, &view, size, &stage.frame(&list), Some(&hud));
        gfx.gpu.queue.submit([encoder.finish()]);
        gfx.window.pre_present_notify();
        gfx.gpu.queue.present(frame);
        gfx.window.request_redraw();
        Ok(())
    }
}

impl ApplicationHandler for Demo {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gfx.is_none() {
            if let Err(e) = self.start(el) {
                self.fail(el, e);
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let res = match event {
            WindowEvent::CloseRequested => {
                el.exit();
                Ok(())
            }
            WindowEvent::Resized(s) => {
                if let Some(g) = self.gfx.as_mut() {
                    g.config.width = s.width.max(1);
                    g.config.height = s.height.max(1);
                    g.surface.configure(&g.gpu.device, &g.config);
                    g.window.request_redraw();
                }
                Ok(())
            }
            WindowEvent::RedrawRequested => self.redraw(el),
            WindowEvent::MouseInput { state, button: MouseButton::Left, .. } => {
                self.drag = (state == ElementState::Pressed).then_some(self.cursor);
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.cursor = (position.x, position.y);
                if let (Some((x0, y0)), Some(stage)) = (self.drag, self.stage.as_mut()) {
                    stage.camera.orbit(((position.x - x0) * 0.008) as f32, ((position.y - y0) * 0.008) as f32);
                    self.drag = Some(self.cursor);
                }
                Ok(())
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                if let Some(stage) = self.stage.as_mut() {
                    stage.camera.zoom(0.9f32.powf(lines));
                }
                Ok(())
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed && !event.repeat => match event.logical_key {
                Key::Named(NamedKey::Space) => {
                    self.paused = !self.paused;
                    Ok(())
                }
                Key::Named(NamedKey::Escape) => {
                    el.exit();
                    Ok(())
                }
                Key::Character(c) if c.eq_ignore_ascii_case("r") => self.reset(),
                Key::Character(c) if c.eq_ignore_ascii_case("p") => {
                    self.shots += 1;
                    let path = self.args.screenshot.clone().unwrap_or_else(|| PathBuf::from(format!("qlmpvic-screenshot-{:03}.png", self.shots)));
                    self.screenshot(&path)
                }
                _ => Ok(()),
            },
            _ => Ok(()),
        };
        if let Err(e) = res {
            self.fail(el, e);
        }
    }
}

pub fn demo(a: DemoArgs) -> Result<(), CliError> {
    if a.run.plant != "panda" {
        return Err(CliError::usage(format!("--plant {}: the demo shows the Panda only", a.run.plant)));
    }
    let backend = Backend::parse(&a.backend).map_err(|e| CliError::usage(format!("--backend: {e}")))?;
    if a.screenshot.is_some() && a.exit_after.is_none() {
        eprintln!("--screenshot without --exit-after: P writes it");
    }
    let assets = assets_dir(a.run.assets.as_deref())?;
    let scene = PandaScene::load(&assets, &a.run.scene).map_err(|e| CliError::usage(format!("--scene: {e}")))?;
    let look = look_of(&assets, &scene, a.mesh_root.as_deref()).map_err(CliError::usage)?;
    let bar = progress_bar(a.run.pretrain_seconds);
    let mut run = a.run.clone();
    // The demo runs until closed (the scene restarts at its end); --seconds is one pass.
    run.seconds = run.seconds.max(a.exit_after.unwrap_or(0.0));
    let setup = prepare(&run, &bar)?;
    bar.finish_and_clear();
    let event_loop = EventLoop::new().map_err(|e| CliError::io(format!("cannot open the display: {e} (is DISPLAY set? under CI: Xvfb)")))?;
    let mut app = Demo {
        args: a,
        backend,
        setup: Some(setup),
        look: Some(look),
        stage: None,
        gfx: None,
        paused: false,
        last: None,
        drag: None,
        cursor: (0.0, 0.0),
        shots: 0,
        error: None,
    };
    event_loop.run_app(&mut app).map_err(|e| CliError::io(format!("window: {e}")))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
