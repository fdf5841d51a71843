//! Developer probe: constant-damping, proportional-lead policies on the lab.
use qlmpvic_control::{Action, ControllerStats, HighLevelController, Measurement};
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
use qlmpvic_sim::metrics::rms_force_between;
struct P {
    zeta: f64,
    gain: f64,
    steps: u64,
}
impl HighLevelController for P {
    fn name(&self) -> &'static str {
        "p"
    }
    fn act(&mut self, z: Measurement) -> Action {
        self.steps += 1;
        let sp = (z.x + self.gain * z.f_h / 500.0).clamp(0.3, 0.7);
        Action { setpoint: sp, damping_ratio: self.zeta, stiffness: 500.0 }
    }
    fn set_learning(&mut self, _: bool) {}
    fn stats(&self) -> ControllerStats {
        ControllerStats::default()
    }
}
fn main() {
    let scene = LabScene::lift();
    for zeta in [0.1, 0.2, 0.3, 0.5, 0.7] {
        for gain in [0.1, 0.3, 0.6, 1.0] {
            let mut p = P { zeta, gain, steps: 0 };
            let out = lab::simulate(&scene, &LabOptions { seconds: 60.0, seed: 1, ..LabOptions::default() }, &mut p, &mut |_| {});
            println!(
                "zeta {zeta:.1} gain {gain:.1}: rms {:.2} osc {} wall {:.4}",
                rms_force_between(&out.trace, 0.0, 60.0),
                out.metrics.oscillations,
                out.metrics.max_wall_violation_m
            );
        }
    }
}
