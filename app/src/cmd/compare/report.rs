//! results.json (every number, nothing that depends on the machine), report.md and
//! report.html (the table and the figures), and the figures themselves.

use std::path::Path;

use serde_json::{json, Value};

use super::figures::{both, ClosedLoopField, CriteriaBars, ForceAndSetpoint, ModelFit, SontagMaps};
use super::model_study::ModelStudy;
use super::stats::{mean_std, paired_sign_flip};
use super::{CompareArgs, RunResult, CONTROLLERS, FIXED};
use crate::output::write_atomic;
use crate::CliError;

/// Where the simulation departs from the paper's experiments (written into the reports).
pub const DEPARTURES: &str = "The paper asked 10 people per scenario to rate each controller from 0 to 4 on seven \
items; here scripted humans (a delayed spring-damper pulling toward a minimum-jerk intent, subjects drawn from the \
seed: K_h 200-1000 N/m, D_h 10-50 N s/m, M_h 1.2-1.8 kg, reaction delay 0.08-0.2 s, intrinsic share 0-0.6, \
fatigue 0-2 %/min, tempo 0.85-1.2, dwells 0.7-1.4; see Subject::population) meet the controllers, and each item \
is a measured criterion. tuned-fixed is not a controller of the paper: the best constant impedance for each subject, \
picked from a grid on another noise seed of the same subject (an oracle). A scripted human does \
not adapt to the robot, does not learn the task, and feels nothing: naturalness, in particular, is our composite of \
effort, reversals and overshoot, not a perception.";

fn criterion_names(runs: &[RunResult]) -> Vec<(&'static str, bool)> {
    runs.first().map(|r| r.criteria.named().iter().map(|(n, _, lb)| (*n, *lb)).collect()).unwrap_or_default()
}

fn values(runs: &[RunResult], controller: usize, k: usize) -> Vec<f64> {
    runs.iter().filter(|r| r.controller == controller).map(|r| r.criteria.named()[k].1).collect()
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

pub fn results_json(a: &CompareArgs, runs: &[RunResult], order: &[String]) -> Value {
    let names = criterion_names(runs);
    let mut summary = serde_json::Map::new();
    for (c, cname) in CONTROLLERS.iter().enumerate() {
        let mut m = serde_json::Map::new();
        for (k, (n, _)) in names.iter().enumerate() {
            let (mean, std) = mean_std(&values(runs, c, k));
            m.insert(n.to_string(), json!({ "mean": num(mean), "std": num(std) }));
        }
        m.insert("stopped_runs".into(), json!(runs.iter().filter(|r| r.controller == c && r.stopped.is_some()).count()));
        let walls: Vec<f64> = runs.iter().filter(|r| r.controller == c && r.wall_violation_m.is_finite()).map(|r| r.wall_violation_m).collect();
        m.insert("worst_wall_violation_m".into(), num(walls.iter().copied().fold(f64::NAN, f64::max)));
        m.insert("runs_over_5mm_past_a_wall".into(), json!(walls.iter().filter(|&&w| w > 0.005).count()));
        let (mine, fixed) = (values(runs, c, 0), values(runs, FIXED, 0));
        let pairs: Vec<(f64, f64)> = runs
            .iter()
            .filter(|r| r.controller == c)
            .filter_map(|r| runs.iter().find(|f| f.controller == FIXED && f.subject == r.subject).map(|f| (r.criteria.effort_rms_n, f.criteria.effort_rms_n)))
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
        m.insert("subjects_below_fixed".into(), json!(pairs.iter().filter(|(a, b)| a < b).count()));
        m.insert("subjects_compared_with_fixed".into(), json!(pairs.len()));
        m.insert("effort_vs_fixed".into(), num(mean_std(&mine).0 / mean_std(&fixed).0));
        summary.insert(cname.to_string(), Value::Object(m));
    }
    let mut paired = serde_json::Map::new();
    for (k, (n, lower_better)) in names.iter().enumerate() {
        let (q, b) = (values(runs, 0, k), values(runs, 1, k));
        let (d, p) = paired_sign_flip(&q, &b, a.seed);
        let better = if p.is_nan() {
            "n/a (not both run)"
        } else if !(p < 0.05) || !d.is_finite() || d == 0.0 {
            "neither (p >= 0.05)"
        } else if (d < 0.0) == *lower_better {
            "qlmpvic"
        } else {
            "mbrlc"
        };
        paired.insert(n.to_string(), json!({ "mean_difference_qlmpvic_minus_mbrlc": num(d), "p_value": num(p), "better": better }));
    }
    let run_list: Vec<Value> = runs
        .iter()
        .map(|r| {
            let crit: serde_json::Map<String, Value> = r.criteria.named().iter().map(|(n, v, _)| (n.to_string(), num(*v))).collect();
            json!({
                "subject": r.subject,
                "controller": CONTROLLERS[r.controller],
                "stopped": r.stopped,
                "wall_violation_m": num(r.wall_violation_m),
                "tuned_damping_ratio": r.tuned.map(|t| t.0),
                "tuned_lead_gain": r.tuned.map(|t| t.1),
                "criteria": crit,
                "subject_params": {
                    "stiffness": r.params.stiffness, "damping": r.params.damping, "mass": r.params.mass,
                    "reaction_delay_s": r.params.reaction_delay, "fatigue_per_min": r.params.fatigue_per_min,
                    "intrinsic_share": r.params.intrinsic_share,
                    "tempo": r.params.tempo, "dwell_scale": r.params.dwell_scale,
                },
            })
        })
        .collect();
    json!({
        "scene": a.scene,
        "plant": a.plant,
        "seed": a.seed,
        "subjects": a.subjects,
        "controllers": CONTROLLERS,
        "protocol": { "pretrain_seconds": a.pretrain_seconds, "seconds": a.seconds, "learning_in_measured_run": true },
        "run_order": order,
        "criteria": names.iter().map(|(n, lb)| json!({ "name": n, "lower_is_better": lb })).collect::<Vec<_>>(),
        "summary": summary,
        "paired_qlmpvic_vs_mbrlc": paired,
        "runs": run_list,
        "version": env!("CARGO_PKG_VERSION"),
    })
}

pub fn write_figures(dir: &Path, runs: &[RunResult]) -> Result<(), CliError> {
    let names = criterion_names(runs);
    let stats: Vec<Vec<(f64, f64)>> = (0..names.len()).map(|k| (0..CONTROLLERS.len()).map(|c| mean_std(&values(runs, c, k))).collect()).collect();
    both(&dir.join("criteria"), (1600, 1250), &CriteriaBars { criteria: &names, controllers: &CONTROLLERS, stats: &stats })?;
    let traces: Vec<Vec<(f64, f64, f64, f64)>> = (0..CONTROLLERS.len())
        .map(|c| {
            runs.iter()
                .find(|r| r.subject == 0 && r.controller == c)
                .map(|r| r.trace.iter().map(|t| (t.t, t.f_h, t.setpoint, t.x_h)).collect())
                .unwrap_or_default()
        })
        .collect();
    both(&dir.join("force_setpoint"), (1400, 800), &ForceAndSetpoint { controllers: &CONTROLLERS, traces: &traces })
}

pub fn write_model_figures(dir: &Path, m: &ModelStudy) -> Result<(), CliError> {
    both(&dir.join("model_fit"), (1400, 600), &ModelFit(m))?;
    both(&dir.join("sontag"), (1300, 600), &SontagMaps(m))?;
    both(&dir.join("closed_loop_field"), (900, 700), &ClosedLoopField(m))
}

/// The model study's numbers for results.json.
pub fn model_json(m: &ModelStudy) -> Value {
    json!({
        "losses": m.losses.iter().map(|l| json!({ "minutes": l.0, "train": num(l.1), "test": num(l.2) })).collect::<Vec<_>>(),
        "prediction_rms_error_n": num((m.prediction.iter().map(|p| (p.1 - p.2).powi(2)).sum::<f64>() / m.prediction.len().max(1) as f64).sqrt()),
        "sontag_h1_max_abs": num(m.h1.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()))),
        "sontag_h2_max_abs": num(m.h2.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()))),
    })
}

fn fmt(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if x.abs() >= 100.0 => format!("{x:.1}"),
        Some(x) if x.abs() >= 1.0 => format!("{x:.3}"),
        Some(x) => format!("{x:.4}"),
        None => "n/a".into(),
    }
}

/// (criterion, [mean ± std per controller], p, better) rows of the headline table.
fn table(results: &Value) -> Vec<(String, Vec<String>, String, String)> {
    let mut rows = Vec::new();
    for c in results["criteria"].as_array().into_iter().flatten() {
        let n = c["name"].as_str().unwrap_or("?");
        let cells = CONTROLLERS.iter().map(|k| format!("{} ± {}", fmt(&results["summary"][k][n]["mean"]), fmt(&results["summary"][k][n]["std"]))).collect();
        let p = &results["paired_qlmpvic_vs_mbrlc"][n];
        rows.push((n.to_string(), cells, fmt(&p["p_value"]), p["better"].as_str().unwrap_or("").to_string()));
    }
    let subjects = results["subjects"].as_u64().unwrap_or(0);
    let stopped = CONTROLLERS.iter().map(|k| format!("{} of {subjects}", results["summary"][k]["stopped_runs"].as_u64().unwrap_or(0))).collect();
    rows.push(("stability_stopped_runs (reflex)".into(), stopped, String::new(), String::new()));
    let walls = CONTROLLERS
        .iter()
        .map(|k| {
            let s = &results["summary"][k];
            let worst = s["worst_wall_violation_m"].as_f64().map_or("n/a".into(), |w| format!("{:.1} mm", w * 1e3));
            format!("{worst}; {} runs over 5 mm", s["runs_over_5mm_past_a_wall"].as_u64().unwrap_or(0))
        })
        .collect();
    rows.push(("worst wall violation".into(), walls, String::new(), String::new()));
    let below = CONTROLLERS
        .iter()
        .map(|k| {
            let s = &results["summary"][k];
            format!(
                "{} of {} ({} x fixed)",
                s["subjects_below_fixed"].as_u64().unwrap_or(0),
                s["subjects_compared_with_fixed"].as_u64().unwrap_or(0),
                fmt(&s["effort_vs_fixed"])
            )
        })
        .collect();
    rows.push(("effort below fixed (subjects; mean ratio)".into(), below, String::new(), String::new()));
    rows
}

pub fn write_reports(a: &CompareArgs, results: &Value) -> Result<(), CliError> {
    let rows = table(results);
    let head = format!(
        "Q-LMPVIC against MBRLC, fixed impedance and the best constant impedance per subject (tuned-fixed, an oracle): {} simulated subjects on {}/{}, seed {}, {} s of pre-training with another subject, then {} s measured with learning on.",
        a.subjects, a.plant, a.scene, a.seed, a.pretrain_seconds, a.seconds
    );
    let mut md =
        format!("# Controller comparison\n\n{head}\n\n| criterion | qlmpvic | mbrlc | fixed | tuned-fixed | p (qlmpvic vs mbrlc) | better |\n|---|---|---|---|---|---|---|\n");
    for (n, cells, p, b) in &rows {
        md.push_str(&format!("| {n} | {} | {} | {} | {} | {p} | {b} |\n", cells[0], cells[1], cells[2], cells[3]));
    }
    md.push_str("\nMean ± standard deviation over subjects; p from a paired sign-flip test (exact up to 16 subjects, else 65536 random sign flips). The criteria are defined in `sim/src/criteria.rs`. A run stopped by the Panda's reflex (a joint torque limit exceeded) counts in the last row and is left out of every mean and of the test.\n\n");
    md.push_str("![criteria](criteria.png)\n\n![force and setpoint of subject 0](force_setpoint.png)\n\n");
    md.push_str("## The model (Q-LMPVIC on the lab)\n\n![ensemble error and prediction](model_fit.png)\n\n![Sontag law](sontag.png)\n\n![closed-loop field](closed_loop_field.png)\n\n## Where this departs from the paper\n\n");
    md.push_str(DEPARTURES);
    md.push('\n');
    write_atomic(&a.out.join("report.md"), md.as_bytes())?;
    let mut html = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>qlmpvic compare</title><style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:4px 8px;text-align:right}}td:first-child{{text-align:left}}img{{max-width:100%}}</style></head><body><h1>Controller comparison</h1><p>{head}</p><table><tr><th>criterion</th><th>qlmpvic</th><th>mbrlc</th><th>fixed</th><th>tuned-fixed</th><th>p (qlmpvic vs mbrlc)</th><th>better</th></tr>"
    );
    for (n, cells, p, b) in &rows {
        html.push_str(&format!(
            "<tr><td>{n}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{p}</td><td>{b}</td></tr>",
            cells[0], cells[1], cells[2], cells[3]
        ));
    }
    html.push_str("</table><p>Mean ± standard deviation over subjects; p from a paired sign-flip test (exact up to 16 subjects, else 65536 random sign flips).</p><img src=\"criteria.svg\" alt=\"criteria\"><img src=\"force_setpoint.svg\" alt=\"force and setpoint\"><h2>The model (Q-LMPVIC on the lab)</h2><img src=\"model_fit.svg\" alt=\"model fit\"><img src=\"sontag.svg\" alt=\"Sontag law\"><img src=\"closed_loop_field.svg\" alt=\"closed-loop field\"><h2>Where this departs from the paper</h2><p>");
    html.push_str(DEPARTURES);
    html.push_str("</p></body></html>\n");
    write_atomic(&a.out.join("report.html"), html.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use qlmpvic_sim::criteria::Criteria;
    use qlmpvic_sim::human::Subject;

    fn args() -> CompareArgs {
        CompareArgs {
            scene: "lift".into(),
            plant: "panda".into(),
            subjects: 2,
            seed: 1,
            pretrain_seconds: 0.0,
            seconds: 1.0,
            jobs: None,
            training: false,
            ablation: false,
            controllers: vec![],
            set: vec![],
            model_minutes: 1.0,
            assets: None,
            out: "out/compare".into(),
        }
    }

    fn run(subject: usize, controller: usize, effort: f64, stopped: Option<&str>) -> RunResult {
        let criteria = if stopped.is_some() { Criteria::undefined() } else { Criteria { effort_rms_n: effort, ..Criteria::default() } };
        RunResult {
            subject,
            controller,
            criteria,
            params: Subject::default(),
            trace: Vec::new(),
            stopped: stopped.map(String::from),
            tuned: None,
            wall_violation_m: if stopped.is_some() { f64::NAN } else { 0.002 * subject as f64 + 0.004 * controller as f64 },
        }
    }

    #[test]
    fn a_stopped_run_counts_as_stopped_and_stays_out_of_the_means() {
        let runs = vec![
            run(0, 0, 10.0, None),
            run(0, 1, 12.0, None),
            run(0, 2, 20.0, None),
            run(1, 0, 14.0, None),
            run(1, 1, 0.0, Some("reflex at t = 3.000 s: joint 6")),
            run(1, 2, 22.0, None),
        ];
        let r = results_json(&args(), &runs, &[]);
        assert_eq!(r["summary"]["mbrlc"]["stopped_runs"], 1);
        assert_eq!(r["summary"]["qlmpvic"]["stopped_runs"], 0);
        assert_eq!(r["summary"]["mbrlc"]["effort_rms_n"]["mean"], 12.0);
        assert_eq!(r["summary"]["qlmpvic"]["effort_rms_n"]["mean"], 12.0);
        // The paired test sees subject 0 alone: qlmpvic - mbrlc = -2.
        assert_eq!(r["paired_qlmpvic_vs_mbrlc"]["effort_rms_n"]["mean_difference_qlmpvic_minus_mbrlc"], -2.0);
        assert_eq!(r["runs"][4]["stopped"], "reflex at t = 3.000 s: joint 6");
        assert!(r["runs"][4]["criteria"]["effort_rms_n"].is_null());
        let rows = table(&r);
        let stopped = rows.iter().find(|r| r.0.starts_with("stability_stopped_runs")).unwrap();
        assert_eq!(stopped.1, vec!["0 of 2", "1 of 2", "0 of 2", "0 of 2"]);
        // The worst wall violation of the finished runs; mbrlc's stopped run is not one.
        assert_eq!(r["summary"]["qlmpvic"]["worst_wall_violation_m"], 0.002);
        assert_eq!(r["summary"]["mbrlc"]["worst_wall_violation_m"], 0.004);
        assert_eq!(r["summary"]["fixed"]["runs_over_5mm_past_a_wall"], 2);
        // Below fixed: qlmpvic on both subjects, mbrlc on the one it finished, no tuned runs.
        assert_eq!(r["summary"]["qlmpvic"]["subjects_below_fixed"], 2);
        assert_eq!(r["summary"]["mbrlc"]["subjects_compared_with_fixed"], 1);
        assert_eq!(r["summary"]["tuned-fixed"]["subjects_compared_with_fixed"], 0);
    }

    #[test]
    fn without_mbrlc_the_paired_test_says_so_instead_of_p_1() {
        let runs = vec![run(0, 0, 10.0, None), run(0, 2, 20.0, None), run(1, 0, 14.0, None), run(1, 2, 22.0, None)];
        let r = results_json(&args(), &runs, &[]);
        let p = &r["paired_qlmpvic_vs_mbrlc"]["effort_rms_n"];
        assert!(p["p_value"].is_null(), "{p}");
        assert_eq!(p["better"], "n/a (not both run)");
        let row = table(&r).into_iter().find(|r| r.0 == "effort_rms_n").unwrap();
        assert_eq!((row.2.as_str(), row.3.as_str()), ("n/a", "n/a (not both run)"));
    }
}
