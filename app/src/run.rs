//! `qlmpvic run`: one controller on one plant, written to run.json and trace.csv.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use qlmpvic_control::{ControllerKind, ControllerStats, HighLevelController};
use qlmpvic_fmi::master::FmuController;
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
use qlmpvic_sim::metrics::Metrics;
use serde_json::json;

use crate::output::{ensure_dir, trace_csv, write_atomic};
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

pub fn subject_of(a: &RunArgs) -> Subject {
    let mut s = Subject::default();
    if let Some(k) = a.human_stiffness {
        s.stiffness = k;
    }
    if let Some(d) = a.human_damping {
        s.damping = d;
    }
    s
}

/// Builds the controller named in `a` for the lab scene, loading weights when asked.
pub fn build_controller(a: &RunArgs, scene: &LabScene) -> Result<Box<dyn HighLevelController>, CliError> {
    build_controller_with(a, scene.controller_config(a.seed))
}

/// Builds the controller named in `a` on `cfg`, loading weights when asked.
pub fn build_controller_with(a: &RunArgs, cfg: qlmpvic_control::QlmpcConfig) -> Result<Box<dyn HighLevelController>, CliError> {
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
        cfg.impedance.damping_ratio = a.fixed_damping_ratio;
        cfg.lead_gain = a.fixed_lead_gain;
    }
    let mut c = kind.build(cfg);
    if let Some(p) = &a.weights {
        let bytes = std::fs::read(p).map_err(|e| CliError::usage(format!("--weights {}: {e}", p.display())))?;
        c.load_weights(&bytes).map_err(|e| CliError::usage(format!("--weights {}: {e}", p.display())))?;
    }
    Ok(c)
}

/// The run's progress bar on stderr, hidden for runs of a second or less.
pub fn progress_bar(total_seconds: f64) -> ProgressBar {
    let bar = if total_seconds > 1.0 { ProgressBar::new(total_seconds.ceil() as u64) } else { ProgressBar::hidden() };
    bar.set_style(ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} sim s  {elapsed} elapsed, eta {eta}").unwrap().progress_chars("=> "));
    bar
}

pub fn run(a: RunArgs) -> Result<(), CliError> {
    match a.plant.as_str() {
        "lab" => {}
        "panda" => return crate::run_panda::run(a),
        other => return Err(CliError::usage(format!("--plant: unknown plant '{other}' (lab, panda)"))),
    }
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

/// run.json's fields, common to every plant.
#[allow(clippy::too_many_arguments)]
pub fn summary_json(
    a: &RunArgs,
    scene: &str,
    controller: &str,
    sim_seconds: f64,
    wall_seconds: f64,
    m: &Metrics,
    st: &ControllerStats,
    subject: &Subject,
) -> serde_json::Value {
    json!({
        "scene": scene,
        "plant": a.plant,
        "controller": controller,
        "seed": a.seed,
        "sim_seconds": sim_seconds,
        "pretrain_seconds": a.pretrain_seconds,
        "wall_seconds": wall_seconds,
        "learning": !a.freeze,
        "rms_force_n": m.rms_force_n,
        "mean_abs_force_n": m.mean_abs_force_n,
        "peak_force_n": m.peak_force_n,
        "rms_jerk_m_s3": m.rms_jerk_m_s3,
        "max_wall_violation_m": m.max_wall_violation_m,
        "setpoint_lag_s": m.setpoint_lag_s,
        "oscillations": m.oscillations,
        "control_steps": st.control_steps,
        "train_events": st.train_events,
        "mean_train_event_ms": st.mean_train_event_ms(),
        "max_control_step_ms": st.max_control_step_ms(),
        "p999_control_step_ms": st.act_times.quantile_ms(0.999),
        "late_train_events": st.late_train_events,
        "unsafe_input_events": st.unsafe_input_events,
        "fallback_events": st.fallback_events,
        "oscillation_events": st.oscillation_events,
        "wall_brake_events": st.wall_brake_events,
        "lyapunov_satisfied_share": st.lyapunov_satisfied_share(),
        "subject": {
            "stiffness": subject.stiffness, "damping": subject.damping, "mass": subject.mass,
            "reaction_delay_s": subject.reaction_delay, "fatigue_per_min": subject.fatigue_per_min,
            "tempo": subject.tempo, "dwell_scale": subject.dwell_scale,
        },
        "version": env!("CARGO_PKG_VERSION"),
    })
}

/// The one-line summary on stderr.
pub fn report(a: &RunArgs, scene: &str, controller: &str, m: &Metrics, st: &ControllerStats) {
    eprintln!(
        "{controller} on {}/{scene}: rms force {:.2} N, peak {:.1} N, oscillations {}, {} train events ({:.1} ms each) -> {}",
        a.plant,
        m.rms_force_n,
        m.peak_force_n,
        m.oscillations,
        st.train_events,
        st.mean_train_event_ms(),
        a.out.display()
    );
}
