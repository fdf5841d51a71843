//! The demo's side panel (egui): scene, controller, human mode, the scripted human's
//! stiffness and damping, learning, pause, reset, simulation speed, frame time, and live
//! plots of f_h, setpoint, damping ratio and the Lyapunov value over the last 10 s.
//!
//! The panel only reports what the user changed ([`Change`]); the session applies it,
//! and the tests drive the session with the same values.

use std::collections::VecDeque;

use egui::{Color32, Pos2, Sense, Stroke, Vec2};

use crate::render::hud::{Backdrop, Sample, PLOT_SECONDS};

/// The choice for the FMU given with --controller-fmu.
pub const FMU_CONTROLLER: &str = "fmu";

/// What the panel shows (owned by the session).
#[derive(Clone, Debug, PartialEq)]
pub struct PanelState {
    pub scenes: Vec<String>,
    pub scene: String,
    pub controllers: Vec<String>,
    pub controller: String,
    pub mouse_mode: bool,
    pub stiffness: f64,
    pub damping: f64,
    pub learning: bool,
    pub paused: bool,
    /// Simulated seconds per wall second.
    pub speed: f64,
    /// Wall time of the last frame [ms].
    pub frame_ms: f64,
    pub sim_time: f64,
}

/// One thing the user changed.
#[derive(Clone, Debug, PartialEq)]
pub enum Change {
    Scene(String),
    Controller(String),
    MouseMode(bool),
    /// The scripted human's K_h [N/m] and D_h [N s/m] (applied by a reset).
    Subject {
        stiffness: f64,
        damping: f64,
    },
    Learning(bool),
    Paused(bool),
    Reset,
    Speed(f64),
}

/// Width of the panel [points].
pub const PANEL_WIDTH: f32 = 270.0;

/// Draws the panel on the right of the window; returns the user's changes and the
/// backdrops (the panel's and its plots' fills) left to the renderer.
pub fn ui(ctx: &egui::Context, s: &PanelState, history: &VecDeque<Sample>, axis: usize) -> (Vec<Change>, Vec<Backdrop>) {
    let mut out = Vec::new();
    let fill = ctx.global_style().visuals.panel_fill;
    let mut backdrops = Vec::new();
    let mut plots = Vec::new();
    ctx.root_ui(|root| {
        let frame = egui::Frame::side_top_panel(&root.style()).fill(Color32::TRANSPARENT);
        let shown = egui::Panel::right("qlmpvic-panel").exact_size(PANEL_WIDTH).resizable(false).frame(frame).show(root, |ui| {
            ui.heading("qlmpvic demo");
            ui.label(format!("t = {:.1} s   frame {:.0} ms", s.sim_time, s.frame_ms));
            ui.separator();
            if let Some(scene) = pick(ui, "scene", &s.scene, &s.scenes) {
                out.push(Change::Scene(scene));
            }
            if let Some(controller) = pick(ui, "controller", &s.controller, &s.controllers) {
                out.push(Change::Controller(controller));
            }
            let mut mouse = s.mouse_mode;
            ui.horizontal(|ui| {
                ui.label("human");
                ui.radio_value(&mut mouse, false, "scripted");
                ui.radio_value(&mut mouse, true, "mouse");
            });
            if mouse != s.mouse_mode {
                out.push(Change::MouseMode(mouse));
            }
            let (mut k, mut d) = (s.stiffness, s.damping);
            ui.add(egui::Slider::new(&mut k, 50.0..=3000.0).logarithmic(true).text("K_h [N/m]"));
            ui.add(egui::Slider::new(&mut d, 1.0..=300.0).logarithmic(true).text("D_h [N s/m]"));
            if (k, d) != (s.stiffness, s.damping) {
                out.push(Change::Subject { stiffness: k, damping: d });
            }
            let mut learning = s.learning;
            ui.checkbox(&mut learning, "learning");
            if learning != s.learning {
                out.push(Change::Learning(learning));
            }
            ui.horizontal(|ui| {
                if ui.button(if s.paused { "run" } else { "pause" }).clicked() {
                    out.push(Change::Paused(!s.paused));
                }
                if ui.button("reset").clicked() {
                    out.push(Change::Reset);
                }
            });
            let mut speed = s.speed;
            ui.add(egui::Slider::new(&mut speed, 0.25..=4.0).logarithmic(true).text("speed x"));
            if speed != s.speed {
                out.push(Change::Speed(speed));
            }
            ui.separator();
            let t1 = s.sim_time;
            let a = ["x", "y", "z"][axis];
            plots.push(plot(ui, history, t1, &format!("f_h,{a} [N]"), Color32::from_rgb(245, 110, 40), |h| h.f_h[axis]));
            plots.push(plot(ui, history, t1, &format!("setpoint {a} [m]"), Color32::from_rgb(70, 190, 255), |h| h.setpoint[axis]));
            plots.push(plot(ui, history, t1, &format!("damping ratio {a}"), Color32::from_rgb(160, 220, 120), |h| h.damping_ratio[axis]));
            plots.push(plot(ui, history, t1, "Lyapunov V", Color32::from_rgb(220, 150, 240), |h| h.lyapunov));
            ui.separator();
            ui.small("left-drag the hand (mouse mode) to push it; right-drag orbits, wheel zooms; space pause, R reset, P screenshot, C next camera");
        });
        backdrops.push(Backdrop { rect: shown.response.rect, colour: fill, radius: 0.0 });
    });
    backdrops.extend(plots.into_iter().map(|rect| Backdrop { rect, colour: PLOT_FILL, radius: 3.0 }));
    (out, backdrops)
}

/// The plots' background.
const PLOT_FILL: Color32 = Color32::from_rgb(24, 26, 30);

/// A small auto-scaled plot of one series over the last `PLOT_SECONDS`; returns its
/// rectangle (its background is a backdrop).
fn plot(ui: &mut egui::Ui, history: &VecDeque<Sample>, t1: f64, label: &str, colour: Color32, value: impl Fn(&Sample) -> f32) -> egui::Rect {
    let (lo, hi) = history.iter().map(&value).filter(|v| v.is_finite()).fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let last = history.back().map(&value).unwrap_or(f32::NAN);
    ui.label(egui::RichText::new(format!("{label}  {last:.3}")).color(colour));
    let (rect, _) = ui.allocate_exact_size(Vec2::new(ui.available_width(), 56.0), Sense::hover());
    let painter = ui.painter_at(rect);
    if !(lo.is_finite() && hi.is_finite()) {
        painter.text(rect.center(), egui::Align2::CENTER_CENTER, "n/a", egui::FontId::proportional(11.0), Color32::GRAY);
        return rect;
    }
    let span = (hi - lo).max(1e-6);
    let (lo, span) = (lo - 0.05 * span, 1.1 * span);
    let t0 = t1 - PLOT_SECONDS;
    let at = |h: &Sample, v: f32| {
        Pos2::new(rect.left() + rect.width() * ((h.t - t0) / PLOT_SECONDS).clamp(0.0, 1.0) as f32, rect.bottom() - rect.height() * (v - lo) / span)
    };
    let points: Vec<Pos2> = history.iter().filter_map(|h| Some(value(h)).filter(|v| v.is_finite()).map(|v| at(h, v))).collect();
    if points.len() >= 2 {
        painter.add(egui::Shape::line(points, Stroke::new(1.5, colour)));
    }
    rect
}

/// A drop-down `label` over `options`; the newly chosen one if it differs from `current`.
fn pick(ui: &mut egui::Ui, label: &str, current: &str, options: &[String]) -> Option<String> {
    let mut chosen = current.to_string();
    egui::ComboBox::from_label(label).selected_text(&chosen).show_ui(ui, |ui| {
        for name in options {
            ui.selectable_value(&mut chosen, name.clone(), name);
        }
    });
    (chosen != current).then_some(chosen)
}
