//! A path in space by arc length: the seam of the deposition use-case and the intent
//! that follows it.

/// Points joined by straight pieces, with their cumulative arc length.
#[derive(Clone, Debug, PartialEq)]
pub struct Polyline {
    points: Vec<[f64; 3]>,
    cum: Vec<f64>,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

impl Polyline {
    /// At least two points; repeated points are dropped.
    pub fn new(points: Vec<[f64; 3]>) -> Result<Self, String> {
        let mut kept: Vec<[f64; 3]> = Vec::with_capacity(points.len());
        for p in points {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(format!("point {p:?} is not finite"));
            }
            if kept.last().is_none_or(|q| norm(sub(p, *q)) > 1e-9) {
                kept.push(p);
            }
        }
        if kept.len() < 2 {
            return Err("a path needs two distinct points".into());
        }
        let mut cum = vec![0.0];
        for w in kept.windows(2) {
            cum.push(cum.last().unwrap() + norm(sub(w[1], w[0])));
        }
        Ok(Polyline { points: kept, cum })
    }

    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    pub fn length(&self) -> f64 {
        *self.cum.last().unwrap_or(&0.0)
    }

    pub fn start(&self) -> [f64; 3] {
        self.points[0]
    }

    pub fn end(&self) -> [f64; 3] {
        self.points[self.points.len() - 1]
    }

    /// The point at arc length `s` (clamped) and the unit tangent there.
    pub fn at(&self, s: f64) -> ([f64; 3], [f64; 3]) {
        let s = s.clamp(0.0, self.length());
        let i = match self.cum.binary_search_by(|c| c.total_cmp(&s)) {
            Ok(i) => i.min(self.points.len() - 2),
            Err(i) => (i.max(1) - 1).min(self.points.len() - 2),
        };
        let (a, b) = (self.points[i], self.points[i + 1]);
        let len = self.cum[i + 1] - self.cum[i];
        let u = (s - self.cum[i]) / len;
        let d = sub(b, a);
        ([a[0] + d[0] * u, a[1] + d[1] * u, a[2] + d[2] * u], [d[0] / len, d[1] / len, d[2] / len])
    }

    /// Distance from `p` to the nearest point of the path, and that point's arc length.
    pub fn nearest(&self, p: [f64; 3]) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0);
        for (i, w) in self.points.windows(2).enumerate() {
            let d = sub(w[1], w[0]);
            let l2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let ap = sub(p, w[0]);
            let u = ((ap[0] * d[0] + ap[1] * d[1] + ap[2] * d[2]) / l2).clamp(0.0, 1.0);
            let q = [w[0][0] + d[0] * u, w[0][1] + d[1] * u, w[0][2] + d[2] * u];
            let dist = norm(sub(p, q));
            if dist < best.0 {
                best = (dist, self.cum[i] + u * l2.sqrt());
            }
        }
        best
    }

    /// The same path moved by `offset`.
    pub fn shifted(&self, offset: [f64; 3]) -> Polyline {
        let points = self.points.iter().map(|p| [p[0] + offset[0], p[1] + offset[1], p[2] + offset[2]]).collect();
        Polyline { points, cum: self.cum.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_length_points_and_nearest() {
        let p = Polyline::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]]).unwrap();
        assert_eq!(p.points().len(), 3);
        assert_eq!(p.length(), 3.0);
        let (q, t) = p.at(2.0);
        assert_eq!((q, t), ([1.0, 1.0, 0.0], [0.0, 1.0, 0.0]));
        assert_eq!(p.at(-1.0).0, [0.0; 3]);
        assert_eq!(p.at(9.0).0, [1.0, 2.0, 0.0]);
        let (d, s) = p.nearest([1.5, 1.0, 0.0]);
        assert!((d - 0.5).abs() < 1e-12 && (s - 2.0).abs() < 1e-12, "{d} {s}");
        assert!(Polyline::new(vec![[0.0; 3], [0.0; 3]]).is_err());
        assert_eq!(p.shifted([0.0, 0.0, 1.0]).at(2.0).0, [1.0, 1.0, 1.0]);
    }
}
