//! The lift scenario on the rapier Panda with a pre-trained Q-LMPVIC (issue "Rapier
//! Panda simulator"): ten up-and-down motions, no wall violation above 5 mm, no NaN,
//! and less human force than the fixed impedance (the mean of three seeds).

use std::path::Path;

use qlmpvic_control::{ControllerKind, HighLevelController, Interval, QlmpcConfig};
use qlmpvic_sim::panda::closed_loop::simulate;
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::plant::RunOptions;

/// Pre-trained on another subject for 300 s (as `run --pretrain-seconds 300` does), then
/// 80 s measured with learning on, for seeds 1, 2 and 3 (run two at a time): every run
/// reaches the ten tops without a wall violation or a NaN, and the mean RMS human force
/// of the three is below the fixed impedance's on the same subjects. Measured: 19.2 /
/// 14.8 / 13.3 N against 18.9 / 19.5 / 18.6 N. A single seed is not the claim: seed 1
/// alone is a coin flip against `fixed` (its runs moved between 15 and 22 N with small
/// changes to the controller that left seeds 2 and 3 well below).
#[test]
fn pretrained_qlmpvic_lifts_ten_times_with_less_force_than_fixed() {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let scene = PandaScene::load(&assets, "lift").unwrap();
    let run = |seed: u64| {
        let cfg = QlmpcConfig { diagnostics: false, ..QlmpcConfig::default() }.with_setpoint_bounds(Interval::new(0.3, 0.7)).with_seed(seed);
        let mut q: Vec<Box<dyn HighLevelController>> = vec![ControllerKind::Qlmpvic.build(cfg.clone())];
        let pre = RunOptions { seconds: 300.0, seed: qlmpvic_sim::human::pretrain_seed(seed), ..RunOptions::default() };
        simulate(&assets, &scene, &pre, &mut q, &mut |_| {}).unwrap();
        // Ten up-and-down motions: 10 x (2.5 s up + 1.5 s dwell + 2.5 s down + 1.5 s dwell).
        let opts = RunOptions { seconds: 80.0, seed, ..RunOptions::default() };
        let learned = simulate(&assets, &scene, &opts, &mut q, &mut |_| {}).unwrap();
        let mut f: Vec<Box<dyn HighLevelController>> = vec![ControllerKind::Fixed.build(cfg)];
        let fixed = simulate(&assets, &scene, &opts, &mut f, &mut |_| {}).unwrap();
        (learned, fixed)
    };
    let mut runs = std::thread::scope(|s| {
        let (a, b) = (s.spawn(|| run(1)), s.spawn(|| run(2)));
        vec![a.join().unwrap(), b.join().unwrap()]
    });
    runs.push(run(3));
    let (mut learned_sum, mut fixed_sum) = (0.0, 0.0);
    for (k, (learned, fixed)) in runs.iter().enumerate() {
        let seed = k + 1;
        // Ten tops reached: the TCP rises above 0.64 m in each 8 s cycle.
        for cycle in 0..10 {
            let (t0, t1) = (cycle as f64 * 8.0, cycle as f64 * 8.0 + 8.0);
            let top = learned.trace.iter().zip(&learned.arm).filter(|(r, _)| r.t >= t0 && r.t < t1).map(|(_, a)| a.tcp[2]).fold(0.0, f64::max);
            assert!(top > 0.64, "seed {seed} cycle {cycle}: top {top}");
        }
        assert!(learned.metrics.max_wall_violation_m < 0.005, "seed {seed}: {}", learned.metrics.max_wall_violation_m);
        assert!(learned.trace.iter().all(|r| r.f_h.is_finite() && r.x.is_finite()), "seed {seed}: NaN");
        learned_sum += learned.metrics.rms_force_n / 3.0;
        fixed_sum += fixed.metrics.rms_force_n / 3.0;
    }
    assert!(learned_sum < fixed_sum, "mean RMS force: Q-LMPVIC {learned_sum} N vs fixed {fixed_sum} N");
}
