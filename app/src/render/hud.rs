//! The HUD, drawn with egui in the scene's pass (offscreen and in the window alike):
//! sim time, controller, the operator's current phase (the scene's waypoint captions),
//! f_h, setpoint and damping ratio of every controlled axis, and a scrolling plot of f_h
//! and the setpoint over the last 10 s (the paper's Fig. 10 as it happens) along the axis
//! the operator pushes hardest, labelled.
//!
//! Everything is painted on one foreground layer with fixed geometry, so the first frame
//! is complete (egui's windows skip their first frame to measure themselves) and the same
//! state gives the same pixels.

use std::collections::VecDeque;

use egui::{Align2, Color32, FontId, Id, LayerId, Order, Pos2, Rect, Stroke, Vec2};
use qlmpvic_sim::panda::closed_loop::LoopView;

pub use super::post::Panel;
pub use super::renderer::HudPaint;

/// Seconds of history in the plot.
pub const PLOT_SECONDS: f64 = 10.0;
/// History sample spacing [s].
pub const SAMPLE_EVERY: f64 = 0.02;

const AXES: [&str; 3] = ["x", "y", "z"];
const FORCE_COLOUR: Color32 = Color32::from_rgb(245, 110, 40);
const SETPOINT_COLOUR: Color32 = Color32::from_rgb(70, 190, 255);
const PHASE_COLOUR: Color32 = Color32::from_rgb(255, 214, 90);

/// egui's own fonts (Hack for numbers, Ubuntu-Light for labels) from
/// epaint_default_fonts.
fn fonts() -> egui::FontDefinitions {
    use std::sync::Arc;
    let mut f = egui::FontDefinitions::empty();
    for (name, bytes) in [("Hack", epaint_default_fonts::HACK_REGULAR), ("Ubuntu-Light", epaint_default_fonts::UBUNTU_LIGHT)] {
        f.font_data.insert(name.into(), Arc::new(egui::FontData::from_static(bytes)));
    }
    f.families.insert(egui::FontFamily::Monospace, vec!["Hack".into(), "Ubuntu-Light".into()]);
    f.families.insert(egui::FontFamily::Proportional, vec!["Ubuntu-Light".into(), "Hack".into()]);
    f
}

/// Seconds over which the plotted axis is chosen (the largest RMS force).
const AXIS_WINDOW: f64 = 2.0;

/// One sample of the plots' history, every axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub f_h: [f32; 3],
    pub setpoint: [f32; 3],
    pub damping_ratio: [f32; 3],
    /// The Lyapunov value V (eq. 31) of the first controller, NaN when it has none.
    pub lyapunov: f32,
}

pub struct Hud {
    ctx: egui::Context,
    controller: String,
    scene: String,
    history: VecDeque<Sample>,
    next_sample: f64,
    /// The controlled axes (0-2).
    axes: Vec<usize>,
    /// The setpoint's range along each axis (the walls), for the plot's right scale.
    setpoint_range: [(f32, f32); 3],
    /// The label of the inset view, when the image has one (framed and labelled here).
    inset: Option<String>,
}

impl Hud {
    pub fn new(controller: &str, scene: &str, axes: &[usize], walls: ([f64; 3], [f64; 3])) -> Self {
        let ctx = egui::Context::default();
        ctx.set_visuals(egui::Visuals::dark());
        ctx.set_fonts(fonts());
        Hud {
            ctx,
            controller: controller.into(),
            scene: scene.into(),
            history: VecDeque::new(),
            next_sample: 0.0,
            axes: if axes.is_empty() { vec![2] } else { axes.to_vec() },
            setpoint_range: [0, 1, 2].map(|i| (walls.0[i] as f32, walls.1[i] as f32)),
            inset: None,
        }
    }

    /// Frames and labels the inset view (`renderer::inset_rect`), or no inset.
    pub fn set_inset(&mut self, label: Option<String>) {
        self.inset = label;
    }

    /// The controlled axis with the largest RMS force over the last `AXIS_WINDOW`: the one
    /// the plots show (the first controlled axis before any force).
    pub fn plotted_axis(&self) -> usize {
        let t1 = self.history.back().map_or(0.0, |s| s.t);
        let power = |a: usize| self.history.iter().rev().take_while(|s| s.t > t1 - AXIS_WINDOW).map(|s| s.f_h[a].powi(2)).sum::<f32>();
        self.axes.iter().copied().fold(self.axes[0], |best, a| if power(a) > power(best) * 1.0001 + 1e-6 { a } else { best })
    }

    /// The egui context (the window's input state is bound to it).
    pub fn context(&self) -> &egui::Context {
        &self.ctx
    }

    /// Draws into `ctx` from now on (a window keeps one context across scene changes).
    pub fn set_context(&mut self, ctx: egui::Context) {
        self.ctx = ctx;
    }

    /// Whether a history sample is due at `t` (call after every step).
    pub fn sample_due(&self, t: f64) -> bool {
        t + 1e-9 >= self.next_sample
    }

    /// Adds a sample to the plots' history.
    pub fn record(&mut self, s: Sample) {
        self.next_sample = s.t + SAMPLE_EVERY;
        self.history.push_back(s);
        while self.history.front().is_some_and(|h| h.t < s.t - PLOT_SECONDS) {
            self.history.pop_front();
        }
    }

    /// The HUD of `view` for an image of `size` pixels; `status` is an extra line
    /// (e.g. "paused").
    pub fn paint(&mut self, view: &LoopView, size: (u32, u32), status: &str) -> HudPaint {
        self.paint_with(view, size, status, None, |_, _, _| Vec::new()).0
    }

    /// The HUD with `extra` ui (the window's panel, which returns the backdrops it left to
    /// the renderer) in the same egui pass, on `input` from the window (pointer, keys,
    /// its pixels per point) or, without it, on a fixed input for an image of `size`.
    pub fn paint_with(
        &mut self,
        view: &LoopView,
        size: (u32, u32),
        status: &str,
        input: Option<egui::RawInput>,
        extra: impl FnOnce(&egui::Context, &VecDeque<Sample>, usize) -> Vec<Backdrop>,
    ) -> (HudPaint, egui::PlatformOutput) {
        let raw = input.unwrap_or_else(|| Self::fixed_input(view.t, size));
        self.ctx.begin_pass(raw);
        let axis = self.plotted_axis();
        let mut backdrops = extra(&self.ctx, &self.history, axis);
        backdrops.extend(self.draw(view, status, axis));
        let out = self.ctx.end_pass();
        let primitives = self.ctx.tessellate(out.shapes, out.pixels_per_point);
        let ppp = out.pixels_per_point;
        let panels = backdrops.into_iter().map(|b| b.panel(ppp)).collect();
        (HudPaint { primitives, textures: out.textures_delta, pixels_per_point: ppp, panels }, out.platform_output)
    }

    /// The input of an image of `size` at time `t`: no pointer, 720 px is a point a pixel.
    fn fixed_input(t: f64, size: (u32, u32)) -> egui::RawInput {
        // Scale with the image height: 720 px is 1 pixel per point.
        let ppp = (size.1 as f32 / 720.0).clamp(0.35, 4.0);
        let mut raw = egui::RawInput {
            screen_rect: Some(Rect::from_min_size(Pos2::ZERO, Vec2::new(size.0 as f32 / ppp, size.1 as f32 / ppp))),
            time: Some(t),
            max_texture_side: Some(4096),
            ..Default::default()
        };
        if let Some(v) = raw.viewports.get_mut(&egui::ViewportId::ROOT) {
            v.native_pixels_per_point = Some(ppp);
        } else {
            let info = egui::ViewportInfo { native_pixels_per_point: Some(ppp), ..Default::default() };
            raw.viewports.insert(egui::ViewportId::ROOT, info);
        }
        raw
    }

    /// The HUD's text and plot along `axis`; returns the panels under them.
    fn draw(&self, view: &LoopView, status: &str, axis: usize) -> Vec<Backdrop> {
        let painter = self.ctx.layer_painter(LayerId::new(Order::Foreground, Id::unique("qlmpvic hud")));
        // What the window's side panel leaves (all of it offscreen).
        let screen = self.ctx.root_ui(|ui| ui.available_rect_before_wrap());
        let text = Color32::from_rgb(235, 235, 235);
        let dim = Color32::from_rgb(170, 175, 185);
        let font = FontId::monospace(14.0);
        let a = AXES[axis];
        let mut y = 20.0;
        let rows = 3 + self.axes.len() + 1 + usize::from(!view.phase.is_empty()) + usize::from(!status.is_empty());
        let panel = Rect::from_min_size(Pos2::new(12.0, 12.0), Vec2::new(300.0, 20.0 * rows as f32 + 14.0));
        let mut panels = vec![Backdrop::hud(panel)];
        let mut line = |cells: &[(f32, String, Color32)]| {
            for (x, s, c) in cells {
                painter.text(Pos2::new(24.0 + x, y), Align2::LEFT_TOP, s, font.clone(), *c);
            }
            y += 20.0;
        };
        line(&[(0.0, format!("t {:>8.2} s", view.t), text)]);
        line(&[(0.0, format!("{} / {}", self.controller, self.scene), text)]);
        if !view.phase.is_empty() {
            line(&[(0.0, format!("> {}", view.phase), PHASE_COLOUR)]);
        }
        line(&[(0.0, "axis".into(), dim), (50.0, "f_h [N]".into(), FORCE_COLOUR), (124.0, "x_d [m]".into(), SETPOINT_COLOUR), (200.0, "zeta".into(), dim)]);
        for &i in &self.axes {
            // The plotted axis in full colour, the others dimmed.
            let (f, s, z) = if i == axis { (FORCE_COLOUR, SETPOINT_COLOUR, text) } else { (dim, dim, dim) };
            let mark = if i == axis { ">" } else { " " };
            line(&[
                (0.0, format!("{mark} {}", AXES[i]), z),
                (42.0, format!("{:>7.2}", view.f_h[i]), f),
                (116.0, format!("{:>7.3}", view.setpoint[i]), s),
                (192.0, format!("{:>6.3}", view.damping_ratio[i]), z),
            ]);
        }
        line(&[(0.0, format!("stiffness  {:>6.0} N/m", view.stiffness[axis]), dim)]);
        if !status.is_empty() {
            line(&[(0.0, status.to_string(), dim)]);
        }

        if let Some(label) = &self.inset {
            // The inset's pixels in points (the HUD's unit).
            let ppp = self.ctx.pixels_per_point();
            let px = (screen.width() * ppp, screen.height() * ppp);
            let (x, y, w, h) = super::renderer::inset_rect((px.0.round() as u32, px.1.round() as u32));
            let r = Rect::from_min_size(Pos2::new(x as f32, y as f32) / ppp, Vec2::new(w as f32, h as f32) / ppp);
            painter.rect_stroke(r, 0.0, Stroke::new(2.0, Color32::from_rgb(235, 235, 235)), egui::StrokeKind::Outside);
            let tag = Rect::from_min_size(r.min, Vec2::new(9.0 + 7.5 * label.len() as f32, 20.0));
            painter.rect_filled(tag, 0.0, PANEL);
            painter.text(tag.min + Vec2::new(5.0, 3.0), Align2::LEFT_TOP, label, FontId::proportional(13.0), text);
        }

        // The plot along the bottom.
        let w = (screen.width() - 24.0).min(560.0);
        let plot = Rect::from_min_size(Pos2::new(12.0, screen.bottom() - 170.0), Vec2::new(w, 158.0));
        panels.push(Backdrop::hud(plot));
        let inner = Rect::from_min_max(plot.min + Vec2::new(46.0, 24.0), plot.max - Vec2::new(52.0, 22.0));
        painter.text(plot.min + Vec2::new(10.0, 5.0), Align2::LEFT_TOP, format!("f_h,{a} [N]"), FontId::proportional(12.0), FORCE_COLOUR);
        painter.text(
            Pos2::new(plot.max.x - 10.0, plot.min.y + 5.0),
            Align2::RIGHT_TOP,
            format!("setpoint {a} [m]"),
            FontId::proportional(12.0),
            SETPOINT_COLOUR,
        );
        let grid = Stroke::new(1.0, Color32::from_rgba_unmultiplied(255, 255, 255, 30));
        for k in 0..=4 {
            let y = inner.top() + inner.height() * k as f32 / 4.0;
            painter.line_segment([Pos2::new(inner.left(), y), Pos2::new(inner.right(), y)], grid);
        }
        let t1 = view.t;
        let t0 = t1 - PLOT_SECONDS;
        for s in 0..=10 {
            let ts = (t0.max(0.0) / 1.0).floor() + s as f64;
            if ts < t0 || ts > t1 {
                continue;
            }
            let x = inner.left() + inner.width() * ((ts - t0) / PLOT_SECONDS) as f32;
            painter.line_segment([Pos2::new(x, inner.top()), Pos2::new(x, inner.bottom())], grid);
            if (ts as i64) % 2 == 0 {
                painter.text(Pos2::new(x, inner.bottom() + 3.0), Align2::CENTER_TOP, format!("{ts:.0}"), FontId::proportional(11.0), dim);
            }
        }
        // Force scale: symmetric, at least 10 N, rounded up to 10 N.
        let fmax = self.history.iter().map(|h| h.f_h[axis].abs()).fold(10.0f32, f32::max);
        let fmax = (fmax / 10.0).ceil() * 10.0;
        let (s_lo, s_hi) = self.setpoint_range[axis];
        for (k, (fv, sv)) in [(fmax, s_hi), (0.0, 0.5 * (s_lo + s_hi)), (-fmax, s_lo)].into_iter().enumerate() {
            let y = inner.top() + inner.height() * k as f32 / 2.0;
            painter.text(Pos2::new(inner.left() - 6.0, y), Align2::RIGHT_CENTER, format!("{fv:.0}"), FontId::proportional(11.0), FORCE_COLOUR);
            painter.text(Pos2::new(inner.right() + 6.0, y), Align2::LEFT_CENTER, format!("{sv:.2}"), FontId::proportional(11.0), SETPOINT_COLOUR);
        }
        let x_of = |t: f64| inner.left() + inner.width() * ((t - t0) / PLOT_SECONDS).clamp(0.0, 1.0) as f32;
        let y_force = |f: f32| inner.center().y - 0.5 * inner.height() * (f / fmax).clamp(-1.0, 1.0);
        let y_set = |s: f32| inner.bottom() - inner.height() * ((s - s_lo) / (s_hi - s_lo).max(1e-6)).clamp(0.0, 1.0);
        let force: Vec<Pos2> = self.history.iter().map(|h| Pos2::new(x_of(h.t), y_force(h.f_h[axis]))).collect();
        let setpoint: Vec<Pos2> = self.history.iter().map(|h| Pos2::new(x_of(h.t), y_set(h.setpoint[axis]))).collect();
        if force.len() >= 2 {
            painter.line(setpoint, Stroke::new(2.0, SETPOINT_COLOUR));
            painter.line(force, Stroke::new(2.0, FORCE_COLOUR));
        }
        panels
    }
}

/// The HUD panels' colour and corner radius in points.
const PANEL: Color32 = Color32::from_rgba_unmultiplied_const(18, 20, 24, 200);
const PANEL_RADIUS: f32 = 6.0;

/// A filled rounded rectangle under egui's shapes, in points, that the renderer draws
/// ([`Panel`]): egui's own fills are textured meshes, dear on CPU rasterisers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Backdrop {
    pub rect: Rect,
    pub colour: Color32,
    pub radius: f32,
}

impl Backdrop {
    fn hud(rect: Rect) -> Self {
        Backdrop { rect, colour: PANEL, radius: PANEL_RADIUS }
    }

    /// The panel at `ppp` pixels a point.
    fn panel(self, ppp: f32) -> Panel {
        let r = self.rect;
        Panel {
            rect: [r.min.x * ppp, r.min.y * ppp, r.max.x * ppp, r.max.y * ppp],
            colour: self.colour.to_srgba_unmultiplied().map(|c| c as f32 / 255.0),
            radius: [self.radius * ppp, 0.0, 0.0, 0.0],
        }
    }
}
