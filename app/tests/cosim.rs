//! The whole loop in co-simulation engines we did not write: the controller FMU and
//! the lab plant FMU connected by hand in FMPy, and lab-loop.ssp loaded as it is by
//! libcosim, agree with `qlmpvic run --plant lab` on the human's RMS force.
//!
//! Measured (AMD EPYC, seeds 1, 3, 5, 120 s, communication step 1/60 s): the fixed
//! impedance 0.3 % above `run` in both engines; frozen Q-LMPVIC 0.4 % above in FMPy
//! and 4.7-4.9 % above in libcosim, whose fixed-step algorithm hands each output to
//! the connected inputs after the step (Jacobi), so the plant takes each command one
//! communication step late; at 1/120 s that is 2.2-2.3 %.

use std::path::Path;
use std::process::Command;

mod common;
use common::fmus::{built, python, run_ok, workspace};
use common::{qlmpvic, read_json};

/// Seed 3 is none the controller was tuned on.
const SEED: &str = "3";

/// `qlmpvic run --plant lab` for 120 s: the run's RMS force.
fn run_rms(controller: &str, weights: &Path, out: &Path) -> f64 {
    let mut cmd = qlmpvic();
    cmd.args(["run", "--plant", "lab", "--controller", controller, "--seconds", "120", "--seed", SEED, "--out"]).arg(out);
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

#[test]
fn fmpy_validates_the_plant_fmus() {
    let b = built();
    let script = workspace().join("tests/fmu/fmpy_check.py");
    let out = run_ok(Command::new(python()).arg(script).arg("validate").arg(b.plant(2)).arg(b.plant(3)));
    assert_eq!(out.matches("no problems").count(), 2, "{out}");
}

#[test]
fn the_lab_loop_in_fmpy_matches_run() {
    let b = built();
    let (c, p, w) = (b.fmu(2), b.plant(2), b.weights.clone());
    let fixed = run_rms("fixed", &w, &b.dir.join("run-fixed"));
    let (rms, _) = engine_rms(&["fmpy", c.to_str().unwrap(), p.to_str().unwrap(), "--controller", "fixed"]);
    assert_close("FMPy, fixed impedance", rms, fixed, 0.02);
    let frozen = run_rms("qlmpvic", &w, &b.dir.join("run-frozen"));
    let (rms, _) = engine_rms(&["fmpy", c.to_str().unwrap(), p.to_str().unwrap(), "--controller", "qlmpvic", "--weights", w.to_str().unwrap()]);
    assert_close("FMPy, frozen Q-LMPVIC", rms, frozen, 0.02);
    // The two controllers' loops differ by more than the tolerance: the check tells them apart.
    assert!((frozen / fixed - 1.0).abs() > 0.04, "frozen Q-LMPVIC {frozen:.3} N vs fixed {fixed:.3} N");
}

#[test]
fn libcosim_runs_the_lab_loop_ssp_and_matches_run() {
    let b = built();
    let (ssp, w) = (b.dir.join("lab-loop.ssp"), b.weights.clone());
    let fixed = run_rms("fixed", &w, &b.dir.join("run-fixed-cosim"));
    let (rms, log) = engine_rms(&["libcosim", ssp.to_str().unwrap(), "--controller", "fixed"]);
    assert!(log.contains("has no warning or error"), "{log}");
    assert_close("libcosim, fixed impedance", rms, fixed, 0.02);
    let frozen = run_rms("qlmpvic", &w, &b.dir.join("run-frozen-cosim"));
    let weights = ["--controller", "qlmpvic", "--weights", w.to_str().unwrap()];
    let (rms, _) = engine_rms(&[&["libcosim", ssp.to_str().unwrap(), "--step", "0.008333333333333333"][..], &weights[..]].concat());
    assert_close("libcosim at 1/120 s, frozen Q-LMPVIC", rms, frozen, 0.05);
    let (late, _) = engine_rms(&[&["libcosim", ssp.to_str().unwrap()][..], &weights[..]].concat());
    assert!(late > rms, "at 1/60 s the command arrives later than at 1/120 s: {late:.3} N vs {rms:.3} N");
    assert_close("libcosim at 1/60 s, frozen Q-LMPVIC", late, frozen, 0.08);
}

#[test]
fn the_ssp_archive_holds_the_system_and_both_fmus() {
    let b = built();
    let mut zip = zip::ZipArchive::new(std::fs::File::open(b.dir.join("lab-loop.ssp")).unwrap()).unwrap();
    let mut names: Vec<String> = zip.file_names().map(String::from).collect();
    names.sort();
    assert_eq!(names, ["SystemStructure.ssd", "resources/qlmpvic.fmu", "resources/qlmpvic_lab.fmu"]);
    let mut ssd = String::new();
    std::io::Read::read_to_string(&mut zip.by_name("SystemStructure.ssd").unwrap(), &mut ssd).unwrap();
    assert!(ssd.contains("xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\"") && ssd.contains("version=\"1.0\""));
    for f in ["qlmpvic.fmu", "qlmpvic_lab.fmu"] {
        let mut packed = Vec::new();
        std::io::Read::read_to_end(&mut zip.by_name(&format!("resources/{f}")).unwrap(), &mut packed).unwrap();
        assert!(packed == std::fs::read(b.dir.join(f)).unwrap(), "{f} in the SSP is not the FMU written beside it");
    }
}
