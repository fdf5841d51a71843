//! Developer diagnosis of a learning run: `cargo run --release --example diag -p qlmpvic -- SECONDS`.
//! Prints the ensemble one-step error, the actor and CEM answers, f, g and U-bar at
//! probe states, and dumps the replay buffer to out/diag_buffer.csv.
use qlmpvic_control::replay::Transition;
use qlmpvic_control::{HighLevelController, Qlmpc};
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
fn main() {
    let secs: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(120.0);
    let scene = LabScene::lift();
    let mut q = Qlmpc::new(scene.controller_config(1));
    let opts = LabOptions { seconds: secs, seed: 1, ..LabOptions::default() };
    let out = lab::simulate(&scene, &opts, &mut q, &mut |_| {});
    println!("rms {}", out.metrics.rms_force_n);
    let data: Vec<Transition> = {
        let b = q.buffer();
        (0..200.min(b.len())).map(|i| *b.newest(i)).collect()
    };
    let scale = [0.1, 0.05, 10.0];
    let e = q.ensemble_mut().prediction_error(&data, scale);
    let e0 = qlmpvic_control::ensemble::no_change_error(&data, scale);
    println!("pred err {e:.4} vs no-change {e0:.4}");
    for z in [[0.044, 0.327, -2.0], [0.05, 0.668, 5.5], [-0.03, 0.691, -4.0], [0.2, 0.5, 30.0], [0.0, 0.5, 0.0]] {
        let a = q.actor_action(z);
        let p = q.plan(&[(z, [z[1], 1.0])]);
        let p2: Vec<_> = (0..4).map(|_| q.plan(&[(z, [z[1], 1.0])])[0]).collect();
        println!("   cem repeats {p2:.3?}");
        let m = q.ensemble_mut().affine(&[z]);
        let an = q.analyse(z, &m[0]);
        println!(
            "z {z:?}: actor {a:.3?} cem {:.3?}  f {:.4?} g1 {:.3?} g2 {:.3?} ubar {:.3?}",
            p[0],
            m[0].f,
            m[0].g[0],
            m[0].g[1],
            an.bounds.map(|b| (b.lo, b.hi))
        );
    }
    println!("stats {:?}", q.stats());
    responses(&mut q);
    dump(&mut q);
}
#[allow(dead_code)]
fn dump(q: &mut Qlmpc) {
    let b = q.buffer();
    let mut s = String::new();
    for t in b.iter() {
        s += &format!("{},{},{},{},{},{},{},{}\n", t.z[0], t.z[1], t.z[2], t.u[0], t.u[1], t.z_next[0], t.z_next[1], t.z_next[2]);
    }
    std::fs::create_dir_all("out").unwrap();
    std::fs::write("out/diag_buffer.csv", s).unwrap();
}
/// Model responses at a probe state: one-step deltas and 7-step constant-input rollouts.
#[allow(dead_code)]
pub fn responses(q: &mut Qlmpc) {
    let z0 = [0.2, 0.5, 30.0];
    for (lead, zeta) in [(0.0, 0.1), (0.0, 0.4), (0.0, 0.7), (0.0, 1.5), (0.0, 3.0), (0.0, 5.0), (-0.04, 0.7), (0.04, 0.7), (0.04, 0.2)] {
        let e = q.ensemble_mut();
        let mut z = z0;
        let mut cost = 0.0;
        let mut first = [0.0; 3];
        for t in 0..7 {
            let mut d = [[0.0; 3]];
            e.predict(&[[z[0], z[1], z[2], z[1] + lead, zeta]], &mut d, None);
            if t == 0 {
                first = d[0];
            }
            z = [z[0] + d[0][0], z[1] + d[0][1], z[2] + d[0][2]];
            cost += 0.9f64.powi(t) * (z[2] / 10.0).powi(2);
        }
        println!("lead {lead:+.2} zeta {zeta:.1}: 1-step d {:+.3?}  7-step f_end {:+.1} cost {:.2}", first, z[2], cost);
    }
}
