//! The two industrial use-cases with Q-LMPVIC (issue "The two industrial use-cases"),
//! each after 120 s of pre-training on its own task, as `qlmpvic render` does: the gear
//! goes onto its shaft for three seeds, and the bead follows the seam (path error below
//! 5 mm, coverage above 95 %) for three seeds.

use std::path::{Path, PathBuf};

use qlmpvic_control::{ControllerKind, HighLevelController, QlmpcConfig};
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::panda::closed_loop::simulate;
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::plant::{RunOptions, RunOutput};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets")
}

/// `qlmpvic run --scene <scene> --seed <seed> --pretrain-seconds 120 --seconds <seconds>`.
fn pretrained_run(scene: &str, seed: u64, seconds: f64) -> RunOutput {
    let scene = PandaScene::load(&assets(), scene).unwrap();
    let base = QlmpcConfig { diagnostics: false, ..QlmpcConfig::default() };
    let configs = scene.axis_configs(&base, seed).unwrap();
    let mut controllers: Vec<Box<dyn HighLevelController>> = configs.into_iter().map(|c| ControllerKind::Qlmpvic.build(c)).collect();
    let subject = scene.task_subject(Subject::default());
    let pre = RunOptions { seconds: 120.0, seed: qlmpvic_sim::human::pretrain_seed(seed), subject, repeat_task: true, ..RunOptions::default() };
    simulate(&assets(), &scene, &pre, &mut controllers, &mut |_| {}).unwrap();
    let opts = RunOptions { seconds, seed, subject, ..RunOptions::default() };
    simulate(&assets(), &scene, &opts, &mut controllers, &mut |_| {}).unwrap()
}

fn task(out: &RunOutput, key: &str) -> f64 {
    out.task.iter().find(|(k, _)| k == key).map(|(_, v)| *v).unwrap_or_else(|| panic!("no {key} in {:?}", out.task))
}

fn three_seeds(scene: &str, seconds: f64) -> Vec<RunOutput> {
    std::thread::scope(|s| {
        let runs: Vec<_> = (0..3).map(|seed| s.spawn(move || pretrained_run(scene, seed, seconds))).collect();
        runs.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

#[test]
fn pretrained_qlmpvic_puts_the_gear_on_its_shaft_for_three_seeds() {
    for (seed, out) in three_seeds("gear-assembly", 20.0).iter().enumerate() {
        assert_eq!(task(out, "insertion_success"), 1.0, "seed {seed}: {:?}", out.task);
        assert!(task(out, "final_depth_error_m").abs() < 0.002, "seed {seed}: {:?}", out.task);
        assert!(task(out, "cycle_time_s") < 15.0, "seed {seed}: {:?}", out.task);
        assert!(out.metrics.max_wall_violation_m < 0.005, "seed {seed}: {}", out.metrics.max_wall_violation_m);
    }
}

#[test]
fn pretrained_qlmpvic_lays_the_bead_along_the_seam_for_three_seeds() {
    let runs = three_seeds("deposition", 32.0);
    for (seed, out) in runs.iter().enumerate() {
        eprintln!("seed {seed}: {:?}", out.task);
    }
    for (seed, out) in runs.iter().enumerate() {
        assert!(task(out, "path_error_rms_m") < 0.005, "seed {seed}: {:?}", out.task);
        assert!(task(out, "coverage_fraction") > 0.95, "seed {seed}: {:?}", out.task);
    }
}
