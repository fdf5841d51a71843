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
//! * The links past joint 7 (flange, hand, TCP frame, fingers) are fused into link 7's
//!   body: their inertials summed into its mass properties, their colliders attached to
//!   it, their poses link 7's times a fixed offset. The multibody has 8 links and 7 DOFs;
//!   its mass matrix, forward kinematics and LU solve grow with both (13 links and 9 DOFs
//!   as loaded). The fingers are kinematic: [`PandaWorld::set_gripper`] slides their
//!   offsets and colliders (their 15 g counted at the open grip); the gear is held by its
//!   own contact model (`gear_fit`). docs/decisions.md has the measured gains.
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
    /// The frame of each link of `model.links`, an index into `frames`.
    chain: Vec<usize>,
    /// For each actuated joint, the rigid body of its child link.
    actuated: Vec<RigidBodyHandle>,
    effort: Vec<f64>,
    /// Every rigid body of the arm's multibody.
    bodies: Vec<RigidBodyHandle>,
    /// Every URDF link's name and where it is.
    names: Vec<String>,
    frames: Vec<LinkFrame>,
    /// The fingers' colliders: the collider, its link's frame and its pose in that link.
    sliding: Vec<(ColliderHandle, usize, Pose)>,
    /// The fingers' opening [m].
    opening: Real,
    /// Each body's mass properties as loaded, fused links included (payloads add to them).
    loaded_mass: Vec<(RigidBodyHandle, MassProperties)>,
}

/// A link's pose on the body that carries it: `pre * slide(opening) * post`, slide a
/// translation along the x axis of a finger's joint frame (identity otherwise).
#[derive(Clone, Copy, Debug)]
struct Offset {
    pre: Pose,
    post: Pose,
    slides: bool,
}

impl Offset {
    /// A link with a body of its own.
    const NONE: Offset = Offset { pre: Pose::IDENTITY, post: Pose::IDENTITY, slides: false };

    fn at(&self, opening: Real) -> Pose {
        if self.slides {
            self.pre * Pose::from_translation(Vector::new(opening, 0.0, 0.0)) * self.post
        } else {
            self.pre * self.post
        }
    }
}

/// Where a URDF link is: on `body`, at `offset` from its frame.
#[derive(Clone, Copy, Debug)]
struct LinkFrame {
    body: RigidBodyHandle,
    offset: Offset,
    /// The link's centre of mass in its frame (the URDF inertial's origin).
    com: Vector,
}

/// For each URDF link: `None` if it keeps a body of its own, else the link whose body it
/// rides on (through fixed joints, and a prismatic one of its own for a finger) and its
/// offset from that body.
fn fusion(robot: &UrdfRobot, description: &urdf_rs::Robot) -> Result<Vec<Option<(usize, Offset)>>, String> {
    let n = robot.links.len();
    let mut up: Vec<Option<(usize, &rapier3d::dynamics::GenericJoint, bool)>> = vec![None; n];
    for j in &robot.joints {
        let kind = &description.joints[j.urdf_joint_index].joint_type;
        let slides = *kind == urdf_rs::JointType::Prismatic;
        if slides || *kind == urdf_rs::JointType::Fixed {
            up[j.link2] = Some((j.link1, &j.joint, slides));
        }
    }
    (0..n)
        .map(|i| {
            let Some((parent, joint, slides)) = up[i] else { return Ok(None) };
            // The parent's own offset (fixed all the way up) times this joint's frames.
            let (mut carrier, mut pre) = (parent, joint.local_frame1);
            while let Some((p, j, s)) = up[carrier] {
                if s {
                    return Err(format!("link {}: rides on a sliding link", description.links[robot.links[i].urdf_link_index].name));
                }
                pre = j.local_frame1 * j.local_frame2.inverse() * pre;
                carrier = p;
            }
            Ok(Some((carrier, Offset { pre, post: joint.local_frame2.inverse(), slides })))
        })
        .collect()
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
    /// step `dt` [s]. Every link of the model's chain must be in it, and every actuated
    /// joint's child a link with a body of its own.
    pub fn load(urdf: &Path, model: ArmModel, dt: f64) -> Result<Self, String> {
        let options = UrdfLoaderOptions {
            create_colliders_from_collision_shapes: true,
            create_colliders_from_visual_shapes: false,
            apply_imported_mass_props: true,
            make_roots_fixed: true,
            // Named frames (flange, TCP) stay links here; `fusion` puts them on link 7's body.
            squeeze_empty_fixed_links: false,
            ..UrdfLoaderOptions::default()
        };
        let (mut robot, description) = UrdfRobot::from_file(urdf, options, None).map_err(|e| format!("{}: {e}", urdf.display()))?;
        let names: Vec<String> = robot.links.iter().map(|l| description.links[l.urdf_link_index].name.clone()).collect();
        let fused = fusion(&robot, &description).map_err(|e| format!("{}: {e}", urdf.display()))?;
        let opening = FINGER_OPEN as Real;
        let coms: Vec<Vector> = robot.links.iter().map(|l| additional_mass(&l.body).local_com).collect();
        // Fused links: their colliders and inertials moved onto the body they ride on.
        let mut sliding = Vec::new();
        for (i, f) in fused.iter().enumerate() {
            let Some((carrier, frame)) = *f else { continue };
            let offset = frame.at(opening);
            let colliders = std::mem::take(&mut robot.links[i].colliders);
            for mut c in colliders {
                let local = *c.collider.position();
                c.collider.set_position(offset * local);
                if frame.slides {
                    sliding.push((carrier, robot.links[carrier].colliders.len(), i, local));
                }
                robot.links[carrier].colliders.push(c);
            }
            let carried = additional_mass(&robot.links[carrier].body) + additional_mass(&robot.links[i].body).transform_by(&offset);
            robot.links[carrier].body.set_additional_mass_properties(carried, false);
        }
        // The multibody keeps the links with bodies of their own.
        let mut index = vec![usize::MAX; names.len()];
        (0..names.len()).filter(|&i| fused[i].is_none()).enumerate().for_each(|(k, i)| index[i] = k);
        robot.links = std::mem::take(&mut robot.links).into_iter().zip(&fused).filter(|(_, f)| f.is_none()).map(|(l, _)| l).collect();
        robot.joints.retain(|j| fused[j.link2].is_none());
        for j in &mut robot.joints {
            (j.link1, j.link2) = (index[j.link1], index[j.link2]);
        }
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
        let frames: Vec<LinkFrame> = fused
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let (carrier, offset) = f.unwrap_or((i, Offset::NONE));
                LinkFrame { body: handles.links[index[carrier]].body, offset, com: coms[i] }
            })
            .collect();
        let sliding = sliding.into_iter().map(|(carrier, k, i, local)| (handles.links[index[carrier]].colliders[k].handle, i, local)).collect();
        let frame_of = |name: &str| -> Result<usize, String> {
            names.iter().position(|n| n == name).ok_or_else(|| format!("{}: link '{name}' is not in the URDF", urdf.display()))
        };
        let chain = model.links.iter().map(|l| frame_of(l)).collect::<Result<Vec<_>, _>>()?;
        let mut actuated = Vec::new();
        let mut effort = Vec::new();
        for (j, &f) in model.joints.iter().zip(&chain) {
            if let JointKind::Revolute { limits, .. } = &j.kind {
                if fused[f].is_some() {
                    return Err(format!("{}: joint {} is actuated but its link rides on another", urdf.display(), j.name));
                }
                actuated.push(frames[f].body);
                effort.push(limits.effort);
            }
        }
        let bodies: Vec<RigidBodyHandle> = handles.links.iter().map(|l| l.body).collect();
        // A resting arm must still answer new motor targets: it never sleeps.
        for h in &bodies {
            if let Some(b) = world.bodies.get_mut(*h) {
                *b.activation_mut() = RigidBodyActivation::cannot_sleep();
            }
        }
        let loaded_mass = bodies.iter().map(|&h| (h, additional_mass(&world.bodies[h]))).collect();
        let mut w = PandaWorld { world, model, chain, actuated, effort, bodies, names, frames, sliding, opening, loaded_mass };
        w.set_gravity_compensation(true);
        w.set_gripper(FINGER_OPEN);
        let n = w.model.dof();
        w.set_joint_positions(&vec![0.0; n]);
        Ok(w)
    }

    /// The rigid body that carries the link called `name` (link 7's for the fused links).
    pub fn body(&self, name: &str) -> Option<RigidBodyHandle> {
        self.link_index(name).map(|i| self.frames[i].body)
    }

    /// The index of the URDF link called `name`, for [`PandaWorld::link_world_pose`].
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The world pose of URDF link `i` (see [`PandaWorld::link_index`]).
    pub fn link_world_pose(&self, i: usize) -> Isometry3<f64> {
        let f = &self.frames[i];
        to_na(&(*self.world.bodies[f.body].position() * f.offset.at(self.opening)))
    }

    /// The rigid body that carries URDF link `i`.
    pub fn link_body(&self, i: usize) -> RigidBodyHandle {
        self.frames[i].body
    }

    /// The world position of URDF link `i`'s own centre of mass (its URDF inertial's).
    pub fn link_com(&self, i: usize) -> Vector {
        let f = &self.frames[i];
        (*self.world.bodies[f.body].position() * f.offset.at(self.opening)).transform_point(f.com)
    }

    /// Adds `props` (in the frame of link `name`) to the mass properties of the body that
    /// carries it, replacing any payload set before.
    pub fn set_payload(&mut self, name: &str, props: MassProperties) -> Result<(), String> {
        let i = self.link_index(name).ok_or_else(|| format!("the URDF has no {name} link"))?;
        let f = self.frames[i];
        let loaded = self.loaded_mass.iter().find(|(h, _)| *h == f.body).map(|(_, m)| *m).unwrap_or_default();
        self.world.bodies[f.body].set_additional_mass_properties(loaded + props.transform_by(&f.offset.at(self.opening)), true);
        Ok(())
    }

    /// Both fingers to `opening` [m] each (0 closed, 0.04 open), at once (kinematic
    /// fingers: their offsets and colliders slide along their joints' axes).
    pub fn set_gripper(&mut self, opening: f64) {
        self.opening = opening.clamp(0.0, FINGER_OPEN) as Real;
        for &(c, i, local) in &self.sliding {
            let offset = self.frames[i].offset.at(self.opening);
            if let Some(c) = self.world.colliders.get_mut(c) {
                c.set_position_wrt_parent(offset * local);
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
        self.link_world_pose(self.chain[i])
    }

    /// Every URDF link of the robot with its name, posed in the world.
    pub fn robot_poses(&self) -> Vec<(String, Isometry3<f64>)> {
        self.names.iter().enumerate().map(|(i, n)| (n.clone(), self.link_world_pose(i))).collect()
    }

    /// The tool pose (last link of the chain).
    pub fn tool_pose(&self) -> Isometry3<f64> {
        self.link_pose(self.chain.len() - 1)
    }

    pub fn step(&mut self) {
        self.world.step();
    }
}

/// A body's additional mass properties (the URDF inertial the loader gave it).
fn additional_mass(body: &RigidBody) -> MassProperties {
    match body.mass_properties().additional_local_mprops.as_deref() {
        Some(rapier3d::dynamics::RigidBodyAdditionalMassProps::MassProps(p)) => *p,
        _ => MassProperties::default(),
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
            let (l, r) = (w.link_index("panda_leftfinger").unwrap(), w.link_index("panda_rightfinger").unwrap());
            (w.link_world_pose(l).translation.vector - w.link_world_pose(r).translation.vector).norm()
        };
        // The finger's collider goes with it (colliders follow their bodies at a step).
        let finger_collider = |w: &PandaWorld| to_na(w.world.colliders[w.sliding[0].0].position()).translation.vector;
        w.step();
        let c_open = finger_collider(&w);
        let open = gap(&w);
        w.set_gripper(0.01);
        w.step();
        let closed = gap(&w);
        // Each finger moves 3 cm toward the other.
        assert!((open - closed - 0.06).abs() < 1e-5, "gap {open} -> {closed} m");
        let moved = (finger_collider(&w) - c_open).norm();
        assert!((moved - 0.03).abs() < 1e-5, "the finger's collider moved {moved} m");
        let (mb, _) = arm_multibody(&mut w.world.multibody_joints, w.actuated[0]);
        assert_eq!((mb.ndofs(), mb.num_links()), (7, 8), "the arm's joints and links only");
    }

    #[test]
    fn the_fused_links_keep_their_masses_and_poses() {
        let mut w = load();
        w.set_joint_positions(&READY_POSE);
        // Link 7 carries itself, the hand and the fingers: 0.7355 + 0.73 + 2 x 0.015 kg.
        w.step();
        let link7 = w.body("panda_link7").unwrap();
        assert_eq!(w.body("panda_hand"), Some(link7));
        let m = w.world.bodies[link7].mass() as f64;
        assert!((m - 1.4955).abs() < 1e-3, "link 7 carries {m} kg");
        // The hand sits 0.107 m along link 7's z axis, turned by -45 degrees about it.
        let (l7, hand) = (w.link_world_pose(w.link_index("panda_link7").unwrap()), w.link_world_pose(w.link_index("panda_hand").unwrap()));
        let rel = l7.inverse() * hand;
        assert!((rel.translation.vector - nalgebra::Vector3::new(0.0, 0.0, 0.107)).norm() < 1e-6, "{rel}");
        assert!((rel.rotation.angle() - std::f64::consts::FRAC_PI_4).abs() < 1e-5, "{rel}");
        // A payload adds to what is loaded, once.
        let payload = MassProperties::new(Vector::new(0.0, 0.0, 0.06), 2.5, Vector::new(0.02, 0.02, 0.01));
        w.set_payload("panda_hand", payload).unwrap();
        w.set_payload("panda_hand", payload).unwrap();
        w.step();
        let m = w.world.bodies[link7].mass() as f64;
        assert!((m - 3.9955).abs() < 1e-3, "link 7 with the payload {m} kg");
        assert!(w.set_payload("panda_nope", payload).unwrap_err().contains("panda_nope"));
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
