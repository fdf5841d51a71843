//! The controller FMUs through a third-party master (FMPy) and through the
//! simulator's own master (`run --controller-fmu`).
//!
//! FMPy and libcosim run from the workspace's .venv (made here with pip when it is
//! missing, as .ci/run does), or from the interpreter named by QLMPVIC_PYTHON.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::fmus::{built, python, run_ok, workspace};
use common::{qlmpvic, read_json};
use qlmpvic_control::{HighLevelController, Measurement, Qlmpc, QlmpcConfig};
use qlmpvic_sim::metrics::rms_force_between;

fn fmpy(args: &[&str]) -> String {
    let script = workspace().join("tests/fmu/fmpy_check.py");
    run_ok(Command::new(python()).arg(script).args(args))
}

#[test]
fn fmpy_validates_and_simulates_both_fmus() {
    let b = built();
    let (two, three) = (b.fmu(2), b.fmu(3));
    let out = fmpy(&["validate", two.to_str().unwrap(), three.to_str().unwrap()]);
    assert_eq!(out.matches("no problems").count(), 2, "{out}");
    for f in [two, three] {
        let out = fmpy(&["simulate", f.to_str().unwrap()]);
        assert!(out.contains("while pushed up"), "{out}");
    }
}

#[test]
fn get_state_step_set_state_replays_through_fmpy() {
    for v in [2, 3] {
        let out = fmpy(&["state", built().fmu(v).to_str().unwrap()]);
        assert!(out.contains("replays 40 steps exactly") && out.contains("another instance restored from it"), "{out}");
    }
}

/// libcosim (the Open Simulation Platform's engine, on the FMI Library) runs the FMI 2.0
/// FMU at 10 ms steps with the setpoint following a push, and logs no problem with the
/// model description.
#[test]
fn libcosim_runs_the_fmi2_fmu_without_a_warning() {
    let script = workspace().join("tests/fmu/libcosim_check.py");
    let out = run_ok(Command::new(python()).arg(script).arg(built().fmu(2)));
    assert!(out.contains("while pushed up") && out.contains("has no warning or error"), "{out}");
}

/// The FMU gives the host back its floating-point mode: Python's denormal arithmetic
/// is the same after instantiate, doStep with training events, state calls and terminate.
#[test]
fn the_fmu_leaves_the_hosts_floating_point_mode_alone() {
    for v in [2, 3] {
        let out = fmpy(&["float-mode", built().fmu(v).to_str().unwrap()]);
        assert!(out.contains("before and after instantiate"), "{out}");
    }
}

/// The in-process controller on the inputs FMPy gave the FMU, acting at the same
/// times (the FMU's rule: every t_k = k T inside the step [t, t + h), one within T / 1000
/// of its end left to the next).
fn in_process_outputs(rows: &[Vec<f64>], h: f64, seed: u64, weights: &Path) -> Vec<[f64; 2]> {
    let cfg = QlmpcConfig::default().with_seed(seed);
    let mut c = Qlmpc::new(cfg.clone());
    c.load_weights(&std::fs::read(weights).unwrap()).unwrap();
    let mut actions = 0u64;
    let mut u = [f64::NAN; 2];
    let mut out = Vec::new();
    for (k, r) in rows.iter().enumerate() {
        let end = k as f64 * h + h;
        while (actions as f64) * cfg.base.control_period < end - (1e-9 * end.abs().max(1.0)).max(1e-3 * cfg.base.control_period) {
            let a = c.act(Measurement::new(r[2], r[1], r[3]));
            u = [a.setpoint, a.damping_ratio];
            actions += 1;
        }
        out.push(u);
    }
    out
}

#[test]
fn fmu_driven_by_fmpy_matches_the_in_process_controller() {
    let b = built();
    for v in [2, 3] {
        let csv = b.dir.join(format!("drive-{v}.csv"));
        // 0.05 s steps: not the control period, so actions fall inside steps.
        fmpy(&["drive", b.fmu(v).to_str().unwrap(), "0.05", "7", csv.to_str().unwrap()]);
        let text = std::fs::read_to_string(&csv).unwrap();
        let rows: Vec<Vec<f64>> = text.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
        assert_eq!(rows.len(), 240);
        let expected = in_process_outputs(&rows, 0.05, 7, &b.weights);
        for (k, (r, e)) in rows.iter().zip(&expected).enumerate() {
            assert_eq!([r[4], r[5]], *e, "FMI {v}, step {k} at t = {}", r[0]);
        }
        let moved = rows.iter().map(|r| r[4]).fold(f64::NEG_INFINITY, f64::max) - rows[0][4];
        assert!(moved > 0.05, "the setpoint hardly moved ({moved} m): the comparison would be weak");
    }
}

/// Garbage in x, xdot and f_h reaches the learned path through the FMU (both versions,
/// learning on, faults from 20 to 40 s, three seeds): the outputs stay finite and in
/// bounds, every rejected or refused input is counted, the actor never fails over, and
/// the minute from 120 s needs about the force of a clean run. A learning run that lost
/// 60 periods diverges from the clean one: over seeds 9-13 the faulted minute needed
/// 0.94-1.36x the clean one's force (mean 1.11), so the claim is on the mean of three
/// seeds (within 1.25x) and a poisoned learner's bound on each (1.6x).
#[test]
fn garbage_through_the_fmu_is_rejected_and_leaves_it_acting_as_well() {
    use qlmpvic_fmi::master::FmuController;
    use qlmpvic_sim::faults::{FaultSchedule, Faulty};
    use qlmpvic_sim::lab::{simulate, LabScene};
    use qlmpvic_sim::plant::RunOptions;
    let b = built();
    let scene = LabScene::lift();
    let cfg = scene.controller_config(9);
    let run = |v: u32, seed: u64, schedule: FaultSchedule| {
        let opts = RunOptions { seconds: 180.0, seed, ..RunOptions::default() };
        let mut c = FmuController::load(&b.fmu(v), &cfg, Some(&b.weights)).unwrap();
        let mut f = Faulty::new(&mut c, schedule, cfg.base.limits);
        let out = simulate(&scene, &opts, &mut f, &mut |_| {});
        (out, f.injected, f.must_reject)
    };
    let seeds = [9, 10, 11];
    let runs: Vec<_> = std::thread::scope(|s| {
        let jobs: Vec<_> = [2, 3]
            .into_iter()
            .flat_map(|v| seeds.map(|seed| (v, seed)))
            .flat_map(|(v, seed)| [false, true].map(|faults| (v, seed, faults)))
            .map(|(v, seed, faults)| {
                let schedule = if faults { FaultSchedule { periods: (121, 240), every: 2 } } else { FaultSchedule { periods: (1, 0), every: 1 } };
                let run = &run;
                s.spawn(move || (v, seed, run(v, seed, schedule)))
            })
            .collect();
        jobs.into_iter().map(|j| j.join().unwrap()).collect()
    });
    for version in runs.chunks(2 * seeds.len()) {
        let mut ratios = Vec::new();
        for pair in version.chunks(2) {
            let [(v, seed, (clean, _, _)), (_, _, (hit, injected, must_reject))] = pair else { unreachable!() };
            for r in &hit.trace {
                assert!(cfg.base.setpoint_bounds.contains(r.setpoint) && cfg.base.damping_bounds.contains(r.damping_ratio), "FMI {v}: {r:?}");
            }
            let (a, e) = (rms_force_between(&clean.trace, 120.0, 180.0), rms_force_between(&hit.trace, 120.0, 180.0));
            eprintln!("FMI {v}, seed {seed}: {injected} faults, {must_reject} rejected; effort in the minute from 120 s {e:.2} N, clean {a:.2} N");
            assert_eq!(*injected, 60);
            assert_eq!(hit.stats[0].unsafe_input_events, *must_reject, "FMI {v}: the FMU counts every rejected input");
            assert!(*must_reject == 60 && clean.stats[0].unsafe_input_events == 0, "FMI {v}: {must_reject}");
            assert!(hit.stats[0].train_events >= 150, "FMI {v}: {} training events", hit.stats[0].train_events);
            assert_eq!(hit.stats[0].fallback_events, 0, "FMI {v}, seed {seed}: the actor failed over after the faults");
            assert!(e <= 1.6 * a, "FMI {v}, seed {seed}: effort after the faults {e:.2} N vs {a:.2} N clean");
            ratios.push(e / a);
        }
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        assert!(mean <= 1.25, "FMI {}: effort after the faults {mean:.2}x the clean runs' on average ({ratios:.2?})", version[0].0);
    }
}

#[test]
fn run_with_the_fmu_gives_the_same_trace_as_in_process() {
    let b = built();
    let common = ["run", "--seconds", "8", "--seed", "3"];
    let direct = b.dir.join("direct");
    run_ok(qlmpvic().args(common).arg("--weights").arg(&b.weights).arg("--out").arg(&direct));
    let reference = std::fs::read(direct.join("trace.csv")).unwrap();
    for v in [2, 3] {
        let out = b.dir.join(format!("via-fmu{v}"));
        run_ok(qlmpvic().args(common).arg("--controller-fmu").arg(b.fmu(v)).arg("--weights").arg(&b.weights).arg("--out").arg(&out));
        let trace = std::fs::read(out.join("trace.csv")).unwrap();
        assert!(trace == reference, "FMI {v}: the trace differs from the in-process controller's");
        let json = read_json(&out.join("run.json"));
        assert_eq!(json["controller"], "qlmpvic-fmu");
        assert_eq!(json["control_steps"], 48);
    }
}

#[test]
fn render_with_the_fmu_draws_the_same_run_as_in_process() {
    let b = built();
    let common = ["render", "--scene", "lift", "--seconds", "2", "--seed", "5", "--fps", "4", "--width", "160", "--height", "90"];
    let direct = b.dir.join("render-direct");
    run_ok(qlmpvic().args(common).arg("--weights").arg(&b.weights).arg("--out").arg(&direct));
    let via = b.dir.join("render-fmu");
    run_ok(qlmpvic().args(common).arg("--controller-fmu").arg(b.fmu(3)).arg("--weights").arg(&b.weights).arg("--out").arg(&via));
    let trace = |d: &Path| std::fs::read(d.join("lift/trace.csv")).unwrap();
    assert!(trace(&direct) == trace(&via), "the rendered run through the FMU differs from the in-process one");
    for i in 0..8 {
        assert!(via.join(format!("lift/frame_{i:05}.png")).is_file(), "frame {i} missing");
    }
    let json = read_json(&via.join("lift/run.json"));
    assert_eq!(json["controller"], "qlmpvic-fmu");
}

#[test]
fn controller_fmu_errors_are_one_line_with_exit_code_2() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let bogus = dir.join("not-an.fmu");
    std::fs::write(&bogus, b"hello").unwrap();
    for (path, needle) in [(bogus.clone(), "not an FMU archive"), (dir.join("missing.fmu"), "missing.fmu")] {
        let out = qlmpvic().args(["run", "--seconds", "1", "--controller-fmu"]).arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{err}");
    }
}

const FMI2_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

const FMI3_FUNCTIONS: [&str; 75] = [
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution",
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3EnterEventMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt8",
    "fmi3GetUInt8",
    "fmi3GetInt16",
    "fmi3GetUInt16",
    "fmi3GetInt32",
    "fmi3GetUInt32",
    "fmi3GetInt64",
    "fmi3GetUInt64",
    "fmi3GetBoolean",
    "fmi3GetString",
    "fmi3GetBinary",
    "fmi3GetClock",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt8",
    "fmi3SetUInt8",
    "fmi3SetInt16",
    "fmi3SetUInt16",
    "fmi3SetInt32",
    "fmi3SetUInt32",
    "fmi3SetInt64",
    "fmi3SetUInt64",
    "fmi3SetBoolean",
    "fmi3SetString",
    "fmi3SetBinary",
    "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetVariableDependencies",
    "fmi3GetFMUState",
    "fmi3SetFMUState",
    "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3EvaluateDiscreteStates",
    "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
    "fmi3EnterStepMode",
    "fmi3GetOutputDerivatives",
    "fmi3DoStep",
    "fmi3ActivateModelPartition",
];

/// The exported symbols of the library at `path` that `names` lists but it lacks.
fn missing_functions(path: &Path, names: &[&str]) -> Vec<String> {
    let lib = unsafe { libloading::Library::new(path) }.unwrap();
    names.iter().filter(|n| unsafe { lib.get::<unsafe extern "C" fn()>(n.as_bytes()) }.is_err()).map(|n| n.to_string()).collect()
}

#[test]
fn each_archive_holds_the_layout_and_exports_every_function() {
    use std::io::Read;
    let b = built();
    for (v, platform, names) in [(2, "linux64", &FMI2_FUNCTIONS[..]), (3, "x86_64-linux", &FMI3_FUNCTIONS[..])] {
        let panda_resources = ["resources/panda/panda.urdf", "resources/scenes/lift.toml", "resources/scenes/sealing-gun.toml"];
        for (fmu, id, resources) in [
            (b.fmu(v), "qlmpvic", &["resources/qlmpvic.weights"][..]),
            (b.plant(v), "qlmpvic_lab", &[][..]),
            (b.panda(v), "qlmpvic_panda", &panda_resources[..]),
        ] {
            let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
            let mut files: Vec<String> = zip.file_names().map(String::from).collect();
            files.sort();
            let so = format!("binaries/{platform}/{id}.so");
            let mut expected = vec![so.clone(), "modelDescription.xml".into()];
            expected.extend(resources.iter().map(|r| r.to_string()));
            assert_eq!(files, expected, "{}", fmu.display());
            let mut bytes = Vec::new();
            zip.by_name(&so).unwrap().read_to_end(&mut bytes).unwrap();
            let path = b.dir.join(format!("probe-{id}-{v}.so"));
            std::fs::write(&path, bytes).unwrap();
            assert_eq!(missing_functions(&path, names), Vec::<String>::new(), "{}", fmu.display());
        }
        let mut zip = zip::ZipArchive::new(std::fs::File::open(b.fmu(v)).unwrap()).unwrap();
        let mut shipped = Vec::new();
        zip.by_name("resources/qlmpvic.weights").unwrap().read_to_end(&mut shipped).unwrap();
        assert!(shipped == std::fs::read(&b.weights).unwrap(), "the shipped weights are not the ones given");
    }
}
