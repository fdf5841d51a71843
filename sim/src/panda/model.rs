//! The arm as loaded: the serial chain from the base link to the tool centre point,
//! read from a URDF (what is loaded, apart from the joint state that changes each
//! step, as MuJoCo splits mjModel from mjData).
//!
//! Every problem is an error naming the file and the element: an unknown link, a
//! chain that does not reach the tool link, an unsupported joint type on the chain,
//! a revolute joint without limits, a zero axis.

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// One joint of the chain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainJoint {
    pub name: String,
    /// Pose of the joint frame in the parent link's frame (the URDF origin).
    pub origin: Isometry3<f64>,
    pub kind: JointKind,
}

#[derive(Clone, Debug, PartialEq)]
pub enum JointKind {
    Fixed,
    /// Rotation about a unit axis of the joint frame.
    Revolute {
        axis: Vector3<f64>,
        limits: Limits,
    },
}

/// Position [rad], velocity [rad/s] and effort [Nm] limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

/// The chain from `base` to `tool` with its actuated joints in order.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModel {
    pub base: String,
    pub tool: String,
    pub joints: Vec<ChainJoint>,
    /// Names of the links after each joint of `joints`.
    pub links: Vec<String>,
    /// Limits of the actuated joints, in order.
    pub limits: Vec<Limits>,
}

/// The URDF origin (xyz, rpy with R = Rz(yaw) Ry(pitch) Rx(roll)) as an isometry.
pub fn origin_pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]))
}

impl ArmModel {
    /// The Panda of this project: assets/panda/panda.urdf, base panda_link0, tool panda_tcp.
    pub fn panda(assets: &Path) -> Result<Self, String> {
        Self::from_urdf_file(&assets.join("panda/panda.urdf"), "panda_link0", "panda_tcp")
    }

    pub fn from_urdf_file(path: &Path, base: &str, tool: &str) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::from_urdf_str(&text, base, tool).map_err(|e| format!("{}: {e}", path.display()))
    }

    pub fn from_urdf_str(text: &str, base: &str, tool: &str) -> Result<Self, String> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| format!("malformed URDF: {e}"))?;
        for name in [base, tool] {
            if !robot.links.iter().any(|l| l.name == name) {
                return Err(format!("no link named '{name}'"));
            }
        }
        // Walk from the tool up to the base through the joints' parent links.
        let mut chain = Vec::new();
        let mut at = tool.to_string();
        while at != base {
            let j = robot
                .joints
                .iter()
                .find(|j| j.child.link == at)
                .ok_or_else(|| format!("link '{at}' has no parent joint: the chain does not reach '{base}'"))?;
            if chain.len() > robot.joints.len() {
                return Err("the joints form a loop".into());
            }
            chain.push(j);
            at = j.parent.link.clone();
        }
        chain.reverse();
        let mut joints = Vec::with_capacity(chain.len());
        let mut links = Vec::with_capacity(chain.len());
        for j in chain {
            let origin = origin_pose(j.origin.xyz.0, j.origin.rpy.0);
            let kind = match &j.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => {
                    let a = Vector3::from(j.axis.xyz.0);
                    if a.norm() < 1e-9 {
                        return Err(format!("joint '{}': zero axis", j.name));
                    }
                    let l = &j.limit;
                    if !(l.lower < l.upper) || l.velocity <= 0.0 || l.effort <= 0.0 {
                        return Err(format!("joint '{}': <limit> needs lower < upper and positive velocity and effort", j.name));
                    }
                    let limits = Limits { lower: l.lower, upper: l.upper, velocity: l.velocity, effort: l.effort };
                    JointKind::Revolute { axis: a.normalize(), limits }
                }
                other => return Err(format!("joint '{}': type {other:?} is not supported on the arm's chain", j.name)),
            };
            joints.push(ChainJoint { name: j.name.clone(), origin, kind });
            links.push(j.child.link.clone());
        }
        let limits = joints
            .iter()
            .filter_map(|j| match &j.kind {
                JointKind::Revolute { limits, .. } => Some(*limits),
                JointKind::Fixed => None,
            })
            .collect();
        Ok(ArmModel { base: base.into(), tool: tool.into(), joints, links, limits })
    }

    /// Number of actuated (revolute) joints.
    pub fn dof(&self) -> usize {
        self.limits.len()
    }

    /// Limits of the actuated joints, in order.
    pub fn limits(&self) -> Vec<Limits> {
        self.limits.clone()
    }
}
