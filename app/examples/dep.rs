//! Developer probe: Q-LMPVIC on a use-case scene after pre-training; prints the TCP, the
//! intent, setpoints, damping ratios, sensed forces and the gear along the way.
//! QL_SCENE (default deposition), QL_PRE (pre-training seconds, default 120), QL_SEED,
//! QL_CTRL (qlmpvic, mbrlc, fixed), QL_SECONDS, QL_EVERY (steps between lines), QL_RATE
//! (setpoint rate limit per control step, default 0.04 m).
use std::path::Path;

use qlmpvic_control::{ControllerKind, HighLevelController, QlmpcConfig};
use qlmpvic_sim::panda::closed_loop::ClosedLoop;
use qlmpvic_sim::panda::plant::{simulate, PandaOptions};
use qlmpvic_sim::panda::scene::PandaScene;

fn env(name: &str, d: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(d)
}

fn main() {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let scene = PandaScene::load(&assets, &std::env::var("QL_SCENE").unwrap_or("deposition".into())).unwrap();
    let seed = env("QL_SEED", 1.0) as u64;
    let base = QlmpcConfig { diagnostics: false, setpoint_rate_limit: env("QL_RATE", 0.04), ..QlmpcConfig::default() };
    let kind = ControllerKind::parse(&std::env::var("QL_CTRL").unwrap_or("qlmpvic".into())).unwrap();
    let mut controllers: Vec<Box<dyn HighLevelController>> = scene.axis_configs(&base, seed).unwrap().into_iter().map(|c| kind.build(c)).collect();
    let subject = scene.task_subject(qlmpvic_sim::human::Subject::default());
    let pre = env("QL_PRE", 120.0);
    if pre > 0.0 {
        let o = PandaOptions { seconds: pre, seed: seed + 7919, subject, repeat_task: true, ..PandaOptions::default() };
        let out = simulate(&assets, &scene, &o, &mut controllers, &mut |_| {}).unwrap();
        println!("pretrain: {:?}", out.task);
    }
    let opts = PandaOptions { seconds: env("QL_SECONDS", 31.0), seed, subject, ..PandaOptions::default() };
    let mut run = ClosedLoop::new(&assets, &scene, &opts, &mut controllers[..]).unwrap();
    while !run.done() {
        run.step().unwrap();
        if run.steps_taken() % env("QL_EVERY", 500.0) as u64 == 0 {
            let v = run.view();
            println!(
                "t {:5.1} tcp [{:.4} {:.4} {:.4}] x_h [{:.4} {:.4} {:.4}] sp [{:.4} {:.4} {:.4}] zeta [{:.2} {:.2} {:.2}] fs [{:5.1} {:5.1} {:5.1}] gear {:?}",
                v.t,
                v.tcp[0],
                v.tcp[1],
                v.tcp[2],
                v.intent[0],
                v.intent[1],
                v.intent[2],
                v.setpoint[0],
                v.setpoint[1],
                v.setpoint[2],
                v.damping_ratio[0],
                v.damping_ratio[1],
                v.damping_ratio[2],
                v.f_sensed[0],
                v.f_sensed[1],
                v.f_sensed[2],
                v.gear.map(|g| [g.translation.x, g.translation.y, g.translation.z])
            );
        }
    }
    let (out, _) = run.finish().unwrap();
    println!("{:?}", out.task);
}
