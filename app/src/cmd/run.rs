//! `qlmpvic run`: a plant with its controllers, written to run.json and trace.csv.

use qlmpvic_sim::plant::PlantKind;

use crate::args::RunArgs;
use crate::output::progress_bar;
use crate::results::{run_json, write_outputs};
use crate::setup::{plant_failed, prepare};
use crate::CliError;

/// One controller per controlled axis on the plant `a` names: pre-training as asked,
/// then the measured run, written to run.json and trace.csv.
pub fn run(a: RunArgs) -> Result<(), CliError> {
    let bar = progress_bar(a.pretrain_seconds + a.seconds);
    // The lab's run.json reports the Lyapunov quantities (a model rollout per action,
    // cheap there); the Panda runs skip them.
    let diagnostics = a.plant == PlantKind::Lab.name();
    let mut setup = prepare(&a, &bar, diagnostics, Some(&a.out))?;
    bar.set_message("run");
    let base = a.pretrain_seconds;
    let out =
        setup.plant.simulate(&setup.opts, &mut setup.controllers, &mut |t| bar.set_position((base + t) as u64)).map_err(|e| plant_failed(&setup.plant, e))?;
    bar.finish_and_clear();
    let json = run_json(&a, &setup, &out);
    write_outputs(&a, &mut setup, &out, &json, &a.out)
}
