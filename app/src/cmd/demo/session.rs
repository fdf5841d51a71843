//! What the demo holds apart from the window and the GPU: the stage (loop, look, HUD,
//! camera), the panel's state, the mouse drag and the drag script. Everything the
//! panel or the input does goes through [`Session::apply`] and the pointer methods, so
//! the tests drive the same code paths without a window.

use std::path::PathBuf;

use glam::Vec3;
use indicatif::ProgressBar;
use qlmpvic_control::ControllerKind;
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::panda::closed_loop::HumanInput;
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::plant::{Plant, RunOptions};

use super::panel::{Change, PanelState, FMU_CONTROLLER};
use super::script::{Entry, Point};
use super::DemoArgs;
use crate::args::RunArgs;
use crate::render::stage::{look_of, Stage};
use crate::results::{run_json, write_outputs};
use crate::setup::{panda_failed, panda_of, plant_of, prepare, prepare_on, Setup};
use crate::CliError;

/// The mouse's spring on the hand: stiffness [N/m], damping [N s/m], force limit [N].
pub const MOUSE_STIFFNESS: f64 = 800.0;
pub const MOUSE_DAMPING: f64 = 40.0;
pub const MOUSE_MAX_FORCE: f64 = 80.0;
/// How near the hand a left press must be to grab it [px].
pub const GRAB_RADIUS_PX: f64 = 60.0;
/// Longest wall time one frame may advance the simulation [s] (a stall does not make the
/// simulation jump).
pub const MAX_FRAME_DT: f64 = 0.25;

/// A drag of the hand: the camera-facing plane through where the hand was grabbed.
#[derive(Clone, Copy, Debug)]
struct Drag {
    point: Vec3,
    normal: Vec3,
}

pub struct Session {
    pub args: DemoArgs,
    pub run: RunArgs,
    pub stage: Stage,
    pub panel: PanelState,
    pub size: (u32, u32),
    setup: Setup,
    drag: Option<Drag>,
    cursor: (f64, f64),
    script: Vec<Entry>,
    script_next: usize,
    script_origin: (f64, f64),
    /// The window's frame times so far [ms] (run.json's frame_ms_*).
    frame_times: Vec<f64>,
}

/// The demo's controller settings before the command line's `--set` (which overrides
/// them): each axis's learner on one thread, a little below the window (nice +5). With
/// two threads each and the same priority, three axes' training events beside lavapipe
/// stretched the frames (docs/decisions.md, Real time).
const DEMO_SETTINGS: [&str; 2] = ["train_threads=1", "train_nice=5"];

impl Session {
    /// Loads the scene and its look, builds (and pre-trains) the controllers.
    pub fn new(args: DemoArgs, script: Vec<Entry>, bar: &ProgressBar) -> Result<Self, CliError> {
        let mut run = args.run.clone();
        run.set.splice(0..0, DEMO_SETTINGS.iter().map(|s| s.to_string()));
        // The demo runs until closed (the scene restarts at its end); --seconds is one pass.
        run.seconds = run.seconds.max(args.exit_after.unwrap_or(0.0) + 1.0);
        let mut scenes: Vec<String> = PandaScene::NAMES.iter().map(|s| s.to_string()).collect();
        if !scenes.contains(&run.scene) {
            scenes.push(run.scene.clone());
        }
        let plant = plant_of(&run.plant, &run.scene, run.assets.as_deref())?;
        let (assets, scene) = panda_of(&plant)?;
        let look = look_of(assets, scene, args.view.mesh_root.as_deref()).map_err(CliError::usage)?;
        let mut setup = prepare_on(plant, &run, bar, true, None)?;
        let controllers = std::mem::take(&mut setup.controllers);
        let (assets, scene) = setup.panda()?;
        let mut stage = Stage::new(assets, scene, &setup.opts, controllers, look).map_err(panda_failed)?;
        stage.without_inset();
        let mut controllers: Vec<String> = ControllerKind::ALL.iter().map(|k| k.name().to_string()).collect();
        let controller = if run.controller_fmu.is_some() {
            controllers.push(FMU_CONTROLLER.into());
            FMU_CONTROLLER.to_string()
        } else {
            run.controller.clone()
        };
        // The scene's operator (its task stiffness and damping unless given on the command line).
        let subject = setup.opts.subject;
        let panel = PanelState {
            scenes,
            scene: run.scene.clone(),
            controllers,
            controller,
            mouse_mode: !script.is_empty(),
            stiffness: subject.stiffness,
            damping: subject.damping,
            learning: !run.freeze,
            paused: false,
            speed: 1.0,
            frame_ms: 0.0,
            sim_time: 0.0,
        };
        let size = (args.view.width, args.view.height);
        let mut s = Session {
            args,
            run,
            stage,
            panel,
            size,
            setup,
            drag: None,
            cursor: (0.0, 0.0),
            script,
            script_next: 0,
            script_origin: (0.0, 0.0),
            frame_times: Vec::new(),
        };
        s.sync_human();
        Ok(s)
    }

    /// A fresh loop of the current scene; `keep` keeps the controllers (and what they
    /// learned), else new ones are built for the panel's choice (without pre-training).
    fn rebuild(&mut self, keep: bool) -> Result<(), CliError> {
        let (assets, current) = self.setup.panda().map(|(a, s)| (a.to_path_buf(), s.name.clone()))?;
        let scene = PandaScene::load(&assets, &self.panel.scene).map_err(|e| CliError::usage(format!("scene: {e}")))?;
        let look = look_of(&assets, &scene, self.args.view.mesh_root.as_deref()).map_err(CliError::usage)?;
        let camera = self.stage.camera;
        let controllers = if keep && scene.name == current {
            // The old loop is replaced below; its controllers move to the new one.
            std::mem::take(self.stage.run.controllers_owner_mut())
        } else {
            let mut run = self.run.clone();
            run.scene = self.panel.scene.clone();
            run.pretrain_seconds = 0.0;
            if self.panel.controller == FMU_CONTROLLER {
                run.controller = "qlmpvic".into();
            } else {
                run.controller = self.panel.controller.clone();
                run.controller_fmu = None;
                if run.controller != "qlmpvic" {
                    run.weights = None;
                }
            }
            let setup = prepare(&run, &ProgressBar::hidden(), true, None)?;
            if scene.name != current {
                // Another scene brings its own operator's gains.
                (self.panel.stiffness, self.panel.damping) = (setup.opts.subject.stiffness, setup.opts.subject.damping);
            }
            setup.controllers
        };
        // The scene's own operator (its intrinsic share; the gains are the panel's, below).
        let opts = RunOptions { subject: scene.task_subject(Subject::default()), ..self.setup.opts.clone() };
        let mut stage = Stage::new(&assets, &scene, &opts, controllers, look).map_err(panda_failed)?;
        stage.without_inset();
        if scene.name == current {
            stage.camera = camera;
        }
        // The window's input state is bound to the HUD's egui context: keep it.
        stage.hud.set_context(self.stage.hud.context().clone());
        self.setup.plant = Plant::Panda { assets, scene };
        self.stage = stage;
        self.drag = None;
        self.stage.run.set_human_gains(self.panel.stiffness, self.panel.damping);
        for c in self.stage.run.controllers_mut() {
            c.set_learning(self.panel.learning);
        }
        self.sync_human();
        Ok(())
    }

    /// Applies one change from the panel (or its key).
    pub fn apply(&mut self, c: Change) -> Result<(), CliError> {
        match c {
            Change::Scene(s) => {
                self.panel.scene = s;
                self.rebuild(false)?;
            }
            Change::Controller(name) => {
                self.panel.controller = name;
                self.rebuild(false)?;
            }
            Change::MouseMode(on) => {
                self.panel.mouse_mode = on;
                self.drag = None;
                self.sync_human();
            }
            Change::Subject { stiffness, damping } => {
                (self.panel.stiffness, self.panel.damping) = (stiffness, damping);
                self.stage.run.set_human_gains(stiffness, damping);
            }
            Change::Learning(on) => {
                self.panel.learning = on;
                for c in self.stage.run.controllers_mut() {
                    c.set_learning(on);
                }
            }
            Change::Paused(p) => self.panel.paused = p,
            Change::Reset => self.rebuild(true)?,
            Change::Speed(x) => self.panel.speed = x.clamp(0.25, 4.0),
        }
        Ok(())
    }

    /// Who pushes the hand now: the scripted human, the mouse's spring, or (mouse mode,
    /// not dragging) nobody.
    fn sync_human(&mut self) {
        let input = match (self.panel.mouse_mode, self.drag) {
            (false, _) => HumanInput::Scripted,
            (true, None) => HumanInput::Spring { anchor: self.stage.run.view().tcp, stiffness: 0.0, damping: 0.0, max_force: 0.0 },
            (true, Some(d)) => {
                let anchor = self.cursor_on_plane(d).unwrap_or(d.point);
                HumanInput::Spring {
                    anchor: [anchor.x as f64, anchor.y as f64, anchor.z as f64],
                    stiffness: MOUSE_STIFFNESS,
                    damping: MOUSE_DAMPING,
                    max_force: MOUSE_MAX_FORCE,
                }
            }
        };
        self.stage.run.set_human_input(input);
    }

    fn aspect(&self) -> f32 {
        self.size.0 as f32 / self.size.1.max(1) as f32
    }

    /// Where the hand body is in the world (the TCP if the robot has none).
    fn hand(&self) -> Vec3 {
        let v = self.stage.run.view();
        let p = v.links.iter().find(|(n, _)| n == "panda_hand").map_or(v.tcp, |(_, p)| p.translation.vector.into());
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)
    }

    /// Where the hand is in the window [px], if in front of the camera.
    pub fn hand_on_screen(&self) -> Option<(f64, f64)> {
        let p = self.hand();
        let clip = self.stage.camera.view_proj(self.aspect()) * p.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        Some((((ndc.x + 1.0) * 0.5 * self.size.0 as f32) as f64, ((1.0 - ndc.y) * 0.5 * self.size.1 as f32) as f64))
    }

    /// The cursor's ray intersected with the drag plane.
    fn cursor_on_plane(&self, d: Drag) -> Option<Vec3> {
        let inv = self.stage.camera.view_proj(self.aspect()).inverse();
        let (x, y) = self.cursor;
        let ndc = glam::Vec2::new((2.0 * x / self.size.0 as f64 - 1.0) as f32, (1.0 - 2.0 * y / self.size.1 as f64) as f32);
        let near = inv.project_point3(ndc.extend(0.0));
        let far = inv.project_point3(ndc.extend(1.0));
        let dir = (far - near).normalize();
        let denom = dir.dot(d.normal);
        if denom.abs() < 1e-6 {
            return None;
        }
        let s = (d.point - near).dot(d.normal) / denom;
        (s > 0.0).then(|| near + dir * s)
    }

    /// A left press at the cursor: grabs the hand in mouse mode when near it.
    pub fn press(&mut self) -> bool {
        if !self.panel.mouse_mode {
            return false;
        }
        let Some((hx, hy)) = self.hand_on_screen() else {
            return false;
        };
        if ((hx - self.cursor.0).powi(2) + (hy - self.cursor.1).powi(2)).sqrt() > GRAB_RADIUS_PX {
            return false;
        }
        let point = self.hand();
        let normal = (self.stage.camera.eye() - self.stage.camera.target).normalize();
        // Grabbing at the hand's projection: the plane point is the hand itself.
        self.drag = Some(Drag { point, normal });
        self.sync_human();
        true
    }

    pub fn move_cursor(&mut self, x: f64, y: f64) {
        self.cursor = (x, y);
        if self.drag.is_some() {
            self.sync_human();
        }
    }

    pub fn release(&mut self) {
        self.drag = None;
        self.sync_human();
    }

    pub fn cursor(&self) -> (f64, f64) {
        self.cursor
    }

    /// Whether a drag script drives the mouse (the window's own pointer is then ignored,
    /// so a pointer resting over the window cannot move the scripted drag).
    pub fn scripted(&self) -> bool {
        !self.script.is_empty()
    }

    /// Advances the simulation by `wall_dt` wall seconds times the speed (none when
    /// paused), firing the drag script's entries at their simulated times; the scene
    /// restarts when its run ends.
    pub fn advance(&mut self, wall_dt: f64) -> Result<(), CliError> {
        self.panel.sim_time = self.stage.run.time();
        if self.panel.paused {
            return Ok(());
        }
        let mut target = self.stage.run.time() + wall_dt.clamp(0.0, MAX_FRAME_DT) * self.panel.speed;
        if let Some(e) = self.args.exit_after {
            target = target.min(e);
        }
        while let Some(entry) = self.script.get(self.script_next).copied() {
            if entry.t > target {
                break;
            }
            self.stage.advance_to(entry.t).map_err(panda_failed)?;
            self.fire(entry);
        }
        self.stage.advance_to(target).map_err(panda_failed)?;
        if self.stage.run.done() {
            self.rebuild(true)?;
        }
        self.panel.sim_time = self.stage.run.time();
        Ok(())
    }

    fn fire(&mut self, e: Entry) {
        let first = self.script_next == 0;
        if first {
            self.script_origin = self.hand_on_screen().unwrap_or((0.0, 0.0));
        }
        let (x, y) = match e.at {
            Point::Absolute(x, y) => (x, y),
            Point::FromHand(dx, dy) => (self.script_origin.0 + dx, self.script_origin.1 + dy),
        };
        self.move_cursor(x, y);
        if first {
            self.panel.mouse_mode = true;
            self.press();
        }
        self.script_next += 1;
        if self.script_next == self.script.len() {
            self.release();
        }
    }

    /// Counts a frame of `ms` (the time since the previous one) for run.json.
    pub fn record_frame(&mut self, ms: f64) {
        self.panel.frame_ms = ms;
        self.frame_times.push(ms);
    }

    /// trace.csv and run.json of the loop so far into `--out`.
    pub fn write_outputs(self) -> Result<PathBuf, CliError> {
        let dir = self.run.out.clone();
        crate::output::ensure_dir(&dir)?;
        let (out, controllers) = self.stage.run.finish().map_err(panda_failed)?;
        let mut setup = Setup { controllers, ..self.setup };
        let mut run = self.run.clone();
        run.scene = self.panel.scene.clone();
        let mut json = run_json(&run, &setup, &out);
        json["demo"] = serde_json::json!(true);
        let mut ms = self.frame_times;
        ms.sort_by(f64::total_cmp);
        let at = |q: f64| ms.get(((ms.len() as f64 - 1.0) * q).round() as usize).copied();
        json["frames_shown"] = serde_json::json!(ms.len());
        json["frame_ms_median"] = serde_json::json!(at(0.5));
        json["frame_ms_p95"] = serde_json::json!(at(0.95));
        json["frame_ms_max"] = serde_json::json!(ms.last());
        write_outputs(&run, &mut setup, &out, &json, &dir)?;
        Ok(dir)
    }
}
