use qlmpvic_control::*;
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
struct Hold { d: f64, x0: Option<f64>, n: u64 }
impl HighLevelController for Hold {
    fn name(&self) -> &'static str { "hold" }
    fn act(&mut self, z: Measurement) -> Action {
        self.n += 1;
        let x0 = *self.x0.get_or_insert(z.x);
        println!("t {:.3} x {:.4} xdot {:.4} f {:.3}", self.n as f64 / 6.0, z.x, z.xdot, z.f_h);
        Action { setpoint: x0 + self.d, damping_ratio: 0.7, stiffness: 500.0 }
    }
    fn set_learning(&mut self, _: bool) {}
    fn stats(&self) -> ControllerStats { ControllerStats::default() }
}
fn main() {
    let mut scene = LabScene::lift();
    for w in scene.waypoints.iter_mut() { w.position[2] = scene.start; }
    for d in [0.0, 0.05] {
        println!("delta {d}");
        let mut c = Hold { d, x0: None, n: 0 };
        lab::simulate(&scene, &LabOptions { seconds: 1.0, ..Default::default() }, &mut c, &mut |_| {});
    }
}
