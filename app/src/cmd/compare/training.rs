//! `qlmpvic compare --training`: training from scratch validated (the paper's Fig. 14,
//! where 5 new people found the naive controller acceptable after about 5 minutes and
//! satisfying after about 10). Each subject meets a naive Q-LMPVIC for `--seconds`,
//! measured one minute at a time (the same subject throughout, the plant restarting each
//! minute), and a pre-trained one (`--pretrain-seconds` with another subject) for one
//! minute. Reported: every criterion per training minute (mean and spread over subjects)
//! and the minutes until the naive controller's effort comes within 10 % of the
//! pre-trained one's. Lab plant.

use qlmpvic_control::Qlmpc;
use qlmpvic_sim::criteria::{criteria, Criteria};
use qlmpvic_sim::lab::{self, LabScene};
use qlmpvic_sim::plant::RunOptions;
use serde_json::{json, Value};

use super::figures::{both, TrainingCurve};
use super::stats::mean_std;
use super::{parallel_map, subject_seed, CompareArgs};
use crate::output::{ensure_dir, write_atomic};
use crate::CliError;

/// Effort within this factor of the pre-trained controller's counts as caught up.
pub const CAUGHT_UP: f64 = 1.1;

struct SubjectTraining {
    per_minute: Vec<Criteria>,
    pretrained: Criteria,
}

fn one_subject(scene: &LabScene, set: &[String], seed: u64, minutes: usize, pretrain: f64) -> SubjectTraining {
    let run = |q: &mut Qlmpc, seed: u64, seconds: f64| {
        let o = RunOptions { seconds, seed, ..RunOptions::default() };
        let out = lab::simulate(scene, &o, q, &mut |_| {});
        criteria(&out.trace, o.dt * o.trace_every as f64, scene.walls)
    };
    let config = || {
        let mut c = scene.controller_config(seed);
        c.apply(set).expect("checked settings");
        c
    };
    let mut naive = Qlmpc::new(config());
    let per_minute = (0..minutes).map(|_| run(&mut naive, seed, 60.0)).collect();
    let mut trained = Qlmpc::new(config());
    if pretrain > 0.0 {
        run(&mut trained, qlmpvic_sim::human::pretrain_seed(seed), pretrain);
    }
    SubjectTraining { per_minute, pretrained: run(&mut trained, seed, 60.0) }
}

pub fn training(a: &CompareArgs) -> Result<(), CliError> {
    if a.plant != "lab" {
        return Err(CliError::usage("--training: the training validation runs on --plant lab"));
    }
    let scene = LabScene::by_name(&a.scene).map_err(|e| CliError::usage(format!("--scene: {e}")))?;
    ensure_dir(&a.out)?;
    let n = a.subjects as usize;
    let minutes = (a.seconds / 60.0).ceil().max(1.0) as usize;
    let subjects: Vec<SubjectTraining> =
        parallel_map(n, a.jobs, "training", |k| one_subject(&scene, &a.set, subject_seed(a.seed, k), minutes, a.pretrain_seconds));
    let names: Vec<&str> = Criteria::default().named().iter().map(|c| c.0).collect();
    let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    let curve: Vec<Value> = (0..minutes)
        .map(|m| {
            let mut c = serde_json::Map::new();
            c.insert("minute".into(), json!(m + 1));
            for (k, name) in names.iter().enumerate() {
                let (mean, std) = mean_std(&subjects.iter().map(|s| s.per_minute[m].named()[k].1).collect::<Vec<_>>());
                c.insert(name.to_string(), json!({ "mean": num(mean), "std": num(std) }));
            }
            Value::Object(c)
        })
        .collect();
    let caught_up: Vec<Value> = subjects
        .iter()
        .map(|s| {
            let target = CAUGHT_UP * s.pretrained.effort_rms_n;
            num(s.per_minute.iter().position(|c| c.effort_rms_n <= target).map_or(f64::NAN, |m| (m + 1) as f64))
        })
        .collect();
    let (ref_mean, _) = mean_std(&subjects.iter().map(|s| s.pretrained.effort_rms_n).collect::<Vec<_>>());
    let results = json!({
        "mode": "training",
        "scene": a.scene, "plant": a.plant, "seed": a.seed, "subjects": a.subjects,
        "protocol": { "naive_seconds": minutes * 60, "pretrain_seconds": a.pretrain_seconds, "caught_up_factor": CAUGHT_UP },
        "per_minute": curve,
        "pretrained_effort_rms_n": num(ref_mean),
        "minutes_until_effort_within_10_percent": caught_up,
        "version": env!("CARGO_PKG_VERSION"),
    });
    write_atomic(&a.out.join("training.json"), serde_json::to_string_pretty(&results).unwrap().as_bytes())?;
    let effort: Vec<(f64, f64, f64)> = (0..minutes)
        .map(|m| {
            let (mean, std) = mean_std(&subjects.iter().map(|s| s.per_minute[m].effort_rms_n).collect::<Vec<_>>());
            ((m + 1) as f64, mean, std)
        })
        .collect();
    both(&a.out.join("training"), (1000, 600), &TrainingCurve { effort: &effort, pretrained: ref_mean })?;
    let mut md = format!(
        "# Training from scratch\n\n{} simulated subjects on lab/{}, seed {}: a naive Q-LMPVIC learns for {} minutes; the reference is one pre-trained for {} s with another subject.\n\n| minute | effort RMS [N] | reversals | naturalness |\n|---|---|---|---|\n",
        a.subjects, a.scene, a.seed, minutes, a.pretrain_seconds
    );
    for c in &curve {
        let f = |n: &str| c[n]["mean"].as_f64().map_or("n/a".to_string(), |v| format!("{v:.3}"));
        md.push_str(&format!("| {} | {} | {} | {} |\n", c["minute"], f("effort_rms_n"), f("stability_reversals"), f("naturalness")));
    }
    md.push_str(&format!(
        "\nPre-trained effort: {ref_mean:.3} N. Minutes until the naive effort is within 10 % of it, per subject: {}.\n\n![effort over training](training.png)\n",
        caught_up.iter().map(|v| v.as_f64().map_or("not reached".to_string(), |m| format!("{m}"))).collect::<Vec<_>>().join(", ")
    ));
    write_atomic(&a.out.join("training.md"), md.as_bytes())?;
    eprintln!("training validation of {} subjects over {} minutes -> {}", n, minutes, a.out.display());
    Ok(())
}
