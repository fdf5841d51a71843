//! The Panda in rapier: the URDF loaded as one multibody with a fixed base, in a
//! z-up world stepped at 1 kHz, joint motors in position mode and gravity
//! compensation.
//!
//! Choices:
//! * Gravity compensation is ideal: the arm's own links have gravity scale 0, which is
//!   what the Panda's model-based compensation g(q) achieves on the robot. Payloads and
//!   tools attached later keep their weight unless the scene says the controller knows it.
//! * Joint motors: rapier's acceleration-based position motors (mass-independent gains)
//!   with natural frequency 50 Hz and damping ratio 1 (20 Hz let the human's force on the
//!   hand and the delayed human feedback shake the arm apart), force-limited to the URDF's
//!   effort limits (87 Nm joints 1-4, 12 Nm joints 5-7; the loader ignores them).
//! * The arm's bodies never sleep: a resting arm must answer new motor targets.
//! * The fingers are kinematic: their prismatic joints are locked and
//!   [`PandaWorld::set_gripper`] moves the joint frames. The multibody's mass matrix and
//!   its LU solve grow with the square and cube of its DOFs (9 with motor-driven fingers, 7
//!   without); the 15 g fingers do not load the arm, and the gear is held by its own contact
//!   model (`gear_fit`); docs/decisions.md has the measured gain.
//! * Joints start at q = 0, outside joint 4's limits: [`PandaWorld::set_joint_positions`]
//!   places the ready pose before the first step.

use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use super::model::{ArmModel, JointKind};

/// Solver iterations per step. The multibody's joints are exact (reduced coordinates);
/// the iterations only serve the motors and joint limits, and one keeps the TCP within
/// 1 mm of the reference (tests) at a sixth of the cost of rapier's default 4 (34 against
/// 220 us per step here). Contact-rich use-cases may need more.
pub const SOLVER_ITERATIONS: usize = 1;

/// Finger opening at start [m].
pub const FINGER_OPEN: f64 = 0.04;

/// Motor natural frequency [Hz] and damping ratio.
pub const MOTOR_HZ: f64 = 50.0;
pub const MOTOR_DAMPING_RATIO: f64 = 1.0;

pub struct PandaWorld {
    pub world: PhysicsWorld,
    pub model: ArmModel,
    /// The rigid body of each link of `model.links`.
    chain: Vec<RigidBodyHandle>,
    /// For each actuated joint, the rigid body of its child link.
    actuated: Vec<RigidBodyHandle>,
    effort: Vec<f64>,
    /// Every rigid body of the robot (chain, hand, fingers), with its link name.
    bodies: Vec<RigidBodyHandle>,
    names: Vec<String>,
    /// Each finger's body and its locked joint's frame on the hand at opening 0.
    fingers: Vec<(RigidBodyHandle, Pose)>,
}

pub(super) fn to_na(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w as f64, r.x as f64, r.y as f64, r.z as f64)),
    )
}

impl PandaWorld {
    /// Loads `urdf` (the same file `model` was read from) into a fresh world with time
    /// step `dt` [s]. Every link of the model's chain must become a rigid body.
    pub fn load(urdf: &Path, model: ArmModel, dt: f64) -> Result<Self, String> {
        let options = UrdfLoaderOptions {
            create_colliders_from_collision_shapes: true,
            create_colliders_from_visual_shapes: false,
            apply_imported_mass_props: true,
            make_roots_fixed: true,
            // Named frames (flange, TCP) must stay links of their own.
            squeeze_empty_fixed_links: false,
            ..UrdfLoaderOptions::default()
        };
        let (mut robot, description) = UrdfRobot::from_file(urdf, options, None).map_err(|e| format!("{}: {e}", urdf.display()))?;
        // The fingers' prismatic joints locked (kinematic fingers, see the module's doc).
        let mut finger_links = Vec::new();
        for j in &mut robot.joints {
            if description.joints[j.urdf_joint_index].joint_type == urdf_rs::JointType::Prismatic {
                j.joint.lock_axes(JointAxesMask::LIN_X);
                finger_links.push((j.link2, j.joint.local_frame1));
            }
        }
        let names: Vec<String> = robot.links.iter().map(|l| description.links[l.urdf_link_index].name.clone()).collect();
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = dt as Real;
        world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
        let handles = robot.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let body_of = |name: &str| -> Result<RigidBodyHandle, String> {
            names
                .iter()
                .position(|n| n == name)
                .map(|i| handles.links[i].body)
                .ok_or_else(|| format!("{}: link '{name}' did not become a rigid body", urdf.display()))
        };
        let chain = model.links.iter().map(|l| body_of(l)).collect::<Result<Vec<_>, _>>()?;
        let mut actuated = Vec::new();
        let mut effort = Vec::new();
        for (j, body) in model.joints.iter().zip(&chain) {
            if let JointKind::Revolute { limits, .. } = &j.kind {
                actuated.push(*body);
                effort.push(limits.effort);
            }
        }
        let bodies: Vec<RigidBodyHandle> = handles.links.iter().map(|l| l.body).collect();
        let fingers = finger_links.into_iter().map(|(link, frame)| (handles.links[link].body, frame)).collect();
        // A resting arm must still answer new motor targets: it never sleeps.
        for h in &bodies {
            if let Some(b) = world.bodies.get_mut(*h) {
                *b.activation_mut() = RigidBodyActivation::cannot_sleep();
            }
        }
        let mut w = PandaWorld { world, model, chain, actuated, effort, bodies, names, fingers };
        w.set_gravity_compensation(true);
        w.set_gripper(FINGER_OPEN);
        let n = w.model.dof();
        w.set_joint_positions(&vec![0.0; n]);
        Ok(w)
    }

    /// The rigid body of the link called `name`.
    pub fn body(&self, name: &str) -> Option<RigidBodyHandle> {
        self.names.iter().position(|n| n == name).map(|i| self.bodies[i])
    }

    /// Both fingers to `opening` [m] each (0 closed, 0.04 open), at once (kinematic
    /// fingers: the locked joints' frames moved along their axes).
    pub fn set_gripper(&mut self, opening: f64) {
        let q = opening.clamp(0.0, FINGER_OPEN) as Real;
        for &(body, frame) in &self.fingers {
            let Some(id) = self.world.multibody_joints.rigid_body_link(body).copied() else {
                continue;
            };
            if let Some(link) = self.world.multibody_joints.get_multibody_mut(id.multibody).and_then(|mb| mb.link_mut(id.id)) {
                link.joint.data.set_local_frame1(frame * Pose::from_translation(Vector::new(q, 0.0, 0.0)));
            }
        }
    }

    /// Ideal gravity compensation of the robot's own links on or off.
    pub fn set_gravity_compensation(&mut self, on: bool) {
        for h in &self.bodies {
            if let Some(b) = self.world.bodies.get_mut(*h) {
                b.set_gravity_scale(if on { 0.0 } else { 1.0 }, true);
            }
        }
    }

    fn with_joint<R>(&mut self, k: usize, f: impl FnOnce(&mut MultibodyJoint) -> R) -> R {
        let (mb, link) = arm_multibody(&mut self.world.multibody_joints, self.actuated[k]);
        f(&mut mb.link_mut(link).expect("link").joint)
    }

    fn refresh(&mut self) {
        let (mb, _) = arm_multibody(&mut self.world.multibody_joints, self.actuated[0]);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, false);
    }

    /// Places the arm at `q` (at rest) and holds it there with the motors.
    pub fn set_joint_positions(&mut self, q: &[f64]) {
        assert_eq!(q.len(), self.actuated.len());
        for (k, &qk) in q.iter().enumerate() {
            self.with_joint(k, |j| {
                let now = j.coords()[3];
                j.apply_displacement(&[qk as Real - now]);
            });
        }
        arm_multibody(&mut self.world.multibody_joints, self.actuated[0]).0.generalized_velocity_mut().fill(0.0);
        self.refresh();
        self.set_targets(q);
    }

    /// Motor position targets [rad].
    pub fn set_targets(&mut self, q: &[f64]) {
        let w = 2.0 * std::f64::consts::PI * MOTOR_HZ;
        let (k, d) = ((w * w) as Real, (2.0 * MOTOR_DAMPING_RATIO * w) as Real);
        for (i, &qi) in q.iter().enumerate() {
            let effort = self.effort[i] as Real;
            self.with_joint(i, |j| {
                j.data.set_motor_position(JointAxis::AngX, qi as Real, k, d);
                j.data.set_motor_max_force(JointAxis::AngX, effort);
            });
        }
    }

    pub fn joint_positions(&mut self) -> Vec<f64> {
        (0..self.actuated.len()).map(|k| self.with_joint(k, |j| j.coords()[3] as f64)).collect()
    }

    /// Pose of link `i` of the chain (`model.links[i]`) in the world.
    pub fn link_pose(&self, i: usize) -> Isometry3<f64> {
        to_na(self.world.bodies[self.chain[i]].position())
    }

    /// Every rigid body of the robot with its URDF link name, posed in the world.
    pub fn robot_poses(&self) -> Vec<(String, Isometry3<f64>)> {
        self.names.iter().zip(&self.bodies).map(|(n, h)| (n.clone(), to_na(self.world.bodies[*h].position()))).collect()
    }

    /// The tool pose (last link of the chain).
    pub fn tool_pose(&self) -> Isometry3<f64> {
        self.link_pose(self.chain.len() - 1)
    }

    pub fn step(&mut self) {
        self.world.step();
    }
}

/// The arm's multibody and the index of `body`'s link in it (`body` one of its links).
fn arm_multibody(joints: &mut MultibodyJointSet, body: RigidBodyHandle) -> (&mut Multibody, usize) {
    let id = *joints.rigid_body_link(body).expect("actuated link is in the multibody");
    (joints.get_multibody_mut(id.multibody).expect("multibody"), id.id)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::kinematics::link_poses;
    use crate::panda::READY_POSE;

    fn assets() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    fn load() -> PandaWorld {
        let model = ArmModel::panda(&assets()).unwrap();
        PandaWorld::load(&assets().join("panda/panda.urdf"), model, 1e-3).unwrap()
    }

    #[test]
    fn forward_kinematics_matches_rapier_link_poses() {
        let mut w = load();
        let mut rng = qlmpvic_control::rng::Rng::new(8);
        let limits = w.model.limits();
        let mut worst: f64 = 0.0;
        for _ in 0..20 {
            let q: Vec<f64> = limits.iter().map(|l| rng.range(l.lower, l.upper)).collect();
            w.set_joint_positions(&q);
            let ours = link_poses(&w.model, &q);
            for (i, p) in ours.iter().enumerate() {
                let theirs = w.link_pose(i);
                worst = worst.max((theirs.translation.vector - p.translation.vector).norm());
                assert!(theirs.rotation.angle_to(&p.rotation) < 1e-5, "link {i} rotation");
            }
        }
        // rapier3d is f32: 1e-6 m is a few ulps at 1 m.
        assert!(worst < 1e-6, "worst position difference {worst} m");
    }

    #[test]
    fn with_gravity_compensation_and_no_human_the_tcp_stays_put() {
        let mut w = load();
        w.set_joint_positions(&READY_POSE);
        let start = w.tool_pose().translation.vector;
        for _ in 0..10_000 {
            w.step();
        }
        let drift = (w.tool_pose().translation.vector - start).norm();
        assert!(drift < 1e-3, "TCP drifted {drift} m in 10 s");
        let q = w.joint_positions();
        assert!(q.iter().zip(&READY_POSE).all(|(a, b)| (a - b).abs() < 1e-3), "{q:?}");
        // Without the compensation the same motors let the arm sag measurably.
        let mut w = load();
        w.set_joint_positions(&READY_POSE);
        w.set_gravity_compensation(false);
        for _ in 0..2_000 {
            w.step();
        }
        let sag = (w.tool_pose().translation.vector - start).norm();
        assert!(sag > 2e-4 && sag > 10.0 * drift, "sag {sag} m vs drift {drift} m");
    }

    #[test]
    fn the_gripper_opens_and_closes_kinematically_without_degrees_of_freedom() {
        let mut w = load();
        w.set_joint_positions(&READY_POSE);
        let gap = |w: &PandaWorld| {
            let (l, r) = (w.body("panda_leftfinger").unwrap(), w.body("panda_rightfinger").unwrap());
            (to_na(w.world.bodies[l].position()).translation.vector - to_na(w.world.bodies[r].position()).translation.vector).norm()
        };
        let open = gap(&w);
        w.set_gripper(0.01);
        w.step();
        let closed = gap(&w);
        // Each finger moves 3 cm toward the other.
        assert!((open - closed - 0.06).abs() < 1e-5, "gap {open} -> {closed} m");
        let (mb, _) = arm_multibody(&mut w.world.multibody_joints, w.actuated[0]);
        assert_eq!(mb.ndofs(), 7, "the arm's joints only");
    }

    #[test]
    fn motors_move_the_arm_to_new_targets_within_their_limits() {
        let mut w = load();
        w.set_joint_positions(&READY_POSE);
        let mut target = READY_POSE;
        target[0] += 0.3;
        target[3] += 0.2;
        target[6] -= 0.4;
        w.set_targets(&target);
        let t0 = w.tool_pose().translation.vector;
        for _ in 0..1000 {
            w.step();
        }
        let q = w.joint_positions();
        for k in 0..7 {
            assert!((q[k] - target[k]).abs() < 2e-3, "joint {}: {} vs {}", k + 1, q[k], target[k]);
        }
        let moved = (w.tool_pose().translation.vector - t0).norm();
        assert!(moved > 0.05, "the TCP moved only {moved} m");
    }
}
