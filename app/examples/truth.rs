//! Developer probe: the true one-period effect of the setpoint and damping on z.
use qlmpvic_control::{Action, ControllerStats, HighLevelController, Measurement};
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
struct P {
    k: u64,
    at: u64,
    dsp: f64,
    dz: f64,
    seen: Vec<Measurement>,
}
impl HighLevelController for P {
    fn name(&self) -> &'static str {
        "p"
    }
    fn act(&mut self, z: Measurement) -> Action {
        self.seen.push(z);
        let mut sp = (z.x + 0.1 * z.f_h / 500.0).clamp(0.3, 0.7);
        let mut zeta = 0.7;
        if self.k == self.at {
            sp += self.dsp;
            zeta += self.dz;
        }
        self.k += 1;
        Action { setpoint: sp, damping_ratio: zeta, stiffness: 500.0 }
    }
    fn set_learning(&mut self, _: bool) {}
    fn stats(&self) -> ControllerStats {
        ControllerStats::default()
    }
}
fn main() {
    let scene = LabScene::lift();
    let opts = LabOptions { seconds: 30.0, seed: 1, ..LabOptions::default() };
    for at in [6u64, 8, 10, 12, 14, 30, 33, 36, 40] {
        let mut res = vec![];
        for (dsp, dz) in [(0.0, 0.0), (0.02, 0.0), (0.0, 1.0)] {
            let mut p = P { k: 0, at, dsp, dz, seen: vec![] };
            lab::simulate(&scene, &opts, &mut p, &mut |_| {});
            res.push(p.seen);
        }
        let z = res[0][at as usize];
        let n = at as usize + 1;
        let dsp = |j: usize| [(res[1][j].xdot - res[0][j].xdot) / 0.02, (res[1][j].f_h - res[0][j].f_h) / 0.02];
        let dzt = |j: usize| [(res[2][j].xdot - res[0][j].xdot), (res[2][j].f_h - res[0][j].f_h)];
        println!(
            "z [{:+.3} {:.3} {:+.1}]: per m setpoint: 1 step dxdot {:+.2} df {:+.1}, 3 steps df {:+.1} | per unit zeta: dxdot {:+.3} df {:+.2}",
            z.xdot,
            z.x,
            z.f_h,
            dsp(n)[0],
            dsp(n)[1],
            dsp(n + 2)[1],
            dzt(n)[0],
            dzt(n)[1]
        );
    }
}
