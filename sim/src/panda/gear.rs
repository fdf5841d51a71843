//! Use-case i) of the paper's section 3.6, the gear and its shaft as data: a spur gear
//! generated in code (trapezoidal teeth on a module-sized profile, a bore with a 45 degree
//! chamfer at its lower edge) and a shaft on a collar, the collar's top being full depth.
//! [`GearSpec::wedges`] gives the contact geometry ([`super::gear_fit`]),
//! [`GearSpec::mesh`] the drawn one.

use serde::Deserialize;
use std::f64::consts::{PI, TAU};

/// `[gear]` of a scene: the part the Franka hand holds [m, kg].
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GearSpec {
    pub teeth: u32,
    pub outer_diameter: f64,
    pub face_width: f64,
    pub bore_diameter: f64,
    /// 45 degree chamfer on the bore's lower edge [m].
    pub chamfer: f64,
    pub mass: f64,
}

/// `[shaft]` of a scene: a cylinder standing on a collar on a fixture block.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShaftSpec {
    /// Centre of the collar's top face: the gear's lower face there is full depth [m].
    pub base: [f64; 3],
    pub diameter: f64,
    /// Length above the collar [m].
    pub length: f64,
    pub collar_diameter: f64,
    pub collar_height: f64,
}

/// A triangle mesh in the gear's frame (origin at the lower face's centre, z up the axis).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub indices: Vec<u32>,
}

impl TriangleMesh {
    fn quad(&mut self, p: [[f64; 3]; 4], n: [[f64; 3]; 4]) {
        let base = self.positions.len() as u32;
        for k in 0..4 {
            self.positions.push(p[k].map(|v| v as f32));
            self.normals.push(n[k].map(|v| v as f32));
        }
        self.indices.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
}

/// A 20-tooth gear and its shaft (the scene's sizes, a lighter gear), for tests.
#[cfg(test)]
pub(crate) fn example() -> (GearSpec, ShaftSpec) {
    let g = GearSpec { teeth: 20, outer_diameter: 0.06, face_width: 0.015, bore_diameter: 0.02, chamfer: 0.001, mass: 0.3 };
    let s = ShaftSpec { base: [0.5, 0.1, 0.11], diameter: 0.019, length: 0.03, collar_diameter: 0.03, collar_height: 0.01 };
    (g, s)
}

impl GearSpec {
    /// The checks a scene's `[gear]` and `[shaft]` must pass; the error names the key.
    pub fn check(&self, shaft: &ShaftSpec) -> Result<(), String> {
        if !(8..=200).contains(&self.teeth) {
            return Err(format!("gear.teeth {} is outside [8, 200]", self.teeth));
        }
        if !(self.outer_diameter > 0.0 && self.outer_diameter < 0.3) || !(self.face_width > 0.0 && self.face_width < 0.1) {
            return Err("gear.outer_diameter must be in (0, 0.3) m and gear.face_width in (0, 0.1) m".into());
        }
        if !(self.mass > 0.0 && self.mass < 3.0) {
            return Err(format!("gear.mass {} is outside (0, 3) kg", self.mass));
        }
        if !(shaft.diameter > 0.0) || !(shaft.length > self.face_width) {
            return Err("shaft.diameter must be > 0 and shaft.length longer than gear.face_width".into());
        }
        if !(self.bore_diameter > shaft.diameter) {
            return Err(format!(
                "gear.bore_diameter ({} m) must be larger than shaft.diameter ({} m): the gear would not fit",
                self.bore_diameter, shaft.diameter
            ));
        }
        if self.bore_diameter - shaft.diameter > 0.005 {
            return Err(format!("gear.bore_diameter exceeds shaft.diameter by {:.4} m: more than 5 mm is not a fit", self.bore_diameter - shaft.diameter));
        }
        if !(self.root_radius() > self.bore_diameter / 2.0 + 0.003) {
            return Err("gear.bore_diameter leaves less than 3 mm of rim under the teeth".into());
        }
        if !(self.chamfer >= 0.0 && self.chamfer < self.face_width / 2.0 && self.chamfer < 0.003) {
            return Err("gear.chamfer must be in [0, 3 mm) and below half the face width".into());
        }
        if !(shaft.collar_diameter > self.bore_diameter && shaft.collar_height > 0.0) {
            return Err("shaft.collar_diameter must exceed gear.bore_diameter (the collar stops the gear) and shaft.collar_height be > 0".into());
        }
        if !(shaft.base[2] > shaft.collar_height) {
            return Err("shaft.base: the collar must stand on a fixture above the floor (z > collar_height)".into());
        }
        Ok(())
    }

    /// Module m = D_outer / (z + 2) [m].
    pub fn module(&self) -> f64 {
        self.outer_diameter / (self.teeth as f64 + 2.0)
    }

    /// Root radius: a full-depth tooth is 2.25 m deep.
    pub fn root_radius(&self) -> f64 {
        self.outer_diameter / 2.0 - 2.25 * self.module()
    }

    pub fn bore_radius(&self) -> f64 {
        self.bore_diameter / 2.0
    }

    /// The tooth outline in the gear's plane: four points a tooth (root, tip, tip, root),
    /// counter-clockwise [m].
    pub fn outline(&self) -> Vec<[f64; 2]> {
        let z = self.teeth as usize;
        let pitch = TAU / z as f64;
        let (r_root, r_tip) = (self.root_radius(), self.outer_diameter / 2.0);
        // Angular widths: 0.62 of the pitch at the root, 0.30 at the tip (about 20 degree flanks).
        let (w_root, w_tip) = (0.62 * pitch, 0.30 * pitch);
        let mut pts = Vec::with_capacity(4 * z);
        for k in 0..z {
            let a = k as f64 * pitch;
            for (r, da) in [(r_root, -w_root / 2.0), (r_tip, -w_tip / 2.0), (r_tip, w_tip / 2.0), (r_root, w_root / 2.0)] {
                pts.push([r * (a + da).cos(), r * (a + da).sin()]);
            }
        }
        pts
    }

    /// The contact shape: `n` convex wedges of the rim between the bore and the root
    /// circle, in the gear's frame [m]. Each wedge's inner face is the chord whose middle
    /// touches the bore (inner vertices at r_bore / cos(pi / n), so the bore stays round to the
    /// shaft whatever n), cut by
    /// the chamfer at its lower edge; the teeth only matter for the drawing.
    pub fn wedges(&self, n: usize) -> Vec<Vec<[f64; 3]>> {
        let half = PI / n as f64;
        let r_in = self.bore_radius() / half.cos();
        let r_out = self.root_radius();
        let (h, c) = (self.face_width, self.chamfer);
        (0..n)
            .map(|k| {
                let a = k as f64 * 2.0 * half;
                let mut pts = Vec::with_capacity(10);
                for s in [a - half, a + half] {
                    let (cs, sn) = (s.cos(), s.sin());
                    let at = |r: f64, z: f64| [r * cs, r * sn, z];
                    pts.extend([at(r_out, 0.0), at(r_out, h), at(r_in, h), at(r_in, c), at(r_in + c, 0.0)]);
                }
                pts
            })
            .collect()
    }

    /// The drawn gear: the tooth outline extruded over the face width, the bore as a
    /// smooth cylinder (its chamfer is too small to see), flat faces top and bottom.
    pub fn mesh(&self) -> TriangleMesh {
        let outline = self.outline();
        let (h, rb) = (self.face_width, self.bore_radius());
        let mut m = TriangleMesh::default();
        let n = outline.len();
        for i in 0..n {
            let (a, b) = (outline[i], outline[(i + 1) % n]);
            let (aa, ab) = (a[1].atan2(a[0]), b[1].atan2(b[0]));
            let (ia, ib) = ([rb * aa.cos(), rb * aa.sin()], [rb * ab.cos(), rb * ab.sin()]);
            // Flank: outward normal of the edge a -> b (counter-clockwise outline).
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len = ex.hypot(ey).max(1e-12);
            let nf = [ey / len, -ex / len, 0.0];
            m.quad([[a[0], a[1], 0.0], [b[0], b[1], 0.0], [b[0], b[1], h], [a[0], a[1], h]], [nf; 4]);
            // Top and bottom faces between the outline and the bore.
            m.quad([[ia[0], ia[1], h], [a[0], a[1], h], [b[0], b[1], h], [ib[0], ib[1], h]], [[0.0, 0.0, 1.0]; 4]);
            m.quad([[ia[0], ia[1], 0.0], [ib[0], ib[1], 0.0], [b[0], b[1], 0.0], [a[0], a[1], 0.0]], [[0.0, 0.0, -1.0]; 4]);
            // Bore, normals toward the axis.
            let (na, nb) = ([-aa.cos(), -aa.sin(), 0.0], [-ab.cos(), -ab.sin(), 0.0]);
            m.quad([[ia[0], ia[1], 0.0], [ia[0], ia[1], h], [ib[0], ib[1], h], [ib[0], ib[1], 0.0]], [na, na, nb, nb]);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::example as gear;

    #[test]
    fn the_profile_and_the_contact_wedges_have_the_sizes_asked_for() {
        let (g, s) = gear();
        g.check(&s).unwrap();
        let out = g.outline();
        assert_eq!(out.len(), 80);
        let r: Vec<f64> = out.iter().map(|p| p[0].hypot(p[1])).collect();
        assert!((r.iter().cloned().fold(0.0, f64::max) - 0.03).abs() < 1e-12);
        assert!((r.iter().cloned().fold(1.0, f64::min) - g.root_radius()).abs() < 1e-12);
        // The wedges' inner chords touch the bore circle at their middles.
        let w = g.wedges(32);
        assert_eq!(w.len(), 32);
        let mid = [(w[0][2][0] + w[0][7][0]) / 2.0, (w[0][2][1] + w[0][7][1]) / 2.0];
        assert!((mid[0].hypot(mid[1]) - 0.01).abs() < 1e-12, "{mid:?}");
        // The chamfer: at the lower face the opening is 1 mm wider.
        assert!((w[0][4][0].hypot(w[0][4][1]) - (0.01 / (PI / 32.0).cos() + 0.001)).abs() < 1e-12);
        let m = g.mesh();
        assert_eq!(m.indices.len(), 80 * 4 * 6);
        assert!(m.positions.iter().all(|p| p[2] >= 0.0 && p[2] <= 0.015 + 1e-6));
    }

    #[test]
    fn a_bore_no_larger_than_the_shaft_is_rejected() {
        let (mut g, s) = gear();
        g.bore_diameter = 0.019;
        let e = g.check(&s).unwrap_err();
        assert!(e.contains("gear.bore_diameter") && e.contains("shaft.diameter"), "{e}");
        g.bore_diameter = 0.018;
        assert!(g.check(&s).is_err());
        let (mut g, s) = gear();
        g.teeth = 3;
        assert!(g.check(&s).unwrap_err().contains("gear.teeth"));
    }
}
