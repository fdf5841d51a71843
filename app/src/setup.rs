//! What a command builds from its arguments before it runs: the subject, the controllers
//! (loaded, pre-trained, frozen as asked), the plant and the measured run's options.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use qlmpvic_control::{ControllerKind, ControllerStats, HighLevelController, QlmpcConfig};
use qlmpvic_fmi::master::FmuController;
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::plant::{Plant, PlantKind, RunOptions};

use crate::args::RunArgs;
use crate::output::{ensure_dir, write_atomic};
use crate::CliError;

/// Builds the controller named in `a` on `cfg`, loading weights when asked.
pub fn build_controller_with(a: &RunArgs, cfg: QlmpcConfig) -> Result<Box<dyn HighLevelController>, CliError> {
    let mut cfg = cfg;
    cfg.apply(&a.set).map_err(|e| CliError::usage(format!("--set {e}")))?;
    if let Some(fmu) = &a.controller_fmu {
        if a.save_weights.is_some() {
            return Err(CliError::usage("--save-weights: the weights of an FMU controller stay inside the FMU"));
        }
        let c = FmuController::load(fmu, &cfg, a.weights.as_deref()).map_err(|e| CliError::usage(format!("--controller-fmu {}: {e}", fmu.display())))?;
        return Ok(Box::new(c));
    }
    let kind = ControllerKind::parse(&a.controller)
        .ok_or_else(|| CliError::usage(format!("--controller: unknown controller '{}' (qlmpvic, mbrlc, fixed)", a.controller)))?;
    if kind != ControllerKind::Qlmpvic && (a.weights.is_some() || a.save_weights.is_some()) {
        return Err(CliError::usage("--weights/--save-weights: only the qlmpvic controller has weights files"));
    }
    if kind == ControllerKind::Fixed {
        cfg.base.impedance.damping_ratio = a.fixed_damping_ratio;
        cfg.base.lead_gain = a.fixed_lead_gain;
    }
    let mut c = kind.build(cfg);
    if let Some(p) = &a.weights {
        let bytes = std::fs::read(p).map_err(|e| CliError::usage(format!("--weights {}: {e}", p.display())))?;
        c.load_weights(&bytes).map_err(|e| CliError::usage(format!("--weights {}: {e}", p.display())))?;
    }
    Ok(c)
}

/// The assets folder: --assets, else the checkout's assets/, else ./assets.
pub fn assets_dir(given: Option<&Path>) -> Result<PathBuf, CliError> {
    let dir = match given {
        Some(d) => d.to_path_buf(),
        None => {
            let checkout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
            if checkout.is_dir() {
                checkout
            } else {
                PathBuf::from("assets")
            }
        }
    };
    if !dir.join("panda/panda.urdf").is_file() {
        return Err(CliError::usage(format!("--assets {}: no panda/panda.urdf there", dir.display())));
    }
    Ok(dir)
}

/// Sums the axes' counters, keeps the largest step time.
pub fn combined(stats: &[ControllerStats]) -> ControllerStats {
    let mut c = ControllerStats::default();
    for s in stats {
        c.control_steps += s.control_steps;
        c.train_events += s.train_events;
        c.train_ms_total += s.train_ms_total;
        c.unsafe_input_events += s.unsafe_input_events;
        c.fallback_events += s.fallback_events;
        c.oscillation_events += s.oscillation_events;
        c.wall_brake_events += s.wall_brake_events;
        c.lyapunov_checked += s.lyapunov_checked;
        c.lyapunov_satisfied += s.lyapunov_satisfied;
        c.lyapunov_bound_events += s.lyapunov_bound_events;
        c.act_times.merge(&s.act_times);
        c.late_train_events += s.late_train_events;
    }
    c
}

/// The plant `--plant`, `--scene` and `--assets` name, loaded.
pub fn plant_of(plant: &str, scene: &str, assets: Option<&Path>) -> Result<Plant, CliError> {
    let plant = match PlantKind::parse(plant) {
        Some(PlantKind::Lab) => Plant::lab(scene),
        Some(PlantKind::Panda) => Plant::panda(&assets_dir(assets)?, scene),
        None => return Err(CliError::usage(format!("--plant: unknown plant '{plant}' (lab, panda)"))),
    };
    plant.map_err(|e| CliError::usage(format!("--scene: {e}")))
}

/// What a measured run needs, ready: the plant, its controllers (built, loaded,
/// pre-trained and frozen as `a` says) and the options of the measured run.
pub struct Setup {
    pub plant: Plant,
    pub controllers: Vec<Box<dyn HighLevelController>>,
    pub opts: RunOptions,
}

impl Setup {
    /// The Panda's assets folder and scene (render and demo draw the Panda only).
    pub fn panda(&self) -> Result<(&Path, &PandaScene), CliError> {
        panda_of(&self.plant)
    }
}

/// The Panda plant's assets folder and scene; an error for the lab, which is not drawn.
pub fn panda_of(plant: &Plant) -> Result<(&Path, &PandaScene), CliError> {
    match plant {
        Plant::Panda { assets, scene } => Ok((assets, scene)),
        Plant::Lab(_) => Err(CliError::usage("--plant lab: only the Panda is drawn")),
    }
}

/// Builds the controllers (one per controlled axis) and runs the pre-training, showing it
/// on `bar`. `diagnostics`: whether the Q-LMPVIC controllers compute their per-action
/// diagnostics (a model rollout per action: the lab's run.json and the demo report the
/// Lyapunov quantities; Panda runs and renders skip them).
/// `out`: the output folder, created once the scene and weights are checked (a bad
/// argument leaves nothing behind) and before the pre-training (an unwritable folder is
/// found before minutes of work).
pub fn prepare(a: &RunArgs, bar: &ProgressBar, diagnostics: bool, out: Option<&Path>) -> Result<Setup, CliError> {
    prepare_on(plant_of(&a.plant, &a.scene, a.assets.as_deref())?, a, bar, diagnostics, out)
}

/// [`prepare`] on a plant already loaded (the renderers check its scene's look first).
pub fn prepare_on(plant: Plant, a: &RunArgs, bar: &ProgressBar, diagnostics: bool, out: Option<&Path>) -> Result<Setup, CliError> {
    let axes = plant.axes();
    let names: Vec<&str> = axes.iter().map(|s| s.as_str()).collect();
    let weights = axis_weight_files(a.weights.as_deref(), plant.scene_name(), &names, "--weights")?;
    if let Some(p) = &a.weights {
        if weights.iter().any(|w| w.as_ref().is_some_and(|w| !w.is_file())) {
            let missing: Vec<String> = weights.iter().flatten().filter(|w| !w.is_file()).map(|w| w.display().to_string()).collect();
            return Err(CliError::usage(format!("--weights {}: missing {}", p.display(), missing.join(", "))));
        }
    }
    // Each axis its own networks (seeds differ per axis).
    let base = QlmpcConfig { diagnostics, ..QlmpcConfig::default() };
    let configs = plant.controller_configs(&base, a.seed).map_err(|e| CliError::usage(format!("--scene: {e}")))?;
    let mut controllers: Vec<Box<dyn HighLevelController>> = Vec::with_capacity(axes.len());
    for (k, cfg) in configs.into_iter().enumerate() {
        let per_axis = RunArgs { weights: weights[k].clone(), ..a.clone() };
        controllers.push(build_controller_with(&per_axis, cfg)?);
    }
    // The scene's operator; the command line's gains win over the task's.
    let task = plant.operator();
    let subject = Subject { stiffness: a.human_stiffness.unwrap_or(task.stiffness), damping: a.human_damping.unwrap_or(task.damping), ..task };
    let (subject, vary_subject) = if a.population { (plant.draw(a.seed), false) } else { (subject, true) };
    let opts = RunOptions { seconds: a.seconds, seed: a.seed, subject, vary_subject, human_force_on_arm: !a.no_human_force_on_arm, ..RunOptions::default() };
    if let Some(dir) = out {
        ensure_dir(dir)?;
    }
    if a.pretrain_seconds > 0.0 {
        bar.set_message("pretrain");
        let pre = plant.pretraining(&opts, a.pretrain_seconds, a.population);
        plant.simulate(&pre, &mut controllers, &mut |t| bar.set_position(t as u64)).map_err(|e| plant_failed(&plant, e))?;
    }
    if a.freeze {
        controllers.iter_mut().for_each(|c| c.set_learning(false));
    }
    Ok(Setup { plant, controllers, opts })
}

pub fn panda_failed(e: String) -> CliError {
    CliError::io(format!("panda: {e}"))
}

/// A run on `plant` that stopped with `e`.
pub fn plant_failed(plant: &Plant, e: String) -> CliError {
    CliError::io(format!("{}: {e}", plant.kind().name()))
}

/// The weights file of each controlled axis: `path` itself for a one-axis scene given a
/// file, else `path/<scene>-<axis>.weights` (the folder `qlmpvic train` writes).
pub fn axis_weight_files(path: Option<&Path>, scene: &str, axes: &[&str], arg: &str) -> Result<Vec<Option<PathBuf>>, CliError> {
    let Some(p) = path else {
        return Ok(vec![None; axes.len()]);
    };
    if p.is_dir() || (axes.len() > 1 && p.extension().is_none()) {
        return Ok(axes.iter().map(|ax| Some(p.join(format!("{scene}-{ax}.weights")))).collect());
    }
    if axes.len() > 1 {
        return Err(CliError::usage(format!(
            "{arg} {}: the scene controls {} axes; give a folder (one <scene>-<axis>.weights per axis)",
            p.display(),
            axes.join(", ")
        )));
    }
    Ok(vec![Some(p.to_path_buf())])
}

/// Saves each axis's learned weights where `--save-weights` says (a file for one axis,
/// a folder of <scene>-<axis>.weights otherwise); returns the files written.
pub fn save_weights(a: &RunArgs, setup: &mut Setup) -> Result<Vec<PathBuf>, CliError> {
    let axes = setup.plant.axes();
    let names: Vec<&str> = axes.iter().map(|s| s.as_str()).collect();
    let files = axis_weight_files(a.save_weights.as_deref(), setup.plant.scene_name(), &names, "--save-weights")?;
    let mut written = Vec::new();
    for (c, f) in setup.controllers.iter_mut().zip(files) {
        let Some(f) = f else { continue };
        if let Some(dir) = f.parent().filter(|d| !d.as_os_str().is_empty()) {
            ensure_dir(dir)?;
        }
        write_atomic(&f, &c.weights_for(&f).unwrap_or_default())?;
        written.push(f);
    }
    Ok(written)
}
