//! Panda scenes as data: assets/scenes/<name>.toml (virtual walls, start, payload,
//! tool, the human's path, the controlled axes, the camera). A bad file is a one-line
//! error naming the file and the key.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::human::Waypoint;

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
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    pub position: [f64; 3],
    pub move_time: f64,
    pub dwell: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HumanSpec {
    pub repeat: bool,
    pub waypoints: Vec<WaypointSpec>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Controlled translational axes: "x", "y", "z".
    pub axes: Vec<String>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    pub fov_deg: f64,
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
    pub camera: Camera,
}

impl PandaScene {
    pub const NAMES: [&'static str; 2] = ["lift", "sealing-gun"];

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
        for (i, wp) in self.human.waypoints.iter().enumerate() {
            if !(wp.move_time > 0.0) || !(wp.dwell >= 0.0) {
                return Err(format!("human.waypoints[{i}]: move_time must be > 0 and dwell >= 0"));
            }
            if !w.contains(wp.position) {
                return Err(format!("human.waypoints[{i}].position {:?} is outside the walls", wp.position));
            }
        }
        let axes = self.axis_indices()?;
        if axes.is_empty() {
            return Err("controller.axes is empty".into());
        }
        if !(self.camera.fov_deg > 1.0 && self.camera.fov_deg < 170.0) {
            return Err(format!("camera.fov_deg {} is outside (1, 170)", self.camera.fov_deg));
        }
        Ok(())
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

    pub fn waypoints(&self) -> Vec<Waypoint> {
        self.human.waypoints.iter().map(|w| Waypoint { position: w.position, move_time: w.move_time, dwell: w.dwell }).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assets() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    #[test]
    fn the_two_scenes_load() {
        let lift = PandaScene::load(&assets(), "lift").unwrap();
        assert_eq!((lift.walls.min[2], lift.walls.max[2]), (0.3, 0.7));
        assert_eq!(lift.axis_indices().unwrap(), vec![2]);
        let gun = PandaScene::load(&assets(), "sealing-gun").unwrap();
        assert_eq!(gun.payload.mass, 2.5);
        assert!(!gun.payload.compensated);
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
        let e = PandaScene::load(&assets(), "nope").unwrap_err();
        assert!(e.contains("unknown scene 'nope'"), "{e}");
    }
}
