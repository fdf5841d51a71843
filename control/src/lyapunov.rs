//! Lyapunov-based input bounds (sections 2.4 and 2.7).
//!
//! V_L(z) = 1/2 P1 xdot^2 + 1/2 P2 f_h^2 (eq. 32), for z = [xdot, x, f_h].
//! For a control-affine model zdot = f(z) + g1(z) u1 + g2(z) u2 (eq. 7, 11-13):
//!   a = dV/dz f,  b_i = dV/dz g_i,  beta = |b|^2,
//!   h(z) = -(a + sqrt(a^2 + q(beta))) / beta * b,  q(beta) = beta^2   (Sontag, eq. 31)
//! and h = 0 where beta = 0. With it dV/dt = a + b.h = -sqrt(a^2 + beta^2) < 0.
//!
//! Input bounds U-bar (eq. 85-87): an input whose Lie derivative b_i is positive may
//! not exceed h_i (it would raise V faster than Sontag's law), one with negative b_i
//! may not go below h_i, one with b_i = 0 is free. Any u inside U-bar has
//! b_i u_i <= b_i h_i for each i, hence dV/dt <= dV/dt under h.
//!
//! Our choices where the paper is silent:
//! * The model is linearised around an operating input u0 (the normaliser mean, i.e.
//!   the networks' normalised input 0), so h is a deviation from u0 and the bound is
//!   u0 + h. The learned f and g are per-period means over `lie_periods` periods of
//!   the discrete model (`Ensemble::affine_over`), divided by the period to give
//!   continuous-time rates.
//! * The bounds are not applied inside the region V <= 1/2 P2 f_rho^2 (two-mode
//!   Lyapunov MPC, `QlmpcConfig::lyapunov_region_force`).
//! * When U-bar and the saturation limits do not intersect, the bound collapses to the
//!   saturation limit nearest to u0 + h: the admissible input with the most decrease.

use crate::interval::Interval;

/// Lyapunov function of eq. 32.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lyapunov {
    pub p1: f64,
    pub p2: f64,
}

/// Lie derivatives of V along the drift and the two input directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LieDerivatives {
    pub a: f64,
    pub b: [f64; 2],
}

impl LieDerivatives {
    pub fn beta(&self) -> f64 {
        self.b[0] * self.b[0] + self.b[1] * self.b[1]
    }
}

impl Lyapunov {
    pub fn value(&self, z: [f64; 3]) -> f64 {
        0.5 * self.p1 * z[0] * z[0] + 0.5 * self.p2 * z[2] * z[2]
    }

    pub fn gradient(&self, z: [f64; 3]) -> [f64; 3] {
        [self.p1 * z[0], 0.0, self.p2 * z[2]]
    }

    /// a = dV/dz f, b_i = dV/dz g_i, for drift `f` and input directions `g` (rates).
    pub fn lie(&self, z: [f64; 3], f: [f64; 3], g: [[f64; 3]; 2]) -> LieDerivatives {
        let dv = self.gradient(z);
        let dot = |v: [f64; 3]| dv[0] * v[0] + dv[1] * v[1] + dv[2] * v[2];
        LieDerivatives { a: dot(f), b: [dot(g[0]), dot(g[1])] }
    }
}

/// Sontag's universal formula, eq. 31 with q(beta) = beta^2; h = 0 at beta = 0.
pub fn sontag(l: LieDerivatives) -> [f64; 2] {
    let beta = l.beta();
    if !(beta > 0.0) || !beta.is_finite() || !l.a.is_finite() {
        return [0.0, 0.0];
    }
    let k = -(l.a + (l.a * l.a + beta * beta).sqrt()) / beta;
    [k * l.b[0], k * l.b[1]]
}

/// U-bar of eq. 85-87 for each input, intersected with the saturation limits.
/// `u0` is the linearisation point, `h` the Sontag deviation from it.
pub fn input_bounds(l: LieDerivatives, u0: [f64; 2], h: [f64; 2], saturation: [Interval; 2]) -> [Interval; 2] {
    let mut out = saturation;
    for i in 0..2 {
        let sat = saturation[i];
        let hb = u0[i] + h[i];
        let b = l.b[i];
        if !hb.is_finite() || !b.is_finite() || b == 0.0 {
            continue;
        }
        out[i] = if b > 0.0 {
            // u_i <= u0_i + h_i
            if hb >= sat.lo {
                Interval::new(sat.lo, hb.min(sat.hi))
            } else {
                Interval::new(sat.lo, sat.lo)
            }
        } else if hb <= sat.hi {
            Interval::new(hb.max(sat.lo), sat.hi)
        } else {
            Interval::new(sat.hi, sat.hi)
        };
    }
    out
}

/// U-bar's setpoint bound (eq. 85-87) with the sign of b1 taken from the plant's
/// structure instead of the learned model (our choice, `QlmpcConfig::force_sign_bound`).
///
/// For the admittance of eq. 1-2 and a human who resists like a spring and damper
/// (eq. 3-6), raising the setpoint moves the robot along +x and so lowers f_h over
/// any horizon: dV/dz g1 = P2 f_h g1[2] has the sign of -f_h, whatever a learned model
/// says at a state it has not seen (the velocity term P1 xdot g1[0] is neglected, P1 is
/// 40 times smaller than P2). Eq. 87 then bounds the setpoint from one side at u0 + h1,
/// taken here at the measured position `x`: a setpoint at x exerts no spring force, and
/// Sontag's h vanishes as V does near rest. So the setpoint may follow the human's force
/// as far as the other limits allow but may not be put against it, and with no force
/// (|f_h| below `rest_force`, both sides) it stays at x: the robot does not move off on
/// its own while the human holds still.
pub fn structural_setpoint_bound(x: f64, f_h: f64, rest_force: f64) -> Interval {
    if !(f_h.abs() >= rest_force) {
        Interval::new(x, x)
    } else if f_h > 0.0 {
        Interval::new(x, f64::INFINITY)
    } else {
        Interval::new(f64::NEG_INFINITY, x)
    }
}

/// The setpoints the robot executes at z (`[xdot, x, f_h]`): the structural bound (where
/// on) and the lead bound |x_d - x| <= lead_factor max_lead_gain |f_h| / K (ours, see
/// `QlmpcConfig::max_lead_gain`). Both contain x, so clamping to the window is clamping
/// to one bound after the other.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetpointWindow {
    pub sign_bound: bool,
    pub rest_force: f64,
    pub max_lead_gain: f64,
    pub stiffness: f64,
}

impl SetpointWindow {
    pub fn at(&self, z: &[f64; 3], lead_factor: f64) -> Interval {
        let mut w = if self.sign_bound { structural_setpoint_bound(z[1], z[2], self.rest_force) } else { Interval::new(f64::NEG_INFINITY, f64::INFINITY) };
        if self.max_lead_gain.is_finite() {
            let cap = lead_factor * self.max_lead_gain * z[2].abs() / self.stiffness.max(1e-9);
            w = Interval::new(w.lo.max(z[1] - cap), w.hi.min(z[1] + cap));
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The pHRC model of eq. 3-6 for a spring-like human (fhdot = -K_h xdot):
    /// a known linear-in-u control-affine model.
    fn phrc(z: [f64; 3]) -> ([f64; 3], [[f64; 3]; 2]) {
        let (m, k, kh) = (10.0, 500.0, 400.0);
        let (xd, x, fh) = (z[0], z[1], z[2]);
        let f = [(fh - k * x) / m, xd, -kh * xd];
        let g1 = [k / m, 0.0, 0.0];
        let g2 = [-2.0 * (k * m).sqrt() * xd / m, 0.0, 0.0];
        (f, [g1, g2])
    }

    #[test]
    fn sontag_law_decreases_v_on_random_states() {
        let lyap = Lyapunov { p1: 1e-5, p2: 4e-4 };
        let mut r = Rng::new(9);
        let mut checked = 0;
        for _ in 0..10_000 {
            let z = [r.range(-0.5, 0.5), r.range(0.3, 0.7), r.range(-60.0, 60.0)];
            let (f, g) = phrc(z);
            let l = lyap.lie(z, f, g);
            let beta = l.beta();
            if beta < 1e-18 {
                continue;
            }
            let h = sontag(l);
            let vdot = l.a + l.b[0] * h[0] + l.b[1] * h[1];
            // dV/dt = -sqrt(a^2 + beta^2) <= -beta = -sigma
            let sigma = beta;
            assert!(vdot <= -sigma * (1.0 - 1e-9), "vdot {vdot} sigma {sigma} at {z:?}");
            assert!((vdot + (l.a * l.a + beta * beta).sqrt()).abs() <= 1e-9 * (1.0 + vdot.abs()));
            checked += 1;
        }
        assert!(checked > 9000);
        assert_eq!(sontag(LieDerivatives { a: 1.0, b: [0.0, 0.0] }), [0.0, 0.0]);
    }

    #[test]
    fn input_bounds_follow_eq_87_case_by_case() {
        let sat = [Interval::new(0.3, 0.7), Interval::new(0.1, 5.0)];
        let u0 = [0.5, 2.5];
        let l = |b0: f64, b1: f64| LieDerivatives { a: 0.0, b: [b0, b1] };
        // b > 0: upper bound u0 + h inside the saturation.
        let u = input_bounds(l(1.0, 1.0), u0, [0.1, -1.0], sat);
        assert_eq!(u[0], Interval::new(0.3, 0.6));
        assert_eq!(u[1], Interval::new(0.1, 1.5));
        // b < 0: lower bound.
        let u = input_bounds(l(-1.0, -1.0), u0, [-0.1, 1.0], sat);
        assert_eq!(u[0], Interval::new(0.4, 0.7));
        assert_eq!(u[1], Interval::new(3.5, 5.0));
        // b = 0: saturation only.
        let u = input_bounds(l(0.0, 0.0), u0, [0.3, 9.0], sat);
        assert_eq!(u, sat);
        // Bound beyond the saturation on the permissive side: saturation wins.
        let u = input_bounds(l(1.0, -1.0), u0, [0.9, -9.0], sat);
        assert_eq!(u, sat);
        // Empty intersection: collapse to the nearest limit.
        let u = input_bounds(l(1.0, -1.0), u0, [-0.4, 9.0], sat);
        assert_eq!(u[0], Interval::new(0.3, 0.3));
        assert_eq!(u[1], Interval::new(5.0, 5.0));
    }

    #[test]
    fn structural_bound_lets_the_setpoint_follow_the_force_only() {
        assert_eq!(structural_setpoint_bound(0.4, 0.2, 0.5), Interval::new(0.4, 0.4));
        assert_eq!(structural_setpoint_bound(0.4, f64::NAN, 0.5), Interval::new(0.4, 0.4));
        let up = structural_setpoint_bound(0.4, 8.0, 0.5);
        assert!(up.contains(0.45) && !up.contains(0.399));
        let down = structural_setpoint_bound(0.4, -8.0, 0.5);
        assert!(down.contains(0.35) && !down.contains(0.401));
    }

    #[test]
    fn the_setpoint_window_follows_the_force_within_the_lead_bound() {
        let w = SetpointWindow { sign_bound: true, rest_force: 0.5, max_lead_gain: 1.5, stiffness: 500.0 };
        // 10 N up: from x to x + 1.5 * 10 / 500 = x + 3 cm; half that at a lead factor of 0.5.
        assert_eq!(w.at(&[0.0, 0.4, 10.0], 1.0), Interval::new(0.4, 0.4 + 0.03));
        assert_eq!(w.at(&[0.0, 0.4, -10.0], 0.5), Interval::new(0.4 - 0.015, 0.4));
        assert_eq!(w.at(&[0.0, 0.4, 0.2], 1.0), Interval::new(0.4, 0.4));
        let free = SetpointWindow { sign_bound: false, max_lead_gain: f64::INFINITY, ..w };
        assert_eq!(free.at(&[0.0, 0.4, 10.0], 1.0), Interval::new(f64::NEG_INFINITY, f64::INFINITY));
    }

    /// The sign the bound relies on: on the pHRC dynamics of eq. 3-6 (admittance, a
    /// spring-damper human holding still), a setpoint put 1 cm against the force ends
    /// the MPC's horizon (7 periods at 6 Hz) with a larger V than the setpoint held at
    /// the position, and than one put 1 cm along the force, from any small-force state.
    #[test]
    fn a_setpoint_against_the_force_raises_v_on_the_phrc_model() {
        let lyap = Lyapunov { p1: 1e-5, p2: 4e-4 };
        let (m, k, kh, dh) = (10.0, 500.0, 400.0, 25.0);
        let d = 2.0 * 0.7 * (k * m as f64).sqrt();
        let v_after = |x0: f64, xh: f64, u: f64| {
            let (mut x, mut xd) = (x0, 0.0);
            for _ in 0..(7 * 1000 / 6) {
                let fh = kh * (xh - x) - dh * xd;
                let acc = (fh + k * (u - x) - d * xd) / m;
                xd += acc * 1e-3;
                x += xd * 1e-3;
            }
            lyap.value([xd, x, kh * (xh - x) - dh * xd])
        };
        let mut r = Rng::new(3);
        for _ in 0..200 {
            let x0 = r.range(0.35, 0.65);
            let xh = x0 + r.range(-0.03, 0.03);
            let f0 = kh * (xh - x0);
            if f0.abs() < 1.0 {
                continue;
            }
            let s = f0.signum();
            let (against, held, along) = (v_after(x0, xh, x0 - 0.01 * s), v_after(x0, xh, x0), v_after(x0, xh, x0 + 0.01 * s));
            assert!(against > held && against > along, "f0 {f0}: V {against} / {held} / {along}");
        }
    }

    #[test]
    fn any_input_inside_u_bar_decreases_v_at_least_as_sontag() {
        let lyap = Lyapunov { p1: 1e-5, p2: 4e-4 };
        let big = [Interval::new(-1e6, 1e6), Interval::new(-1e6, 1e6)];
        let mut r = Rng::new(4);
        for _ in 0..2000 {
            let z = [r.range(-0.5, 0.5), r.range(0.3, 0.7), r.range(-60.0, 60.0)];
            let (f, g) = phrc(z);
            let l = lyap.lie(z, f, g);
            let h = sontag(l);
            if h.iter().any(|v| v.abs() > 1e5) {
                continue;
            }
            let ub = input_bounds(l, [0.0, 0.0], h, big);
            let u = [r.range(ub[0].lo, ub[0].hi), r.range(ub[1].lo, ub[1].hi)];
            let vdot = l.a + l.b[0] * u[0] + l.b[1] * u[1];
            let vdot_h = l.a + l.b[0] * h[0] + l.b[1] * h[1];
            assert!(vdot <= vdot_h + 1e-9 * (1.0 + vdot_h.abs()));
        }
    }
}
