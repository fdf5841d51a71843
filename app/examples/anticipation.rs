//! Developer probe: does the learned model anticipate the scripted human's next move from
//! the position alone? `cargo run --release -p qlmpvic --example anticipation -- SECONDS
//! SEED DWELL_SCALE` learns on the lab, then rolls the ensemble out for 7 control periods
//! from rest at the bottom dwell, mid-range and the top dwell with the setpoint held at
//! x + lead, and prints the predicted force and the MPC cost of each, with the actor's
//! and three CEM answers. Session 5 (seed 1, 300 s): from rest at the bottom the model
//! predicts +47 N within 7 periods with no lead and +3 N with a 3 cm lead upward (cost
//! 25 against 0.17), mirrored at the top: it has learned that the human reverses after
//! the dwell, so the MPC leads toward the next move while the intent still dwells.
use qlmpvic_control::Qlmpc;
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
fn main() {
    let secs: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(300.0);
    let seed: u64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(1);
    let dwell: f64 = std::env::args().nth(3).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let scene = LabScene::lift();
    let mut q = Qlmpc::new(scene.controller_config(seed));
    let mut opts = LabOptions { seconds: secs, seed, ..LabOptions::default() };
    opts.subject.dwell_scale = dwell;
    let out = lab::simulate(&scene, &opts, &mut q, &mut |_| {});
    println!("rms {:.2} osc {}", out.metrics.rms_force_n, out.metrics.oscillations);
    for z0 in [[0.0, 0.322, -1.0], [0.0, 0.5, 0.0], [0.0, 0.678, 1.0]] {
        for (lead, zeta) in [(-0.03, 1.0), (0.0, 1.0), (0.03, 1.0), (0.0, 0.3), (0.0, 3.0)] {
            let e = q.ensemble_mut();
            let mut z = z0;
            let mut fs = vec![];
            let mut cost = 0.0;
            for t in 0..7 {
                let mut d = [[0.0; 3]];
                e.predict(&[[z[0], z[1], z[2], z0[1] + lead, zeta]], &mut d, None);
                z = [z[0] + d[0][0], z[1] + d[0][1], z[2] + d[0][2]];
                fs.push(z[2]);
                cost += 0.9f64.powi(t) * (z[2] / 10.0).powi(2);
            }
            println!("z0 {z0:?} lead {lead:+.2} zeta {zeta}: f {:+.1?} cost {cost:.2}", fs);
        }
        let a = q.actor_action(z0);
        let p: Vec<_> = (0..3).map(|_| q.plan(&[(z0, [z0[1], 1.0])])[0]).collect();
        println!("  actor {a:.3?} cem {p:.3?}");
    }
}
