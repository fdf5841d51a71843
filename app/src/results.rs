//! What a run writes when it ends: run.json (the common fields, the axes, the real-time
//! factor, the task's measures), trace.csv and the learned weights.

use std::path::Path;

use qlmpvic_sim::plant::RunOutput;

use crate::args::RunArgs;
use crate::output::{report, summary_json, trace_csv, write_atomic};
use crate::setup::{combined, save_weights, Setup};
use crate::CliError;

/// run.json of a run: the common fields, the axes, the real-time factor and the task's
/// own measures.
pub fn run_json(a: &RunArgs, setup: &Setup, out: &RunOutput) -> serde_json::Value {
    let st = combined(&out.stats);
    let mut json = summary_json(a, setup.plant.scene_name(), setup.controllers[0].name(), out.sim_seconds, out.wall_seconds, &out.metrics, &st, &out.subject);
    json["axes"] = serde_json::json!(setup.plant.axes());
    json["real_time_factor"] = serde_json::json!(out.sim_seconds / out.wall_seconds.max(1e-9));
    for (name, v) in &out.task {
        json[name.as_str()] = if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
    }
    json
}

/// Saves the weights when asked, writes trace.csv (with the arm's columns on the Panda)
/// and run.json into `dir`, reports.
pub fn write_outputs(a: &RunArgs, setup: &mut Setup, out: &RunOutput, json: &serde_json::Value, dir: &Path) -> Result<(), CliError> {
    save_weights(a, setup)?;
    let arm = (!out.arm.is_empty()).then_some(&out.arm[..]);
    write_atomic(&dir.join("trace.csv"), &trace_csv(&out.trace, arm))?;
    write_atomic(&dir.join("run.json"), serde_json::to_string_pretty(json).unwrap().as_bytes())?;
    let mut shown = a.clone();
    shown.out = dir.to_path_buf();
    report(&shown, setup.plant.scene_name(), setup.controllers[0].name(), &out.metrics, &combined(&out.stats));
    Ok(())
}
