//! The learning claims of the controller-core issue on the 1-DoF lab.

use qlmpvic_control::replay::Transition;
use qlmpvic_control::{FixedImpedance, Qlmpc};
use qlmpvic_sim::lab::{simulate, LabOptions, LabScene};
use qlmpvic_sim::metrics::{rms_force_between, sign_changes, OSCILLATION_SPEED};

#[test]
fn ensemble_beats_predicting_no_change_on_held_out_lab_data() {
    let scene = LabScene::lift();
    // Training data: 70 s with Q-LMPVIC learning (its warm-up explores); held out: another subject.
    let mut q = Qlmpc::new(scene.controller_config(5));
    simulate(&scene, &LabOptions { seconds: 70.0, seed: 5, ..LabOptions::default() }, &mut q, &mut |_| {});
    let mut probe = Qlmpc::new(scene.controller_config(6));
    simulate(&scene, &LabOptions { seconds: 40.0, seed: 99, ..LabOptions::default() }, &mut probe, &mut |_| {});
    let held: Vec<Transition> = probe.buffer().iter().copied().collect();
    assert!(held.len() > 200);
    let scale = [0.1, 0.05, 10.0];
    let model = q.ensemble_mut().prediction_error(&held, scale);
    let no_change: f64 = held
        .iter()
        .map(|t| {
            let d = t.delta();
            (0..3).map(|i| (d[i] / scale[i]).powi(2)).sum::<f64>()
        })
        .sum::<f64>()
        / held.len() as f64;
    assert!(model < 0.5 * no_change, "model error {model} vs no-change {no_change}");
}

#[test]
fn same_seed_gives_an_identical_trace() {
    let scene = LabScene::lift();
    let run = || {
        let mut q = Qlmpc::new(scene.controller_config(11));
        simulate(&scene, &LabOptions { seconds: 20.0, seed: 11, ..LabOptions::default() }, &mut q, &mut |_| {}).trace
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), b.len());
    assert!(a.iter().zip(&b).all(|(r, s)| r == s), "traces differ");
    let mut q = Qlmpc::new(scene.controller_config(12));
    let c = simulate(&scene, &LabOptions { seconds: 20.0, seed: 12, ..LabOptions::default() }, &mut q, &mut |_| {}).trace;
    assert!(a.iter().zip(&c).any(|(r, s)| r != s), "another seed must give another trace");
}

/// The learning claim. It does not hold yet (see README, "Status"): the
/// learned policy settles at about 24-25 N RMS against 18.9 N for `fixed`. Run with
/// `cargo test --release -- --ignored` to check progress.
#[test]
#[ignore = "Q-LMPVIC does not yet beat the fixed baseline on the lab (README, Status)"]
fn qlmpvic_learns_to_beat_fixed_without_oscillating() {
    let scene = LabScene::lift();
    for seed in [1, 2, 3] {
        let opts = LabOptions { seconds: 300.0, seed, ..LabOptions::default() };
        let mut q = Qlmpc::new(scene.controller_config(seed));
        let learned = simulate(&scene, &opts, &mut q, &mut |_| {});
        let mut f = FixedImpedance::new(scene.controller_config(seed));
        let fixed = simulate(&scene, &opts, &mut f, &mut |_| {});
        let first = rms_force_between(&learned.trace, 0.0, 60.0);
        let last = rms_force_between(&learned.trace, 240.0, 300.0);
        let fixed_last = rms_force_between(&fixed.trace, 240.0, 300.0);
        assert!(last < first, "seed {seed}: last {last} first {first}");
        assert!(last < fixed_last, "seed {seed}: last {last} fixed {fixed_last}");
        let osc = |rows: &[qlmpvic_sim::metrics::TraceRow]| {
            let tail: Vec<_> = rows.iter().filter(|r| r.t >= 240.0).collect();
            let v: Vec<f64> = tail.iter().map(|r| r.xdot).collect();
            let m: Vec<bool> = tail.iter().map(|r| r.dwelling).collect();
            sign_changes(&v, &m, OSCILLATION_SPEED)
        };
        // Margin: 2 extra sign changes per minute (one small settling wobble every 10 dwells).
        assert!(osc(&learned.trace) <= osc(&fixed.trace) + 2, "seed {seed}: oscillations");
    }
}
