//! Panda scenes as data: assets/scenes/<name>.toml (virtual walls, start, payload,
//! tool, the human's path, the controlled axes, the camera). A bad file is a one-line
//! error naming the file and the key.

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
    /// The task's setpoint rate limit [m per control period], for every controller
    /// (`ControllerConfig::setpoint_rate_limit`; `--set` still wins); none: the default.
    #[serde(default)]
    pub setpoint_rate_limit: Option<f64>,
    /// The top of the damping ratios Q-LMPVIC learns to choose, and so of its
    /// supervisor's floor (`QlmpcConfig::learned_damping_max`; `--set` still wins); 5: the
    /// paper's [0.1, 5]; none: the default's 1.5.
    #[serde(default)]
    pub learned_damping_max: Option<f64>,
    /// The CEM's iterations for Q-LMPVIC on this task (`CemConfig::iterations`; `--set`
    /// still wins); none: the paper's 4.
    #[serde(default)]
    pub cem_iterations: Option<usize>,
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

impl PandaScene {
    pub const NAMES: [&'static str; 4] = ["lift", "sealing-gun", "deposition", "gear-assembly"];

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
    /// scene's walls bound the setpoint, its `controller.setpoint_rate_limit`,
    /// `controller.learned_damping_max` and `controller.cem_iterations` (if any) replace
    /// `base`'s, and each axis's networks have their own seed, `seed + 1000 k` for the k-th
    /// axis; the rest is `base`.
    pub fn axis_configs(&self, base: &QlmpcConfig, seed: u64) -> Result<Vec<QlmpcConfig>, String> {
        let w = &self.walls;
        let mut base = base.clone();
        if let Some(r) = self.controller.setpoint_rate_limit {
            base.base.setpoint_rate_limit = r;
        }
        if let Some(d) = self.controller.learned_damping_max {
            base.learned_damping_max = Some(d);
        }
        if let Some(n) = self.controller.cem_iterations {
            base.cem.iterations = n;
        }
        Ok(self
            .axis_indices()?
            .into_iter()
            .enumerate()
            .map(|(k, i)| base.clone().with_setpoint_bounds(Interval::new(w.min[i], w.max[i])).with_seed(seed.wrapping_add(1000 * k as u64)))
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
