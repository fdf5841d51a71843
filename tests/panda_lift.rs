//! The lift scenario on the rapier Panda with a pre-trained Q-LMPVIC (issue "Rapier
//! Panda simulator"): ten up-and-down motions, no wall violation above 5 mm, no NaN,
//! and less human force than the fixed impedance.

use std::path::Path;

use qlmpvic_control::{ControllerKind, HighLevelController, Interval, QlmpcConfig};
use qlmpvic_sim::panda::plant::{simulate, PandaOptions};
use qlmpvic_sim::panda::scene::PandaScene;

#[test]
fn pretrained_qlmpvic_lifts_ten_times_with_less_force_than_fixed() {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let scene = PandaScene::load(&assets, "lift").unwrap();
    let cfg = QlmpcConfig { setpoint_bounds: Interval::new(0.3, 0.7), seed: 1, diagnostics: false, ..QlmpcConfig::default() };
    let mut q: Vec<Box<dyn HighLevelController>> = vec![ControllerKind::Qlmpvic.build(cfg.clone())];
    // Pre-training with another subject, as `run --pretrain-seconds 300` does.
    let pre = PandaOptions { seconds: 300.0, seed: 1 + 7919, ..PandaOptions::default() };
    simulate(&assets, &scene, &pre, &mut q, &mut |_| {}).unwrap();
    // Ten up-and-down motions: 10 x (2.5 s up + 1.5 s dwell + 2.5 s down + 1.5 s dwell).
    let opts = PandaOptions { seconds: 80.0, seed: 1, ..PandaOptions::default() };
    let learned = simulate(&assets, &scene, &opts, &mut q, &mut |_| {}).unwrap();
    let mut f: Vec<Box<dyn HighLevelController>> = vec![ControllerKind::Fixed.build(cfg)];
    let fixed = simulate(&assets, &scene, &opts, &mut f, &mut |_| {}).unwrap();
    // Ten tops reached: the TCP rises above 0.64 m in each 8 s cycle.
    for cycle in 0..10 {
        let (t0, t1) = (cycle as f64 * 8.0, cycle as f64 * 8.0 + 8.0);
        let top = learned.trace.iter().zip(&learned.arm).filter(|(r, _)| r.t >= t0 && r.t < t1).map(|(_, a)| a.tcp[2]).fold(0.0, f64::max);
        assert!(top > 0.64, "cycle {cycle}: top {top}");
    }
    assert!(learned.metrics.max_wall_violation_m < 0.005, "{}", learned.metrics.max_wall_violation_m);
    assert!(learned.trace.iter().all(|r| r.f_h.is_finite() && r.x.is_finite()));
    assert!(
        learned.metrics.rms_force_n < fixed.metrics.rms_force_n,
        "Q-LMPVIC {} N vs fixed {} N",
        learned.metrics.rms_force_n,
        fixed.metrics.rms_force_n
    );
}
