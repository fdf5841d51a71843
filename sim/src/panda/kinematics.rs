//! Forward kinematics and the 6 x n geometric Jacobian of an [`ArmModel`], hand-rolled
//! on nalgebra (f64).

use nalgebra::{Isometry3, Matrix6xX, Translation3, UnitQuaternion, Unit};

use super::model::{ArmModel, JointKind};

/// The pose of every link of the chain (after each joint) in the base frame, for
/// joint positions `q` (one per actuated joint, in order).
pub fn link_poses(model: &ArmModel, q: &[f64]) -> Vec<Isometry3<f64>> {
    assert_eq!(q.len(), model.dof(), "one position per actuated joint");
    let mut t = Isometry3::identity();
    let mut k = 0;
    let mut out = Vec::with_capacity(model.joints.len());
    for j in &model.joints {
        t *= j.origin;
        if let JointKind::Revolute { axis, .. } = &j.kind {
            t *= Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&Unit::new_unchecked(*axis), q[k]));
            k += 1;
        }
        out.push(t);
    }
    out
}

/// The tool pose in the base frame.
pub fn tool_pose(model: &ArmModel, q: &[f64]) -> Isometry3<f64> {
    link_poses(model, q).last().copied().unwrap_or_else(Isometry3::identity)
}

/// Geometric Jacobian of the tool: rows 0-2 linear velocity, rows 3-5 angular
/// velocity, both in the base frame, per unit joint velocity.
pub fn jacobian(model: &ArmModel, q: &[f64]) -> Matrix6xX<f64> {
    let poses = link_poses(model, q);
    let p_tool = poses.last().map(|p| p.translation.vector).unwrap_or_default();
    let mut jac = Matrix6xX::zeros(model.dof());
    let mut k = 0;
    for (j, pose) in model.joints.iter().zip(&poses) {
        if let JointKind::Revolute { axis, .. } = &j.kind {
            // The joint frame after its rotation: the axis and origin are unchanged by it.
            let z = pose.rotation * axis;
            let lin = z.cross(&(p_tool - pose.translation.vector));
            jac.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, k).copy_from(&z);
            k += 1;
        }
    }
    jac
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn panda() -> ArmModel {
        ArmModel::panda(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")).unwrap()
    }

    const READY: [f64; 7] = [0.0, -std::f64::consts::FRAC_PI_4, 0.0, -3.0 * std::f64::consts::FRAC_PI_4, 0.0, std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_4];

    #[test]
    fn the_ready_pose_puts_the_tcp_where_franka_says() {
        let m = panda();
        assert_eq!(m.dof(), 7);
        let t = tool_pose(&m, &READY);
        // Franka's ready pose: TCP at (0.307, 0, 0.487) m, gripper pointing down.
        let p = t.translation.vector;
        assert!((p.x - 0.3069).abs() < 1e-3 && p.y.abs() < 1e-6 && (p.z - 0.4869).abs() < 1e-3, "{p}");
        let down = t.rotation * nalgebra::Vector3::z();
        assert!((down.z + 1.0).abs() < 1e-9, "tool z {down}");
        // At q = 0 the arm stands straight: TCP above the base at 0.333 + 0.316 + 0.384 - 0.107 - 0.1034.
        let up = tool_pose(&m, &[0.0; 7]).translation.vector;
        assert!((up.x - 0.088).abs() < 1e-9 && (up.z - (0.333 + 0.316 + 0.384 - 0.107 - 0.1034)).abs() < 1e-9, "{up}");
    }

    #[test]
    fn jacobian_matches_finite_differences_of_fk() {
        let m = panda();
        let mut rng = qlmpvic_control::rng::Rng::new(3);
        for _ in 0..20 {
            let q: Vec<f64> = m.limits().iter().map(|l| rng.range(l.lower, l.upper)).collect();
            let jac = jacobian(&m, &q);
            let t0 = tool_pose(&m, &q);
            let h = 1e-6;
            for k in 0..7 {
                let mut qk = q.clone();
                qk[k] += h;
                let t1 = tool_pose(&m, &qk);
                let dp = (t1.translation.vector - t0.translation.vector) / h;
                let dr = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
                for i in 0..3 {
                    assert!((jac[(i, k)] - dp[i]).abs() < 1e-5, "linear {i},{k}: {} vs {}", jac[(i, k)], dp[i]);
                    assert!((jac[(3 + i, k)] - dr[i]).abs() < 1e-5, "angular {i},{k}");
                }
            }
        }
    }

    #[test]
    fn bad_urdfs_are_errors_naming_the_element() {
        let bad = |text: &str| ArmModel::from_urdf_str(text, "a", "b").unwrap_err();
        assert!(bad("<robot name=\"x\"><link name=\"a\"/>").contains("malformed URDF"));
        assert!(bad("<robot name=\"x\"><link name=\"a\"/></robot>").contains("no link named 'b'"));
        let orphan = "<robot name=\"x\"><link name=\"a\"/><link name=\"b\"/></robot>";
        assert!(bad(orphan).contains("link 'b' has no parent joint"));
        let nolimit = "<robot name=\"x\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\">\
            <parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"/></joint></robot>";
        assert!(bad(nolimit).contains("joint 'j'"), "{}", bad(nolimit));
        let e = ArmModel::from_urdf_file(Path::new("/nonexistent/panda.urdf"), "a", "b").unwrap_err();
        assert!(e.contains("/nonexistent/panda.urdf"), "{e}");
    }
}
