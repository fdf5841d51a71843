//! Developer probe: what one Panda step costs, part by part (FK, IK, rapier).
use qlmpvic_sim::panda::kinematics::*;
use qlmpvic_sim::panda::world::PandaWorld;
use qlmpvic_sim::panda::{ArmModel, READY_POSE};
use std::time::Instant;
fn main() {
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let m = ArmModel::panda(&assets).unwrap();
    let mut w = PandaWorld::load(&assets.join("panda/panda.urdf"), m.clone(), 1e-3).unwrap();
    w.set_joint_positions(&READY_POSE);
    let n = 20000;
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(tool_pose(&m, &READY_POSE)); } println!("fk {:.2} us", t.elapsed().as_secs_f64()/n as f64*1e6);
    let target = tool_pose(&m, &READY_POSE);
    let ms = vec![0.002; 7];
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(dls_step(&m, &READY_POSE, &target, &READY_POSE, &ms, &IkSettings::default())); } println!("dls {:.2} us", t.elapsed().as_secs_f64()/n as f64*1e6);
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(w.joint_positions()); } println!("joint_positions {:.2} us", t.elapsed().as_secs_f64()/n as f64*1e6);
    let t = Instant::now(); for _ in 0..n { w.set_targets(&READY_POSE); } println!("set_targets {:.2} us", t.elapsed().as_secs_f64()/n as f64*1e6);
    let t = Instant::now(); for _ in 0..n { w.step(); } println!("step {:.2} us", t.elapsed().as_secs_f64()/n as f64*1e6);
}
