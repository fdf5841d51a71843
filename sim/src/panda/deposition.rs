//! The sealant deposition use-case (the paper's section 3.6, ii): the nozzle of the
//! sealing gun guided along a seam on a panel; a bead is laid where the nozzle passes
//! with the trigger pulled (the human following the seam) and the tip within
//! `LAY_HEIGHT` of the surface.
//!
//! Bead: the flow is constant, so the laid cross-section is flow / nozzle speed and the
//! width goes with 1/sqrt(speed): `seam.bead_width` at `seam.nominal_speed`, clamped to
//! a third and three times that. A bead point every `BEAD_SPACING` of nozzle travel.
//! Measures (run.json): the path error is the tip's distance from where it should be
//! (on the seam, `seam.height` above the surface) while the trigger is pulled, RMS and
//! maximum; coverage is the share of the seam (sampled every 2 mm) under the bead: within
//! half a bead width of its centreline, the tube through consecutive bead points (up to
//! `BEAD_JOIN` apart, as drawn); `bead_width_cv` the widths' coefficient of variation.

use super::scene::PandaScene;
use crate::polyline::Polyline;

/// The tip must be this close to the surface for the bead to land [m].
pub const LAY_HEIGHT: f64 = 0.005;
/// Nozzle travel between bead points [m].
pub const BEAD_SPACING: f64 = 0.002;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeadPoint {
    /// On the surface [m].
    pub position: [f64; 3],
    pub width: f64,
}

#[derive(Clone, Debug)]
pub struct Deposition {
    seam: Polyline,
    surface_z: f64,
    height: f64,
    width: f64,
    speed: f64,
    pub bead: Vec<BeadPoint>,
    last_lay: Option<[f64; 3]>,
    err2: f64,
    err_max: f64,
    samples: usize,
    /// Steps the trigger has been held past the intent's end of the seam.
    held_past: usize,
}

/// The operator keeps the trigger pulled past the end of their seam move, until the tip
/// is within `FINISH_RADIUS` of the seam's end, for at most `FINISH_STEPS` steps [m, 1 ms].
pub const FINISH_RADIUS: f64 = 0.003;
pub const FINISH_STEPS: usize = 2000;

impl Deposition {
    /// The task of `scene`, if it has a seam.
    pub fn of(scene: &PandaScene) -> Option<Self> {
        let spec = scene.seam.as_ref()?;
        let seam = scene.seam_polyline().ok()?;
        let surface_z = scene.panel.as_ref()?.top_centre[2];
        Some(Deposition {
            seam,
            surface_z,
            height: spec.height,
            width: spec.bead_width,
            speed: spec.nominal_speed,
            bead: Vec::new(),
            last_lay: None,
            err2: 0.0,
            err_max: 0.0,
            samples: 0,
            held_past: 0,
        })
    }

    pub fn seam(&self) -> &Polyline {
        &self.seam
    }

    /// Whether the operator pulls the trigger: while following the seam, and after that
    /// (see `FINISH_RADIUS`) until the nozzle has caught up with the seam's end.
    pub fn trigger(&mut self, following: bool, tip: [f64; 3]) -> bool {
        if following {
            self.held_past = 0;
            return true;
        }
        let end = self.seam.end();
        let at_end = (tip[0] - end[0]).hypot(tip[1] - end[1]) < FINISH_RADIUS;
        if self.last_lay.is_some() && !at_end && self.held_past < FINISH_STEPS {
            self.held_past += 1;
            return true;
        }
        self.held_past = FINISH_STEPS;
        false
    }

    /// One step: the tip's position and speed, and whether the trigger is pulled.
    pub fn step(&mut self, tip: [f64; 3], speed: f64, trigger: bool) {
        if !trigger {
            self.last_lay = None;
            return;
        }
        let on_surface = [tip[0], tip[1], self.surface_z];
        let (d_xy, _) = self.seam.nearest(on_surface);
        let dz = tip[2] - (self.surface_z + self.height);
        let e = (d_xy * d_xy + dz * dz).sqrt();
        self.err2 += e * e;
        self.err_max = self.err_max.max(e);
        self.samples += 1;
        if tip[2] - self.surface_z > LAY_HEIGHT {
            self.last_lay = None;
            return;
        }
        let due = self.last_lay.is_none_or(|l| ((l[0] - tip[0]).powi(2) + (l[1] - tip[1]).powi(2)).sqrt() >= BEAD_SPACING);
        if due {
            let width = (self.width * (self.speed / speed.max(1e-4)).sqrt()).clamp(self.width / 3.0, 3.0 * self.width);
            self.bead.push(BeadPoint { position: on_surface, width });
            self.last_lay = Some(tip);
        }
    }

    /// (name, value) pairs for run.json.
    pub fn metrics(&self) -> Vec<(String, f64)> {
        let n = (self.seam.length() / 0.002).ceil().max(1.0) as usize;
        let covered = (0..=n)
            .filter(|&k| {
                let (p, _) = self.seam.at(self.seam.length() * k as f64 / n as f64);
                let near = |b: &BeadPoint| (b.position[0] - p[0]).hypot(b.position[1] - p[1]) <= 0.5 * b.width;
                self.bead.iter().any(near) || self.bead.windows(2).any(|w| tube_covers(&w[0], &w[1], p))
            })
            .count();
        let widths: Vec<f64> = self.bead.iter().map(|b| b.width).collect();
        let mean = widths.iter().sum::<f64>() / widths.len().max(1) as f64;
        let var = widths.iter().map(|w| (w - mean).powi(2)).sum::<f64>() / widths.len().max(1) as f64;
        let rms = if self.samples > 0 { (self.err2 / self.samples as f64).sqrt() } else { f64::NAN };
        vec![
            ("path_error_rms_m".into(), rms),
            ("path_error_max_m".into(), if self.samples > 0 { self.err_max } else { f64::NAN }),
            ("coverage_fraction".into(), covered as f64 / (n + 1) as f64),
            ("bead_width_cv".into(), if mean > 0.0 { var.sqrt() / mean } else { f64::NAN }),
            ("bead_points".into(), self.bead.len() as f64),
        ]
    }
}

/// Longest gap between two bead points that the bead still joins [m] (the renderer
/// draws the tube through consecutive points up to this far apart).
pub const BEAD_JOIN: f64 = 0.02;

/// Whether the bead between consecutive points `a` and `b` (a tube, its width going
/// linearly from one to the other) covers the surface point `p`.
fn tube_covers(a: &BeadPoint, b: &BeadPoint, p: [f64; 3]) -> bool {
    let (dx, dy) = (b.position[0] - a.position[0], b.position[1] - a.position[1]);
    let len2 = dx * dx + dy * dy;
    if len2 < 1e-12 || len2 > BEAD_JOIN * BEAD_JOIN {
        return false;
    }
    let s = (((p[0] - a.position[0]) * dx + (p[1] - a.position[1]) * dy) / len2).clamp(0.0, 1.0);
    let (cx, cy) = (a.position[0] + s * dx, a.position[1] + s * dy);
    (p[0] - cx).hypot(p[1] - cy) <= 0.5 * (a.width + s * (b.width - a.width))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn a_nozzle_on_the_seam_at_nominal_speed_covers_it_with_an_even_bead() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
        let scene = PandaScene::load(&assets, "deposition").unwrap();
        let mut d = Deposition::of(&scene).unwrap();
        let seam = d.seam().clone();
        let h = scene.seam.as_ref().unwrap().height;
        let v = scene.seam.as_ref().unwrap().nominal_speed;
        let steps = (seam.length() / v / 1e-3) as usize;
        for k in 0..=steps {
            let (p, _) = seam.at(v * k as f64 * 1e-3);
            d.step([p[0], p[1], p[2] + h], v, true);
        }
        let m: std::collections::HashMap<String, f64> = d.metrics().into_iter().collect();
        assert!(m["path_error_rms_m"] < 1e-6, "{m:?}");
        assert!(m["coverage_fraction"] > 0.99, "{m:?}");
        assert!(m["bead_width_cv"] < 1e-9, "{m:?}");
        // 5 mm to the side: the error shows, half the bead misses the seam.
        let mut off = Deposition::of(&scene).unwrap();
        for k in 0..=steps {
            let (p, _) = seam.at(v * k as f64 * 1e-3);
            off.step([p[0] + 0.005, p[1] + 0.005, p[2] + h], v, true);
        }
        let m: std::collections::HashMap<String, f64> = off.metrics().into_iter().collect();
        assert!(m["path_error_rms_m"] > 0.004, "{m:?}");
        assert!(m["coverage_fraction"] < 0.6, "{m:?}");
        // Four times as fast (a 3 mm bead, points 2 mm apart) and 1.2 mm to the side:
        // midway between two points no point is within half a width, the tube is.
        let mut fast = Deposition::of(&scene).unwrap();
        for k in 0..=steps / 4 {
            let (p, _) = seam.at(4.0 * v * k as f64 * 1e-3);
            fast.step([p[0], p[1] + 0.0012, p[2] + h], 4.0 * v, true);
        }
        let m: std::collections::HashMap<String, f64> = fast.metrics().into_iter().collect();
        assert!(m["coverage_fraction"] > 0.95, "{m:?}");
        // The operator keeps the trigger pulled until the nozzle reaches the seam's end.
        let mut late = Deposition::of(&scene).unwrap();
        let (short, _) = seam.at(seam.length() - 0.01);
        let tip = [short[0], short[1], short[2] + h];
        assert!(late.trigger(true, tip));
        late.step(tip, v, true);
        assert!(late.trigger(false, tip), "released 1 cm short of the end");
        let end = seam.end();
        assert!(!late.trigger(false, [end[0], end[1], end[2] + h]));
        assert!(!late.trigger(false, tip), "pulled again after the end");
        // Too high: no bead at all.
        let mut high = Deposition::of(&scene).unwrap();
        high.step([seam.start()[0], seam.start()[1], seam.start()[2] + 0.02], v, true);
        assert!(high.bead.is_empty());
    }
}
