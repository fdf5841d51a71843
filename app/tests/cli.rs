//! The `qlmpvic` command line: outputs and error handling.

mod common;
use common::{assert_ok, qlmpvic, read_json, tmpdir};

#[test]
fn run_writes_run_json_and_trace_csv() {
    let out = tmpdir("test", "run");
    let st = qlmpvic()
        .args(["run", "--plant", "lab", "--scene", "lift", "--controller", "fixed", "--seconds", "12", "--seed", "4"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_ok(&st);
    let json = read_json(&out.join("run.json"));
    for key in [
        "scene",
        "plant",
        "controller",
        "seed",
        "sim_seconds",
        "wall_seconds",
        "rms_force_n",
        "mean_abs_force_n",
        "peak_force_n",
        "rms_jerk_m_s3",
        "max_wall_violation_m",
        "setpoint_lag_s",
        "oscillations",
        "control_steps",
        "train_events",
        "mean_train_event_ms",
        "max_control_step_ms",
        "unsafe_input_events",
    ] {
        assert!(json.get(key).is_some(), "run.json lacks {key}");
    }
    assert_eq!(json["control_steps"], 72);
    assert!(json["rms_force_n"].as_f64().unwrap() > 1.0);
    let csv = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(csv.starts_with("t,x,xdot,f_h,x_h,setpoint,damping_ratio"));
    assert_eq!(csv.lines().count(), 1 + 1200);
    assert!(!out.join("run.json.tmp").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// A `run` killed with SIGKILL at any moment leaves run.json and trace.csv each whole
/// (the trace byte-identical to an uninterrupted run's) or absent.
#[test]
fn a_run_killed_at_any_moment_leaves_whole_outputs_or_none() {
    let args = ["run", "--plant", "lab", "--scene", "lift", "--controller", "fixed", "--seconds", "900", "--seed", "6"];
    let reference = tmpdir("test", "kill-ref");
    let t0 = std::time::Instant::now();
    assert_ok(&qlmpvic().args(args).arg("--out").arg(&reference).output().unwrap());
    let whole = t0.elapsed().as_secs_f64();
    let trace = std::fs::read(reference.join("trace.csv")).unwrap();
    let keys: Vec<String> = read_json(&reference.join("run.json")).as_object().unwrap().keys().cloned().collect();
    let mut seen = [0usize; 2];
    for (k, f) in [0.3, 0.6, 0.8, 0.9, 0.95, 0.98, 1.0, 1.02, 1.05, 1.1].into_iter().enumerate() {
        let out = tmpdir("test", &format!("kill-{k}"));
        let mut child = qlmpvic().args(args).arg("--out").arg(&out).stderr(std::process::Stdio::null()).spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(f * whole));
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        match std::fs::read(out.join("trace.csv")) {
            Ok(t) => {
                assert!(t == trace, "kill at {f:.2} of the run: trace.csv is not the whole trace ({} of {} bytes)", t.len(), trace.len());
                seen[1] += 1;
            }
            Err(_) => seen[0] += 1,
        }
        if out.join("run.json").exists() {
            let json = read_json(&out.join("run.json"));
            assert!(keys.iter().all(|k| json.get(k).is_some()), "kill at {f:.2}: run.json is not whole");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
    eprintln!("runs killed before their outputs: {}, after: {} (one run: {whole:.2} s)", seen[0], seen[1]);
    let _ = std::fs::remove_dir_all(&reference);
}

/// A typo in a closed set of choices names the choices and the nearest one, on one line.
#[test]
fn a_typo_in_a_choice_lists_the_choices_and_suggests_one() {
    let st = qlmpvic().args(["run", "--plant", "pandaa"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("[possible values: lab, panda]") && err.contains("similar value exists: 'panda'"), "{err}");
    let help = String::from_utf8_lossy(&qlmpvic().args(["render", "--help"]).output().unwrap().stdout).to_string();
    assert!(help.contains("- vulkan: Vulkan only") && help.contains("[possible values: qlmpvic, mbrlc, fixed]"), "{help}");
}

#[test]
fn bad_arguments_exit_2_with_one_line() {
    let cases: [&[&str]; 5] = [
        &["run", "--controller", "pid"],
        &["run", "--scene", "moon"],
        &["run", "--seconds=-3"],
        &["run", "--plant", "mars"],
        &["run", "--controller", "fixed", "--weights", "/nonexistent/w.bin"],
    ];
    for args in cases {
        let out = tmpdir("test", "bad");
        let st = qlmpvic().args(args).arg("--out").arg(&out).output().unwrap();
        assert_eq!(st.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        // Nothing half-made: not even the output folder.
        assert!(!out.exists(), "{args:?}: {} left behind", out.display());
    }
    // A weights file that is not one: named in the error.
    let bad = tmpdir("test", "weights");
    std::fs::create_dir_all(&bad).unwrap();
    let f = bad.join("w.bin");
    std::fs::write(&f, b"not weights").unwrap();
    let st = qlmpvic().args(["run", "--seconds", "1", "--weights"]).arg(&f).arg("--out").arg(&bad).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("w.bin"));
}

#[test]
fn weights_round_trip_through_the_cli() {
    let out = tmpdir("test", "weights-rt");
    let w = out.join("w.qlmv");
    std::fs::create_dir_all(&out).unwrap();
    let st = qlmpvic().args(["run", "--seconds", "5", "--seed", "2", "--save-weights"]).arg(&w).arg("--out").arg(&out).output().unwrap();
    assert_ok(&st);
    let st = qlmpvic().args(["run", "--seconds", "2", "--freeze", "--weights"]).arg(&w).arg("--out").arg(&out).output().unwrap();
    assert_ok(&st);
    let json = read_json(&out.join("run.json"));
    assert_eq!(json["train_events"], 0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn run_on_the_panda_writes_the_arm_columns_and_reports_bad_scenes() {
    let out = tmpdir("test", "panda");
    let st = qlmpvic()
        .args(["run", "--plant", "panda", "--scene", "lift", "--controller", "fixed", "--seconds", "5", "--seed", "1"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_ok(&st);
    let csv = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(csv.lines().next().unwrap().ends_with("tcp_x,tcp_y,tcp_z,q1,q2,q3,q4,q5,q6,q7"));
    assert_eq!(csv.lines().count(), 1 + 500);
    let json = read_json(&out.join("run.json"));
    assert_eq!(json["plant"], "panda");
    assert_eq!(json["control_steps"], 30);
    assert!(json["max_wall_violation_m"].as_f64().unwrap() < 0.005);
    assert!(json["real_time_factor"].as_f64().unwrap() > 0.0);
    // A scene file with a bad key: one line naming the file and the key, exit code 2.
    let bad = out.join("bad.toml");
    let good = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/scenes/lift.toml")).unwrap();
    std::fs::write(&bad, good.replace("fov_deg = 40.0", "fov_deg = 400.0")).unwrap();
    let st = qlmpvic().args(["run", "--plant", "panda", "--seconds", "1", "--scene"]).arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.toml") && err.contains("camera[0].fov_deg") && err.trim().lines().count() == 1, "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn train_writes_one_weights_file_per_axis_that_run_takes_back() {
    let out = tmpdir("test", "train");
    let st = qlmpvic().args(["train", "--scene", "deposition", "--seconds", "3", "--seed", "5", "--out"]).arg(&out).output().unwrap();
    assert_ok(&st);
    for ax in ["x", "y", "z"] {
        assert!(std::fs::metadata(out.join(format!("deposition-{ax}.weights"))).unwrap().len() > 100_000, "axis {ax}");
    }
    let json = read_json(&out.join("deposition-train.json"));
    assert_eq!(json["seed"], 5);
    assert!(json["command"].as_str().unwrap().contains("qlmpvic train --scene deposition"));
    for key in ["path_error_rms_m", "coverage_fraction", "bead_width_cv", "cycle_time_s"] {
        assert!(json.get(key).is_some(), "train.json lacks {key}");
    }
    let run = out.join("run");
    let st = qlmpvic().args(["run", "--scene", "deposition", "--seconds", "2", "--weights"]).arg(&out).arg("--out").arg(&run).output().unwrap();
    assert_ok(&st);
    // One file for three axes, and a folder that lacks an axis, are one-line errors.
    let one = out.join("deposition-x.weights");
    let st = qlmpvic().args(["run", "--scene", "deposition", "--seconds", "1", "--weights"]).arg(&one).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("give a folder"), "{}", String::from_utf8_lossy(&st.stderr));
    std::fs::remove_file(out.join("deposition-y.weights")).unwrap();
    let st = qlmpvic().args(["run", "--scene", "deposition", "--seconds", "1", "--weights"]).arg(&out).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("deposition-y.weights"), "{}", String::from_utf8_lossy(&st.stderr));
    let _ = std::fs::remove_dir_all(&out);
}
