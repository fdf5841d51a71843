//! Reading a scene file: TOML to [`PandaScene`], then the checks (every number finite,
//! the parts consistent, then [`super::plausible`]); an error names the file and the key.

use std::path::{Path, PathBuf};

use super::scene::PandaScene;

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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::scene::*;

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
        // The task's setpoint rate limit reaches every axis's controller; the lift keeps the default's.
        let rate = |s: &PandaScene| s.axis_configs(&Default::default(), 1).unwrap().iter().map(|c| c.base.setpoint_rate_limit).collect::<Vec<_>>();
        assert_eq!(rate(&dep), vec![0.05; 3]);
        assert_eq!(rate(&lift), vec![qlmpvic_control::ControllerConfig::default().setpoint_rate_limit]);
        // The deposition keeps the paper's damping range for the learner and its floor; the lift the default's.
        let range =
            |s: &PandaScene| s.axis_configs(&Default::default(), 1).unwrap().iter().map(|c| (c.learned_damping().hi, c.floor_cap())).collect::<Vec<_>>();
        assert_eq!(range(&dep), vec![(5.0, 5.0); 3]);
        assert_eq!(range(&lift), vec![(1.5, 1.5)]);
        // The use-cases search 2 CEM iterations; the lift the paper's 4.
        let iterations = |s: &PandaScene| s.axis_configs(&Default::default(), 1).unwrap().iter().map(|c| c.cem.iterations).collect::<Vec<_>>();
        assert_eq!(iterations(&dep), vec![2; 3]);
        assert_eq!(iterations(&lift), vec![4]);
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
        assert!(bad("axes = [\"z\"]", "axes = [\"z\"]\nsetpoint_rate_limit = -0.05").contains("controller.setpoint_rate_limit"));
        assert!(bad("axes = [\"z\"]", "axes = [\"z\"]\nlearned_damping_max = 0.05").contains("controller.learned_damping_max"));
        assert!(bad("axes = [\"z\"]", "axes = [\"z\"]\ncem_iterations = 0").contains("controller.cem_iterations"));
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
