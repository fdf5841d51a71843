//! The gear-onto-shaft contact (use-case i of the paper's section 3.6) in a rapier world
//! of its own, in millimetres, coupled to the arm through the gripper.
//!
//! Why a second world: a 0.5 mm clearance fit fails in metres
//! (parry's tolerances are about 1 mm absolute). This world has `length_unit` 1000, gravity
//! and lengths x1000 (forces in mN, torques in uN m), contact recycling off, prediction
//! distance 0.2 mm, contacts at 500 Hz and 4 solver iterations. The gear is a dynamic body
//! (the compound of [`GearSpec::wedges`]); the shaft and its collar are fixed cylinders,
//! the fixture's top and the floor fixed boxes.
//!
//! The gripper: while closed, a 6-D spring-damper from the gear to where the fingers hold
//! it (the gear's mid-height at the TCP, its axis along the hand's approach), 5 kN/m and
//! 10 Nm/rad, critically damped (finger compliance and friction). Its reaction acts on the
//! hand body of the arm's world. The wrist sensor sees that reaction less the gear's
//! weight (tared with the gear in the hand, as one does): a jammed gear pushes back on the
//! controller, a gear in free air does not. Beyond `SLIP_FORCE`/`SLIP_TORQUE` the gear
//! slips in the fingers (the grip moves). Opening the gripper removes the spring.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::gear::{GearSpec, ShaftSpec};
use super::world::to_na;

/// Millimetres per metre: the contact world's length unit.
pub const MM: f64 = 1000.0;
/// Gripper spring: translation [N/m] and rotation [Nm/rad].
pub const GRIP_STIFFNESS: f64 = 5000.0;
pub const GRIP_ROT_STIFFNESS: f64 = 10.0;
/// The most the fingers hold before the gear slips in them: force [N] (70 N grasp, two
/// fingers, friction 0.3) and torque [Nm]. A slip moves the grip, not the force.
pub const SLIP_FORCE: f64 = 40.0;
pub const SLIP_TORQUE: f64 = 1.5;
/// Contact wedges of the gear's rim.
pub const WEDGES: usize = 32;
/// Steel on steel, lightly oiled.
pub const FRICTION: f32 = 0.2;
/// The gear is at rest below this speed [m/s].
pub const REST_SPEED: f64 = 0.005;
/// Seated: within 2 mm of full depth (the use-case's criterion), the axes within 2 mm
/// (a gear around the shaft cannot be further off than its clearance and a tilt).
pub const SEATED_DEPTH: f64 = 0.002;
pub const SEATED_RADIAL: f64 = 0.002;

pub struct GearFit {
    world: PhysicsWorld,
    gear: RigidBodyHandle,
    /// The shaft's base (collar top centre) in the arm's world [m]: the contact world's origin.
    origin: Vector3<f64>,
    /// The gear's frame in the TCP frame while gripped (moved by slips), and as picked.
    in_tcp: Isometry3<f64>,
    held: Isometry3<f64>,
    gripped: bool,
    mass: f64,
    inertia: f64,
    last_target: Option<Isometry3<f64>>,
    dt: f64,
}

fn v(x: Vector3<f64>) -> Vector {
    Vector::new(x.x as f32, x.y as f32, x.z as f32)
}

fn na(x: Vector) -> Vector3<f64> {
    Vector3::new(x.x as f64, x.y as f64, x.z as f64)
}

impl GearFit {
    /// The gear in the hand at `tcp` (the arm's world, m), the shaft where `shaft` says.
    pub fn new(gear: &GearSpec, shaft: &ShaftSpec, tcp: &Isometry3<f64>, dt: f64) -> Result<Self, String> {
        gear.check(shaft)?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, (-9.81 * MM) as f32);
        let p = &mut world.integration_parameters;
        p.dt = dt as Real;
        p.length_unit = MM as Real;
        p.contact_recycling = false;
        p.normalized_prediction_distance = 0.0002;
        p.contact_softness = SpringCoefficients::new(500.0, 10.0);
        p.static_contact_softness = SpringCoefficients::new(500.0, 10.0);
        p.num_solver_iterations = 4;
        // Cylinders are along y in parry: turned to stand along z.
        let upright = Pose::from_rotation(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
        let fixed = world.bodies.insert(RigidBodyBuilder::fixed());
        let fixed_collider = |c: ColliderBuilder, at: [f64; 3], world: &mut PhysicsWorld| {
            let pose = Pose::from_translation(Vector::new(at[0] as f32, at[1] as f32, at[2] as f32)) * upright;
            world.colliders.insert_with_parent(c.position(pose).friction(FRICTION), fixed, &mut world.bodies);
        };
        let (r_s, len) = (shaft.diameter / 2.0 * MM, shaft.length * MM);
        fixed_collider(ColliderBuilder::cylinder((len / 2.0) as f32, r_s as f32), [0.0, 0.0, len / 2.0], &mut world);
        let (r_c, h_c) = (shaft.collar_diameter / 2.0 * MM, shaft.collar_height * MM);
        fixed_collider(ColliderBuilder::cylinder((h_c / 2.0) as f32, r_c as f32), [0.0, 0.0, -h_c / 2.0], &mut world);
        // The floor (world z = 0) under everything, should the gear be dropped beside the shaft.
        let floor = -shaft.base[2] * MM;
        world.colliders.insert_with_parent(
            ColliderBuilder::cuboid(1000.0, 1000.0, 10.0).translation(Vector::new(0.0, 0.0, (floor - 10.0) as f32)).friction(FRICTION),
            fixed,
            &mut world.bodies,
        );
        let mut parts = Vec::with_capacity(WEDGES);
        for (k, w) in gear.wedges(WEDGES).iter().enumerate() {
            let pts: Vec<Vector> = w.iter().map(|p| Vector::new((p[0] * MM) as f32, (p[1] * MM) as f32, (p[2] * MM) as f32)).collect();
            let hull = SharedShape::convex_hull(&pts).ok_or_else(|| format!("gear: contact wedge {k} is degenerate"))?;
            parts.push((Pose::IDENTITY, hull));
        }
        // The fingers hold the gear at mid-height, its axis up while the hand points down.
        let in_tcp = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, gear.face_width / 2.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        let origin = Vector3::new(shaft.base[0], shaft.base[1], shaft.base[2]);
        let start = tcp * in_tcp;
        let body = RigidBodyBuilder::dynamic().pose(to_pose(&start, &origin)).can_sleep(false).ccd_enabled(false);
        let gear_body = world.bodies.insert(body);
        world.colliders.insert_with_parent(ColliderBuilder::compound(parts).mass(gear.mass as Real).friction(FRICTION), gear_body, &mut world.bodies);
        let (ro, ri) = (gear.root_radius(), gear.bore_radius());
        Ok(GearFit {
            world,
            gear: gear_body,
            origin,
            in_tcp,
            held: in_tcp,
            gripped: true,
            mass: gear.mass,
            inertia: gear.mass * (ro * ro + ri * ri) / 4.0,
            last_target: None,
            dt,
        })
    }

    pub fn gripped(&self) -> bool {
        self.gripped
    }

    /// A new gear in the hand at `tcp` (pre-training's next pass picks one): placed
    /// where the fingers hold it, at rest, gripped.
    pub fn regrip(&mut self, tcp: &Isometry3<f64>) {
        let body = &mut self.world.bodies[self.gear];
        body.set_position(to_pose(&(tcp * self.held), &self.origin), true);
        body.set_linvel(Vector::ZERO, true);
        body.set_angvel(Vector::ZERO, true);
        self.gripped = true;
        self.last_target = None;
        self.in_tcp = self.held;
    }

    /// Whether the gear sits at full depth around the shaft and at rest, let go: within
    /// `SEATED_DEPTH` of the collar, its axis within `SEATED_RADIAL` of the shaft's.
    pub fn seated(&self) -> bool {
        !self.gripped && self.depth_error().abs() < SEATED_DEPTH && self.radial_error() < SEATED_RADIAL && self.speed() < REST_SPEED
    }

    /// Opens the gripper: the spring is gone from the next step on.
    pub fn release(&mut self) {
        self.gripped = false;
    }

    /// One step with the TCP at `tcp` (arm's world). Returns the force [N] the gear
    /// exerts on the hand, the point it acts at [m], the torque about that point [Nm],
    /// and the force the tared wrist sensor reads [N].
    pub fn step(&mut self, tcp: &Isometry3<f64>) -> GripReaction {
        let mut out = GripReaction::default();
        let pose = self.pose();
        let body = &mut self.world.bodies[self.gear];
        body.reset_forces(false);
        body.reset_torques(false);
        if self.gripped {
            let target = tcp * self.in_tcp;
            let (vt, wt) = match self.last_target {
                Some(last) => {
                    let dr = target.rotation * last.rotation.inverse();
                    ((target.translation.vector - last.translation.vector) / self.dt, dr.scaled_axis() / self.dt)
                }
                None => (Vector3::zeros(), Vector3::zeros()),
            };
            self.last_target = Some(target);
            let (vg, wg) = (na(body.linvel()) / MM, na(body.angvel()));
            let d = 2.0 * (GRIP_STIFFNESS * self.mass).sqrt();
            let mut e = target.translation.vector - pose.translation.vector;
            if GRIP_STIFFNESS * e.norm() > SLIP_FORCE {
                // Slip: the fingers now hold the gear where the spring pulls with SLIP_FORCE.
                e *= SLIP_FORCE / (GRIP_STIFFNESS * e.norm());
                let held = tcp.inverse() * Point3::from(pose.translation.vector + e);
                self.in_tcp.translation.vector = held.coords;
            }
            // The fingers pass no more than the slip limits, damping included.
            let f = clamp_norm(GRIP_STIFFNESS * e + d * (vt - vg), SLIP_FORCE);
            let mut err = (target.rotation * pose.rotation.inverse()).scaled_axis();
            if GRIP_ROT_STIFFNESS * err.norm() > SLIP_TORQUE {
                err *= SLIP_TORQUE / (GRIP_ROT_STIFFNESS * err.norm());
                let held = UnitQuaternion::from_scaled_axis(err) * pose.rotation;
                self.in_tcp.rotation = tcp.rotation.inverse() * held;
            }
            let dr = 2.0 * (GRIP_ROT_STIFFNESS * self.inertia).sqrt();
            let tau = clamp_norm(GRIP_ROT_STIFFNESS * err + dr * (wt - wg), SLIP_TORQUE);
            body.add_force(v(f * MM), true);
            body.add_torque(v(tau * MM * MM), true);
            let weight = Vector3::new(0.0, 0.0, -9.81 * self.mass);
            out = GripReaction { force: (-f).into(), point: pose.translation.vector.into(), torque: (-tau).into(), sensed: (-f - weight).into() };
        }
        self.world.step();
        out
    }

    /// The gear's frame (lower face centre, z along the axis) in the arm's world [m].
    pub fn pose(&self) -> Isometry3<f64> {
        let mut p = to_na(self.world.bodies[self.gear].position());
        p.translation.vector = p.translation.vector / MM + self.origin;
        p
    }

    /// Height of the gear's lower face above the collar (full depth) [m].
    pub fn depth_error(&self) -> f64 {
        self.pose().translation.z - self.origin.z
    }

    /// Distance of the gear's axis from the shaft's at the lower face [m].
    pub fn radial_error(&self) -> f64 {
        let p = self.pose().translation.vector - self.origin;
        p.x.hypot(p.y)
    }

    /// The gear's speed [m/s].
    pub fn speed(&self) -> f64 {
        na(self.world.bodies[self.gear].linvel()).norm() / MM
    }
}

/// What the gripped gear does to the hand (see [`GearFit::step`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GripReaction {
    pub force: [f64; 3],
    pub point: [f64; 3],
    pub torque: [f64; 3],
    pub sensed: [f64; 3],
}

fn clamp_norm(x: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = x.norm();
    if n > max {
        x * (max / n)
    } else {
        x
    }
}

fn to_pose(p: &Isometry3<f64>, origin: &Vector3<f64>) -> Pose {
    let t = (p.translation.vector - origin) * MM;
    let q = p.rotation.quaternion();
    Pose::from_parts(v(t), Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32))
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::panda::gear::example as parts;

    /// A hand pointing down, its TCP at `p`.
    fn tcp(p: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
    }

    /// Lowers the hand from 3 cm above the shaft top to 2 mm past full depth over 3 s
    /// with `offset` along x, releases, waits; returns the fit.
    fn insert(offset: f64) -> (GearFit, f64, f64) {
        let (g, s) = parts();
        let (x, y) = (s.base[0] + offset, s.base[1]);
        let top = s.base[2] + s.length + 0.03 + g.face_width / 2.0;
        let bottom = s.base[2] + g.face_width / 2.0 - 0.002;
        let mut fit = GearFit::new(&g, &s, &tcp([x, y, top]), 1e-3).unwrap();
        let (mut peak, mut held_at): (f64, f64) = (0.0, 0.0);
        for k in 0..5000 {
            let t = k as f64 * 1e-3;
            let z = top + (bottom - top) * ((t - 0.5) / 3.0).clamp(0.0, 1.0);
            if k == 4000 {
                held_at = fit.depth_error();
                fit.release();
            }
            let r = fit.step(&tcp([x, y, z]));
            peak = peak.max(r.sensed[2]);
        }
        (fit, peak, held_at)
    }

    #[test]
    fn an_aligned_gear_slides_to_full_depth_and_a_misaligned_one_jams_on_the_shaft_top() {
        let (fit, _, _) = insert(0.0);
        assert!(fit.depth_error().abs() < 0.002, "depth error {}", fit.depth_error());
        assert!(fit.radial_error() < 0.001 && fit.speed() < REST_SPEED, "{} {}", fit.radial_error(), fit.speed());
        // 1 mm off: the chamfer leads it in.
        let (fit, _, _) = insert(0.001);
        assert!(fit.depth_error().abs() < 0.002, "1 mm off: depth error {}", fit.depth_error());
        // 10 mm off: it sits on the shaft's top and the sensor feels it push back; let go,
        // it tips off (and is nowhere near full depth).
        let (fit, peak, held_at) = insert(0.01);
        assert!(held_at > 0.012, "10 mm off: held {held_at} above full depth");
        assert!(peak > 5.0 && peak < SLIP_FORCE + 5.0, "jam force {peak}");
        assert!(fit.depth_error().abs() > 0.002 || fit.radial_error() > 0.005);
    }

    #[test]
    fn a_gear_held_in_free_air_reads_nothing_on_the_tared_sensor() {
        let (g, s) = parts();
        let mut fit = GearFit::new(&g, &s, &tcp([0.4, 0.0, 0.3]), 1e-3).unwrap();
        let mut r = GripReaction::default();
        for _ in 0..500 {
            r = fit.step(&tcp([0.4, 0.0, 0.3]));
        }
        assert!(r.sensed.iter().all(|f| f.abs() < 0.05), "{:?}", r.sensed);
        assert!((r.force[2] + 9.81 * 0.3).abs() < 0.05, "{:?}", r.force);
    }
}
