//! The closed loop on the Panda as a value that steps (what changes each step, apart
//! from the loaded [`Panda`] and scene): [`simulate`] runs it to
//! the end, the renderer steps it between video frames and reads a [`LoopView`].
//!
//! The order within one step of `dt` is the one documented in [`super::plant`].

use std::borrow::BorrowMut;
use std::path::Path;
use std::time::Instant;

use nalgebra::{Isometry3, Point3, Vector3};
use qlmpvic_control::impedance::CartesianAdmittance;
use qlmpvic_control::{ControlClock, HighLevelController, Interval, Measurement};
use rapier3d::prelude::Vector as RVec;

use super::assembly::Assembly;
use super::deposition::{BeadPoint, Deposition};
use super::kinematics::tool_pose;
use super::plant::{Panda, REFLEX_TRACKING_RAD};
use super::scene::{PandaScene, HAND_TCP_Z};
use crate::human::{limit_norm, Aim, Intent, IntentPath, ScriptedHuman, Subject};
use crate::metrics::{compute, TraceRow};
use crate::run::{ArmSample, RunOptions, RunOutput};
use crate::sensor::ForceSensor;

/// The largest visual correction of a scene's operator [m] (`HumanSpec::aim_time`).
pub const AIM_MAX_OFFSET: f64 = 0.05;

/// What the renderer and the HUD read of the loop at one instant.
#[derive(Clone, Debug)]
pub struct LoopView {
    pub t: f64,
    /// Every rigid body of the robot with its URDF link name, posed in the world.
    pub links: Vec<(String, Isometry3<f64>)>,
    /// Measured TCP position [m].
    pub tcp: [f64; 3],
    /// The human's force on the hand [N].
    pub f_h: [f64; 3],
    /// The force the controller measured [N].
    pub f_sensed: [f64; 3],
    /// The human's intent point [m].
    pub intent: [f64; 3],
    /// The impedance setpoint (x_d of eq. 1) and the compliant reference [m].
    pub setpoint: [f64; 3],
    pub reference: [f64; 3],
    pub damping_ratio: [f64; 3],
    pub stiffness: [f64; 3],
    /// Indices 0-2 of the controlled axes.
    pub axes: Vec<usize>,
    pub dwelling: bool,
    /// The deposition's bead so far (empty in other scenes).
    pub bead: Vec<BeadPoint>,
    /// The gear-assembly's gear (lower face centre, z along its axis) [m].
    pub gear: Option<Isometry3<f64>>,
    /// The caption of the scripted operator's current waypoint ("" without one).
    pub phase: String,
}

/// Who pushes the hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HumanInput {
    /// The scene's scripted human (intent path, delayed spring-damper, M_h).
    Scripted,
    /// A spring-damper from `anchor` to the TCP, evaluated every step and limited to
    /// `max_force` [N]: the demo's mouse, the user being the human. Applied and sensed
    /// exactly as the scripted human's force; `anchor` is shown as the intent.
    Spring { anchor: [f64; 3], stiffness: f64, damping: f64, max_force: f64 },
}

/// The controllers of a loop: borrowed (`&mut [Box<dyn HighLevelController>]`) or owned
/// (`Vec<..>`).
pub trait AxisControllers: BorrowMut<[Box<dyn HighLevelController>]> {}
impl<T: BorrowMut<[Box<dyn HighLevelController>]>> AxisControllers for T {}

/// What a loop loaded and never changes (MuJoCo's model): the scene, the options, the
/// controlled axes, the run's subject and the arm's fixed quantities.
struct LoopModel {
    scene: PandaScene,
    opts: RunOptions,
    axes: Vec<usize>,
    /// The hand's URDF link (`PandaWorld::link_index`).
    hand: usize,
    /// The gun's centre of mass in the hand's frame, where its weight acts.
    gun_com: Point3<f64>,
    subject: Subject,
    /// Largest joint command change per step.
    max_step: Vec<f64>,
    gun_weight: f64,
    /// The tool tip in the TCP frame.
    tip_in_tcp: Vector3<f64>,
    cycle_time: f64,
    steps: u64,
}

/// The Panda, the human, the sensors and the controllers, one `dt` at a time: the loaded
/// [`LoopModel`] and what changes each step (MuJoCo's data).
pub struct ClosedLoop<C: AxisControllers> {
    model: LoopModel,
    controllers: C,
    panda: Panda,
    adm: CartesianAdmittance,
    human: ScriptedHuman,
    sensors: Vec<ForceSensor>,
    q_cmd: Vec<f64>,
    tcp: [f64; 3],
    acc: [f64; 6],
    f_h: [f64; 3],
    f_s: [f64; 3],
    intent: [f64; 3],
    dwelling: bool,
    /// The scripted operator's current intent segment (None under the mouse).
    segment: Option<usize>,
    input: HumanInput,
    deposition: Option<Deposition>,
    assembly: Option<Assembly>,
    /// Where the tool tip was a step ago.
    tip: [f64; 3],
    clock: ControlClock,
    max_violation: f64,
    k: u64,
    trace: Vec<TraceRow>,
    arm: Vec<ArmSample>,
    wall0: Instant,
}

impl<C: AxisControllers> ClosedLoop<C> {
    /// Loads the arm for `scene` and begins an episode of each controller (one per axis of
    /// `scene.controller.axes`).
    pub fn new(assets: &Path, scene: &PandaScene, opts: &RunOptions, mut controllers: C) -> Result<Self, String> {
        let wall0 = Instant::now();
        let axes = scene.axis_indices()?;
        let n = controllers.borrow().len();
        if n != axes.len() {
            return Err(format!("scene {} controls {} axes but {n} controllers were given", scene.name, axes.len()));
        }
        // One clock for the axes: their controllers must share a period.
        let periods: Vec<f64> = controllers.borrow().iter().map(|c| c.control_period()).collect();
        if periods.iter().any(|p| !(p.is_finite() && *p > 0.0) || *p != periods[0]) {
            return Err(format!("the axes' controllers act at periods {periods:?} s; one positive period for all is needed"));
        }
        let mut panda = Panda::load(assets, scene, opts.dt)?;
        let hand = panda.world.link_index("panda_hand").ok_or("the URDF has no panda_hand link")?;
        let p0 = panda.start_pose.translation.vector;
        let adm = panda.admittance();
        let subject = if opts.vary_subject { Subject::sample(&opts.subject, opts.seed) } else { opts.subject };
        let repeat = opts.repeat_task || scene.human.repeat;
        let path = IntentPath::new(scene.start.position, &scene.waypoints_with(scene.tip_below_tcp()), &subject, repeat);
        let cycle_time = path.duration();
        let mut human = ScriptedHuman::new(subject, path, opts.dt);
        human.max_force = scene.human.max_force.unwrap_or(f64::INFINITY);
        human.aim = scene.human.aim_time.map(|time| Aim { time, max_offset: AIM_MAX_OFFSET });
        let sensors = (0..3).map(|i| ForceSensor::new(opts.sensor, opts.seed.wrapping_add(i))).collect();
        let assembly = Assembly::of(scene, &mut panda, opts.dt)?;
        for c in controllers.borrow_mut().iter_mut() {
            c.begin_episode();
        }
        let steps = (opts.seconds / opts.dt).round() as u64;
        let samples = steps as usize / opts.trace_every.max(1) + 1;
        let model = LoopModel {
            max_step: panda.max_joint_steps(opts.dt),
            gun_weight: if scene.payload.compensated { 0.0 } else { scene.payload.mass * 9.81 },
            scene: scene.clone(),
            opts: opts.clone(),
            axes,
            hand,
            gun_com: Point3::from(scene.payload.com),
            subject,
            tip_in_tcp: scene.tool.tip.map_or(Vector3::zeros(), |t| Vector3::new(t[0], t[1], t[2] - HAND_TCP_Z)),
            cycle_time,
            steps,
        };
        Ok(ClosedLoop {
            model,
            q_cmd: panda.start_q.clone(),
            tcp: [p0.x, p0.y, p0.z],
            intent: [p0.x, p0.y, p0.z],
            segment: None,
            controllers,
            panda,
            adm,
            human,
            sensors,
            acc: [0.0; 6],
            f_h: [0.0; 3],
            f_s: [0.0; 3],
            dwelling: true,
            input: HumanInput::Scripted,
            deposition: Deposition::of(scene),
            assembly,
            tip: [p0.x, p0.y, p0.z],
            clock: ControlClock::new(periods[0]),
            max_violation: 0.0,
            k: 0,
            trace: Vec::with_capacity(samples),
            arm: Vec::with_capacity(samples),
            wall0,
        })
    }

    /// Simulated time of the next step [s].
    pub fn time(&self) -> f64 {
        self.k as f64 * self.model.opts.dt
    }

    pub fn steps_taken(&self) -> u64 {
        self.k
    }

    /// Whether `opts.seconds` have been simulated.
    pub fn done(&self) -> bool {
        self.k >= self.model.steps
    }

    pub fn scene(&self) -> &PandaScene {
        &self.model.scene
    }

    pub fn controllers(&self) -> &[Box<dyn HighLevelController>] {
        self.controllers.borrow()
    }

    pub fn subject(&self) -> &Subject {
        &self.model.subject
    }

    /// Switches who pushes the hand from the next step on.
    pub fn set_human_input(&mut self, input: HumanInput) {
        self.input = input;
    }

    pub fn human_input(&self) -> HumanInput {
        self.input
    }

    /// The scripted human's arm stiffness K_h [N/m] and damping D_h [N s/m] from now on
    /// (the subject's sampled values replaced).
    pub fn set_human_gains(&mut self, stiffness: f64, damping: f64) {
        self.human.subject.stiffness = stiffness;
        self.human.subject.damping = damping;
        self.model.subject.stiffness = stiffness;
        self.model.subject.damping = damping;
    }

    pub fn controllers_mut(&mut self) -> &mut [Box<dyn HighLevelController>] {
        self.controllers.borrow_mut()
    }

    /// The controllers' owner itself (to take owned controllers out of a loop that is
    /// about to be replaced).
    pub fn controllers_owner_mut(&mut self) -> &mut C {
        &mut self.controllers
    }

    /// One step of `opts.dt`: sense, control (when the period is due), actuate, record.
    pub fn step(&mut self) -> Result<(), String> {
        let (t, q) = self.sense()?;
        self.control(t);
        self.actuate();
        self.record(t, &q);
        self.k += 1;
        Ok(())
    }

    /// The arm's pose, the human's force, the contact and the sensors at the step's start;
    /// the deposition's bead. Returns the time and the joint positions.
    fn sense(&mut self) -> Result<(f64, Vec<f64>), String> {
        let (dt, k) = (self.model.opts.dt, self.k);
        let t = self.time();
        let q = self.panda.world.joint_positions();
        // Reflex, as the real arm's: a joint far from its command (or not finite) means
        // the loads exceeded the torque limits; stop rather than simulate a wreck.
        if let Some(j) = (0..q.len()).find(|&j| !((q[j] - self.q_cmd[j]).abs() < REFLEX_TRACKING_RAD)) {
            return Err(format!("reflex at t = {t:.3} s: joint {} is {:.3} rad from its command (torque limit exceeded?)", j + 1, q[j] - self.q_cmd[j]));
        }
        let tcp_pose = tool_pose(&self.panda.model, &q);
        let tcp = [tcp_pose.translation.x, tcp_pose.translation.y, tcp_pose.translation.z];
        let tcp_vel = [0, 1, 2].map(|i| if k == 0 { 0.0 } else { (tcp[i] - self.tcp[i]) / dt });
        self.tcp = tcp;
        self.max_violation = self.max_violation.max(self.model.scene.walls.violation(tcp));
        let (f_h, intent) = match self.input {
            HumanInput::Scripted => {
                let (f_m, intent) = self.human.force(t, tcp, tcp_vel);
                ([0, 1, 2].map(|i| f_m[i] - self.model.subject.mass * self.acc[i]), intent)
            }
            HumanInput::Spring { anchor, stiffness, damping, max_force } => {
                let f = [0, 1, 2].map(|i| stiffness * (anchor[i] - tcp[i]) - damping * tcp_vel[i]);
                (limit_norm(f, max_force), Intent { position: anchor, velocity: [0.0; 3], dwelling: false, segment: 0, following: false })
            }
        };
        let contact = match self.assembly.as_mut() {
            Some(a) => a.step(&tcp_pose, intent.segment, t, &mut self.panda),
            None => [0.0; 3],
        };
        let f_s = [0, 1, 2].map(|i| self.sensors[i].measure(f_h[i] + contact[i], dt));
        (self.f_h, self.f_s, self.intent, self.dwelling) = (f_h, f_s, intent.position, intent.dwelling);
        self.segment = (self.input == HumanInput::Scripted).then_some(intent.segment);
        if let Some(dep) = self.deposition.as_mut() {
            let tip = tcp_pose * Point3::from(self.model.tip_in_tcp);
            let tip = [tip.x, tip.y, tip.z];
            let speed = if k == 0 { 0.0 } else { (0..3).map(|i| (tip[i] - self.tip[i]).powi(2)).sum::<f64>().sqrt() / dt };
            self.tip = tip;
            let trigger = dep.trigger(intent.following && self.input == HumanInput::Scripted, tip);
            dep.step(tip, speed, trigger);
        }
        Ok((t, q))
    }

    /// Each axis's controller, when its period is due: the sensed state in, the
    /// admittance's setpoint and impedance out.
    fn control(&mut self, t: f64) {
        if !self.clock.due(t) {
            return;
        }
        let adm = &mut self.adm;
        for (c, &i) in self.controllers.borrow_mut().iter_mut().zip(&self.model.axes) {
            let u = c.act(Measurement::new(adm.velocity[i], adm.pose[i], self.f_s[i]));
            adm.setpoint[i] = u.setpoint;
            adm.params.damping_ratio[i] = u.damping_ratio;
            adm.params.stiffness[i] = u.stiffness;
        }
    }

    /// The admittance (eq. 1-2) held inside the walls, the IK's joint command, the forces
    /// on the hand, and one physics step.
    fn actuate(&mut self) {
        let (dt, f_s, f_h, walls) = (self.model.opts.dt, self.f_s, self.f_h, &self.model.scene.walls);
        let adm = &mut self.adm;
        self.acc = adm.step([f_s[0], f_s[1], f_s[2], 0.0, 0.0, 0.0], dt);
        for i in 0..3 {
            let clamped = adm.pose[i].clamp(walls.min[i], walls.max[i]);
            if clamped != adm.pose[i] {
                adm.pose[i] = clamped;
                adm.velocity[i] = 0.0;
                self.acc[i] = 0.0;
            }
        }
        self.panda.command(&mut self.q_cmd, &self.adm.pose, &self.model.max_step);
        let world = &mut self.panda.world;
        // The human pushes at the hand's own centre of mass.
        let push_point = world.link_com(self.model.hand);
        let gun_com = (self.model.gun_weight > 0.0).then(|| {
            let p = world.link_world_pose(self.model.hand).transform_point(&self.model.gun_com);
            RVec::new(p.x as f32, p.y as f32, p.z as f32)
        });
        let carrier = world.link_body(self.model.hand);
        let body = &mut world.world.bodies[carrier];
        // Both: rapier keeps user torques (add_force_at_point's too) until reset.
        body.reset_forces(false);
        body.reset_torques(false);
        if self.model.opts.human_force_on_arm {
            body.add_force_at_point(RVec::new(f_h[0] as f32, f_h[1] as f32, f_h[2] as f32), push_point, true);
        }
        if let Some(a) = &self.assembly {
            let r = a.reaction;
            let p = |x: [f64; 3]| RVec::new(x[0] as f32, x[1] as f32, x[2] as f32);
            body.add_force_at_point(p(r.force), p(r.point), true);
            body.add_torque(p(r.torque), true);
        }
        if let Some(com) = gun_com {
            body.add_force_at_point(RVec::new(0.0, 0.0, -self.model.gun_weight as f32), com, true);
        }
        self.panda.world.step();
    }

    /// The trace's row and the arm's sample every `trace_every` steps.
    fn record(&mut self, t: f64, q: &[f64]) {
        if self.k % self.model.opts.trace_every as u64 != 0 {
            return;
        }
        let (first, adm) = (self.model.axes[0], &self.adm);
        self.trace.push(TraceRow {
            t,
            x: adm.pose[first],
            xdot: adm.velocity[first],
            f_h: self.f_h[first],
            f_sensed: self.f_s[first],
            x_h: self.intent[first],
            setpoint: adm.setpoint[first],
            damping_ratio: adm.params.damping_ratio[first],
            stiffness: adm.params.stiffness[first],
            dwelling: self.dwelling,
        });
        let mut qa = [0.0; 7];
        qa.copy_from_slice(&q[..7]);
        self.arm.push(ArmSample { tcp: self.tcp, q: qa });
    }

    /// What a controller of `axis` would measure now, and the truth: (compliant
    /// position, its velocity, sensed force, true human force, intent) along `axis`,
    /// and the TCP's distance beyond the walls.
    pub fn measured(&self, axis: usize) -> ([f64; 5], f64) {
        let a = &self.adm;
        ([a.pose[axis], a.velocity[axis], self.f_s[axis], self.f_h[axis], self.intent[axis]], self.model.scene.walls.violation(self.tcp))
    }

    /// (t, f_h, setpoint, damping ratio) of every axis after the last step, without the
    /// allocation of [`Self::view`] (the HUD's plot samples it).
    pub fn view_axes(&self) -> (f64, [f64; 3], [f64; 3], [f64; 3]) {
        let a = &self.adm;
        (self.time(), self.f_h, [0, 1, 2].map(|i| a.setpoint[i]), [0, 1, 2].map(|i| a.params.damping_ratio[i]))
    }

    /// The caption of the waypoint the scripted operator is moving to or dwelling at.
    fn phase(&self) -> String {
        let wps = &self.model.scene.human.waypoints;
        let current = self.segment.and_then(|s| wps.get(s % wps.len().max(1)));
        current.and_then(|w| w.caption.clone()).unwrap_or_default()
    }

    /// The loop now, for the renderer and the HUD.
    pub fn view(&self) -> LoopView {
        let a = &self.adm;
        LoopView {
            t: self.time(),
            links: self.panda.world.robot_poses(),
            tcp: self.tcp,
            f_h: self.f_h,
            f_sensed: self.f_s,
            intent: self.intent,
            setpoint: [a.setpoint[0], a.setpoint[1], a.setpoint[2]],
            reference: [a.pose[0], a.pose[1], a.pose[2]],
            damping_ratio: [a.params.damping_ratio[0], a.params.damping_ratio[1], a.params.damping_ratio[2]],
            stiffness: [a.params.stiffness[0], a.params.stiffness[1], a.params.stiffness[2]],
            axes: self.model.axes.clone(),
            dwelling: self.dwelling,
            bead: self.deposition.as_ref().map(|d| d.bead.clone()).unwrap_or_default(),
            gear: self.assembly.as_ref().map(|a| a.fit.pose()),
            phase: self.phase(),
        }
    }

    /// The trace, the metrics and the controllers' counters of the steps taken, and the
    /// controllers back.
    pub fn finish(self) -> Result<(RunOutput, C), String> {
        if self.trace.iter().any(|r| !(r.x.is_finite() && r.f_h.is_finite())) {
            return Err(format!("scene {}: the simulation produced NaN", self.model.scene.name));
        }
        let (first, walls) = (self.model.axes[0], &self.model.scene.walls);
        let mut metrics = compute(&self.trace, self.model.opts.dt * self.model.opts.trace_every as f64, Interval::new(walls.min[first], walls.max[first]));
        metrics.max_wall_violation_m = self.max_violation;
        let mut task = Vec::new();
        if let Some(d) = &self.deposition {
            task = d.metrics();
            task.push(("cycle_time_s".into(), self.model.cycle_time));
            task.push(("task_complete".into(), if self.time() + 1e-9 >= self.model.cycle_time { 1.0 } else { 0.0 }));
        }
        if let Some(a) = &self.assembly {
            task = a.metrics(self.time());
        }
        let out = RunOutput {
            task,
            stats: self.controllers.borrow().iter().map(|c| c.stats()).collect(),
            trace: self.trace,
            arm: self.arm,
            metrics,
            subject: self.model.subject,
            sim_seconds: self.k as f64 * self.model.opts.dt,
            wall_seconds: self.wall0.elapsed().as_secs_f64(),
        };
        Ok((out, self.controllers))
    }
}

/// Runs `controllers` (one per axis of `scene.controller.axes`) on the Panda.
pub fn simulate(
    assets: &Path,
    scene: &PandaScene,
    opts: &RunOptions,
    controllers: &mut [Box<dyn HighLevelController>],
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutput, String> {
    let mut run = ClosedLoop::new(assets, scene, opts, controllers)?;
    while !run.done() {
        run.step()?;
        if run.steps_taken() % 1000 == 0 {
            progress(run.time());
        }
    }
    run.finish().map(|(out, _)| out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use qlmpvic_control::{ControllerKind, QlmpcConfig};

    #[test]
    fn a_spring_from_an_anchor_above_lifts_the_tcp_through_the_sensor_and_the_admittance() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
        let scene = PandaScene::load(&assets, "lift").unwrap();
        let cfg = QlmpcConfig::default().with_setpoint_bounds(Interval::new(0.3, 0.7));
        let controllers = vec![ControllerKind::Fixed.build(cfg)];
        let opts = RunOptions { seconds: 4.0, ..RunOptions::default() };
        let mut run = ClosedLoop::new(&assets, &scene, &opts, controllers).unwrap();
        let z0 = run.view().tcp[2];
        let anchor = [0.4, 0.0, z0 + 0.2];
        run.set_human_input(HumanInput::Spring { anchor, stiffness: 800.0, damping: 40.0, max_force: 80.0 });
        while !run.done() {
            run.step().unwrap();
        }
        let v = run.view();
        assert!(v.tcp[2] - z0 > 0.1, "rose {} m", v.tcp[2] - z0);
        assert_eq!(v.intent, anchor);
        let f = v.f_h[2];
        assert!(f > 0.0 && f <= 80.0, "{f}");
        // The force is the spring's: stiffness times the remaining gap (damping ~0 at rest).
        assert!((f - 800.0 * (anchor[2] - v.tcp[2])).abs() < 3.0, "{f} vs {}", 800.0 * (anchor[2] - v.tcp[2]));
    }
}
