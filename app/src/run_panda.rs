//! `qlmpvic run --plant panda`: the controllers on the rapier Panda, one per controlled
//! axis of the scene, with the same outputs as the lab plus the arm's columns.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use qlmpvic_control::{ControllerStats, HighLevelController, QlmpcConfig};
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::panda::plant::{simulate, PandaOptions, PandaRunOutput};
use qlmpvic_sim::panda::scene::PandaScene;

use crate::output::{ensure_dir, trace_csv, write_atomic};
use crate::run::{build_controller_with, progress_bar, report, summary_json, RunArgs};
use crate::CliError;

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
fn combined(stats: &[ControllerStats]) -> ControllerStats {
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
        c.act_times.merge(&s.act_times);
        c.late_train_events += s.late_train_events;
    }
    c
}

/// What a measured Panda run needs, ready: the scene, its controllers (built, loaded,
/// pre-trained and frozen as `a` says) and the options of the measured run.
pub struct PandaSetup {
    pub assets: PathBuf,
    pub scene: PandaScene,
    pub controllers: Vec<Box<dyn HighLevelController>>,
    pub opts: PandaOptions,
}

/// Builds the controllers (one per controlled axis) and runs the pre-training, showing it
/// on `bar`. `diagnostics`: whether the Q-LMPVIC controllers compute their per-action
/// diagnostics (the demo plots the Lyapunov value; runs and renders read none).
/// `out`: the output folder, created once the scene and weights are checked (a bad
/// argument leaves nothing behind) and before the pre-training (an unwritable folder is
/// found before minutes of work).
pub fn prepare(a: &RunArgs, bar: &ProgressBar, diagnostics: bool, out: Option<&Path>) -> Result<PandaSetup, CliError> {
    let assets = assets_dir(a.assets.as_deref())?;
    let scene = PandaScene::load(&assets, &a.scene).map_err(|e| CliError::usage(format!("--scene: {e}")))?;
    let axes = scene.axis_indices().map_err(|e| CliError::usage(format!("--scene: {e}")))?;
    let names: Vec<&str> = scene.controller.axes.iter().map(|s| s.as_str()).collect();
    let weights = axis_weight_files(a.weights.as_deref(), &scene.name, &names, "--weights")?;
    if let Some(p) = &a.weights {
        if weights.iter().any(|w| w.as_ref().is_some_and(|w| !w.is_file())) {
            let missing: Vec<String> = weights.iter().flatten().filter(|w| !w.is_file()).map(|w| w.display().to_string()).collect();
            return Err(CliError::usage(format!("--weights {}: missing {}", p.display(), missing.join(", "))));
        }
    }
    // Each axis its own networks (seeds differ per axis). Diagnostics cost a model rollout
    // per action (QlmpcConfig::diagnostics).
    let base = QlmpcConfig { diagnostics, ..QlmpcConfig::default() };
    let configs = scene.axis_configs(&base, a.seed).map_err(|e| CliError::usage(format!("--scene: {e}")))?;
    let mut controllers: Vec<Box<dyn HighLevelController>> = Vec::with_capacity(axes.len());
    for (k, cfg) in configs.into_iter().enumerate() {
        let per_axis = RunArgs { weights: weights[k].clone(), ..a.clone() };
        controllers.push(build_controller_with(&per_axis, cfg)?);
    }
    // The scene's operator; the command line's gains win over the task's.
    let task = scene.task_subject(Subject::default());
    let subject = Subject { stiffness: a.human_stiffness.unwrap_or(task.stiffness), damping: a.human_damping.unwrap_or(task.damping), ..task };
    let (subject, vary_subject) = if a.population { (Subject::population(a.seed), false) } else { (subject, true) };
    let opts =
        PandaOptions { seconds: a.seconds, seed: a.seed, subject, vary_subject, human_force_on_arm: !a.no_human_force_on_arm, ..PandaOptions::default() };
    if let Some(dir) = out {
        ensure_dir(dir)?;
    }
    if a.pretrain_seconds > 0.0 {
        bar.set_message("pretrain");
        let seed = qlmpvic_sim::human::pretrain_seed(a.seed);
        let subject = if a.population { Subject::population(seed) } else { opts.subject };
        let pre = PandaOptions { seconds: a.pretrain_seconds, seed, subject, repeat_task: true, ..opts.clone() };
        simulate(&assets, &scene, &pre, &mut controllers, &mut |t| bar.set_position(t as u64)).map_err(panda_failed)?;
    }
    if a.freeze {
        controllers.iter_mut().for_each(|c| c.set_learning(false));
    }
    Ok(PandaSetup { assets, scene, controllers, opts })
}

pub fn panda_failed(e: String) -> CliError {
    CliError::io(format!("panda: {e}"))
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
pub fn save_weights(a: &RunArgs, setup: &mut PandaSetup) -> Result<Vec<PathBuf>, CliError> {
    let names: Vec<&str> = setup.scene.controller.axes.iter().map(|s| s.as_str()).collect();
    let files = axis_weight_files(a.save_weights.as_deref(), &setup.scene.name, &names, "--save-weights")?;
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

/// run.json of a Panda run: the common fields, the axes and the real-time factor.
pub fn panda_json(a: &RunArgs, setup: &PandaSetup, out: &PandaRunOutput) -> serde_json::Value {
    let st = combined(&out.stats);
    let mut json = summary_json(a, &setup.scene.name, setup.controllers[0].name(), out.sim_seconds, out.wall_seconds, &out.metrics, &st, &out.subject);
    json["axes"] = serde_json::json!(setup.scene.controller.axes);
    json["real_time_factor"] = serde_json::json!(out.sim_seconds / out.wall_seconds.max(1e-9));
    for (name, v) in &out.task {
        json[name.as_str()] = if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
    }
    json
}

/// Saves the weights when asked, writes trace.csv and run.json into `dir`, reports.
pub fn write_panda_outputs(a: &RunArgs, setup: &mut PandaSetup, out: &PandaRunOutput, json: &serde_json::Value, dir: &Path) -> Result<(), CliError> {
    save_weights(a, setup)?;
    write_atomic(&dir.join("trace.csv"), &trace_csv(&out.trace, Some(&out.arm)))?;
    write_atomic(&dir.join("run.json"), serde_json::to_string_pretty(json).unwrap().as_bytes())?;
    let mut shown = a.clone();
    shown.out = dir.to_path_buf();
    report(&shown, &setup.scene.name, setup.controllers[0].name(), &out.metrics, &combined(&out.stats));
    Ok(())
}

pub fn run(a: RunArgs) -> Result<(), CliError> {
    let bar = progress_bar(a.pretrain_seconds + a.seconds);
    let mut setup = prepare(&a, &bar, false, Some(&a.out))?;
    bar.set_message("run");
    let base = a.pretrain_seconds;
    let out = simulate(&setup.assets, &setup.scene, &setup.opts, &mut setup.controllers, &mut |t| bar.set_position((base + t) as u64)).map_err(panda_failed)?;
    bar.finish_and_clear();
    let json = panda_json(&a, &setup, &out);
    write_panda_outputs(&a, &mut setup, &out, &json, &a.out)
}
