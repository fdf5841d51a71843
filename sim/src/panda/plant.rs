//! The closed loop on the Panda (issue "Rapier Panda simulator"): physics and the
//! admittance at 1 kHz, the high-level controllers at their own period.
//!
//! Each 1 ms step:
//!   the human's force on the hand  f_h = K_h (x_h - x) + D_h (xdot_h - xdot) - M_h a_ref,
//!     applied to the hand body in rapier at its centre of mass (the position motors
//!     resist it; the controller sees it through the force sensor). Applied at the flange
//!     with `add_force_at_point` instead, it made joint 6 run away from its command within
//!     seconds on some subjects (lift, seed 1, at 2 s), with any motor gains we tried;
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
use std::time::Instant;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use qlmpvic_control::impedance::{CartesianAdmittance, CartesianImpedance};
use qlmpvic_control::{ControllerStats, HighLevelController, Interval, Measurement};
use rapier3d::prelude::{MassProperties, Vector as RVec};

use super::kinematics::{dls_step, solve_ik, tool_pose, IkSettings};
use super::scene::PandaScene;
use super::world::PandaWorld;
use super::{ArmModel, READY_POSE};
use crate::human::{IntentPath, ScriptedHuman, Subject};
use crate::metrics::{compute, Metrics, TraceRow};
use crate::sensor::{ForceSensor, SensorSpec};

/// Joint tracking error that stops a run [rad].
pub const REFLEX_TRACKING_RAD: f64 = 0.1;

/// How to run the Panda.
#[derive(Clone, Debug, PartialEq)]
pub struct PandaOptions {
    pub seconds: f64,
    pub seed: u64,
    pub subject: Subject,
    pub sensor: SensorSpec,
    pub dt: f64,
    pub trace_every: usize,
    pub control_period: f64,
    /// Apply the human's force to the hand body in rapier (against the position motors);
    /// off, the force only reaches the controller through the sensor.
    pub human_force_on_arm: bool,
}

impl Default for PandaOptions {
    fn default() -> Self {
        PandaOptions {
            seconds: 60.0,
            seed: 0,
            subject: Subject::default(),
            sensor: SensorSpec::default(),
            dt: 1e-3,
            trace_every: 10,
            control_period: 1.0 / 6.0,
            human_force_on_arm: true,
        }
    }
}

/// One trace sample of the arm beyond the controlled axis's [`TraceRow`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmSample {
    /// Measured TCP position [m].
    pub tcp: [f64; 3],
    /// Measured joint positions [rad].
    pub q: [f64; 7],
}

#[derive(Clone, Debug)]
pub struct PandaRunOutput {
    /// Along the first controlled axis.
    pub trace: Vec<TraceRow>,
    pub arm: Vec<ArmSample>,
    pub metrics: Metrics,
    /// One per controlled axis.
    pub stats: Vec<ControllerStats>,
    pub subject: Subject,
    pub sim_seconds: f64,
    pub wall_seconds: f64,
}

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
            let hand = world.body("panda_hand").ok_or("the URDF has no panda_hand link")?;
            let c = scene.payload.com;
            let m = scene.payload.mass as f32;
            // A gun-sized box (0.1 x 0.1 x 0.3 m) about its centre of mass.
            let inertia = RVec::new(m * (0.01 + 0.09) / 12.0, m * (0.01 + 0.09) / 12.0, m * 0.02 / 12.0);
            let props = MassProperties::new(RVec::new(c[0] as f32, c[1] as f32, c[2] as f32), m, inertia);
            world.world.bodies[hand].set_additional_mass_properties(props, true);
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

/// Runs `controllers` (one per axis of `scene.controller.axes`) on the Panda.
pub fn simulate(
    assets: &Path,
    scene: &PandaScene,
    opts: &PandaOptions,
    controllers: &mut [Box<dyn HighLevelController>],
    progress: &mut dyn FnMut(f64),
) -> Result<PandaRunOutput, String> {
    let wall0 = Instant::now();
    let axes = scene.axis_indices()?;
    if controllers.len() != axes.len() {
        return Err(format!("scene {} controls {} axes but {} controllers were given", scene.name, axes.len(), controllers.len()));
    }
    let mut panda = Panda::load(assets, scene, opts.dt)?;
    let model = panda.model.clone();
    let hand = panda.world.body("panda_hand").ok_or("the URDF has no panda_hand link")?;
    let p0 = panda.start_pose.translation.vector;
    let mut adm = panda.admittance();
    let subject = Subject::sample(&opts.subject, opts.seed);
    let path = IntentPath::new(scene.start.position, &scene.waypoints(), &subject, scene.human.repeat);
    let mut human = ScriptedHuman::new(subject, path, opts.dt);
    let mut sensors: Vec<ForceSensor> = (0..3).map(|i| ForceSensor::new(opts.sensor, opts.seed.wrapping_add(i))).collect();
    for c in controllers.iter_mut() {
        c.begin_episode();
    }
    let max_step = panda.max_joint_steps(opts.dt);
    let walls = &scene.walls;
    let gun_weight = if scene.payload.compensated { 0.0 } else { scene.payload.mass * 9.81 };
    let mut q_cmd = panda.start_q.clone();
    let mut tcp_prev = [p0.x, p0.y, p0.z];
    let mut acc = [0.0; 6];
    let mut next_control = 0.0;
    let mut max_violation: f64 = 0.0;
    let steps = (opts.seconds / opts.dt).round() as u64;
    let mut trace = Vec::with_capacity(steps as usize / opts.trace_every.max(1) + 1);
    let mut arm = Vec::with_capacity(trace.capacity());
    let first = axes[0];
    for k in 0..steps {
        let t = k as f64 * opts.dt;
        let q = panda.world.joint_positions();
        // Reflex, as the real arm's: a joint far from its command (or not finite) means
        // the loads exceeded the torque limits; stop rather than simulate a wreck.
        if let Some(j) = (0..q.len()).find(|&j| !((q[j] - q_cmd[j]).abs() < REFLEX_TRACKING_RAD)) {
            return Err(format!(
                "reflex at t = {t:.3} s: joint {} is {:.3} rad from its command (torque limit exceeded?)",
                j + 1,
                q[j] - q_cmd[j]
            ));
        }
        let tcp_pose = tool_pose(&model, &q);
        let tcp = [tcp_pose.translation.x, tcp_pose.translation.y, tcp_pose.translation.z];
        let tcp_vel = [0, 1, 2].map(|i| if k == 0 { 0.0 } else { (tcp[i] - tcp_prev[i]) / opts.dt });
        tcp_prev = tcp;
        max_violation = max_violation.max(walls.violation(tcp));
        let (f_m, intent) = human.force(t, tcp, tcp_vel);
        let f_h = [0, 1, 2].map(|i| f_m[i] - subject.mass * acc[i]);
        let f_s = [0, 1, 2].map(|i| sensors[i].measure(f_h[i], opts.dt));
        if t + 1e-9 >= next_control {
            for (c, &i) in controllers.iter_mut().zip(&axes) {
                let u = c.act(Measurement::new(adm.velocity[i], adm.pose[i], f_s[i]));
                adm.setpoint[i] = u.setpoint;
                adm.params.damping_ratio[i] = u.damping_ratio;
                adm.params.stiffness[i] = u.stiffness;
            }
            next_control += opts.control_period;
        }
        acc = adm.step([f_s[0], f_s[1], f_s[2], 0.0, 0.0, 0.0], opts.dt);
        for i in 0..3 {
            let clamped = adm.pose[i].clamp(walls.min[i], walls.max[i]);
            if clamped != adm.pose[i] {
                adm.pose[i] = clamped;
                adm.velocity[i] = 0.0;
                acc[i] = 0.0;
            }
        }
        panda.command(&mut q_cmd, &adm.pose, &max_step);
        {
            let body = &mut panda.world.world.bodies[hand];
            body.reset_forces(false);
            if opts.human_force_on_arm {
                body.add_force(RVec::new(f_h[0] as f32, f_h[1] as f32, f_h[2] as f32), true);
            }
            if gun_weight > 0.0 {
                let com = body.mass_properties().world_com;
                body.add_force_at_point(RVec::new(0.0, 0.0, -gun_weight as f32), com, true);
            }
        }
        panda.world.step();
        if k % opts.trace_every as u64 == 0 {
            trace.push(TraceRow {
                t,
                x: adm.pose[first],
                xdot: adm.velocity[first],
                f_h: f_h[first],
                f_sensed: f_s[first],
                x_h: intent.position[first],
                setpoint: adm.setpoint[first],
                damping_ratio: adm.params.damping_ratio[first],
                stiffness: adm.params.stiffness[first],
                dwelling: intent.dwelling,
            });
            let mut qa = [0.0; 7];
            qa.copy_from_slice(&q[..7]);
            arm.push(ArmSample { tcp, q: qa });
        }
        if k % 1000 == 0 {
            progress(t);
        }
    }
    if trace.iter().any(|r| !(r.x.is_finite() && r.f_h.is_finite())) {
        return Err(format!("scene {}: the simulation produced NaN", scene.name));
    }
    let mut metrics = compute(&trace, opts.dt * opts.trace_every as f64, Interval::new(walls.min[first], walls.max[first]));
    metrics.max_wall_violation_m = max_violation;
    Ok(PandaRunOutput {
        trace,
        arm,
        metrics,
        stats: controllers.iter().map(|c| c.stats()).collect(),
        subject,
        sim_seconds: steps as f64 * opts.dt,
        wall_seconds: wall0.elapsed().as_secs_f64(),
    })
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
    use qlmpvic_control::{ControllerKind, QlmpcConfig};

    fn assets() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    fn fixed_for(scene: &PandaScene, seed: u64) -> Vec<Box<dyn HighLevelController>> {
        let w = &scene.walls;
        scene
            .axis_indices()
            .unwrap()
            .into_iter()
            .map(|i| {
                let cfg = QlmpcConfig { setpoint_bounds: Interval::new(w.min[i], w.max[i]), seed, ..QlmpcConfig::default() };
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
        let opts = PandaOptions { seconds: 12.0, seed: 2, ..PandaOptions::default() };
        let run = |seed| {
            let mut c = fixed_for(&scene, seed);
            simulate(&assets(), &scene, &PandaOptions { seed, ..opts.clone() }, &mut c, &mut |_| {}).unwrap()
        };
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
        let lag = |o: &PandaRunOutput| o.trace.iter().zip(&o.arm).map(|(r, a)| (a.tcp[2] - r.x).abs()).fold(0.0, f64::max);
        let mut c = fixed_for(&scene, 2);
        let sensor_only = simulate(&assets(), &scene, &PandaOptions { human_force_on_arm: false, ..opts.clone() }, &mut c, &mut |_| {}).unwrap();
        assert!(lag(&out) < 3e-3 && lag(&sensor_only) < 3e-3, "{} {}", lag(&out), lag(&sensor_only));
        assert!(out.arm != sensor_only.arm, "the force on the arm changed nothing");
    }
}
