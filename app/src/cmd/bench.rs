//! `qlmpvic bench`: the speed figures of the README, measured on this machine.
//!
//! The kernels run on the calling thread (gemm is told not to spawn); the online loops
//! show training inline and on its worker threads. Every line names the CPU and the
//! kernel paths it ran on.

use std::time::Instant;

use clap::Args;
use qlmpvic_control::ensemble::member_sizes;
use qlmpvic_control::mlp::{mse_loss, Activation, Mlp, Tape};
use qlmpvic_control::optim::Adam;
use qlmpvic_control::qlmpc::PlanState;
use qlmpvic_control::rng::Rng;
use qlmpvic_control::{HighLevelController, Qlmpc, QlmpcConfig};
use qlmpvic_sim::lab::{self, LabScene};
use qlmpvic_sim::plant::RunOptions;

use crate::bench_machine::{fma_peak_gflops, tag, training_event_flops};
use crate::{bounded_f64, CliError};

/// `println!` with the machine's tag at the end of the line.
macro_rules! say {
    ($($t:tt)*) => { println!("{}  {}", format!($($t)*), tag()) };
}

#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// Simulated seconds of the full online loop measurement.
    #[arg(long, default_value_t = 120.0, value_parser = bounded_f64(10.0, 1e5))]
    pub loop_seconds: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// How many times its real 6 Hz rate the paced loop calls `act` at (the control
    /// thread's latency while training runs beside it; 1 is a robot's pace).
    #[arg(long, default_value_t = 2.0, value_parser = bounded_f64(0.5, 20.0))]
    pub paced_speedup: f64,
    /// Simulated seconds of each scene's render measurement (lift, gear-assembly,
    /// deposition; 1280x720 at 30 frames/s, the default smoothing, shadows, HUD, readback
    /// and PNG writing); 0 skips it.
    #[arg(long, default_value_t = 10.0, value_parser = bounded_f64(0.0, 600.0))]
    pub render_seconds: f64,
    /// Instead of the speed measurements: a soak of Q-LMPVIC learning for this many
    /// simulated minutes on the lab and a sixth of it on the Panda lift (memory over the
    /// run, replay buffer, NaN / fallback / unsafe counts, effort per ten minutes); 60 is
    /// the README's
    #[arg(long, value_parser = bounded_f64(1.0, 1440.0))]
    pub soak_minutes: Option<f64>,
}

fn time_per_call(n: usize, mut f: impl FnMut()) -> f64 {
    f();
    let t0 = Instant::now();
    for _ in 0..n {
        f();
    }
    t0.elapsed().as_secs_f64() / n as f64
}

pub fn bench(a: BenchArgs) -> Result<(), CliError> {
    if let Some(minutes) = a.soak_minutes {
        return super::soak::soak(minutes, a.seed);
    }
    let _mode = qlmpvic_control::linalg::flush_to_zero();
    println!("qlmpvic bench (release build) on {}", tag());
    let peak = fma_peak_gflops();
    if let Some((p, chains)) = peak {
        say!("  one core's f32 FMA peak ({chains}): {p:.0} GFLOP/s");
    }
    let mut rng = Rng::new(a.seed);
    // One member of the default ensemble.
    let e = QlmpcConfig::default().ensemble;
    let net = Mlp::new(&member_sizes(e.hidden_layers, e.width, e.history), Activation::Relu, Activation::Identity, &mut rng);
    let shape = format!("{} x {}", e.hidden_layers, e.width);
    let mut tape = Tape::default();
    // The f32 forward (training) and the bf16 inference of `Ensemble::predict`.
    let fast = net.bf16_weights();
    let bf16_path = if qlmpvic_control::bf16::uses_amx() { "AMX tiles" } else { "f32 gemm of the rounded operands" };
    for bf16 in [false, true] {
        for batch in [15, 75, 150] {
            let x: Vec<f32> = (0..batch * net.input_size()).map(|_| rng.normal() as f32).collect();
            let t = if bf16 {
                time_per_call(50, || net.forward_bf16(&fast, &x, batch, &mut tape))
            } else {
                time_per_call(50, || net.forward(&x, batch, &mut tape))
            };
            let gflops = 2.0 * batch as f64 * (net.num_params() as f64) / t / 1e9;
            let what = if bf16 { format!("inference (bf16, {bf16_path})") } else { "forward".to_string() };
            say!("  ensemble member ({shape}) {what}, batch {batch:>3}: {:>8.3} ms  ({gflops:.0} GFLOP/s)", t * 1e3);
        }
    }
    {
        let mut net = net.clone();
        let mut adam = Adam::new(net.num_params());
        let mut grad = vec![0.0; net.num_params()];
        let x: Vec<f32> = (0..32 * net.input_size()).map(|_| rng.normal() as f32).collect();
        let y: Vec<f32> = (0..32 * 3).map(|_| rng.normal() as f32).collect();
        let mut d = Vec::new();
        let t = time_per_call(30, || {
            net.forward(&x, 32, &mut tape);
            mse_loss(tape.output(), &y, &mut d);
            net.backward(&mut tape, &d, &mut grad);
            adam.step(net.params_mut(), &grad, 1e-3);
        });
        say!("  ensemble member ({shape}) train step (fwd+bwd+Adam), batch 32: {:>8.3} ms", t * 1e3);
    }
    // A controller with some experience, from a short lab run.
    let scene = LabScene::lift();
    let mut q = Qlmpc::new(scene.controller_config(a.seed));
    let warm = RunOptions { seconds: 20.0, seed: a.seed, ..RunOptions::default() };
    lab::simulate(&scene, &warm, &mut q, &mut |_| {});
    let z = [0.1, 0.5, 8.0];
    let t = time_per_call(100_000, || {
        std::hint::black_box(q.actor_action(std::hint::black_box(z)));
    });
    say!("  actor inference: {:>8.2} us", t * 1e6);
    let z_out = [0.3, 0.5, 25.0];
    let t = time_per_call(200, || {
        std::hint::black_box(q.executed_bounds(std::hint::black_box(z_out)));
    });
    say!("  U-bar on the executed command (each member's 7-period Lie derivatives): {:>6.2} ms", t * 1e3);
    let states = [PlanState::new(z, [0.5, 1.0]); 5];
    let t1 = time_per_call(10, || {
        q.plan(&states[..1]);
    });
    let t5 = time_per_call(10, || {
        q.plan(&states);
    });
    say!("  CEM call (1 state, 15 x 7 x 4, both members): {:>8.2} ms", t1 * 1e3);
    say!("  CEM for a training event (5 states batched):  {:>8.2} ms", t5 * 1e3);
    fmu_overhead(&scene, a.seed);
    panda_rtf(a.seed);
    if a.render_seconds > 0.0 {
        render_fps(a.render_seconds, a.seed)?;
    }
    // The worker at the control thread's priority (the default) and below it.
    for nice in [0, 10] {
        paced_loop(&scene, a.seed, a.paced_speedup, a.loop_seconds / 2.0, nice);
    }
    // The full online loop on the lab plant, as fast as it runs: training inline (the
    // paper's loop), then on a worker beside the control loop with 1 and 2 threads.
    for threads in [0, 1, 2] {
        let mut q = Qlmpc::new(QlmpcConfig { train_threads: threads, ..scene.controller_config(a.seed) });
        let opts = RunOptions { seconds: a.loop_seconds, seed: a.seed, ..RunOptions::default() };
        let out = lab::simulate(&scene, &opts, &mut q, &mut |_| {});
        let st = q.stats();
        let place = if threads == 0 { "inline in act".to_string() } else { format!("on a worker, {threads} thread(s)") };
        say!(
            "  online loop, training {place}: {} sim s in {:.1} s wall ({:.1}x real time), {:.1} training events/s, {:.1} ms each; act p99.9 {:.2} ms, max {:.1} ms, {} late",
            out.sim_seconds,
            out.wall_seconds,
            out.sim_seconds / out.wall_seconds,
            st.train_events as f64 / out.wall_seconds,
            st.mean_train_event_ms(),
            st.act_times.quantile_ms(0.999),
            st.max_control_step_ms(),
            st.late_train_events,
        );
        if let (Some((p, _)), true) = (peak, threads == 2) {
            let flops = training_event_flops(q.config());
            let rate = flops / (st.mean_train_event_ms() * 1e-3) / 1e9;
            say!(
                "  training event: {:.1} GFLOP at {rate:.0} GFLOP/s, {:.0} % of one core's FMA peak ({:.0} % of {threads} cores')",
                flops / 1e9,
                100.0 * rate / p,
                100.0 * rate / (p * threads as f64)
            );
        }
    }
    Ok(())
}

/// A controller whose calls come at its control period of wall time divided by
/// `speedup`, as a robot's loop calls it (sped up so the bench stays short).
struct Paced<'a> {
    inner: &'a mut Qlmpc,
    start: Instant,
    period: f64,
    calls: u64,
}

impl HighLevelController for Paced<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn control_period(&self) -> f64 {
        self.inner.control_period()
    }
    fn act(&mut self, z: qlmpvic_control::Measurement) -> qlmpvic_control::Action {
        let due = self.start + std::time::Duration::from_secs_f64(self.calls as f64 * self.period);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        self.calls += 1;
        self.inner.act(z)
    }
    fn set_learning(&mut self, on: bool) {
        self.inner.set_learning(on)
    }
    fn stats(&self) -> qlmpvic_control::ControllerStats {
        self.inner.stats()
    }
}

/// The learning lab loop with the controller called at `speedup` times its real rate:
/// what `act` costs the control thread while training runs beside it.
fn paced_loop(scene: &LabScene, seed: u64, speedup: f64, seconds: f64, nice: u32) {
    let mut q = Qlmpc::new(QlmpcConfig { train_nice: nice, ..scene.controller_config(seed) });
    let period = q.config().base.control_period / speedup;
    let mut paced = Paced { inner: &mut q, start: Instant::now(), period, calls: 0 };
    let opts = RunOptions { seconds, seed, ..RunOptions::default() };
    lab::simulate(scene, &opts, &mut paced, &mut |_| {});
    let st = q.stats();
    say!(
        "  online loop called at {speedup}x its 6 Hz rate, training on its worker at nice +{nice}: act median {:.3} ms, p99 {:.3} ms, p99.9 {:.3} ms, max {:.2} ms over {} calls; {} of {} training events late",
        st.act_times.quantile_ms(0.5),
        st.act_times.quantile_ms(0.99),
        st.act_times.quantile_ms(0.999),
        st.max_control_step_ms(),
        st.act_times.count(),
        st.late_train_events,
        st.train_events
    );
}

/// Per-doStep cost of the FMU's instance glue (set 3 inputs, doStep, get 2 outputs:
/// what each FMI 2 and FMI 3 C call does behind its NULL check) against `act` on the
/// same controller, both with learning frozen so that no training event hides the
/// difference; the minimum of alternating rounds. A doStep with no action due shows
/// the glue alone.
fn fmu_overhead(scene: &LabScene, seed: u64) {
    use qlmpvic_control::Measurement;
    use qlmpvic_fmi::controller::Controller;
    use qlmpvic_fmi::variables::{Type, Value};
    let n = 400;
    let mut q = Qlmpc::new(scene.controller_config(seed).with_learning(false));
    let z = |k: usize| Measurement::new(0.05, 0.45 + 1e-5 * (k % 1000) as f64, 6.0);
    let period = 1.0 / 6.0;
    let mut inst = qlmpvic_fmi::Instance::<Controller>::new("bench", None, Box::new(|_, _, _| {}), false);
    let setup = inst
        .set_many(vec![(122, Value::String(String::new())), (120, Value::Boolean(false))])
        .and_then(|_| inst.set_start_time(0.0))
        .and_then(|_| inst.enter_initialization())
        .and_then(|_| inst.exit_initialization());
    if let Err(e) = setup {
        say!("  FMU instance: {}", e.message);
        return;
    }
    let (mut direct, mut via, mut glue) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut t = 0.0;
    let mut k = 0;
    let mut step = |h: f64, k: usize, t: &mut f64| {
        let z = z(k);
        let _ = inst.set_many(vec![(1, Value::Real(z.x)), (2, Value::Real(z.xdot)), (3, Value::Real(z.f_h))]);
        let _ = inst.do_step(*t, h);
        let _ = std::hint::black_box((inst.get(10, Type::Real), inst.get(11, Type::Real)));
        *t += h;
    };
    for _ in 0..3 {
        direct = direct.min(time_per_call(n, || {
            std::hint::black_box(q.act(z(k)));
            k += 1;
        }));
        // Steps of one control period from a control instant: one action each.
        via = via.min(time_per_call(n, || {
            step(period, k, &mut t);
            k += 1;
        }));
    }
    // Right after an action, tiny steps have no action due: the glue alone.
    glue = glue.min(time_per_call(20_000, || {
        step(1e-7, k, &mut t);
    }));
    say!(
        "  FMU doStep with an action (instance glue, frozen): {:>8.2} us vs direct act {:>8.2} us (difference {:+.2} us)",
        via * 1e6,
        direct * 1e6,
        (via - direct) * 1e6
    );
    say!("  FMU doStep with no action due (the glue alone):       {:>8.3} us", glue * 1e6);
}

/// Real-time factor of the Panda closed loop (physics, admittance and IK at 1 kHz, the
/// controller at 6 Hz) on the lift scene: with learning frozen and with learning on.
fn panda_rtf(seed: u64) {
    use qlmpvic_sim::panda::closed_loop::simulate;
    use qlmpvic_sim::panda::scene::PandaScene;
    use qlmpvic_sim::plant::RunOptions;
    let Ok(assets) = crate::setup::assets_dir(None) else {
        say!("  panda real-time factor: skipped (no assets/ found)");
        return;
    };
    let Ok(scene) = PandaScene::load(&assets, "lift") else {
        return;
    };
    // The lift's one axis, as `run --plant panda` configures it.
    let Some(cfg) = scene.axis_configs(&Default::default(), seed).ok().and_then(|c| c.into_iter().next()) else {
        return;
    };
    // As `run --plant panda` builds it: no per-action diagnostics (QlmpcConfig::diagnostics).
    for (label, learning, diagnostics) in [("frozen", false, false), ("frozen, with diagnostics", false, true), ("learning", true, false)] {
        let seconds = 30.0;
        let mut c: Vec<Box<dyn HighLevelController>> =
            vec![Box::new(Qlmpc::new(qlmpvic_control::QlmpcConfig { diagnostics, ..cfg.clone() }.with_learning(learning)))];
        let opts = RunOptions { seconds, seed, ..RunOptions::default() };
        match simulate(&assets, &scene, &opts, &mut c, &mut |_| {}) {
            Ok(out) => say!(
                "  panda closed loop, Q-LMPVIC {label}: {:.1}x real time ({seconds} sim s in {:.2} s)",
                out.sim_seconds / out.wall_seconds,
                out.wall_seconds
            ),
            Err(e) => say!("  panda closed loop, Q-LMPVIC {label}: failed: {e}"),
        }
    }
    let mut c: Vec<Box<dyn HighLevelController>> = vec![qlmpvic_control::ControllerKind::Fixed.build(cfg)];
    let opts = RunOptions { seconds: 30.0, seed, ..RunOptions::default() };
    if let Ok(out) = simulate(&assets, &scene, &opts, &mut c, &mut |_| {}) {
        say!("  panda closed loop, fixed impedance (physics + admittance + IK alone): {:.1}x real time", out.sim_seconds / out.wall_seconds);
    }
}

/// Frames per second of `qlmpvic render` itself (its own code path, PNG encoders on their
/// threads) at 1280x720 with the fixed controller, for each scene, from the run.json it
/// writes.
fn render_fps(seconds: f64, seed: u64) -> Result<(), CliError> {
    use clap::Parser;
    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        r: super::render::RenderArgs,
    }
    let out = std::env::temp_dir().join(format!("qlmpvic-bench-render-{}", std::process::id()));
    let (secs, seed, dir) = (format!("{seconds}"), format!("{seed}"), out.display().to_string());
    for scene in ["lift", "gear-assembly", "deposition"] {
        let args = ["render", "--scene", scene, "--controller", "fixed", "--pretrain-seconds", "0", "--seconds", &secs, "--seed", &seed, "--out", &dir];
        let w = Wrap::try_parse_from(args).map_err(|e| CliError::usage(e.to_string()))?;
        super::render::render(w.r)?;
        let json: serde_json::Value = std::fs::read(out.join(scene).join("run.json"))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .ok_or_else(|| CliError::io("render bench: no run.json"))?;
        say!(
            "  render {scene} 1280x720, {}, shadows, HUD, readback and PNG (all cores): {:.1} frames/s ({:.0} ms to draw and read back a frame) on {} ({})",
            json["antialias"].as_str().unwrap_or("?"),
            json["render_fps"].as_f64().unwrap_or(0.0),
            json["render_ms_per_frame"].as_f64().unwrap_or(0.0),
            json["adapter"].as_str().unwrap_or("?"),
            json["backend"].as_str().unwrap_or("?"),
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}
