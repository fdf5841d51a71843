//! Developer probe of the learning claim: per-minute RMS force, damping, lead and
//! oscillations of Q-LMPVIC on the lab, with config overrides from the environment
//! (QL_SEED, QL_SECONDS, QL_EXPLORE_SP, QL_EXPLORE_Z, QL_ENS_STEPS, QL_WARMUP, QL_NO_UBAR).
//! QL_SAME: also a new minute with the same subject, learning on and frozen (session 5:
//! frozen on the same subject wobbles as much as learning, 23 against 26 reversals; the
//! frozen minute with another subject, 0-8, depends on that subject).
use qlmpvic_control::{FixedImpedance, Qlmpc};
use qlmpvic_sim::lab::{self, LabOptions, LabScene};
use qlmpvic_sim::metrics::{rms_force_between, sign_changes, TraceRow, OSCILLATION_SPEED};
fn env(k: &str) -> Option<f64> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}
fn main() {
    let seed = env("QL_SEED").unwrap_or(1.0) as u64;
    let secs = env("QL_SECONDS").unwrap_or(300.0);
    let scene = LabScene::lift();
    let mut cfg = scene.controller_config(seed);
    if let Some(v) = env("QL_EXPLORE_SP") {
        cfg.exploration_std[0] = v;
    }
    if let Some(v) = env("QL_EXPLORE_Z") {
        cfg.exploration_std[1] = v;
    }
    if let Some(v) = env("QL_ENS_STEPS") {
        cfg.ensemble_steps = v as usize;
    }
    if let Some(v) = env("QL_WARMUP") {
        cfg.warmup_transitions = v as usize;
    }
    if let Some(v) = env("QL_LIE") {
        cfg.lie_periods = v as usize;
    }
    if let Some(v) = env("QL_P1") {
        cfg.p1 = v;
    }
    if let Some(v) = env("QL_REGION") {
        cfg.lyapunov_region_force = v;
    }
    if let Some(v) = env("QL_BOUND_ACTOR") {
        cfg.bound_actor = v != 0.0;
    }
    if let Some(v) = env("QL_REACH") {
        cfg.setpoint_reach = v;
    }
    if let Some(v) = env("QL_HOLD") {
        cfg.warmup_damping_hold = v as usize;
    }
    let opts = LabOptions { seconds: secs, seed, ..LabOptions::default() };
    let mut q = Qlmpc::new(cfg.clone());
    let out = lab::simulate(&scene, &opts, &mut q, &mut |_| {});
    if std::env::var("QL_SAME").is_ok() {
        // The same subject again for a minute, learning on, then frozen.
        let snap = q.save_state();
        let mut q2 = Qlmpc::new(cfg.clone());
        q2.load_state(&snap).unwrap();
        let o = LabOptions { seconds: 60.0, seed, ..LabOptions::default() };
        let on = lab::simulate(&scene, &o, &mut q2, &mut |_| {});
        let mut q3 = Qlmpc::new(cfg.clone());
        q3.load_state(&snap).unwrap();
        qlmpvic_control::HighLevelController::set_learning(&mut q3, false);
        let off = lab::simulate(&scene, &o, &mut q3, &mut |_| {});
        println!(
            "same subject, new run: learning {:.1}N osc{} | frozen {:.1}N osc{}",
            on.metrics.rms_force_n, on.metrics.oscillations, off.metrics.rms_force_n, off.metrics.oscillations
        );
    }
    let mut f = FixedImpedance::new(cfg);
    let fixed = lab::simulate(&scene, &opts, &mut f, &mut |_| {});
    let osc = |rows: &[TraceRow], a: f64, b: f64| {
        let tail: Vec<_> = rows.iter().filter(|r| r.t >= a && r.t < b).collect();
        sign_changes(&tail.iter().map(|r| r.xdot).collect::<Vec<_>>(), &tail.iter().map(|r| r.dwelling).collect::<Vec<_>>(), OSCILLATION_SPEED)
    };
    let mut line = String::new();
    for m in 0..(secs / 60.0) as usize {
        let (a, b) = (m as f64 * 60.0, m as f64 * 60.0 + 60.0);
        let rows: Vec<_> = out.trace.iter().filter(|r| r.t >= a && r.t < b).collect();
        let zeta = rows.iter().map(|r| r.damping_ratio).sum::<f64>() / rows.len() as f64;
        let lead = rows.iter().map(|r| (r.setpoint - r.x) * r.f_h.signum()).sum::<f64>() / rows.len() as f64;
        line += &format!("[{:.1}N z{:.2} lead{:+.3} osc{}] ", rms_force_between(&out.trace, a, b), zeta, lead, osc(&out.trace, a, b));
    }
    let last = secs - 60.0;
    let frozen = {
        qlmpvic_control::HighLevelController::set_learning(&mut q, false);
        let o = lab::simulate(&scene, &LabOptions { seconds: 60.0, seed: seed + 100, ..LabOptions::default() }, &mut q, &mut |_| {});
        let mut f2 = FixedImpedance::new(scene.controller_config(seed));
        let of = lab::simulate(&scene, &LabOptions { seconds: 60.0, seed: seed + 100, ..LabOptions::default() }, &mut f2, &mut |_| {});
        let z = o.trace.iter().map(|r| r.damping_ratio).sum::<f64>() / o.trace.len() as f64;
        let mut csv = String::from("t,x,xdot,f_h,x_h,setpoint,damping,dwelling\n");
        for r in &o.trace {
            csv += &format!("{:.2},{:.4},{:.4},{:.2},{:.4},{:.4},{:.2},{}\n", r.t, r.x, r.xdot, r.f_h, r.x_h, r.setpoint, r.damping_ratio, r.dwelling as u8);
        }
        std::fs::write(format!("/tmp/frozen-{seed}.csv"), csv).unwrap();
        format!(
            "frozen {:.1}N z{:.2} osc{} (fixed {:.1}N osc{})",
            o.metrics.rms_force_n, z, o.metrics.oscillations, of.metrics.rms_force_n, of.metrics.oscillations
        )
    };
    println!(
        "seed {seed}: {line}| {frozen} | fixed last {:.1}N osc{} | train {:.0} ms",
        rms_force_between(&fixed.trace, last, secs),
        osc(&fixed.trace, last, secs),
        qlmpvic_control::HighLevelController::stats(&q).mean_train_event_ms()
    );
}
