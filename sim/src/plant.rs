//! One interface over the two plants: the 1-DoF lab of the paper's section 2.2
//! ([`crate::lab`]) and the rapier Panda ([`crate::panda`]). Both run from the same
//! [`RunOptions`], give back the same [`RunOutput`] and run the paper's protocol the same
//! way ([`Plant::pretrain_then_run`]): learning with another subject of the population
//! (seed [`pretrain_seed`]), then the measured run.

use std::path::{Path, PathBuf};

use qlmpvic_control::{HighLevelController, Interval, QlmpcConfig};

use crate::human::{pretrain_seed, Subject};
use crate::lab::{self, LabScene};
use crate::panda::scene::PandaScene;
pub use crate::run::{ArmSample, RunOptions, RunOutput};

/// The plants by name (`--plant`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantKind {
    Lab,
    Panda,
}

impl PlantKind {
    pub const ALL: [PlantKind; 2] = [PlantKind::Lab, PlantKind::Panda];

    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Lab => "lab",
            PlantKind::Panda => "panda",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// A loaded plant: what every run on it shares.
#[derive(Clone, Debug)]
pub enum Plant {
    Lab(LabScene),
    Panda { assets: PathBuf, scene: PandaScene },
}

impl Plant {
    /// The lab with the scene named `scene`.
    pub fn lab(scene: &str) -> Result<Self, String> {
        LabScene::by_name(scene).map(Plant::Lab)
    }

    /// The Panda from `assets` (panda/panda.urdf, scenes/) with the scene `scene` (a name
    /// or a .toml file).
    pub fn panda(assets: &Path, scene: &str) -> Result<Self, String> {
        Ok(Plant::Panda { assets: assets.to_path_buf(), scene: PandaScene::load(assets, scene)? })
    }

    pub fn kind(&self) -> PlantKind {
        match self {
            Plant::Lab(_) => PlantKind::Lab,
            Plant::Panda { .. } => PlantKind::Panda,
        }
    }

    pub fn scene_name(&self) -> &str {
        match self {
            Plant::Lab(s) => &s.name,
            Plant::Panda { scene, .. } => &scene.name,
        }
    }

    /// The controlled axes' names (the lab's one axis is `x`).
    pub fn axes(&self) -> Vec<String> {
        match self {
            Plant::Lab(_) => vec!["x".into()],
            Plant::Panda { scene, .. } => scene.controller.axes.clone(),
        }
    }

    /// The walls along the first controlled axis.
    pub fn walls(&self) -> Interval {
        match self {
            Plant::Lab(s) => s.walls,
            Plant::Panda { scene, .. } => {
                let i = scene.axis_indices().map(|a| a[0]).unwrap_or(2);
                Interval::new(scene.walls.min[i], scene.walls.max[i])
            }
        }
    }

    /// The scene's operator: the default subject with the task's arm where the scene sets it.
    pub fn operator(&self) -> Subject {
        match self {
            Plant::Lab(_) => Subject::default(),
            Plant::Panda { scene, .. } => scene.task_subject(Subject::default()),
        }
    }

    /// The evaluation subject of `seed`: the wide population (`Subject::population`), or
    /// on a use-case scene that sets the task's arm, a subject drawn around it.
    pub fn draw(&self, seed: u64) -> Subject {
        match self {
            Plant::Panda { scene, .. } if scene.human.stiffness.is_some() || scene.human.intrinsic_share.is_some() => Subject::sample(&self.operator(), seed),
            _ => Subject::population(seed),
        }
    }

    /// One controller configuration per controlled axis: `base` with the axis's walls as
    /// setpoint bounds and its own seed.
    pub fn controller_configs(&self, base: &QlmpcConfig, seed: u64) -> Result<Vec<QlmpcConfig>, String> {
        match self {
            Plant::Lab(s) => Ok(vec![s.controller_config_on(base, seed)]),
            Plant::Panda { scene, .. } => scene.axis_configs(base, seed),
        }
    }

    /// The pre-training before a run with `run`: `seconds` of learning with another subject
    /// (seed `pretrain_seed`), drawn by [`Plant::draw`] when `population`, else `run`'s
    /// subject varied by the other seed; the task repeats for as long as it lasts.
    pub fn pretraining(&self, run: &RunOptions, seconds: f64, population: bool) -> RunOptions {
        let seed = pretrain_seed(run.seed);
        let subject = if population { self.draw(seed) } else { run.subject };
        RunOptions { seconds, seed, subject, repeat_task: true, ..run.clone() }
    }

    /// Runs `controllers` (one per controlled axis) on the plant; `progress` gets the
    /// simulated time now and then.
    pub fn simulate(&self, opts: &RunOptions, controllers: &mut [Box<dyn HighLevelController>], progress: &mut dyn FnMut(f64)) -> Result<RunOutput, String> {
        match self {
            Plant::Lab(scene) => match controllers {
                [c] => Ok(lab::simulate(scene, opts, c.as_mut(), progress)),
                _ => Err(format!("the lab controls one axis but {} controllers were given", controllers.len())),
            },
            Plant::Panda { assets, scene } => crate::panda::closed_loop::simulate(assets, scene, opts, controllers, progress),
        }
    }

    /// The paper's protocol: `pretrain` when given, learning frozen when `freeze`, then the
    /// measured run with `run`. `progress` gets the phase ("pretrain", "run") and the
    /// simulated time since the start of the first.
    pub fn pretrain_then_run(
        &self,
        controllers: &mut [Box<dyn HighLevelController>],
        pretrain: Option<&RunOptions>,
        freeze: bool,
        run: &RunOptions,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<RunOutput, String> {
        let mut base = 0.0;
        if let Some(pre) = pretrain {
            self.simulate(pre, controllers, &mut |t| progress("pretrain", t)).map_err(|e| format!("pre-training: {e}"))?;
            base = pre.seconds;
        }
        if freeze {
            controllers.iter_mut().for_each(|c| c.set_learning(false));
        }
        self.simulate(run, controllers, &mut |t| progress("run", base + t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use qlmpvic_control::ControllerKind;

    fn assets() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    #[test]
    fn both_plants_run_the_protocol_through_one_interface() {
        for plant in [Plant::lab("lift").unwrap(), Plant::panda(&assets(), "lift").unwrap()] {
            let mut c: Vec<Box<dyn HighLevelController>> =
                plant.controller_configs(&QlmpcConfig::default(), 3).unwrap().into_iter().map(|cfg| ControllerKind::Fixed.build(cfg)).collect();
            let run = RunOptions { seconds: 2.0, seed: 3, ..RunOptions::default() };
            let pre = plant.pretraining(&run, 1.0, true);
            assert_eq!((pre.seed, pre.subject), (pretrain_seed(3), plant.draw(pretrain_seed(3))));
            let mut phases = Vec::new();
            let out = plant.pretrain_then_run(&mut c, Some(&pre), true, &run, &mut |p, t| phases.push((p.to_string(), t))).unwrap();
            // 2 s at 6 Hz after 1 s of pre-training: the stats count both.
            assert_eq!(out.stats[0].control_steps, 18, "{}", plant.scene_name());
            assert_eq!(out.trace.len(), 200);
            assert_eq!(out.arm.is_empty(), plant.kind() == PlantKind::Lab);
            assert!(phases.first().is_some_and(|p| p.0 == "pretrain") && phases.last().is_some_and(|p| p.0 == "run" && p.1 >= 1.0));
        }
        let mut two: Vec<Box<dyn HighLevelController>> = (0..2).map(|_| ControllerKind::Fixed.build(QlmpcConfig::default())).collect();
        let err = Plant::lab("lift").unwrap().simulate(&RunOptions::default(), &mut two, &mut |_| {}).unwrap_err();
        assert!(err.contains("one axis"), "{err}");
    }
}
