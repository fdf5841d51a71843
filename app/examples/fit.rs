//! Developer probe: can the ensemble learn the inputs' effects from warm-up data?
use qlmpvic_control::ensemble::{input_prior, Ensemble};
use qlmpvic_control::replay::Ring;
use qlmpvic_control::rng::Rng;
use qlmpvic_control::{Qlmpc, QlmpcConfig};
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
fn main() {
    let scene = LabScene::lift();
    let width: usize = std::env::var("W").ok().and_then(|v| v.parse().ok()).unwrap_or(512);
    let layers: usize = std::env::var("L").ok().and_then(|v| v.parse().ok()).unwrap_or(5);
    let lr: f32 = std::env::var("LR").ok().and_then(|v| v.parse().ok()).unwrap_or(1e-3);
    let cfg = QlmpcConfig { warmup_transitions: 720, ..scene.controller_config(1) };
    let mut q = Qlmpc::new(cfg.clone());
    lab::simulate(&scene, &LabOptions { seconds: 120.0, seed: 1, ..LabOptions::default() }, &mut q, &mut |_| {});
    let buf = q.buffer().clone();
    let mut rng = Rng::new(5);
    let prior = input_prior(cfg.setpoint_bounds, (0.0, cfg.setpoint_reach / 2.0), cfg.damping_bounds);
    let mut e = Ensemble::new(2, layers, width, lr, prior, true, &mut rng);
    let mut ring = Ring::new(3000);
    for t in buf.iter() {
        e.observe(t);
        ring.push(*t);
    }
    let mut done = 0;
    for target in [100, 300, 1000, 3000] {
        let loss = e.train(&ring, target - done, 32, 0);
        done = target;
        let mut line = format!("steps {target:>5} loss {loss:.4}:");
        for z in [[0.2, 0.5, 30.0], [-0.2, 0.5, -30.0], [0.0, 0.5, 0.0]] {
            let m = e.affine(&[z]);
            line += &format!("  z{:?} g1f {:+.1} g2f {:+.2} g2v {:+.3}", z, m[0].g[0][2], m[0].g[1][2], m[0].g[1][0]);
        }
        println!("{line}");
    }
}
