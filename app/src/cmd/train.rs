//! `qlmpvic train`: pre-training in simulation, as the paper does before its experiments.
//! Q-LMPVIC learns on a Panda scene (its task repeated for the whole run, one controller
//! per controlled axis) and the weights are written as DIR/<scene>-<axis>.weights, which
//! `run`, `render` and `demo` take with `--weights DIR`; DIR/<scene>-train.json records
//! how they were made (scene, seconds, seed, version, the run's measures).

use std::path::PathBuf;

use clap::Args;

use crate::args::RunArgs;
use crate::output::{progress_bar, write_atomic};
use crate::results::run_json;
use crate::setup::{panda_failed, prepare, save_weights};
use crate::{bounded_f64, CliError};

#[derive(Args, Clone, Debug)]
pub struct TrainArgs {
    /// Scene: lift, sealing-gun, deposition or a scene file (.toml).
    #[arg(long, default_value = "lift")]
    pub scene: String,
    /// Simulated seconds of learning.
    #[arg(long, default_value_t = 300.0, value_parser = bounded_f64(1.0, 1e6))]
    pub seconds: f64,
    /// Seed of the subject, the sensor noise and the networks.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue from the weights in this folder (or file, for a one-axis scene).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Folder with panda/panda.urdf and scenes/ (default: the checkout's assets/).
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// Output folder for the weights.
    #[arg(long, default_value = "weights")]
    pub out: PathBuf,
}

pub fn train(a: TrainArgs) -> Result<(), CliError> {
    let run = RunArgs {
        plant: "panda".into(),
        scene: a.scene.clone(),
        assets: a.assets.clone(),
        seconds: a.seconds,
        seed: a.seed,
        weights: a.weights.clone(),
        save_weights: Some(a.out.clone()),
        out: a.out.clone(),
        ..RunArgs::defaults()
    };
    let bar = progress_bar(a.seconds);
    let mut setup = prepare(&run, &bar, false, Some(&a.out))?;
    setup.opts.repeat_task = true;
    bar.set_message("train");
    let out = setup.plant.simulate(&setup.opts, &mut setup.controllers, &mut |t| bar.set_position(t as u64)).map_err(panda_failed)?;
    bar.finish_and_clear();
    // A one-axis scene given no file name still gets the folder layout (save_weights is
    // the --out folder).
    let files = save_weights(&run, &mut setup)?;
    let mut json = run_json(&run, &setup, &out);
    json["trained"] = serde_json::json!(files.iter().map(|f| f.file_name().map(|n| n.to_string_lossy().to_string())).collect::<Vec<_>>());
    json["command"] = serde_json::json!(format!("qlmpvic train --scene {} --seconds {} --seed {}", a.scene, a.seconds, a.seed));
    let report = a.out.join(format!("{}-train.json", setup.plant.scene_name()));
    write_atomic(&report, serde_json::to_string_pretty(&json).unwrap().as_bytes())?;
    eprintln!(
        "trained {} s on {} (rms force {:.2} N, {} train events) -> {}",
        a.seconds,
        setup.plant.scene_name(),
        out.metrics.rms_force_n,
        json["train_events"],
        files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}
