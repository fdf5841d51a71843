//! The loaded Panda ([`Panda`]: model, rapier world, start pose) and the closed loop it
//! runs in ([`super::closed_loop`]): physics and the admittance at 1 kHz, the high-level
//! controllers at their own period.
//!
//! Each 1 ms step:
//!   the human's force on the hand  f_h = K_h (x_h - x) + D_h (xdot_h - xdot) - M_h a_ref,
//!     applied in rapier at the hand's centre of mass, on link 7's body that carries the
//!     hand (the position motors resist it; the controller sees it through the force
//!     sensor). Applied at the flange instead, it made joint 6 run away from its command
//!     within seconds on some subjects (lift, seed 1, at 2 s), with any motor gains we tried;
//!   the force sensor per axis      f_s = sensor(f_h) (noise, 30 Hz low-pass, 2 N dead-band);
//!     the controller sees this, not joint torques;
//!   the admittance (eq. 1-2)       M xdd + D (xd - xd_d) + K (x - x_d) = f_s, 6 DoF;
//!   the virtual walls              the compliant reference is clamped into the box and its
//!                                  outward velocity zeroed: it never leaves the box;
//!   damped-least-squares IK        one step from the commanded joints toward the reference,
//!                                  null-space pull to the start pose, joint velocity and
//!                                  position limits;
//!   the joint motors               track the commanded joints; rapier steps.
//! Every control period each controlled axis's controller acts on z = [xdot, x, f_s] of the
//! compliant reference along its axis and sets that axis's setpoint, damping ratio and
//! stiffness.

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use qlmpvic_control::impedance::{CartesianAdmittance, CartesianImpedance};
use rapier3d::prelude::{MassProperties, Vector as RVec};

use super::kinematics::{dls_step, solve_ik, tool_pose, IkSettings};
use super::scene::PandaScene;
use super::world::PandaWorld;
use super::{ArmModel, READY_POSE};

/// Joint tracking error that stops a run [rad].
pub const REFLEX_TRACKING_RAD: f64 = 0.1;

fn pose_of(p: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_euler_angles(p[3], p[4], p[5]))
}

/// The loaded arm, ready to run scenes: model, world, start joints.
pub struct Panda {
    pub model: ArmModel,
    pub world: PandaWorld,
    pub start_q: Vec<f64>,
    pub start_pose: Isometry3<f64>,
}

impl Panda {
    /// Loads the arm from `assets` and places it at the scene's start (gripper down).
    pub fn load(assets: &Path, scene: &PandaScene, dt: f64) -> Result<Self, String> {
        let model = ArmModel::panda(assets)?;
        let mut world = PandaWorld::load(&assets.join("panda/panda.urdf"), model.clone(), dt)?;
        let ready = tool_pose(&model, &READY_POSE);
        let p = scene.start.position;
        let target = Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), ready.rotation);
        let start_q = solve_ik(&model, &READY_POSE, &target, &READY_POSE).map_err(|e| format!("scene {}: start: {e}", scene.name))?;
        world.set_joint_positions(&start_q);
        if scene.payload.mass > 0.0 {
            let c = scene.payload.com;
            let m = scene.payload.mass as f32;
            // A gun-sized box (0.1 x 0.1 x 0.3 m) about its centre of mass.
            let inertia = RVec::new(m * (0.01 + 0.09) / 12.0, m * (0.01 + 0.09) / 12.0, m * 0.02 / 12.0);
            let props = MassProperties::new(RVec::new(c[0] as f32, c[1] as f32, c[2] as f32), m, inertia);
            world.set_payload("panda_hand", props)?;
        }
        Ok(Panda { start_pose: tool_pose(&model, &start_q), model, world, start_q })
    }

    /// The default 6-DoF admittance, at rest on the start pose.
    pub fn admittance(&self) -> CartesianAdmittance {
        let (roll, pitch, yaw) = self.start_pose.rotation.euler_angles();
        let p = self.start_pose.translation.vector;
        CartesianAdmittance::new(CartesianImpedance::default(), [p.x, p.y, p.z, roll, pitch, yaw])
    }

    /// Largest joint change per step of `dt` the IK may command (95 % of the limits).
    pub fn max_joint_steps(&self, dt: f64) -> Vec<f64> {
        self.model.limits.iter().map(|l| 0.95 * l.velocity * dt).collect()
    }

    /// One IK step of `q_cmd` toward the compliant `reference` pose, sent to the motors.
    pub fn command(&mut self, q_cmd: &mut Vec<f64>, reference: &[f64; 6], max_step: &[f64]) {
        *q_cmd = dls_step(&self.model, q_cmd, &pose_of(reference), &self.start_q, max_step, &IkSettings::default());
        self.world.set_targets(q_cmd);
    }
}

/// The tool's measured position at the start and at the end of each phase of constant
/// force on the hand, with the default fixed impedance (K 500 N/m, zeta 0.7, setpoint
/// held at the start) and no human: for the f/K check.
pub fn push_response(assets: &Path, scene: &PandaScene, phases: &[(Vector3<f64>, f64)]) -> Result<Vec<Vector3<f64>>, String> {
    let dt = 1e-3;
    let mut panda = Panda::load(assets, scene, dt)?;
    let p0 = panda.start_pose.translation.vector;
    let mut adm = panda.admittance();
    let max_step = panda.max_joint_steps(dt);
    let mut q_cmd = panda.start_q.clone();
    let mut out = vec![p0];
    for (force, seconds) in phases {
        for _ in 0..(seconds / dt).round() as usize {
            adm.step([force.x, force.y, force.z, 0.0, 0.0, 0.0], dt);
            panda.command(&mut q_cmd, &adm.pose, &max_step);
            panda.world.step();
        }
        let q = panda.world.joint_positions();
        out.push(tool_pose(&panda.model, &q).translation.vector);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::closed_loop::simulate;
    use crate::run::{RunOptions, RunOutput};
    use qlmpvic_control::{ControllerKind, HighLevelController, Interval, QlmpcConfig};

    fn assets() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    /// `scene` under `opts` with the fixed impedance on every controlled axis.
    fn run_fixed(scene: &PandaScene, opts: &RunOptions) -> RunOutput {
        let mut c = fixed_for(scene, opts.seed);
        simulate(&assets(), scene, opts, &mut c, &mut |_| {}).unwrap()
    }

    fn fixed_for(scene: &PandaScene, seed: u64) -> Vec<Box<dyn HighLevelController>> {
        let w = &scene.walls;
        scene
            .axis_indices()
            .unwrap()
            .into_iter()
            .map(|i| {
                let cfg = QlmpcConfig::default().with_setpoint_bounds(Interval::new(w.min[i], w.max[i])).with_seed(seed);
                ControllerKind::Fixed.build(cfg)
            })
            .collect()
    }

    #[test]
    fn a_constant_push_moves_the_tcp_by_f_over_k_and_it_comes_back() {
        let scene = PandaScene::load(&assets(), "lift").unwrap();
        let push = Vector3::new(0.0, 0.0, 20.0);
        let p = push_response(&assets(), &scene, &[(push, 3.0), (Vector3::zeros(), 3.0)]).unwrap();
        let moved = p[1].z - p[0].z;
        assert!((moved - 20.0 / 500.0).abs() < 0.1 * 0.04, "moved {moved} m, f/K = 0.04 m");
        assert!((p[1].xy() - p[0].xy()).norm() < 2e-3, "sideways {}", (p[1].xy() - p[0].xy()).norm());
        assert!((p[2] - p[0]).norm() < 2e-3, "did not return: {} m off", (p[2] - p[0]).norm());
    }

    #[test]
    fn the_lift_scene_runs_between_the_walls_deterministically() {
        let scene = PandaScene::load(&assets(), "lift").unwrap();
        let opts = RunOptions { seconds: 12.0, seed: 2, ..RunOptions::default() };
        let run = |seed| run_fixed(&scene, &RunOptions { seed, ..opts.clone() });
        let out = run(2);
        // The first move goes up to 0.68 m in 2.5 s (after the reaction delay), dwells 1.5 s.
        let top = out.arm.iter().zip(&out.trace).filter(|(_, r)| r.t > 3.0 && r.t < 4.2).map(|(a, _)| a.tcp[2]).fold(0.0, f64::max);
        assert!(top > 0.62, "TCP top {top}");
        assert!(out.metrics.max_wall_violation_m < 0.005, "{}", out.metrics.max_wall_violation_m);
        assert!(out.trace.iter().all(|r| r.x >= 0.3 - 1e-12 && r.x <= 0.7 + 1e-12), "reference left the walls");
        assert_eq!(out.stats[0].control_steps, 72);
        let again = run(2);
        assert!(again.trace == out.trace && again.arm == out.arm, "same seed, other trace");
        assert!(run(3).trace != out.trace);
        // The human's force acts on the arm body: the motors hold it, but it shows as a
        // (sub-millimetre) tracking error that the sensor-only run does not have.
        let lag = |o: &RunOutput| o.trace.iter().zip(&o.arm).map(|(r, a)| (a.tcp[2] - r.x).abs()).fold(0.0, f64::max);
        let sensor_only = run_fixed(&scene, &RunOptions { human_force_on_arm: false, ..opts.clone() });
        assert!(lag(&out) < 3e-3 && lag(&sensor_only) < 3e-3, "{} {}", lag(&out), lag(&sensor_only));
        assert!(out.arm != sensor_only.arm, "the force on the arm changed nothing");
    }

    fn task(out: &RunOutput, key: &str) -> f64 {
        out.task.iter().find(|(k, _)| k == key).map(|(_, v)| *v).unwrap_or_else(|| panic!("no {key} in {:?}", out.task))
    }

    #[test]
    fn the_gear_goes_onto_the_shaft_for_three_subjects_and_a_10_mm_misaligned_push_jams() {
        let scene = PandaScene::load(&assets(), "gear-assembly").unwrap();
        let opts = RunOptions { seconds: 18.0, ..RunOptions::default() };
        for seed in 0..3 {
            let out = run_fixed(&scene, &RunOptions { seed, ..opts.clone() });
            assert_eq!(task(&out, "insertion_success"), 1.0, "seed {seed}: {:?}", out.task);
            assert!(task(&out, "final_depth_error_m").abs() < 0.002 && task(&out, "final_radial_error_m") < 0.002, "{:?}", out.task);
            assert!(task(&out, "cycle_time_s") < 13.0 && task(&out, "peak_contact_force_n") > 1.0, "{:?}", out.task);
        }
        // The test-only misalignment: every waypoint over the shaft 10 mm off along x.
        let mut off = scene.clone();
        for w in off.human.waypoints.iter_mut().take(3) {
            if let Some(p) = w.position.as_mut() {
                p[0] += 0.01;
            }
        }
        let out = run_fixed(&off, &RunOptions { seed: 0, ..opts.clone() });
        assert_eq!(task(&out, "insertion_success"), 0.0, "{:?}", out.task);
        // When the gripper opened the gear sat on the shaft's top, not around it.
        let held = task(&out, "released_depth_error_m");
        assert!(held > 0.01, "released {held} m above full depth: {:?}", out.task);
        assert!(task(&out, "peak_contact_force_n") > 10.0, "{:?}", out.task);
    }
}
