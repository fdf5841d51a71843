//! `qlmpvic compare` end to end on the lab plant: every file, determinism, figure sizes.

mod common;
use common::{assert_ok, qlmpvic, read_json};

fn compare(out: &std::path::Path, jobs: &str) -> std::process::Output {
    qlmpvic()
        .args([
            "compare",
            "--plant",
            "lab",
            "--subjects",
            "2",
            "--pretrain-seconds",
            "0",
            "--seconds",
            "15",
            "--seed",
            "9",
            "--model-minutes",
            "0.5",
            "--jobs",
            jobs,
        ])
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn a_two_subject_lab_comparison_writes_every_file_and_repeats_exactly() {
    let base = std::env::temp_dir().join(format!("qlmpvic-compare-{}", std::process::id()));
    let (a, b) = (base.join("a"), base.join("b"));
    let st = compare(&a, "2");
    assert_ok(&st);
    for f in [
        "results.json",
        "report.md",
        "report.html",
        "criteria.png",
        "criteria.svg",
        "force_setpoint.png",
        "force_setpoint.svg",
        "model_fit.png",
        "model_fit.svg",
        "sontag.png",
        "sontag.svg",
        "closed_loop_field.png",
        "closed_loop_field.svg",
    ] {
        assert!(std::fs::metadata(a.join(f)).map(|m| m.len() > 500).unwrap_or(false), "{f} missing or empty");
    }
    for (f, size) in [
        ("criteria.png", (1600, 1250)),
        ("force_setpoint.png", (1400, 800)),
        ("model_fit.png", (1400, 600)),
        ("sontag.png", (1300, 600)),
        ("closed_loop_field.png", (900, 700)),
    ] {
        let img = image::open(a.join(f)).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), size, "{f}");
        // Not blank: the bars and lines put many non-white pixels on the page.
        let ink = img.pixels().filter(|p| p.0[..3].iter().any(|&c| c < 200)).count();
        assert!(ink > 20_000, "{f}: only {ink} drawn pixels");
    }
    let json = read_json(&a.join("results.json"));
    assert_eq!(json["runs"].as_array().unwrap().len(), 8);
    for c in ["qlmpvic", "mbrlc", "fixed", "tuned-fixed"] {
        assert!(json["summary"][c]["effort_rms_n"]["mean"].as_f64().unwrap() > 1.0, "{c}");
    }
    // The oracle picks its constant on another noise seed among points that include the
    // default: it may not need more force than the default fixed impedance.
    let effort = |c: &str| json["summary"][c]["effort_rms_n"]["mean"].as_f64().unwrap();
    assert!(effort("tuned-fixed") < 1.02 * effort("fixed"), "tuned {} fixed {}", effort("tuned-fixed"), effort("fixed"));
    let tuned: Vec<_> = json["runs"].as_array().unwrap().iter().filter(|r| r["controller"] == "tuned-fixed").collect();
    assert!(tuned.iter().all(|r| r["tuned_damping_ratio"].as_f64().is_some() && r["tuned_lead_gain"].as_f64().is_some()));
    assert!(json["paired_qlmpvic_vs_mbrlc"]["effort_rms_n"]["p_value"].as_f64().is_some());
    for c in ["qlmpvic", "mbrlc", "fixed", "tuned-fixed"] {
        let worst = json["summary"][c]["worst_wall_violation_m"].as_f64().unwrap();
        assert!(worst.is_finite() && worst >= 0.0, "{c}: {worst}");
    }
    // The fixed impedance and Q-LMPVIC's warm-up exploration (low damping ratios, held
    // by the wall brake near a wall) stay inside.
    for c in ["qlmpvic", "fixed"] {
        let worst = json["summary"][c]["worst_wall_violation_m"].as_f64().unwrap();
        assert!(worst < 0.005, "{c}: {worst} m past a wall");
    }
    assert!(json["runs"].as_array().unwrap().iter().all(|r| r["wall_violation_m"].as_f64().is_some()));
    assert!(json["model"]["losses"][0]["test"].as_f64().is_some_and(|v| v > 0.0));
    let md = std::fs::read_to_string(a.join("report.md")).unwrap();
    assert!(md.contains("| effort_rms_n |") && md.contains("departs from the paper"), "{md}");
    // One thread instead of two: the same numbers, byte for byte.
    let st = compare(&b, "1");
    assert!(st.status.success());
    assert!(std::fs::read(a.join("results.json")).unwrap() == std::fs::read(b.join("results.json")).unwrap(), "results.json differs");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn training_validation_writes_a_curve_per_minute_and_the_catch_up_time() {
    let out = std::env::temp_dir().join(format!("qlmpvic-training-{}", std::process::id()));
    let st = qlmpvic()
        .args(["compare", "--training", "--subjects", "2", "--seconds", "60", "--pretrain-seconds", "20", "--seed", "4"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_ok(&st);
    let json = read_json(&out.join("training.json"));
    assert_eq!(json["per_minute"].as_array().unwrap().len(), 1);
    assert!(json["per_minute"][0]["effort_rms_n"]["mean"].as_f64().unwrap() > 1.0);
    assert_eq!(json["minutes_until_effort_within_10_percent"].as_array().unwrap().len(), 2);
    assert!(json["pretrained_effort_rms_n"].as_f64().unwrap() > 1.0);
    let img = image::open(out.join("training.png")).unwrap();
    assert_eq!((img.width(), img.height()), (1000, 600));
    assert!(std::fs::read_to_string(out.join("training.md")).unwrap().contains("| 1 |"));
    // --set reaches the naive and the pre-trained controller (a slow setpoint needs more force).
    let slow = out.join("slow");
    let st = qlmpvic()
        .args(["compare", "--training", "--subjects", "2", "--seconds", "60", "--pretrain-seconds", "20", "--seed", "4", "--set", "setpoint_rate_limit=0.01"])
        .arg("--out")
        .arg(&slow)
        .output()
        .unwrap();
    assert_ok(&st);
    let slow = read_json(&slow.join("training.json"));
    let effort = |j: &serde_json::Value| j["per_minute"][0]["effort_rms_n"]["mean"].as_f64().unwrap();
    assert!(effort(&slow) > 1.2 * effort(&json), "{} against {}", effort(&slow), effort(&json));
    assert!(slow["pretrained_effort_rms_n"].as_f64().unwrap() > 1.2 * json["pretrained_effort_rms_n"].as_f64().unwrap());
    let st = qlmpvic().args(["compare", "--training", "--subjects", "1", "--set", "no_such=1"]).arg("--out").arg(out.join("bad")).output().unwrap();
    assert_eq!(st.status.code(), Some(2), "a bad --set");
    assert!(!out.join("bad").exists());
    let st = qlmpvic().args(["compare", "--training", "--plant", "panda", "--subjects", "1"]).arg("--out").arg(&out).output().unwrap();
    assert_eq!(st.status.code(), Some(2), "the training validation is on the lab");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_ablation_writes_a_row_per_variant_and_refuses_a_bad_setting() {
    let out = std::env::temp_dir().join(format!("qlmpvic-ablation-{}", std::process::id()));
    let args = ["compare", "--ablation", "--plant", "lab", "--subjects", "2", "--pretrain-seconds", "0", "--seconds", "10", "--seed", "3"];
    let st = qlmpvic().args(args).arg("--out").arg(&out).output().unwrap();
    assert_ok(&st);
    let json = read_json(&out.join("ablation.json"));
    let rows = json["variants"].as_array().unwrap();
    assert_eq!(rows.len(), 21, "20 variants and the fixed impedance");
    assert_eq!(rows[0]["variant"], "as shipped");
    assert!(rows.iter().any(|r| r["variant"] == "paper's ensemble width"), "{rows:?}");
    assert!(rows.iter().all(|r| r["effort_rms_n"].as_f64().is_some_and(|e| e > 1.0)), "{rows:?}");
    let md = std::fs::read_to_string(out.join("ablation.md")).unwrap();
    assert!(md.contains("| no supervisor |") && md.contains("| fixed impedance |"), "{md}");
    let bad = qlmpvic().args(args).args(["--set", "no_such=1"]).arg("--out").arg(&out).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("no_such") && err.lines().count() == 1, "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

/// A `compare` killed with SIGKILL at any moment leaves each of its files (results.json,
/// the reports, the figures) whole, byte-identical to an uninterrupted run's, or absent.
#[test]
fn a_comparison_killed_at_any_moment_leaves_whole_files_or_none() {
    let args = [
        "compare",
        "--plant",
        "lab",
        "--subjects",
        "3",
        "--controllers",
        "fixed",
        "--pretrain-seconds",
        "0",
        "--seconds",
        "60",
        "--model-minutes",
        "0.5",
        "--seed",
        "5",
        "--jobs",
        "1",
    ];
    let base = std::env::temp_dir().join(format!("qlmpvic-compare-kill-{}", std::process::id()));
    let reference = base.join("ref");
    let t0 = std::time::Instant::now();
    assert_ok(&qlmpvic().args(args).arg("--out").arg(&reference).output().unwrap());
    let whole = t0.elapsed().as_secs_f64();
    let files: Vec<(String, Vec<u8>)> =
        std::fs::read_dir(&reference).unwrap().map(|e| e.unwrap()).map(|e| (e.file_name().into_string().unwrap(), std::fs::read(e.path()).unwrap())).collect();
    assert!(
        files.iter().any(|(n, _)| n == "results.json") && files.iter().any(|(n, _)| n == "report.html"),
        "{:?}",
        files.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    let mut present = Vec::new();
    for (k, f) in [0.2, 0.5, 0.7, 0.8, 0.85, 0.9, 0.95, 0.98, 1.0, 1.05].into_iter().enumerate() {
        let out = base.join(format!("kill-{k}"));
        let mut child = qlmpvic().args(args).arg("--out").arg(&out).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(f * whole));
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        let mut n = 0;
        for (name, bytes) in &files {
            if let Ok(b) = std::fs::read(out.join(name)) {
                assert!(&b == bytes, "kill at {f:.2} of the run: {name} is not whole ({} of {} bytes)", b.len(), bytes.len());
                n += 1;
            }
        }
        present.push(n);
    }
    eprintln!("files present after each kill (of {}): {present:?} (one run: {whole:.1} s)", files.len());
    // The kills must have landed both before and among the writes, or the test shows nothing.
    assert!(present.iter().any(|&n| n < files.len()), "{present:?}");
    let _ = std::fs::remove_dir_all(&base);
}
