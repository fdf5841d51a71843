//! The comparison's figures, drawn once for both backends: PNG (plotters' bitmap, written
//! with our PNG encoder) and SVG. Text uses the HUD's font (registered with ab_glyph), so
//! no system fonts are needed and every machine draws the same pixels.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::output::write_atomic;
use crate::output::write_png;
use crate::CliError;

/// Controller colours, in the order of `super::CONTROLLERS`.
pub const COLOURS: [RGBColor; 4] = [RGBColor(220, 90, 30), RGBColor(60, 120, 200), RGBColor(120, 120, 120), RGBColor(60, 160, 90)];

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
}

/// A figure that can draw itself on any plotters backend.
pub trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Draws `fig` into `stem.png` and `stem.svg` of `size`.
pub fn both(stem: &Path, size: (u32, u32), fig: &impl Figure) -> Result<(), CliError> {
    register_font();
    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| CliError::io(e.to_string()))?;
        fig.draw(&root).map_err(|e| CliError::io(format!("{}: {e}", stem.display())))?;
        root.present().map_err(|e| CliError::io(e.to_string()))?;
    }
    let rgba: Vec<u8> = rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
    write_png(&stem.with_extension("png"), size, &rgba)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| CliError::io(e.to_string()))?;
        fig.draw(&root).map_err(|e| CliError::io(format!("{}: {e}", stem.display())))?;
        root.present().map_err(|e| CliError::io(e.to_string()))?;
    }
    write_atomic(&stem.with_extension("svg"), svg.as_bytes())
}

/// A tick label with as many digits as its size needs.
fn short(v: f64) -> String {
    match v.abs() {
        a if a == 0.0 => "0".into(),
        a if a >= 100.0 => format!("{v:.0}"),
        a if a >= 1.0 => format!("{v:.1}"),
        a if a >= 0.01 => format!("{v:.3}"),
        _ => format!("{v:.1e}"),
    }
}

/// One bar chart per criterion: mean and standard deviation per controller (the paper's
/// Figs. 8 and 11, with measures instead of scores). `stats[k][c]` = (mean, std).
pub struct CriteriaBars<'a> {
    pub criteria: &'a [(&'a str, bool)],
    pub controllers: &'a [&'a str],
    pub stats: &'a [Vec<(f64, f64)>],
}

impl Figure for CriteriaBars<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (criteria, controllers) = (self.criteria, self.controllers);
        let stats = |k: usize, c: usize| self.stats[k][c];
        let cols = 4;
        let rows = criteria.len().div_ceil(cols);
        let cells = root.split_evenly((rows, cols));
        for (k, (name, lower_better)) in criteria.iter().enumerate() {
            let area = &cells[k];
            let values: Vec<(f64, f64)> = (0..controllers.len()).map(|c| stats(k, c)).collect();
            let top = values.iter().map(|(m, s)| if m.is_finite() { m + s.max(0.0) } else { 0.0 }).fold(0.0f64, f64::max);
            let bottom = values.iter().map(|(m, s)| if m.is_finite() { m - s.max(0.0) } else { 0.0 }).fold(0.0f64, f64::min);
            let (lo, hi) = (bottom.min(0.0) * 1.1, if top > 0.0 { top * 1.15 } else { 1.0 });
            let caption = format!("{name} ({})", if *lower_better { "lower is better" } else { "higher is better" });
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(22)
                .y_label_area_size(48)
                .build_cartesian_2d(-0.5f64..controllers.len() as f64 - 0.5, lo..hi)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(controllers.len())
                .x_label_formatter(&|x| controllers.get(x.round() as usize).map_or(String::new(), |s| s.to_string()))
                .y_label_formatter(&|y| short(*y))
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(|e| e.to_string())?;
            for (c, (m, s)) in values.iter().enumerate() {
                if !m.is_finite() {
                    continue;
                }
                let x = c as f64;
                chart
                    .draw_series(std::iter::once(Rectangle::new([(x - 0.3, 0.0), (x + 0.3, *m)], COLOURS[c % COLOURS.len()].filled())))
                    .map_err(|e| e.to_string())?;
                chart.draw_series(std::iter::once(ErrorBar::new_vertical(x, m - s, *m, m + s, BLACK.stroke_width(1), 8))).map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }
}

/// Force and setpoint over time of one subject under each controller (the paper's Fig. 10):
/// per controller (t, f_h, setpoint, x_h).
pub struct ForceAndSetpoint<'a> {
    pub controllers: &'a [&'a str],
    pub traces: &'a [Vec<(f64, f64, f64, f64)>],
}

impl Figure for ForceAndSetpoint<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (controllers, traces) = (self.controllers, self.traces);
        let (upper, lower) = root.split_vertically(root.dim_in_pixel().1 / 2);
        let t1 = traces.iter().flat_map(|t| t.last().map(|r| r.0)).fold(1.0f64, f64::max);
        let fmax = traces.iter().flatten().map(|r| r.1.abs()).fold(1.0f64, f64::max) * 1.1;
        let mut f = ChartBuilder::on(&upper)
            .caption("human force f_h [N]", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(24)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t1, -fmax..fmax)
            .map_err(|e| e.to_string())?;
        f.configure_mesh().label_style(("sans-serif", 12)).draw().map_err(|e| e.to_string())?;
        for (c, tr) in traces.iter().enumerate() {
            f.draw_series(LineSeries::new(tr.iter().map(|r| (r.0, r.1)), COLOURS[c % COLOURS.len()].stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(controllers[c])
                .legend(legend_line(COLOURS[c % COLOURS.len()]));
        }
        draw_legend(&mut f, SeriesLabelPosition::MiddleRight)?;
        let (lo, hi) = traces.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r.2.min(r.3)), b.max(r.2.max(r.3))));
        let pad = 0.05 * (hi - lo).max(1e-3);
        let mut s = ChartBuilder::on(&lower)
            .caption("setpoint (solid) and human intent (dotted) [m]", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t1, lo - pad..hi + pad)
            .map_err(|e| e.to_string())?;
        s.configure_mesh().x_desc("t [s]").label_style(("sans-serif", 12)).draw().map_err(|e| e.to_string())?;
        if let Some(tr) = traces.first() {
            s.draw_series(tr.iter().step_by(4).map(|r| Circle::new((r.0, r.3), 1, BLACK.filled()))).map_err(|e| e.to_string())?;
        }
        for (c, tr) in traces.iter().enumerate() {
            s.draw_series(LineSeries::new(tr.iter().map(|r| (r.0, r.2)), COLOURS[c % COLOURS.len()].stroke_width(2))).map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// The ensemble's one-step errors over learning time and the measured against the
/// predicted next force on held-out data (the paper's Figs. 6 and 7).
pub struct ModelFit<'a>(pub &'a super::model_study::ModelStudy);

impl Figure for ModelFit<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let s = self.0;
        let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
        let t1 = s.losses.last().map_or(1.0, |l| l.0).max(0.5);
        let top = s.losses.iter().flat_map(|l| [l.1, l.2]).filter(|v| v.is_finite()).fold(1e-6f64, f64::max) * 1.1;
        let mut c = ChartBuilder::on(&left)
            .caption("ensemble one-step error (Fig. 6)", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..t1, 0.0..top)
            .map_err(|e| e.to_string())?;
        c.configure_mesh().x_desc("minutes of learning").y_label_formatter(&|y| short(*y)).label_style(("sans-serif", 12)).draw().map_err(|e| e.to_string())?;
        for (k, (label, colour)) in [("train (own recent data)", COLOURS[0]), ("test (held out)", COLOURS[1])].into_iter().enumerate() {
            c.draw_series(LineSeries::new(s.losses.iter().map(|l| (l.0, if k == 0 { l.1 } else { l.2 })), colour.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(label)
                .legend(legend_line(colour));
        }
        draw_legend(&mut c, SeriesLabelPosition::MiddleRight)?;
        let t1 = s.prediction.last().map_or(1.0, |p| p.0).max(1.0);
        let fmax = s.prediction.iter().flat_map(|p| [p.1.abs(), p.2.abs()]).filter(|v| v.is_finite()).fold(1.0f64, f64::max) * 1.1;
        let mut c = ChartBuilder::on(&right)
            .caption("next f_h on held-out data (Fig. 7)", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t1, -fmax..fmax)
            .map_err(|e| e.to_string())?;
        c.configure_mesh().x_desc("t [s]").y_desc("N").label_style(("sans-serif", 12)).draw().map_err(|e| e.to_string())?;
        for (k, (label, colour)) in [("measured", BLACK), ("predicted", COLOURS[0])].into_iter().enumerate() {
            c.draw_series(LineSeries::new(s.prediction.iter().map(|p| (p.0, if k == 0 { p.1 } else { p.2 })), colour.stroke_width(if k == 0 { 2 } else { 1 })))
                .map_err(|e| e.to_string())?
                .label(label)
                .legend(legend_line(colour));
        }
        draw_legend(&mut c, SeriesLabelPosition::MiddleRight)?;
        Ok(())
    }
}

/// The legend box every figure here draws, at `at`.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(c: &mut ChartContext<'a, DB, CT>, at: SeriesLabelPosition) -> Result<(), String> {
    c.configure_series_labels()
        .position(at)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

/// A legend entry: a short line in `colour`.
fn legend_line(colour: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
}

/// Blue (negative) - white - red (positive), by `v / scale` in [-1, 1].
fn diverging(v: f64, scale: f64) -> RGBColor {
    let t = (v / scale.max(1e-12)).clamp(-1.0, 1.0);
    let mix = |a: u8, b: u8, w: f64| (a as f64 + (b as f64 - a as f64) * w) as u8;
    if t >= 0.0 {
        RGBColor(mix(255, 200, t), mix(255, 40, t), mix(255, 30, t))
    } else {
        RGBColor(mix(255, 30, -t), mix(255, 90, -t), mix(255, 200, -t))
    }
}

/// Sontag's law h1 (setpoint) and h2 (damping ratio) over (xdot, x) (the paper's Figs. 2-3).
pub struct SontagMaps<'a>(pub &'a super::model_study::ModelStudy);

impl Figure for SontagMaps<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let s = self.0;
        let (Some(&x0), Some(&x1), Some(&v0), Some(&v1)) = (s.xs.first(), s.xs.last(), s.vs.first(), s.vs.last()) else {
            return Ok(());
        };
        let (dx, dv) = ((x1 - x0) / (s.xs.len().max(2) - 1) as f64, (v1 - v0) / (s.vs.len().max(2) - 1) as f64);
        let halves = root.split_evenly((1, 2));
        for (k, (grid, name)) in [(&s.h1, "h1: setpoint correction [m]"), (&s.h2, "h2: damping-ratio correction")].into_iter().enumerate() {
            let scale = grid.iter().flatten().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs()));
            let mut c = ChartBuilder::on(&halves[k])
                .caption(format!("{name}, max |h| {}", short(scale)), ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(v0 - dv / 2.0..v1 + dv / 2.0, x0 - dx / 2.0..x1 + dx / 2.0)
                .map_err(|e| e.to_string())?;
            c.configure_mesh().x_desc("xdot [m/s]").y_desc("x [m]").label_style(("sans-serif", 12)).draw().map_err(|e| e.to_string())?;
            c.draw_series(s.xs.iter().enumerate().flat_map(|(i, &x)| {
                s.vs.iter().enumerate().map(move |(j, &v)| {
                    let h = grid[i][j];
                    Rectangle::new([(v - dv / 2.0, x - dx / 2.0), (v + dv / 2.0, x + dx / 2.0)], diverging(if h.is_finite() { h } else { 0.0 }, scale).filled())
                })
            }))
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// The closed loop of the actor on the learned model: one-period steps over (x, xdot)
/// and streamlines (the paper's Fig. 4).
pub struct ClosedLoopField<'a>(pub &'a super::model_study::ModelStudy);

impl Figure for ClosedLoopField<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let s = self.0;
        let (Some(&x0), Some(&x1)) = (s.xs.first(), s.xs.last()) else {
            return Ok(());
        };
        let mut c = ChartBuilder::on(root)
            .caption(format!("closed loop on the model at f_h = {} N (Fig. 4)", super::model_study::MAP_FORCE), ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, -0.5f64..0.5)
            .map_err(|e| e.to_string())?;
        c.configure_mesh().x_desc("x [m]").y_desc("xdot [m/s]").label_style(("sans-serif", 12)).draw().map_err(|e| e.to_string())?;
        // Arrows scaled together so the longest spans most of a grid cell (in axis fractions).
        let (lx, lv) = (x1 - x0, 1.0);
        let longest = s.field.iter().map(|(_, d)| (d.0 / lx).hypot(d.1 / lv)).fold(1e-9f64, f64::max);
        let cell = 0.8 / (s.xs.len().max(2) as f64 / 2.0);
        for ((x, v), (dx, dv)) in &s.field {
            let k = cell / longest;
            let (ex, ev) = (x + dx * k, v + dv * k);
            c.draw_series(std::iter::once(PathElement::new(vec![(*x, *v), (ex, ev)], COLOURS[2].stroke_width(1)))).map_err(|e| e.to_string())?;
            c.draw_series(std::iter::once(Circle::new((ex, ev), 2, COLOURS[2].filled()))).map_err(|e| e.to_string())?;
        }
        for line in &s.streams {
            c.draw_series(LineSeries::new(line.iter().copied(), COLOURS[0].stroke_width(2))).map_err(|e| e.to_string())?;
            if let Some(&p) = line.first() {
                c.draw_series(std::iter::once(Circle::new(p, 4, COLOURS[1].filled()))).map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }
}

/// Effort over training minutes, mean and spread over subjects, against the pre-trained
/// controller's (the paper's Fig. 14 with a measure instead of scores).
pub struct TrainingCurve<'a> {
    /// (minute, mean, std).
    pub effort: &'a [(f64, f64, f64)],
    pub pretrained: f64,
}

impl Figure for TrainingCurve<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let t1 = self.effort.last().map_or(1.0, |e| e.0) + 0.5;
        let top = self.effort.iter().map(|e| e.1 + e.2).chain([self.pretrained]).filter(|v| v.is_finite()).fold(1.0f64, f64::max) * 1.15;
        let mut c = ChartBuilder::on(root)
            .caption("effort while learning from scratch (Fig. 14)", ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.5..t1, 0.0..top)
            .map_err(|e| e.to_string())?;
        c.configure_mesh().x_desc("minute of training").y_desc("RMS f_h [N]").label_style(("sans-serif", 12)).draw().map_err(|e| e.to_string())?;
        c.draw_series(self.effort.iter().map(|e| ErrorBar::new_vertical(e.0, e.1 - e.2, e.1, e.1 + e.2, COLOURS[0].stroke_width(2), 10)))
            .map_err(|e| e.to_string())?;
        c.draw_series(LineSeries::new(self.effort.iter().map(|e| (e.0, e.1)), COLOURS[0].stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label("naive Q-LMPVIC")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], COLOURS[0].stroke_width(2)));
        if self.pretrained.is_finite() {
            let p = self.pretrained;
            c.draw_series(LineSeries::new([(0.5, p), (t1, p)], COLOURS[1].stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label("pre-trained")
                .legend(legend_line(COLOURS[1]));
        }
        // Top right: the curve falls from the top left and ends low.
        draw_legend(&mut c, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}
