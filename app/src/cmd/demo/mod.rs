//! `qlmpvic demo`: you are the human. A Panda scene in a window in real time through the
//! same renderer as `render`, with an egui side panel (scene, controller, human mode,
//! the scripted human's gains, learning, pause, reset, speed, live plots). In mouse mode
//! a left-drag from the hand pulls it with a spring-damper from the cursor's point on a
//! camera-facing plane, which the controller senses like the scripted human's force.
//! Right-drag (or a left-drag off the hand) orbits, the wheel zooms; space pauses, R
//! resets, P writes a screenshot, Esc quits. `--exit-after T --screenshot PNG` and
//! `--drag-script FILE` make it scriptable (it works under Xvfb); at exit the run so far
//! is written to `--out` (trace.csv, run.json).

mod panel;
mod script;
mod session;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use clap::Args;
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use self::panel::Change;
use self::session::Session;
use crate::args::RunArgs;
use crate::args::ViewArgs;
use crate::output::progress_bar;
use crate::output::write_png;
use crate::render::gpu::{Backend, Gpu};
use crate::render::offscreen::Offscreen;
use crate::render::renderer::Renderer;
use crate::{bounded_f64, CliError};

#[derive(Args, Clone, Debug)]
pub struct DemoArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Write the window's image here when exiting (with --exit-after) or on P.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Exit when the simulation reaches this time [s].
    #[arg(long, value_parser = bounded_f64(0.0, 1e6))]
    pub exit_after: Option<f64>,
    /// Drive the mouse from a file of timed cursor positions (`T X Y`, or `T @ DX DY`
    /// from the hand; pressed at the first, released after the last); turns mouse mode on.
    #[arg(long)]
    pub drag_script: Option<PathBuf>,
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    gpu: Gpu,
    renderer: Renderer,
    input: egui_winit::State,
}

struct Demo {
    session: Option<Session>,
    backend: Backend,
    gfx: Option<Gfx>,
    last: Option<Instant>,
    orbit: Option<(f64, f64)>,
    shots: u32,
    error: Option<CliError>,
}

impl Demo {
    fn fail(&mut self, el: &ActiveEventLoop, e: CliError) {
        self.error = Some(e);
        el.exit();
    }

    fn start(&mut self, el: &ActiveEventLoop) -> Result<(), CliError> {
        let session = self.session.as_mut().expect("made before the window");
        let attrs =
            Window::default_attributes().with_title("qlmpvic demo").with_inner_size(PhysicalSize::new(session.args.view.width, session.args.view.height));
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
        session.size = (config.width, config.height);
        let renderer = Renderer::new(&gpu, format, &session.stage.look.meshes, session.args.view.antialias);
        let ctx = session.stage.hud.context().clone();
        let max_side = gpu.device.limits().max_texture_dimension_2d as usize;
        let input = egui_winit::State::new(ctx, egui::ViewportId::ROOT, &*window, Some(window.scale_factor() as f32), None, Some(max_side));
        self.gfx = Some(Gfx { window, surface, config, gpu, renderer, input });
        Ok(())
    }

    fn redraw(&mut self, el: &ActiveEventLoop) -> Result<(), CliError> {
        let now = Instant::now();
        let dt = self.last.map(|l| now.duration_since(l).as_secs_f64());
        self.last = Some(now);
        let (Some(session), Some(gfx)) = (self.session.as_mut(), self.gfx.as_mut()) else {
            return Ok(());
        };
        if let Some(dt) = dt {
            session.record_frame(1e3 * dt);
        }
        let dt = dt.unwrap_or(0.0);
        session.advance(dt)?;
        let exiting = session.args.exit_after.is_some_and(|e| session.stage.run.time() + 1e-9 >= e);
        let shot = if exiting { session.args.screenshot.clone() } else { None };
        let changes = draw(session, gfx, shot.as_deref())?;
        for c in changes {
            session.apply(c)?;
        }
        if exiting {
            el.exit();
            return Ok(());
        }
        gfx.window.request_redraw();
        Ok(())
    }

    fn screenshot_now(&mut self) -> Result<(), CliError> {
        let (Some(session), Some(gfx)) = (self.session.as_mut(), self.gfx.as_mut()) else {
            return Ok(());
        };
        self.shots += 1;
        let path = session.args.screenshot.clone().unwrap_or_else(|| PathBuf::from(format!("qlmpvic-screenshot-{:03}.png", self.shots)));
        draw(session, gfx, Some(&path)).map(|_| ())
    }

    fn key(&mut self, el: &ActiveEventLoop, key: Key) -> Result<(), CliError> {
        let Some(session) = self.session.as_mut() else {
            return Ok(());
        };
        match key {
            Key::Named(NamedKey::Space) => session.apply(Change::Paused(!session.panel.paused)),
            Key::Named(NamedKey::Escape) => {
                el.exit();
                Ok(())
            }
            Key::Character(c) if c.eq_ignore_ascii_case("r") => session.apply(Change::Reset),
            Key::Character(c) if c.eq_ignore_ascii_case("p") => self.screenshot_now(),
            Key::Character(c) if c.eq_ignore_ascii_case("c") => {
                session.stage.next_shot();
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

/// Draws one frame into the window (and into `shot` as a PNG); returns the panel's changes.
fn draw(session: &mut Session, gfx: &mut Gfx, shot: Option<&Path>) -> Result<Vec<Change>, CliError> {
    let size = (gfx.config.width, gfx.config.height);
    // Centre the scene in the part of the window left of the panel.
    let panel_px = panel::PANEL_WIDTH * gfx.window.scale_factor() as f32;
    session.stage.camera.ndc_shift_x = -(panel_px / size.0.max(1) as f32).min(0.5);
    let view = session.stage.run.view();
    let list = session.stage.look.draw_list(&view, &session.stage.overlays);
    let raw = gfx.input.take_egui_input(&gfx.window);
    let status = if session.panel.paused { "paused (space)" } else { "" };
    let panel_state = session.panel.clone();
    let mut changes = Vec::new();
    let (hud, platform) = session.stage.hud.paint_with(&view, size, status, Some(raw), |ctx, history, axis| {
        let (changed, backdrops) = panel::ui(ctx, &panel_state, history, axis);
        changes = changed;
        backdrops
    });
    gfx.input.handle_platform_output(&gfx.window, platform);
    let frame = session.stage.frame(&list);
    if let Some(path) = shot {
        let mut target = Offscreen::new(&gfx.gpu, size, gfx.config.format);
        let pixels = target.render(&gfx.gpu, &mut gfx.renderer, &frame, Some(&hud)).map_err(CliError::io)?;
        write_png(path, size, &pixels)?;
        eprintln!("screenshot at t = {:.2} s -> {}", session.stage.run.time(), path.display());
    }
    let texture = match gfx.surface.get_current_texture() {
        wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
        wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => return Ok(changes),
        wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
            gfx.surface.configure(&gfx.gpu.device, &gfx.config);
            return Ok(changes);
        }
        other => return Err(CliError::io(format!("{}: no frame from the window: {other:?}", gfx.gpu.info))),
    };
    let target = texture.texture.create_view(&Default::default());
    let mut encoder = gfx.gpu.device.create_command_encoder(&Default::default());
    gfx.renderer.encode(&gfx.gpu, &mut encoder, &target, size, &frame, Some(&hud));
    gfx.gpu.queue.submit([encoder.finish()]);
    gfx.window.pre_present_notify();
    gfx.gpu.queue.present(texture);
    Ok(changes)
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
        let consumed = match self.gfx.as_mut() {
            Some(g) => g.input.on_window_event(&g.window, &event).consumed,
            None => false,
        };
        let res = match event {
            WindowEvent::CloseRequested => {
                el.exit();
                Ok(())
            }
            WindowEvent::Resized(s) => {
                if let (Some(g), Some(session)) = (self.gfx.as_mut(), self.session.as_mut()) {
                    g.config.width = s.width.max(1);
                    g.config.height = s.height.max(1);
                    g.surface.configure(&g.gpu.device, &g.config);
                    session.size = (g.config.width, g.config.height);
                    g.window.request_redraw();
                }
                Ok(())
            }
            WindowEvent::RedrawRequested => self.redraw(el),
            _ if consumed => Ok(()),
            WindowEvent::MouseInput { .. } | WindowEvent::CursorMoved { .. } if self.session.as_ref().is_some_and(|s| s.scripted()) => Ok(()),
            WindowEvent::MouseInput { state, button, .. } => {
                let Some(session) = self.session.as_mut() else {
                    return;
                };
                match (button, state) {
                    (MouseButton::Left, ElementState::Pressed) if session.press() => {}
                    (MouseButton::Left | MouseButton::Right, ElementState::Pressed) => self.orbit = Some(session.cursor()),
                    (MouseButton::Left | MouseButton::Right, ElementState::Released) => {
                        session.release();
                        self.orbit = None;
                    }
                    _ => {}
                }
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                if let Some(session) = self.session.as_mut() {
                    session.move_cursor(position.x, position.y);
                    if let Some((x0, y0)) = self.orbit {
                        session.stage.camera.orbit(((position.x - x0) * 0.008) as f32, ((position.y - y0) * 0.008) as f32);
                        self.orbit = Some((position.x, position.y));
                    }
                }
                Ok(())
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                if let Some(session) = self.session.as_mut() {
                    session.stage.camera.zoom(0.9f32.powf(lines));
                }
                Ok(())
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed && !event.repeat => self.key(el, event.logical_key),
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
    let backend = a.view.backend;
    if a.screenshot.is_some() && a.exit_after.is_none() {
        eprintln!("--screenshot without --exit-after: P writes it");
    }
    let script = match &a.drag_script {
        Some(p) => script::load(p).map_err(CliError::usage)?,
        None => Vec::new(),
    };
    let bar = progress_bar(a.run.pretrain_seconds);
    let session = Session::new(a, script, &bar)?;
    bar.finish_and_clear();
    let event_loop = EventLoop::new().map_err(|e| CliError::io(format!("cannot open the display: {e} (is DISPLAY set? under CI: Xvfb)")))?;
    let mut app = Demo { session: Some(session), backend, gfx: None, last: None, orbit: None, shots: 0, error: None };
    event_loop.run_app(&mut app).map_err(|e| CliError::io(format!("window: {e}")))?;
    // Drop the window and the GPU before writing the run out.
    app.gfx = None;
    if let Some(e) = app.error {
        return Err(e);
    }
    if let Some(session) = app.session.take() {
        let dir = session.write_outputs()?;
        let _ = dir;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        d: DemoArgs,
    }

    fn session(args: &[&str]) -> Session {
        let mut all = vec!["demo"];
        all.extend_from_slice(args);
        let a = Wrap::try_parse_from(all).unwrap().d;
        Session::new(a, Vec::new(), &indicatif::ProgressBar::hidden()).unwrap()
    }

    #[test]
    fn switching_controller_and_scene_from_the_panel_resets_the_run() {
        let mut s = session(&["--controller", "fixed", "--seconds", "3"]);
        s.advance(0.2).unwrap();
        s.advance(0.2).unwrap();
        assert!(s.stage.run.time() > 0.39);
        s.apply(Change::Controller("mbrlc".into())).unwrap();
        assert_eq!(s.stage.run.time(), 0.0);
        assert_eq!(s.stage.run.controllers()[0].name(), "mbrlc");
        s.advance(0.2).unwrap();
        s.apply(Change::Scene("sealing-gun".into())).unwrap();
        assert_eq!(s.stage.run.scene().name, "sealing-gun");
        assert_eq!(s.stage.run.controllers()[0].name(), "mbrlc");
        s.apply(Change::Controller("qlmpvic".into())).unwrap();
        s.apply(Change::Learning(false)).unwrap();
        s.apply(Change::Speed(9.0)).unwrap();
        assert_eq!(s.panel.speed, 4.0);
        s.advance(0.2).unwrap();
        assert!((s.stage.run.time() - 0.8).abs() < 2e-3, "{}", s.stage.run.time());
        s.apply(Change::Paused(true)).unwrap();
        s.advance(0.2).unwrap();
        assert!((s.stage.run.time() - 0.8).abs() < 2e-3);
        s.apply(Change::Subject { stiffness: 300.0, damping: 20.0 }).unwrap();
        assert_eq!(s.stage.run.subject().stiffness, 300.0);
        s.apply(Change::Reset).unwrap();
        assert_eq!(s.stage.run.time(), 0.0);
        assert_eq!(s.stage.run.subject().stiffness, 300.0, "the gains survive a reset");
    }

    #[test]
    fn the_panel_starts_with_the_scenes_operator_and_a_new_scene_brings_its_own() {
        let mut s = session(&["--controller", "fixed", "--seconds", "3", "--scene", "deposition"]);
        assert_eq!((s.panel.stiffness, s.panel.damping), (1000.0, 50.0));
        s.apply(Change::Reset).unwrap();
        assert_eq!(s.stage.run.subject().stiffness, 1000.0);
        assert_eq!(s.stage.run.subject().intrinsic_share, 0.6);
        s.apply(Change::Scene("lift".into())).unwrap();
        assert_eq!((s.panel.stiffness, s.stage.run.subject().stiffness), (400.0, 400.0));
        assert_eq!(s.stage.run.subject().intrinsic_share, 0.0);
        s.apply(Change::Scene("gear-assembly".into())).unwrap();
        assert_eq!((s.panel.stiffness, s.stage.run.subject().damping), (1000.0, 50.0));
        assert_eq!(s.stage.run.subject().intrinsic_share, 0.6);
        let given = session(&["--controller", "fixed", "--seconds", "3", "--scene", "deposition", "--human-stiffness", "700"]);
        assert_eq!(given.panel.stiffness, 700.0);
    }

    #[test]
    fn a_mouse_drag_from_the_hand_pulls_it_up() {
        let mut s = session(&["--controller", "fixed", "--seconds", "6"]);
        s.apply(Change::MouseMode(true)).unwrap();
        s.advance(0.2).unwrap();
        let z0 = s.stage.run.view().tcp[2];
        let (hx, hy) = s.hand_on_screen().unwrap();
        // Far from the hand nothing is grabbed.
        s.move_cursor(hx + 200.0, hy);
        assert!(!s.press());
        s.move_cursor(hx, hy);
        assert!(s.press());
        for k in 1..=10 {
            s.move_cursor(hx, hy - 15.0 * k as f64);
            s.advance(0.15).unwrap();
        }
        for _ in 0..8 {
            s.advance(0.25).unwrap();
        }
        let v = s.stage.run.view();
        assert!(v.tcp[2] - z0 > 0.1, "the hand rose {} m", v.tcp[2] - z0);
        assert!(v.f_h[2] > 0.0);
        s.release();
        s.advance(0.1).unwrap();
        assert_eq!(s.stage.run.view().f_h, [0.0; 3], "released, nobody pushes");
    }
}
