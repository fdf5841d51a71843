//! Panda scenes as data: assets/scenes/<name>.toml (virtual walls, start, payload,
//! tool, the human's path, the controlled axes, the camera). A bad file is a one-line
//! error naming the file and the key.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use qlmpvic_control::{Interval, QlmpcConfig};

use crate::human::{Subject, Waypoint};
use crate::polyline::Polyline;

pub use super::gear::{GearSpec, ShaftSpec};

/// The TCP's offset along the panda_hand z axis [m] (franka_description, our URDF).
pub const HAND_TCP_Z: f64 = 0.1034;

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Walls {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Walls {
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
    pub fn clamp(&self, p: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|i| p[i].clamp(self.min[i], self.max[i]))
    }
    /// How far `p` is outside the box [m] (0 inside).
    pub fn violation(&self, p: [f64; 3]) -> f64 {
        (0..3).map(|i| (self.min[i] - p[i]).max(p[i] - self.max[i]).max(0.0)).fold(0.0, f64::max)
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Start {
    pub position: [f64; 3],
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    pub mass: f64,
    pub com: [f64; 3],
    /// Whether the gravity compensation knows the payload.
    pub compensated: bool,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tool {
    pub name: String,
    /// The tool's working point (a nozzle's tip) in the panda_hand frame [m]; the
    /// deposition's bead and path error are measured there.
    #[serde(default)]
    pub tip: Option<[f64; 3]>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// Where the TCP goes; absent with `along`.
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// "seam": follow the seam (at the seam's height, the nozzle tip on it) to its end.
    #[serde(default)]
    pub along: Option<String>,
    pub move_time: f64,
    pub dwell: f64,
    /// Open the gripper as this move begins (the gear-assembly's release).
    #[serde(default)]
    pub release: bool,
    /// What the operator does in this move and dwell, for a video's caption.
    #[serde(default)]
    pub caption: Option<String>,
}

/// A work piece: a box whose top surface is centred at `top_centre` [m].
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PanelSpec {
    pub top_centre: [f64; 3],
    pub size: [f64; 3],
}

/// One piece of a seam: a straight line to `line`, or an arc about `centre` to `to`
/// (the shorter way round), in the panel's top plane [m].
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SeamPiece {
    #[serde(default)]
    pub line: Option<[f64; 2]>,
    #[serde(default)]
    pub arc: Option<ArcSpec>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArcSpec {
    pub centre: [f64; 2],
    pub to: [f64; 2],
}

/// The deposition seam on the panel's top surface.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SeamSpec {
    pub start: [f64; 2],
    pub path: Vec<SeamPiece>,
    /// Nozzle height above the surface the human holds [m].
    pub height: f64,
    /// Bead width at `nominal_speed` [m]; the flow is constant, so slower is wider.
    pub bead_width: f64,
    pub nominal_speed: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HumanSpec {
    pub repeat: bool,
    pub waypoints: Vec<WaypointSpec>,
    /// The task's arm stiffness K_h [N/m] and damping D_h [N s/m] before per-subject
    /// variation (a precise task stiffens the arm); the subject defaults otherwise, and
    /// --human-stiffness/--human-damping override both.
    #[serde(default)]
    pub stiffness: Option<f64>,
    #[serde(default)]
    pub damping: Option<f64>,
    /// Share of that impedance acting without the reaction delay
    /// (`human::Subject::intrinsic_share`: a stiffened arm's co-contraction); the
    /// subject's default (0, all delayed) if absent.
    #[serde(default)]
    pub intrinsic_share: Option<f64>,
    /// The most force the operator applies [N] (on a delicate tool); unlimited if absent.
    #[serde(default)]
    pub max_force: Option<f64>,
    /// The operator's visual correction time constant [s] (`human::Aim`, offset capped at
    /// 5 cm) for a precise task; none if absent.
    #[serde(default)]
    pub aim_time: Option<f64>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Controlled translational axes: "x", "y", "z".
    pub axes: Vec<String>,
}

/// `[defaults]` of a use-case: how long a render shows it and how long the controller
/// learns the task first, unless the command line says otherwise.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunDefaults {
    /// Simulated seconds of the measured run [s].
    pub seconds: f64,
    /// Simulated seconds of pre-training on the task before it [s].
    pub pretrain_seconds: f64,
}

/// A view of the scene: `[[camera]]`, the first the wide shot, a second one the close shot
/// of the task (a render's inset; the window switches between them).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// What the shot shows, for its label ("wide", "close").
    #[serde(default)]
    pub name: Option<String>,
    pub eye: [f64; 3],
    pub target: [f64; 3],
    pub fov_deg: f64,
}

/// `[camera]` (one) or `[[camera]]` (several).
fn one_or_more_cameras<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<Camera>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Cameras {
        One(Camera),
        More(Vec<Camera>),
    }
    match Cameras::deserialize(d)? {
        Cameras::One(c) => Ok(vec![c]),
        Cameras::More(v) if !v.is_empty() => Ok(v),
        Cameras::More(_) => Err(serde::de::Error::custom("camera: at least one [[camera]]")),
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PandaScene {
    pub name: String,
    pub description: String,
    pub walls: Walls,
    pub start: Start,
    pub payload: Payload,
    pub tool: Tool,
    pub human: HumanSpec,
    pub controller: ControllerSpec,
    #[serde(rename = "camera", deserialize_with = "one_or_more_cameras")]
    pub cameras: Vec<Camera>,
    #[serde(default)]
    pub defaults: Option<RunDefaults>,
    #[serde(default)]
    pub panel: Option<PanelSpec>,
    #[serde(default)]
    pub seam: Option<SeamSpec>,
    /// The gear the hand holds and the shaft it goes onto (gear-assembly).
    #[serde(default)]
    pub gear: Option<GearSpec>,
    #[serde(default)]
    pub shaft: Option<ShaftSpec>,
}

/// Every number of a scene is finite: NaN or inf anywhere is an error naming the key.
fn finite_numbers(v: &toml::Value, key: &str) -> Result<(), String> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Err(format!("{key}: {f} is not a finite number")),
        toml::Value::Table(t) => t.iter().try_for_each(|(k, v)| finite_numbers(v, &if key.is_empty() { k.clone() } else { format!("{key}.{k}") })),
        toml::Value::Array(a) => a.iter().enumerate().try_for_each(|(i, v)| finite_numbers(v, &format!("{key}[{i}]"))),
        _ => Ok(()),
    }
}

impl PandaScene {
    pub const NAMES: [&'static str; 4] = ["lift", "sealing-gun", "deposition", "gear-assembly"];

    /// The file of a built-in scene.
    pub fn path_of(assets: &Path, name: &str) -> PathBuf {
        assets.join("scenes").join(format!("{name}.toml"))
    }

    /// A built-in scene by name, or a scene file by path.
    pub fn load(assets: &Path, name_or_path: &str) -> Result<Self, String> {
        let p = Path::new(name_or_path);
        let path = if p.extension().is_some_and(|e| e == "toml") { p.to_path_buf() } else { Self::path_of(assets, name_or_path) };
        if !path.is_file() && !Self::NAMES.contains(&name_or_path) && p.extension().is_none() {
            return Err(format!("unknown scene '{name_or_path}' (known: {}, or a .toml file)", Self::NAMES.join(", ")));
        }
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and checks a scene; the error names the key.
    pub fn parse(text: &str) -> Result<Self, String> {
        if let Ok(value) = text.parse::<toml::Table>() {
            finite_numbers(&toml::Value::Table(value), "")?;
        }
        let scene: PandaScene = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].lines().count().max(1));
            let msg = e.message().lines().next().unwrap_or("invalid TOML").to_string();
            match line {
                Some(l) => format!("line {l}: {msg}"),
                None => msg,
            }
        })?;
        scene.check()?;
        Ok(scene)
    }

    fn check(&self) -> Result<(), String> {
        let w = &self.walls;
        if !(0..3).all(|i| w.min[i] < w.max[i] && w.min[i].is_finite() && w.max[i].is_finite()) {
            return Err("walls: every `min` must be below its `max`".into());
        }
        if !w.contains(self.start.position) {
            return Err(format!("start.position {:?} is outside the walls", self.start.position));
        }
        if !(self.payload.mass >= 0.0 && self.payload.mass < 20.0) {
            return Err(format!("payload.mass {} is outside [0, 20) kg", self.payload.mass));
        }
        if self.human.waypoints.is_empty() {
            return Err("human.waypoints is empty".into());
        }
        if self.human.stiffness.is_some_and(|k| !(k > 0.0 && k < 1e5)) || self.human.damping.is_some_and(|d| !(d >= 0.0 && d < 1e4)) {
            return Err("human.stiffness must be in (0, 1e5) N/m and human.damping in [0, 1e4) N s/m".into());
        }
        if self.human.intrinsic_share.is_some_and(|s| !(0.0..=1.0).contains(&s)) {
            return Err(format!("human.intrinsic_share {} is outside [0, 1]", self.human.intrinsic_share.unwrap_or(f64::NAN)));
        }
        let seam_path = self.seam.as_ref().map(|_| self.seam_polyline()).transpose()?;
        if seam_path.is_some() && self.panel.is_none() {
            return Err("seam: a seam needs a [panel]".into());
        }
        if seam_path.is_some() && self.tool.tip.is_none() {
            return Err("seam: a seam needs tool.tip (the nozzle's tip in the hand frame)".into());
        }
        for (i, wp) in self.human.waypoints.iter().enumerate() {
            if !(wp.move_time > 0.0) || !(wp.dwell >= 0.0) {
                return Err(format!("human.waypoints[{i}]: move_time must be > 0 and dwell >= 0"));
            }
            match (&wp.position, wp.along.as_deref()) {
                (Some(p), None) if !w.contains(*p) => return Err(format!("human.waypoints[{i}].position {p:?} is outside the walls")),
                (Some(_), None) => {}
                (None, Some("seam")) if seam_path.is_none() => return Err(format!("human.waypoints[{i}].along: the scene has no [seam]")),
                (None, Some("seam")) => {
                    let tcp_path = self.seam_tcp_path(self.tip_below_tcp())?;
                    let start = tcp_path.start();
                    let before = if i == 0 { Some(self.start.position) } else { self.human.waypoints[i - 1].position };
                    let gap = before.map_or(f64::INFINITY, |b| (0..3).map(|k| (b[k] - start[k]).powi(2)).sum::<f64>().sqrt());
                    if gap > 0.01 {
                        return Err(format!(
                            "human.waypoints[{i}]: the seam starts (TCP {start:.3?}) {gap:.3} m from the waypoint before; put that waypoint there"
                        ));
                    }
                    for p in tcp_path.points() {
                        if !w.contains(*p) {
                            return Err(format!("seam: the TCP path passes {p:.3?}, outside the walls"));
                        }
                    }
                }
                (None, Some(other)) => return Err(format!("human.waypoints[{i}].along: unknown path '{other}' (seam)")),
                (None, None) => return Err(format!("human.waypoints[{i}]: needs `position` or `along`")),
                (Some(_), Some(_)) => return Err(format!("human.waypoints[{i}]: `position` and `along` exclude each other")),
            }
        }
        match (&self.gear, &self.shaft) {
            (Some(g), Some(s)) => g.check(s)?,
            (None, None) => {}
            _ => return Err("gear and shaft: a [gear] needs a [shaft] and a [shaft] a [gear]".into()),
        }
        let releases = self.human.waypoints.iter().filter(|w| w.release).count();
        if releases > 1 || (releases == 1 && self.gear.is_none()) {
            return Err("human.waypoints: `release` opens the gripper on a [gear], once".into());
        }
        let axes = self.axis_indices()?;
        if axes.is_empty() {
            return Err("controller.axes is empty".into());
        }
        for (i, c) in self.cameras.iter().enumerate() {
            if !(c.fov_deg > 1.0 && c.fov_deg < 170.0) {
                return Err(format!("camera[{i}].fov_deg {} is outside (1, 170)", c.fov_deg));
            }
        }
        super::plausible::check(self)
    }

    /// Indices 0-2 of the controlled axes.
    pub fn axis_indices(&self) -> Result<Vec<usize>, String> {
        let mut out = Vec::new();
        for a in &self.controller.axes {
            let i = match a.as_str() {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                other => return Err(format!("controller.axes: unknown axis '{other}' (x, y, z)")),
            };
            if out.contains(&i) {
                return Err(format!("controller.axes: '{a}' twice"));
            }
            out.push(i);
        }
        Ok(out)
    }

    /// The seam on the panel's top surface (world frame), arcs sampled every 5 mm.
    pub fn seam_polyline(&self) -> Result<Polyline, String> {
        let seam = self.seam.as_ref().ok_or("the scene has no [seam]")?;
        let z = self.panel.as_ref().map_or(0.0, |p| p.top_centre[2]);
        if seam.path.is_empty() {
            return Err("seam.path is empty".into());
        }
        if !(seam.height >= 0.0 && seam.height < 0.05) || !(seam.bead_width > 0.0 && seam.bead_width < 0.05) || !(seam.nominal_speed > 0.0) {
            return Err("seam: height in [0, 0.05) m, bead_width in (0, 0.05) m and nominal_speed > 0 m/s".into());
        }
        let mut pts = vec![[seam.start[0], seam.start[1], z]];
        for (i, piece) in seam.path.iter().enumerate() {
            let at = *pts.last().unwrap();
            match (&piece.line, &piece.arc) {
                (Some(to), None) => pts.push([to[0], to[1], z]),
                (None, Some(arc)) => {
                    let (c, to) = (arc.centre, arc.to);
                    let (r0, r1) = ((at[0] - c[0]).hypot(at[1] - c[1]), (to[0] - c[0]).hypot(to[1] - c[1]));
                    if !(r0 > 1e-3) || (r0 - r1).abs() > 1e-3 {
                        return Err(format!(
                            "seam.path[{i}].arc: the start and `to` must be at the same radius (> 1 mm) from `centre` ({r0:.4} and {r1:.4} m)"
                        ));
                    }
                    let a0 = (at[1] - c[1]).atan2(at[0] - c[0]);
                    let mut da = (to[1] - c[1]).atan2(to[0] - c[0]) - a0;
                    while da > std::f64::consts::PI {
                        da -= std::f64::consts::TAU;
                    }
                    while da < -std::f64::consts::PI {
                        da += std::f64::consts::TAU;
                    }
                    let n = ((r0 * da.abs()) / 0.005).ceil().max(2.0) as usize;
                    for k in 1..=n {
                        let a = a0 + da * k as f64 / n as f64;
                        pts.push([c[0] + r0 * a.cos(), c[1] + r0 * a.sin(), z]);
                    }
                }
                _ => return Err(format!("seam.path[{i}]: exactly one of `line` and `arc`")),
            }
        }
        Polyline::new(pts).map_err(|e| format!("seam.path: {e}"))
    }

    /// The TCP's path while the nozzle tip follows the seam at its height (the tool
    /// pointing straight down, as the scenes hold it).
    pub fn seam_tcp_path(&self, tip_below_tcp: f64) -> Result<Polyline, String> {
        let h = self.seam.as_ref().map_or(0.0, |s| s.height);
        Ok(self.seam_polyline()?.shifted([0.0, 0.0, h + tip_below_tcp]))
    }

    /// The human's waypoints; a seam move follows `seam_tcp_path(tip_below_tcp)`.
    pub fn waypoints_with(&self, tip_below_tcp: f64) -> Vec<Waypoint> {
        let via = self.seam.as_ref().and_then(|_| self.seam_tcp_path(tip_below_tcp).ok()).map(Arc::new);
        self.human
            .waypoints
            .iter()
            .map(|w| match (w.position, &via) {
                (Some(p), _) => Waypoint::new(p, w.move_time, w.dwell),
                (None, Some(v)) => Waypoint { position: v.end(), move_time: w.move_time, dwell: w.dwell, via: Some(v.clone()) },
                (None, None) => Waypoint::new(self.start.position, w.move_time, w.dwell),
            })
            .collect()
    }

    /// How far below the TCP the tool's tip is when the tool points down [m] (the
    /// Panda's TCP is `HAND_TCP_Z` along the hand's z axis).
    pub fn tip_below_tcp(&self) -> f64 {
        self.tool.tip.map_or(0.0, |t| t[2] - HAND_TCP_Z)
    }

    /// The controller configuration of each controlled axis (`axis_indices` order): the
    /// scene's walls bound the setpoint, and each axis's networks have their own seed,
    /// `seed + 1000 k` for the k-th axis; the rest is `base`.
    pub fn axis_configs(&self, base: &QlmpcConfig, seed: u64) -> Result<Vec<QlmpcConfig>, String> {
        let w = &self.walls;
        Ok(self
            .axis_indices()?
            .into_iter()
            .enumerate()
            .map(|(k, i)| QlmpcConfig { setpoint_bounds: Interval::new(w.min[i], w.max[i]), seed: seed.wrapping_add(1000 * k as u64), ..base.clone() })
            .collect())
    }

    /// `base` with the task's arm stiffness, damping and intrinsic share where the scene
    /// sets them.
    pub fn task_subject(&self, base: Subject) -> Subject {
        Subject {
            stiffness: self.human.stiffness.unwrap_or(base.stiffness),
            damping: self.human.damping.unwrap_or(base.damping),
            intrinsic_share: self.human.intrinsic_share.unwrap_or(base.intrinsic_share),
            ..base
        }
    }

    /// Index of the waypoint whose move opens the gripper.
    pub fn release_waypoint(&self) -> Option<usize> {
        self.human.waypoints.iter().position(|w| w.release)
    }

    /// The human's waypoints for a scene without a seam.
    pub fn waypoints(&self) -> Vec<Waypoint> {
        self.waypoints_with(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assets() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    #[test]
    fn the_scenes_load() {
        let lift = PandaScene::load(&assets(), "lift").unwrap();
        assert_eq!((lift.walls.min[2], lift.walls.max[2]), (0.3, 0.7));
        assert_eq!(lift.axis_indices().unwrap(), vec![2]);
        let gun = PandaScene::load(&assets(), "sealing-gun").unwrap();
        assert_eq!(gun.payload.mass, 2.5);
        assert!(!gun.payload.compensated);
        let dep = PandaScene::load(&assets(), "deposition").unwrap();
        assert_eq!(dep.axis_indices().unwrap(), vec![0, 1, 2]);
        let seam = dep.seam_polyline().unwrap();
        // 16 cm, a quarter arc of 8 cm radius, 14 cm.
        let expect = 0.16 + 0.25 * std::f64::consts::TAU * 0.08 + 0.14;
        assert!((seam.length() - expect).abs() < 1e-3, "{} vs {expect}", seam.length());
        let tcp = dep.seam_tcp_path(dep.tip_below_tcp()).unwrap();
        assert!((tcp.start()[2] - (0.10 + 0.003 + 0.32 - HAND_TCP_Z)).abs() < 1e-12);
        assert!(dep.waypoints_with(dep.tip_below_tcp())[1].via.is_some());
        let gear = PandaScene::load(&assets(), "gear-assembly").unwrap();
        assert_eq!(gear.release_waypoint(), Some(2));
        assert_eq!(gear.gear.as_ref().unwrap().teeth, 20);
    }

    #[test]
    fn bad_scenes_name_the_key() {
        let good = std::fs::read_to_string(PandaScene::path_of(&assets(), "lift")).unwrap();
        let bad = |from: &str, to: &str| PandaScene::parse(&good.replacen(from, to, 1)).unwrap_err();
        assert!(bad("[walls]", "[wall]").contains("wall"), "{}", bad("[walls]", "[wall]"));
        assert!(bad("mass = 0.0", "mass = \"heavy\"").contains("line"), "{}", bad("mass = 0.0", "mass = \"heavy\""));
        assert!(bad("axes = [\"z\"]", "axes = [\"w\"]").contains("controller.axes"));
        assert!(bad("position = [0.40, 0.0, 0.32]", "position = [0.40, 0.0, 0.9]").contains("start.position"));
        assert!(bad("move_time = 2.5", "move_time = 0.0").contains("human.waypoints[0]"));
        let dep = std::fs::read_to_string(PandaScene::path_of(&assets(), "deposition")).unwrap();
        let bad_dep = |from: &str, to: &str| {
            assert!(dep.contains(from), "{from}");
            PandaScene::parse(&dep.replacen(from, to, 1)).unwrap_err()
        };
        let empty = bad_dep(
            "path = [\n  { line = [0.40, 0.02] },\n  { arc = { centre = [0.48, 0.02], to = [0.48, 0.10] } },\n  { line = [0.62, 0.10] },\n]",
            "path = []",
        );
        assert!(empty.contains("seam.path is empty"), "{empty}");
        let e = bad_dep("to = [0.48, 0.10]", "to = [0.48, 0.12]");
        assert!(e.contains("seam.path[1].arc") && e.contains("same radius"), "{e}");
        let e = bad_dep("intrinsic_share = 0.6", "intrinsic_share = 1.5");
        assert!(e.contains("human.intrinsic_share 1.5"), "{e}");
        let e = bad_dep("tip = [0.0, 0.0, 0.32]", "");
        assert!(e.contains("tool.tip"), "{e}");
        let e = bad_dep("position = [0.40, -0.14, 0.3196]", "position = [0.40, -0.10, 0.3196]");
        assert!(e.contains("human.waypoints[1]") && e.contains("seam starts"), "{e}");
        let gear = std::fs::read_to_string(PandaScene::path_of(&assets(), "gear-assembly")).unwrap();
        let e = PandaScene::parse(&gear.replacen("bore_diameter = 0.020", "bore_diameter = 0.018", 1)).unwrap_err();
        assert!(e.contains("gear.bore_diameter") && e.contains("shaft.diameter"), "{e}");
        let e = PandaScene::parse(&gear.replacen("[shaft]", "[shaft_]", 1)).unwrap_err();
        assert!(e.contains("shaft"), "{e}");
        let e = PandaScene::parse(&good.replacen("move_time = 2.5", "move_time = 2.5, release = true", 1)).unwrap_err();
        assert!(e.contains("release"), "{e}");
        let e = PandaScene::parse(&good.replacen("{ position = [0.40, 0.0, 0.68]", "{ along = \"seam\"", 1)).unwrap_err();
        assert!(e.contains("no [seam]"), "{e}");
        let e = PandaScene::load(&assets(), "nope").unwrap_err();
        assert!(e.contains("unknown scene 'nope'"), "{e}");
    }
}
