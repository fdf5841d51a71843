//! The whole loop in co-simulation engines we did not write: the controller FMU and a
//! plant FMU (the lab, the Panda lift) connected by hand in FMPy, and lab-loop.ssp and
//! panda-lift-loop.ssp loaded as they are by libcosim, agree with `qlmpvic run` on the
//! human's RMS force.
//!
//! Measured (AMD EPYC, 120 s, communication step 1/60 s; lab seeds 1, 3, 5, Panda seed
//! 3): the fixed impedance 0.3 % above `run` in both engines; frozen Q-LMPVIC 0.4 %
//! above in FMPy and 4.7-5.3 % above in libcosim, whose fixed-step algorithm hands each
//! output to the connected inputs after the step (Jacobi), so the plant takes each
//! command one communication step late; at 1/120 s that is 2.2-2.6 %.

use std::path::Path;
use std::process::Command;

mod common;
use common::fmus::{built, python, run_ok, workspace};
use common::{qlmpvic, read_json};

/// Seed 3 is none the controller was tuned on.
const SEED: &str = "3";

/// `qlmpvic run --plant PLANT` (scene lift) for 120 s: the run's RMS force.
fn run_rms(plant: &str, controller: &str, weights: &Path, out: &Path) -> f64 {
    let mut cmd = qlmpvic();
    cmd.args(["run", "--plant", plant, "--scene", "lift", "--controller", controller, "--seconds", "120", "--seed", SEED, "--out"]).arg(out);
    if controller == "qlmpvic" {
        cmd.args(["--freeze", "--weights"]).arg(weights);
    }
    run_ok(&mut cmd);
    read_json(&out.join("run.json"))["rms_force_n"].as_f64().unwrap()
}

/// loop_check.py's JSON line.
fn engine_rms(args: &[&str]) -> (f64, String) {
    let script = workspace().join("tests/fmu/loop_check.py");
    let text = run_ok(Command::new(python()).arg(script).args(args).args(["--seed", SEED]));
    let line = text.lines().find(|l| l.starts_with('{')).unwrap_or_else(|| panic!("no result in:\n{text}"));
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    assert!(v["max_wall_violation"].as_f64().unwrap() < 0.005, "{line}");
    (v["rms_f_h"].as_f64().unwrap(), text)
}

fn assert_close(what: &str, engine: f64, run: f64, tolerance: f64) {
    let rel = engine / run - 1.0;
    assert!(rel.abs() < tolerance, "{what}: {engine:.3} N against run's {run:.3} N ({:+.1} %, allowed {:.0} %)", rel * 100.0, tolerance * 100.0);
}

/// Weights of 60 s of learning on the Panda lift (seed 2), made once per test binary.
fn panda_weights() -> &'static Path {
    static W: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    W.get_or_init(|| {
        let dir = built().dir.join("panda-train");
        let w = dir.join("lift.weights");
        run_ok(
            qlmpvic().args(["run", "--plant", "panda", "--scene", "lift", "--seconds", "60", "--seed", "2", "--save-weights"]).arg(&w).arg("--out").arg(&dir),
        );
        w
    })
}

#[test]
fn fmpy_validates_the_plant_fmus() {
    let b = built();
    let script = workspace().join("tests/fmu/fmpy_check.py");
    let out = run_ok(Command::new(python()).arg(script).arg("validate").arg(b.plant(2)).arg(b.plant(3)).arg(b.panda(2)).arg(b.panda(3)));
    assert_eq!(out.matches("no problems").count(), 4, "{out}");
}

/// FMPy: the fixed impedance (in the master) on the plant FMU and frozen Q-LMPVIC (the
/// controller FMU) around it, against `run` with the same seed and weights.
fn fmpy_loop_matches_run(plant: &str, plant_fmu: &Path, w: &Path) {
    let b = built();
    let c = b.fmu(2);
    let fixed = run_rms(plant, "fixed", w, &b.dir.join(format!("run-{plant}-fixed")));
    let (rms, _) = engine_rms(&["fmpy", c.to_str().unwrap(), plant_fmu.to_str().unwrap(), "--controller", "fixed"]);
    assert_close(&format!("FMPy, {plant}, fixed impedance"), rms, fixed, 0.02);
    let frozen = run_rms(plant, "qlmpvic", w, &b.dir.join(format!("run-{plant}-frozen")));
    let (rms, _) = engine_rms(&["fmpy", c.to_str().unwrap(), plant_fmu.to_str().unwrap(), "--controller", "qlmpvic", "--weights", w.to_str().unwrap()]);
    assert_close(&format!("FMPy, {plant}, frozen Q-LMPVIC"), rms, frozen, 0.02);
    // The two controllers' loops differ by more than the tolerance: the check tells them apart.
    assert!((frozen / fixed - 1.0).abs() > 0.04, "{plant}: frozen Q-LMPVIC {frozen:.3} N vs fixed {fixed:.3} N");
}

#[test]
fn the_lab_loop_in_fmpy_matches_run() {
    fmpy_loop_matches_run("lab", &built().plant(2), &built().weights);
}

#[test]
fn the_panda_lift_loop_in_fmpy_matches_run() {
    fmpy_loop_matches_run("panda", &built().panda(2), panda_weights());
}

#[test]
fn libcosim_runs_the_lab_loop_ssp_and_matches_run() {
    libcosim_loop_matches_run("lab", "lab-loop.ssp", &built().weights);
}

#[test]
fn libcosim_runs_the_panda_lift_loop_ssp_and_matches_run() {
    libcosim_loop_matches_run("panda", "panda-lift-loop.ssp", panda_weights());
}

/// libcosim on the SSP file: the fixed impedance in the master through a manipulator,
/// frozen Q-LMPVIC at 1/120 s (within 5 %) and at 1/60 s (commands up to 1/60 s later:
/// another loop, within 8 %; the learned lead may gain or lose by the delay).
fn libcosim_loop_matches_run(plant: &str, ssp: &str, w: &Path) {
    let b = built();
    let ssp = b.dir.join(ssp);
    let fixed = run_rms(plant, "fixed", w, &b.dir.join(format!("run-{plant}-fixed-cosim")));
    let (rms, log) = engine_rms(&["libcosim", ssp.to_str().unwrap(), "--controller", "fixed"]);
    assert!(log.contains("has no warning or error"), "{log}");
    assert_close(&format!("libcosim, {plant}, fixed impedance"), rms, fixed, 0.02);
    let frozen = run_rms(plant, "qlmpvic", w, &b.dir.join(format!("run-{plant}-frozen-cosim")));
    let weights = ["--controller", "qlmpvic", "--weights", w.to_str().unwrap()];
    let (rms, _) = engine_rms(&[&["libcosim", ssp.to_str().unwrap(), "--step", "0.008333333333333333"][..], &weights[..]].concat());
    assert_close(&format!("libcosim at 1/120 s, {plant}, frozen Q-LMPVIC"), rms, frozen, 0.05);
    let (late, _) = engine_rms(&[&["libcosim", ssp.to_str().unwrap()][..], &weights[..]].concat());
    assert!((late / rms - 1.0).abs() > 0.002, "{plant}: the step does not reach the loop: {late:.3} N at 1/60 s, {rms:.3} N at 1/120 s");
    assert_close(&format!("libcosim at 1/60 s, {plant}, frozen Q-LMPVIC"), late, frozen, 0.08);
}

#[test]
fn each_ssp_archive_holds_its_system_and_both_fmus() {
    let b = built();
    for (ssp, plant) in [("lab-loop.ssp", "qlmpvic_lab.fmu"), ("panda-lift-loop.ssp", "qlmpvic_panda.fmu")] {
        let mut zip = zip::ZipArchive::new(std::fs::File::open(b.dir.join(ssp)).unwrap()).unwrap();
        let mut names: Vec<String> = zip.file_names().map(String::from).collect();
        names.sort();
        assert_eq!(names, ["SystemStructure.ssd".to_string(), "resources/qlmpvic.fmu".into(), format!("resources/{plant}")], "{ssp}");
        let mut ssd = String::new();
        std::io::Read::read_to_string(&mut zip.by_name("SystemStructure.ssd").unwrap(), &mut ssd).unwrap();
        assert!(ssd.contains("xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\"") && ssd.contains("version=\"1.0\""));
        for f in ["qlmpvic.fmu", plant] {
            let mut packed = Vec::new();
            std::io::Read::read_to_end(&mut zip.by_name(&format!("resources/{f}")).unwrap(), &mut packed).unwrap();
            assert!(packed == std::fs::read(b.dir.join(f)).unwrap(), "{f} in {ssp} is not the FMU written beside it");
        }
    }
}
