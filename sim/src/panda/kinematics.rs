//! Forward kinematics and the 6 x n geometric Jacobian of an [`ArmModel`], hand-rolled
//! on nalgebra (f64).

use nalgebra::{Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion};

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
    jacobian_at(model, &link_poses(model, q))
}

/// The Jacobian from the link poses of [`link_poses`] (no second FK pass).
pub fn jacobian_at(model: &ArmModel, poses: &[Isometry3<f64>]) -> Matrix6xX<f64> {
    let p_tool = poses.last().map(|p| p.translation.vector).unwrap_or_default();
    let mut jac = Matrix6xX::zeros(model.dof());
    let mut k = 0;
    for (j, pose) in model.joints.iter().zip(poses) {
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

/// Settings of the damped-least-squares IK step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSettings {
    /// Damping lambda of (J J^T + lambda^2 I)^-1 [m].
    pub damping: f64,
    /// Gain of the null-space pull toward the rest pose, per step.
    pub null_gain: f64,
    /// Distance kept from the joint limits [rad].
    pub limit_margin: f64,
}

impl Default for IkSettings {
    fn default() -> Self {
        IkSettings { damping: 0.02, null_gain: 2e-3, limit_margin: 0.02 }
    }
}

/// One damped-least-squares step from `q` toward the tool pose `target`:
/// dq = J^T (J J^T + lambda^2 I)^-1 e + (I - J+ J) k (q_rest - q), each joint's change
/// limited to `max_step[i]` and the result kept inside the limits (minus the margin).
/// The error e stacks the position error and the rotation error as a rotation vector.
pub fn dls_step(model: &ArmModel, q: &[f64], target: &Isometry3<f64>, rest: &[f64], max_step: &[f64], s: &IkSettings) -> Vec<f64> {
    use nalgebra::{DMatrix, DVector, Matrix6, Vector6};
    let poses = link_poses(model, q);
    let cur = poses.last().copied().unwrap_or_else(Isometry3::identity);
    let dp = target.translation.vector - cur.translation.vector;
    let dr = (target.rotation * cur.rotation.inverse()).scaled_axis();
    let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
    let jac = jacobian_at(model, &poses);
    let a: Matrix6<f64> = &jac * jac.transpose() + Matrix6::identity() * (s.damping * s.damping);
    let Some(a_inv) = a.try_inverse() else {
        return q.to_vec();
    };
    let pinv: DMatrix<f64> = jac.transpose() * DMatrix::from_column_slice(6, 6, a_inv.as_slice());
    let n = q.len();
    let mut dq: DVector<f64> = &pinv * DVector::from_column_slice(e.as_slice());
    let null = DMatrix::<f64>::identity(n, n) - &pinv * &jac;
    let pull = DVector::from_iterator(n, (0..n).map(|i| s.null_gain * (rest[i] - q[i])));
    dq += null * pull;
    let limits = &model.limits;
    (0..n)
        .map(|i| {
            let step = dq[i].clamp(-max_step[i], max_step[i]);
            (q[i] + step).clamp(limits[i].lower + s.limit_margin, limits[i].upper - s.limit_margin)
        })
        .collect()
}

/// Joint positions that put the tool at `target`, from `start` (offline: many steps).
pub fn solve_ik(model: &ArmModel, start: &[f64], target: &Isometry3<f64>, rest: &[f64]) -> Result<Vec<f64>, String> {
    // With the null-space pull first, then without it: with the damped pseudo-inverse
    // the pull leaks slightly into the task and would leave a small residual.
    let s = IkSettings::default();
    let exact = IkSettings { null_gain: 0.0, ..s };
    let big = vec![0.05; start.len()];
    let mut q = start.to_vec();
    for k in 0..5000 {
        q = dls_step(model, &q, target, rest, &big, if k < 4000 { &s } else { &exact });
    }
    let err = (tool_pose(model, &q).translation.vector - target.translation.vector).norm();
    if err > 1e-4 {
        return Err(format!("the tool cannot reach {:?} (1e-4 m): {err:.4} m off", target.translation.vector.as_slice()));
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::READY_POSE as READY;
    use std::path::Path;

    fn panda() -> ArmModel {
        ArmModel::panda(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")).unwrap()
    }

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
    fn ik_reaches_poses_and_refuses_unreachable_ones() {
        let m = panda();
        let ready = tool_pose(&m, &READY);
        let mut target = ready;
        target.translation.vector += nalgebra::Vector3::new(0.1, -0.05, -0.15);
        let q = solve_ik(&m, &READY, &target, &READY).unwrap();
        let got = tool_pose(&m, &q);
        assert!((got.translation.vector - target.translation.vector).norm() < 1e-6);
        assert!(got.rotation.angle_to(&target.rotation) < 1e-5);
        let limits = m.limits();
        assert!(q.iter().zip(&limits).all(|(v, l)| *v > l.lower && *v < l.upper));
        let mut far = ready;
        far.translation.vector.x = 2.0;
        assert!(solve_ik(&m, &READY, &far, &READY).is_err());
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
