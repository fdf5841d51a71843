//! `qlmpvic run`: one controller on one plant, written to run.json and trace.csv.

use std::path::PathBuf;

use clap::Args;
use qlmpvic_control::ControllerKind;
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
use qlmpvic_sim::panda::plant::simulate;

use crate::output::{ensure_dir, panda_json, progress_bar, report, summary_json, trace_csv, write_atomic, write_panda_outputs};
use crate::setup::{build_controller, panda_failed, prepare, subject_of};
use crate::{bounded_f64, CliError};

/// The plants a run can use (`--plant`).
pub const PLANTS: [&str; 2] = ["lab", "panda"];

#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// Plant: `panda` (the Franka Emika Panda in rapier, 1 kHz admittance and IK) or
    /// `lab` (the 1-DoF pHRC model of the paper's section 2.2).
    #[arg(long, default_value = "panda", value_parser = PLANTS)]
    pub plant: String,
    /// Scene: `lift` (the paper's scenario i); on the panda also `sealing-gun`
    /// (scenario ii), the use-cases `deposition` and `gear-assembly`, or a scene file
    /// (.toml, see assets/scenes/).
    #[arg(long, default_value = "lift")]
    pub scene: String,
    /// Panda: do not apply the human's force to the hand body in rapier (it then only
    /// reaches the controller through the force sensor).
    #[arg(long)]
    pub no_human_force_on_arm: bool,
    /// Folder with panda/panda.urdf and scenes/ (default: the checkout's assets/).
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// High-level controller: qlmpvic, mbrlc or fixed.
    #[arg(long, default_value = "qlmpvic", value_parser = ControllerKind::ALL.map(ControllerKind::name))]
    pub controller: String,
    /// Damping ratio of `--controller fixed`.
    #[arg(long, default_value_t = 0.7, value_parser = bounded_f64(0.1, 5.0))]
    pub fixed_damping_ratio: f64,
    /// Lead gain G of `--controller fixed`'s setpoint law x_d = x + G f_h / K.
    #[arg(long, default_value_t = 0.1, value_parser = bounded_f64(0.0, 2.0))]
    pub fixed_lead_gain: f64,
    /// Simulated seconds of the measured run.
    #[arg(long, default_value_t = 60.0, value_parser = bounded_f64(0.001, 1e6))]
    pub seconds: f64,
    /// Seed of the subject, the sensor noise and the controller's networks.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Human arm stiffness K_h before per-subject variation [N/m].
    #[arg(long, value_parser = bounded_f64(1.0, 1e5))]
    pub human_stiffness: Option<f64>,
    /// Human arm damping D_h before per-subject variation [N s/m].
    #[arg(long, value_parser = bounded_f64(0.0, 1e4))]
    pub human_damping: Option<f64>,
    /// Draw the subject from the wide evaluation population of `--seed`
    /// (`Subject::population`, what `compare` uses) instead of around the defaults;
    /// --human-stiffness and --human-damping then do not apply.
    #[arg(long, conflicts_with_all = ["human_stiffness", "human_damping"])]
    pub population: bool,
    /// Controller parameters NAME=VALUE (QlmpcConfig's field names, e.g.
    /// setpoint_rate_limit=0.04); repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Seconds of learning with another subject before the measured run.
    #[arg(long, default_value_t = 0.0, value_parser = bounded_f64(0.0, 1e6))]
    pub pretrain_seconds: f64,
    /// Use the controller inside this FMU (qlmpvic.fmu or qlmpvic-fmi3.fmu from
    /// `qlmpvic fmu`) through its C API, instead of --controller.
    #[arg(long, conflicts_with = "controller")]
    pub controller_fmu: Option<PathBuf>,
    /// Start from weights saved by --save-weights, either format (qlmpvic and --controller-fmu only).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Save the learned weights here at the end (qlmpvic only); a name ending in
    /// .safetensors gets safetensors (networks, normalisers, Adam moments) for ML tools.
    #[arg(long)]
    pub save_weights: Option<PathBuf>,
    /// Freeze learning during the measured run (act with the current networks).
    #[arg(long)]
    pub freeze: bool,
    /// Output folder.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
}

impl RunArgs {
    /// `run`'s defaults, as its command line has them (one source: the clap attributes).
    pub fn defaults() -> RunArgs {
        #[derive(clap::Parser)]
        struct Only {
            #[command(flatten)]
            run: RunArgs,
        }
        <Only as clap::Parser>::parse_from(["qlmpvic"]).run
    }
}

pub fn run(a: RunArgs) -> Result<(), CliError> {
    match a.plant.as_str() {
        "lab" => run_lab(a),
        "panda" => run_panda(a),
        other => Err(CliError::usage(format!("--plant: unknown plant '{other}' (lab, panda)"))),
    }
}

/// The 1-DoF lab plant: one controller, one axis.
fn run_lab(a: RunArgs) -> Result<(), CliError> {
    let scene = LabScene::by_name(&a.scene).map_err(|e| CliError::usage(format!("--scene: {e}")))?;
    let mut controller = build_controller(&a, &scene)?;
    ensure_dir(&a.out)?;
    let total = a.pretrain_seconds + a.seconds;
    let bar = progress_bar(total);
    let subject = if a.population { Subject::population(a.seed) } else { subject_of(&a) };
    let vary_subject = !a.population;
    if a.pretrain_seconds > 0.0 {
        bar.set_message("pretrain");
        let seed = qlmpvic_sim::human::pretrain_seed(a.seed);
        let subject = if a.population { Subject::population(seed) } else { subject };
        let opts = LabOptions { seconds: a.pretrain_seconds, seed, subject, vary_subject, ..LabOptions::default() };
        lab::simulate(&scene, &opts, controller.as_mut(), &mut |t| bar.set_position(t as u64));
    }
    if a.freeze {
        controller.set_learning(false);
    }
    bar.set_message("run");
    let opts = LabOptions { seconds: a.seconds, seed: a.seed, subject, vary_subject, ..LabOptions::default() };
    let base = a.pretrain_seconds;
    let out = lab::simulate(&scene, &opts, controller.as_mut(), &mut |t| bar.set_position((base + t) as u64));
    bar.finish_and_clear();
    if let Some(p) = &a.save_weights {
        // build_controller checked that the kind has weights.
        write_atomic(p, &controller.weights_for(p).unwrap_or_default())?;
    }
    let run_json = summary_json(&a, &scene.name, controller.name(), out.sim_seconds, out.wall_seconds, &out.metrics, &out.stats, &out.subject);
    write_atomic(&a.out.join("trace.csv"), &trace_csv(&out.trace, None))?;
    write_atomic(&a.out.join("run.json"), serde_json::to_string_pretty(&run_json).unwrap().as_bytes())?;
    report(&a, &scene.name, controller.name(), &out.metrics, &out.stats);
    Ok(())
}

/// The rapier Panda: one controller per controlled axis of the scene, with the same
/// outputs as the lab plus the arm's columns.
fn run_panda(a: RunArgs) -> Result<(), CliError> {
    let bar = progress_bar(a.pretrain_seconds + a.seconds);
    let mut setup = prepare(&a, &bar, false, Some(&a.out))?;
    bar.set_message("run");
    let base = a.pretrain_seconds;
    let out = simulate(&setup.assets, &setup.scene, &setup.opts, &mut setup.controllers, &mut |t| bar.set_position((base + t) as u64)).map_err(panda_failed)?;
    bar.finish_and_clear();
    let json = panda_json(&a, &setup, &out);
    write_panda_outputs(&a, &mut setup, &out, &json, &a.out)
}
