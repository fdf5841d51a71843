//! `qlmpvic compare`: the paper's user study in simulation (section 3.5, Figs. 8-12) with
//! objective criteria (`qlmpvic_sim::criteria`) instead of questionnaires. Every
//! controller (qlmpvic, mbrlc, fixed) meets the same simulated subjects with the same
//! protocol: `--pretrain-seconds` of learning with another subject, then the measured
//! run of `--seconds` with this subject (learning on, as in the paper's sessions). The
//! runs go in a seeded random order over all cores; each run's numbers depend only on its
//! own seeds, so results.json is the same for the same seed whatever the order and the
//! number of threads. Writes DIR/results.json, DIR/report.md, DIR/report.html and the
//! figures DIR/criteria.{png,svg} and DIR/force_setpoint.{png,svg}.

mod ablation;
mod figures;
mod model_study;
mod report;
mod stats;
mod training;
mod tuned;

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use clap::Args;
use qlmpvic_control::rng::Rng;
use qlmpvic_control::{ControllerKind, HighLevelController, QlmpcConfig};
use qlmpvic_sim::criteria::{criteria, Criteria};
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::lab::LabScene;
use qlmpvic_sim::metrics::TraceRow;
use qlmpvic_sim::plant::{Plant, PlantKind, RunOptions};

use crate::output::{ensure_dir, progress_bar, write_atomic};
use crate::setup::plant_of;
use crate::{bounded_f64, CliError};

/// The contenders, in the order of the reports: the three controllers and the tuned
/// constant oracle (`tuned`).
pub const CONTROLLERS: [&str; 4] = ["qlmpvic", "mbrlc", "fixed", "tuned-fixed"];
/// Index of `tuned-fixed` in [`CONTROLLERS`].
pub const TUNED: usize = 3;
/// Index of `fixed` in [`CONTROLLERS`].
pub const FIXED: usize = 2;

#[derive(Args, Clone, Debug)]
pub struct CompareArgs {
    /// Scene: lift (lab and panda) or sealing-gun (panda).
    #[arg(long, default_value = "lift")]
    pub scene: String,
    /// Plant: lab or panda.
    #[arg(long, default_value = "lab", value_parser = PlantKind::ALL.map(PlantKind::name))]
    pub plant: String,
    /// Simulated subjects (drawn from the seed).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=200))]
    pub subjects: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Seconds of learning with another subject before each measured run.
    #[arg(long, default_value_t = 300.0, value_parser = bounded_f64(0.0, 1e5))]
    pub pretrain_seconds: f64,
    /// Seconds of each measured run.
    #[arg(long, default_value_t = 60.0, value_parser = bounded_f64(1.0, 1e5))]
    pub seconds: f64,
    /// Parallel runs (default: the number of cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub jobs: Option<u32>,
    /// Training validation instead (the paper's Fig. 14): naive Q-LMPVIC controllers learn
    /// from scratch for `--seconds`, measured minute by minute against a pre-trained one.
    #[arg(long)]
    pub training: bool,
    /// Ablation instead: Q-LMPVIC with each of its mechanisms switched off or changed,
    /// beside the fixed impedance, on the same subjects (DIR/ablation.md).
    #[arg(long, conflicts_with = "training")]
    pub ablation: bool,
    /// The contenders to run, comma-separated (default: all of qlmpvic, mbrlc, fixed,
    /// tuned-fixed).
    #[arg(long, value_delimiter = ',', value_parser = clap::builder::PossibleValuesParser::new(CONTROLLERS))]
    pub controllers: Vec<String>,
    /// Controller parameters for every contender, NAME=VALUE (QlmpcConfig's field names,
    /// e.g. setpoint_rate_limit=0.04, cem.plain=true); repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Minutes of learning on the lab for the model figures (Figs. 2-4, 6, 7).
    #[arg(long, default_value_t = 5.0, value_parser = bounded_f64(0.5, 600.0))]
    pub model_minutes: f64,
    #[arg(long)]
    pub assets: Option<PathBuf>,
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
}

/// One measured run's outcome.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub subject: usize,
    pub controller: usize,
    /// `Criteria::undefined()` for a stopped run.
    pub criteria: Criteria,
    pub params: Subject,
    pub trace: Vec<TraceRow>,
    /// Why the run stopped before its end (the Panda's reflex: a joint torque limit
    /// exceeded, in pre-training or in the measured run); `None` for a finished run. A
    /// stopped run counts against its controller's stability (`stopped_runs` in the
    /// summary) and is left out of every other criterion's mean and of the paired test.
    pub stopped: Option<String>,
    /// The tuned constant's (damping ratio, lead gain), for `tuned-fixed`.
    pub tuned: Option<(f64, f64)>,
    /// How far the compliant position went past a virtual wall [m] (NaN when stopped).
    pub wall_violation_m: f64,
}

/// A measured run: the trace along the first controlled axis, its sample period, and how
/// far the robot went past a virtual wall [m].
pub struct Measured {
    pub trace: Vec<TraceRow>,
    pub dt: f64,
    pub wall_violation_m: f64,
}

/// The contenders' controllers on `plant`, one per controlled axis, `tweak`ed.
fn controllers(plant: &Plant, kind: ControllerKind, tweak: &dyn Fn(&mut QlmpcConfig), seed: u64) -> Vec<Box<dyn HighLevelController>> {
    let base = QlmpcConfig { diagnostics: false, ..QlmpcConfig::default() };
    let build = |mut cfg: QlmpcConfig| {
        tweak(&mut cfg);
        kind.build(cfg)
    };
    plant.controller_configs(&base, seed).unwrap_or_default().into_iter().map(build).collect()
}

/// A run of `seconds` on `plant` with `subject` (sensor noise from `noise_seed`), after
/// `pretrain` when given.
#[allow(clippy::too_many_arguments)]
pub fn measure(
    plant: &Plant,
    kind: ControllerKind,
    tweak: &dyn Fn(&mut QlmpcConfig),
    subject: Subject,
    noise_seed: u64,
    controller_seed: u64,
    pretrain: Option<RunOptions>,
    seconds: f64,
) -> Result<Measured, String> {
    let mut c = controllers(plant, kind, tweak, controller_seed);
    let o = RunOptions { seconds, seed: noise_seed, subject, vary_subject: false, ..RunOptions::default() };
    let out = plant.pretrain_then_run(&mut c, pretrain.as_ref(), false, &o, &mut |_, _| {})?;
    // The measured position against the walls on every axis (on the Panda, the trace's
    // compliant reference never leaves them).
    Ok(Measured { trace: out.trace, dt: o.trace_period(), wall_violation_m: out.metrics.max_wall_violation_m })
}

/// Pre-training as the protocol runs it for the subject of `seed`: `seconds` with
/// another subject of the population; `None` for none.
pub fn pretraining(plant: &Plant, seed: u64, seconds: f64) -> Option<RunOptions> {
    (seconds > 0.0).then(|| plant.pretraining(&RunOptions { seed, vary_subject: false, ..RunOptions::default() }, seconds, true))
}

/// Contender `c` with subject `s` of seed `seed`: pre-training (learners only) and the
/// measured run; the tuned constant first picks its (Z, G) on another seed.
fn contend(plant: &Plant, c: usize, subject: Subject, seed: u64, a: &CompareArgs) -> Result<(Measured, Option<(f64, f64)>), String> {
    let set = |cfg: &mut QlmpcConfig| cfg.apply(&a.set).expect("checked settings");
    if c == TUNED {
        let (z, g, _) = tuned::choose(plant, &set, subject, seed, a.seconds)?;
        let m = measure(plant, ControllerKind::Fixed, &|cfg| tuned::with(set, cfg, z, g), subject, seed, seed, None, a.seconds)?;
        return Ok((m, Some((z, g))));
    }
    let kind = ControllerKind::parse(CONTROLLERS[c]).expect("a controller's name");
    let pre = if kind == ControllerKind::Fixed { None } else { pretraining(plant, seed, a.pretrain_seconds) };
    Ok((measure(plant, kind, &set, subject, seed, seed, pre, a.seconds)?, None))
}

/// The seed of subject `s` of a comparison seeded `seed` (the same in every mode).
pub fn subject_seed(seed: u64, s: usize) -> u64 {
    seed.wrapping_mul(1_000_003).wrapping_add(s as u64 + 1)
}

/// `f(k)` for every k in 0..n on `jobs` threads (default: one per core), each taking the
/// next k as it is free; the results in the order of k, whatever the threads did. A
/// progress bar labelled `what` counts them.
pub fn parallel_map<T: Send>(n: usize, jobs: Option<u32>, what: &str, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = jobs.map(|j| j as usize).unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |p| p.get())).clamp(1, n.max(1));
    // progress_bar hides totals of a second or less: size it as two units, then count.
    let bar = progress_bar(2.0 * n as f64);
    bar.set_length(n as u64);
    bar.set_message(what.to_string());
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                if k >= n {
                    break;
                }
                let r = f(k);
                out.lock().expect("results")[k] = Some(r);
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    out.into_inner().expect("results").into_iter().map(|r| r.expect("every job ran")).collect()
}

pub fn compare(a: CompareArgs) -> Result<(), CliError> {
    QlmpcConfig::default().apply(&a.set).map_err(|e| CliError::usage(format!("--set {e}")))?;
    if a.training {
        return training::training(&a);
    }
    let plant = plant_of(&a.plant, &a.scene, a.assets.as_deref())?;
    ensure_dir(&a.out)?;
    if a.ablation {
        return ablation::ablation(&a, &plant);
    }
    let n = a.subjects as usize;
    let chosen: Vec<usize> = (0..CONTROLLERS.len()).filter(|&c| a.controllers.is_empty() || a.controllers.iter().any(|k| k == CONTROLLERS[c])).collect();
    // Every (subject, contender) pair, in a seeded random order.
    let mut jobs: Vec<(usize, usize)> = (0..n).flat_map(|s| chosen.iter().map(move |&c| (s, c))).collect();
    let mut rng = Rng::new(a.seed ^ 0x5eed);
    for i in (1..jobs.len()).rev() {
        let j = (rng.uniform() * (i + 1) as f64) as usize;
        jobs.swap(i, j.min(i));
    }
    let walls = plant.walls();
    let mut runs = parallel_map(jobs.len(), a.jobs, "compare", |k| {
        let (s, c) = jobs[k];
        let seed = subject_seed(a.seed, s);
        let params = plant.draw(seed);
        match contend(&plant, c, params, seed, &a) {
            Ok((m, tuned)) => RunResult {
                subject: s,
                controller: c,
                criteria: criteria(&m.trace, m.dt, walls),
                params,
                trace: m.trace,
                stopped: None,
                tuned,
                wall_violation_m: m.wall_violation_m,
            },
            Err(e) => RunResult {
                subject: s,
                controller: c,
                criteria: Criteria::undefined(),
                params,
                trace: Vec::new(),
                stopped: Some(e),
                tuned: None,
                wall_violation_m: f64::NAN,
            },
        }
    });
    runs.sort_by_key(|r| (r.subject, r.controller));
    for r in &runs {
        if let Some(e) = &r.stopped {
            eprintln!("compare: {} with subject {} stopped: {e}", CONTROLLERS[r.controller], r.subject);
        }
    }
    if runs.iter().all(|r| r.stopped.is_some()) {
        let first = runs[0].stopped.as_deref().unwrap_or_default();
        return Err(CliError::io(format!("compare: every run stopped; the first: {first}")));
    }
    let order: Vec<String> = jobs.iter().map(|&(s, c)| format!("{}:{}", s, CONTROLLERS[c])).collect();
    let mut base = QlmpcConfig::default();
    base.apply(&a.set).expect("checked settings");
    let model = model_study::study(&LabScene::lift(), &base, a.seed, a.model_minutes);
    let mut results = report::results_json(&a, &runs, &order);
    results["model"] = report::model_json(&model);
    write_atomic(&a.out.join("results.json"), serde_json::to_string_pretty(&results).unwrap().as_bytes())?;
    report::write_figures(&a.out, &runs)?;
    report::write_model_figures(&a.out, &model)?;
    report::write_reports(&a, &results)?;
    eprintln!("{} runs ({} subjects x {} contenders) -> {}", runs.len(), n, chosen.len(), a.out.display());
    Ok(())
}
