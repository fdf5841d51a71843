//! The 1-DoF pHRC lab: the plant of section 2.2 (eq. 3-6) along the vertical axis,
//! integrated at 1 kHz, with the scripted human and the force sensor.
//!
//! Each physics step:
//!   f_m  = K_h (x_h - x(t - delay)) + D_h (xdot_h - xdot(t - delay))   (human muscle force)
//!   f_h  = f_m - M_h a_prev                                            (the arm's mass rides with the handle)
//!   f_s  = sensor(f_h)                                                 (noise, 30 Hz low-pass, 2 N dead-band)
//!   a    = (f_s + f_wall - D (xdot) - K (x - x_d)) / M                  (admittance, eq. 1-2, D = 2 zeta sqrt(K M))
//! semi-implicit Euler. The robot tracks its compliant reference ideally, so x is
//! the reference. The virtual walls are stiff critically damped springs (2e4 N/m)
//! acting beyond the walls, so a hard push shows as a measurable wall violation.
//! The high-level controller acts every control period on z = [xdot, x, f_s].

use std::time::Instant;

use qlmpvic_control::impedance::axis_acceleration;
use qlmpvic_control::{Action, ControlClock, HighLevelController, Interval, Measurement, QlmpcConfig};

use crate::human::{IntentPath, ScriptedHuman, Subject, Waypoint};
use crate::metrics::{compute, TraceRow};
use crate::run::{RunOptions, RunOutput};
use crate::sensor::ForceSensor;

/// A lab task: walls, start position and the human's waypoints along the axis.
#[derive(Clone, Debug, PartialEq)]
pub struct LabScene {
    pub name: String,
    pub walls: Interval,
    pub start: f64,
    pub waypoints: Vec<Waypoint>,
    /// Stiffness of the virtual walls [N/m] (critically damped).
    pub wall_stiffness: f64,
}

impl LabScene {
    pub const NAMES: [&'static str; 1] = ["lift"];

    /// The paper's scenario i): up-and-down motions between the virtual walls at 0.3 and
    /// 0.7 m, ten per pass (2.5 s moves to 2 cm inside each wall, 1.5 s dwells), repeated
    /// for as long as the run lasts.
    pub fn lift() -> Self {
        let walls = Interval::new(0.3, 0.7);
        let (lo, hi) = (walls.lo + 0.02, walls.hi - 0.02);
        let mut waypoints = Vec::new();
        for _ in 0..10 {
            waypoints.push(Waypoint::new([0.0, 0.0, hi], 2.5, 1.5));
            waypoints.push(Waypoint::new([0.0, 0.0, lo], 2.5, 1.5));
        }
        LabScene { name: "lift".into(), walls, start: lo, waypoints, wall_stiffness: 2e4 }
    }

    pub fn by_name(name: &str) -> Result<Self, String> {
        match name {
            "lift" => Ok(Self::lift()),
            other => Err(format!("unknown lab scene '{other}' (known: {})", Self::NAMES.join(", "))),
        }
    }

    /// The controller configuration for this scene: the paper's defaults with the
    /// setpoint bounded by the walls.
    pub fn controller_config(&self, seed: u64) -> QlmpcConfig {
        self.controller_config_on(&QlmpcConfig::default(), seed)
    }

    /// `base` with the setpoint bounded by the walls and the seed `seed`.
    pub fn controller_config_on(&self, base: &QlmpcConfig, seed: u64) -> QlmpcConfig {
        base.clone().with_setpoint_bounds(self.walls).with_seed(seed)
    }
}

/// The lab's state between physics steps (what changes; the scene and the options are
/// what is loaded): step = f(scene, options, state).
#[derive(Clone, Debug)]
pub struct LabPlant {
    scene: LabScene,
    opts: RunOptions,
    pub subject: Subject,
    human: ScriptedHuman,
    sensor: ForceSensor,
    mass: f64,
    wall_damping: f64,
    /// Physics steps taken.
    pub steps: u64,
    pub x: f64,
    pub xdot: f64,
    acc: f64,
}

impl LabPlant {
    /// The plant at rest at the scene's start, with the run's subject (drawn from the
    /// seed around `opts.subject` when `opts.vary_subject`).
    pub fn new(scene: &LabScene, opts: &RunOptions) -> Self {
        let subject = if opts.vary_subject { Subject::sample(&opts.subject, opts.seed) } else { opts.subject };
        let path = IntentPath::new([0.0, 0.0, scene.start], &scene.waypoints, &subject, true);
        let mass = qlmpvic_control::AxisImpedance::default().mass;
        LabPlant {
            scene: scene.clone(),
            opts: opts.clone(),
            subject,
            human: ScriptedHuman::new(subject, path, opts.dt),
            sensor: ForceSensor::new(opts.sensor, opts.seed),
            mass,
            wall_damping: 2.0 * (scene.wall_stiffness * mass).sqrt(),
            steps: 0,
            x: scene.start,
            xdot: 0.0,
            acc: 0.0,
        }
    }

    /// The time of the next step's start [s].
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.opts.dt
    }

    /// Reads the human and the sensor at the start of the next step, without stepping:
    /// `advance` with the same sample completes it. Split so that a controller can act
    /// on this step's sensed force before the admittance integrates it. The readings are
    /// a trace row at the step's start, its command fields zero.
    pub fn sense(&mut self) -> TraceRow {
        let t = self.time();
        let (f_m, intent) = self.human.force(t, [0.0, 0.0, self.x], [0.0, 0.0, self.xdot]);
        let f_h = f_m[2] - self.subject.mass * self.acc;
        let f_sensed = self.sensor.measure(f_h, self.opts.dt);
        TraceRow { t, x: self.x, xdot: self.xdot, f_h, f_sensed, x_h: intent.position[2], dwelling: intent.dwelling, ..TraceRow::default() }
    }

    /// Integrates one step under the impedance `u` (eq. 1-2) and the walls.
    pub fn advance(&mut self, sample: &TraceRow, u: &Action) {
        let walls = self.scene.walls;
        let (x, xdot) = (self.x, self.xdot);
        let pen = if x > walls.hi {
            x - walls.hi
        } else if x < walls.lo {
            x - walls.lo
        } else {
            0.0
        };
        let f_wall = if pen != 0.0 { -self.scene.wall_stiffness * pen - self.wall_damping * xdot } else { 0.0 };
        self.acc = axis_acceleration(self.mass, u.stiffness, u.damping_ratio, x, xdot, u.setpoint, 0.0, sample.f_sensed + f_wall);
        self.xdot += self.acc * self.opts.dt;
        self.x += self.xdot * self.opts.dt;
        self.steps += 1;
    }

    /// How far the position is beyond a wall [m] (0 inside).
    pub fn wall_violation(&self) -> f64 {
        (self.scene.walls.lo - self.x).max(self.x - self.scene.walls.hi).max(0.0)
    }
}

/// The impedance before the controller's first action: setpoint at the start.
pub fn initial_action(scene: &LabScene) -> Action {
    let imp = qlmpvic_control::AxisImpedance::default();
    Action { setpoint: scene.start, damping_ratio: imp.damping_ratio, stiffness: imp.stiffness }
}

/// Runs `controller` on the lab plant; `progress` gets the simulated time now and then.
pub fn simulate(scene: &LabScene, opts: &RunOptions, controller: &mut dyn HighLevelController, progress: &mut dyn FnMut(f64)) -> RunOutput {
    let wall0 = Instant::now();
    controller.begin_episode();
    let mut plant = LabPlant::new(scene, opts);
    let mut u = initial_action(scene);
    let steps = (opts.seconds / opts.dt).round() as u64;
    let mut clock = ControlClock::new(controller.control_period());
    let mut trace = Vec::with_capacity((steps as usize) / opts.trace_every.max(1) + 1);
    for k in 0..steps {
        let s = plant.sense();
        if clock.due(s.t) {
            u = controller.act(Measurement::new(s.xdot, s.x, s.f_sensed));
        }
        plant.advance(&s, &u);
        if k % opts.trace_every as u64 == 0 {
            let commanded = TraceRow { setpoint: u.setpoint, damping_ratio: u.damping_ratio, stiffness: u.stiffness, ..s };
            trace.push(TraceRow { x: plant.x, xdot: plant.xdot, ..commanded });
        }
        if k % 1000 == 0 {
            progress(s.t);
        }
    }
    let metrics = compute(&trace, opts.dt * opts.trace_every as f64, scene.walls);
    RunOutput {
        trace,
        arm: Vec::new(),
        metrics,
        stats: vec![controller.stats()],
        subject: plant.subject,
        sim_seconds: steps as f64 * opts.dt,
        wall_seconds: wall0.elapsed().as_secs_f64(),
        task: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use qlmpvic_control::FixedImpedance;

    #[test]
    fn fixed_impedance_follows_the_human_between_the_walls() {
        let scene = LabScene::lift();
        let opts = RunOptions { seconds: 20.0, ..RunOptions::default() };
        let mut c = FixedImpedance::new(scene.controller_config(0).base);
        let out = simulate(&scene, &opts, &mut c, &mut |_| {});
        // The robot reaches the top: within 3 cm of the upper target at the end of the first dwell.
        let top = out.trace.iter().filter(|r| r.t > 3.5 && r.t < 4.0).map(|r| r.x).fold(0.0, f64::max);
        assert!(top > 0.65, "top {top}");
        assert!(out.metrics.max_wall_violation_m < 0.005);
        assert!(out.metrics.rms_force_n > 5.0 && out.metrics.rms_force_n < 80.0, "{}", out.metrics.rms_force_n);
        assert_eq!(out.stats[0].control_steps, 120);
    }
}
