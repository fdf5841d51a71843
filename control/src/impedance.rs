//! The low-level Cartesian impedance in admittance form (section 2.1, eq. 1-2).
//!
//! Translation:  M xdd + D (xd - xd_d) + K (x - x_d) = f_ext
//! Rotation:     I phidd + D_r (phid - phid_d) + K_r (phi - phi_d) = S_omega(phi)^T tau_ext
//! with D = 2 zeta sqrt(K M) per axis (eq. 2) and phi the roll-pitch-yaw angles
//! (R = Rz(yaw) Ry(pitch) Rx(roll)), whose rates map to the world angular velocity by
//! omega = S_omega(phi) phid. Integrated by semi-implicit Euler at the 1 kHz loop rate.
//! The compliant pose it produces is the reference the robot's inner loop tracks.

use crate::interval::Interval;

/// x_d = x + G f_h / K, clamped to the walls (reference [20] with G = 0.1,
/// `ControllerConfig::lead_gain`).
pub fn setpoint_law(x: f64, f_h: f64, stiffness: f64, walls: Interval, gain: f64) -> f64 {
    walls.clamp(x + gain * f_h / stiffness.max(1e-9))
}

/// The setpoint law x_d = x + G f_h / K inside the walls with G in `gains`, as
/// Q-LMPVIC's setpoint input (`CemConfig::lead_law`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeadLaw {
    pub stiffness: f64,
    pub walls: Interval,
    pub gains: Interval,
}

impl LeadLaw {
    /// The setpoint at state z (`[xdot, x, f_h]`) for lead gain `gain`.
    pub fn setpoint(&self, z: &[f64; 3], gain: f64) -> f64 {
        setpoint_law(z[1], z[2], self.stiffness, self.walls, gain)
    }

    /// The gain that puts the setpoint at `setpoint` from z; None without a force to lead by.
    pub fn gain(&self, z: &[f64; 3], setpoint: f64) -> Option<f64> {
        (z[2].abs() > 1e-6).then(|| (setpoint - z[1]) * self.stiffness / z[2]).filter(|g| g.is_finite())
    }

    /// The gains whose setpoints from z lie in `setpoints` (all of them without a
    /// force; the gain nearest to them where none does).
    pub fn gains_within(&self, z: &[f64; 3], setpoints: Interval) -> Interval {
        let gains = self.gains;
        let (Some(a), Some(b)) = (self.gain(z, setpoints.lo), self.gain(z, setpoints.hi)) else { return gains };
        let (lo, hi) = (a.min(b).max(gains.lo), a.max(b).min(gains.hi));
        if lo <= hi {
            Interval::new(lo, hi)
        } else {
            let g = gains.clamp(if a.max(b) < gains.lo { gains.lo } else { gains.hi });
            Interval::new(g, g)
        }
    }
}

/// Damping from stiffness, mass and damping ratio: D = 2 zeta sqrt(K M) (eq. 2).
pub fn damping(stiffness: f64, mass: f64, damping_ratio: f64) -> f64 {
    2.0 * damping_ratio * (stiffness * mass).sqrt()
}

/// Acceleration of one admittance axis (eq. 1 along one coordinate).
#[allow(clippy::too_many_arguments)]
pub fn axis_acceleration(mass: f64, stiffness: f64, damping_ratio: f64, x: f64, xdot: f64, setpoint: f64, setpoint_vel: f64, force: f64) -> f64 {
    let d = damping(stiffness, mass, damping_ratio);
    (force - d * (xdot - setpoint_vel) - stiffness * (x - setpoint)) / mass
}

/// S_omega(phi): Euler-rate to world angular velocity for roll-pitch-yaw angles.
pub fn s_omega(phi: [f64; 3]) -> [[f64; 3]; 3] {
    let (_, pitch, yaw) = (phi[0], phi[1], phi[2]);
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    [[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]]
}

/// Impedance parameters of all six DoF: [x, y, z, roll, pitch, yaw].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CartesianImpedance {
    /// M for the three translations [kg], I for the three rotations [kg m^2].
    pub mass: [f64; 6],
    /// K [N/m] and K_r [Nm/rad].
    pub stiffness: [f64; 6],
    pub damping_ratio: [f64; 6],
}

impl Default for CartesianImpedance {
    /// The paper's defaults: M 10 kg, I 10 kg m^2, K 500 N/m, 50 Nm/rad, zeta 0.7.
    fn default() -> Self {
        CartesianImpedance { mass: [10.0; 6], stiffness: [500.0, 500.0, 500.0, 50.0, 50.0, 50.0], damping_ratio: [0.7; 6] }
    }
}

/// State of the 6-DoF admittance: compliant pose, its rate, and the setpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CartesianAdmittance {
    pub params: CartesianImpedance,
    /// Compliant pose [x, y, z, roll, pitch, yaw].
    pub pose: [f64; 6],
    /// Its time derivative (linear velocity and Euler-angle rates).
    pub velocity: [f64; 6],
    /// Setpoint pose x_d and its rate xd_d.
    pub setpoint: [f64; 6],
    pub setpoint_velocity: [f64; 6],
}

impl CartesianAdmittance {
    /// At rest on its setpoint `pose`.
    pub fn new(params: CartesianImpedance, pose: [f64; 6]) -> Self {
        CartesianAdmittance { params, pose, velocity: [0.0; 6], setpoint: pose, setpoint_velocity: [0.0; 6] }
    }

    /// Generalised forces: the force as is, the torque mapped through S_omega^T (eq. 1).
    pub fn generalized_wrench(&self, wrench: [f64; 6]) -> [f64; 6] {
        let s = s_omega([self.pose[3], self.pose[4], self.pose[5]]);
        let mut g = wrench;
        for j in 0..3 {
            g[3 + j] = (0..3).map(|i| s[i][j] * wrench[3 + i]).sum();
        }
        g
    }

    /// Advances by `dt` under the external wrench [f; tau] (world frame); returns the accelerations.
    pub fn step(&mut self, wrench: [f64; 6], dt: f64) -> [f64; 6] {
        let g = self.generalized_wrench(wrench);
        let mut acc = [0.0; 6];
        for i in 0..6 {
            let p = &self.params;
            acc[i] = axis_acceleration(
                p.mass[i],
                p.stiffness[i],
                p.damping_ratio[i],
                self.pose[i],
                self.velocity[i],
                self.setpoint[i],
                self.setpoint_velocity[i],
                g[i],
            );
            self.velocity[i] += acc[i] * dt;
            self.pose[i] += self.velocity[i] * dt;
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lead_law_maps_gains_to_setpoints_and_setpoint_bounds_to_gains() {
        let law = LeadLaw { stiffness: 500.0, walls: Interval::new(0.3, 0.7), gains: Interval::new(0.0, 1.5) };
        let z = [0.0, 0.5, 10.0];
        assert!((law.setpoint(&z, 1.0) - 0.52).abs() < 1e-12);
        assert!((law.gain(&z, 0.51).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(law.gain(&[0.0, 0.5, 0.0], 0.51), None);
        assert_eq!(law.setpoint(&[0.0, 0.69, 10.0], 1.5), 0.7, "inside the walls");
        // Setpoints [0.505, 0.51] pulled by +10 N: gains [0.25, 0.5]; by -10 N the same
        // setpoints need negative gains, outside [0, 1.5]: the nearest, 0.
        let g = law.gains_within(&z, Interval::new(0.505, 0.51));
        assert!((g.lo - 0.25).abs() < 1e-9 && (g.hi - 0.5).abs() < 1e-9, "{g:?}");
        assert_eq!(law.gains_within(&[0.0, 0.5, -10.0], Interval::new(0.505, 0.51)), Interval::new(0.0, 0.0));
        assert_eq!(law.gains_within(&[0.0, 0.5, 0.0], Interval::new(0.505, 0.51)), law.gains, "no force, any gain");
        // Bounds beyond the largest gain's setpoint: the largest gain.
        assert_eq!(law.gains_within(&z, Interval::new(0.6, 0.7)), Interval::new(1.5, 1.5));
    }

    #[test]
    fn constant_force_settles_at_f_over_k_with_the_designed_damping() {
        let mut a = CartesianAdmittance::new(CartesianImpedance::default(), [0.0; 6]);
        let mut peak: f64 = 0.0;
        for _ in 0..10_000 {
            a.step([20.0, 0.0, 0.0, 0.0, 0.0, 5.0], 1e-3);
            peak = peak.max(a.pose[0]);
        }
        assert!((a.pose[0] - 20.0 / 500.0).abs() < 1e-5, "{}", a.pose[0]);
        // Yaw torque 5 Nm about z at zero roll/pitch maps one-to-one: 5 / 50 rad.
        assert!((a.pose[5] - 0.1).abs() < 1e-5);
        // zeta = 0.7 overshoots by exp(-pi zeta / sqrt(1 - zeta^2)) = 4.6 %.
        let overshoot = peak / 0.04 - 1.0;
        assert!((overshoot - 0.046).abs() < 0.01, "overshoot {overshoot}");
    }

    #[test]
    fn s_omega_maps_rates_to_angular_velocity() {
        // At pitch 90 deg, roll rate and yaw rate spin about the same world axis (gimbal lock).
        let s = s_omega([0.0, std::f64::consts::FRAC_PI_2, 0.0]);
        assert!((s[2][0] + 1.0).abs() < 1e-12 && s[0][0].abs() < 1e-12);
        let s0 = s_omega([0.0; 3]);
        assert_eq!(s0, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }
}
