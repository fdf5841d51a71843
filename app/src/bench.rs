//! `qlmpvic bench`: the speed figures of the README, measured on this machine.
//!
//! Everything runs on the calling thread (one core); gemm is told not to spawn.

use std::time::Instant;

use clap::Args;
use qlmpvic_control::mlp::{mse_loss, Activation, Mlp, Tape};
use qlmpvic_control::optim::Adam;
use qlmpvic_control::rng::Rng;
use qlmpvic_control::{HighLevelController, Qlmpc};
use qlmpvic_sim::lab::{self, LabOptions, LabScene};

use crate::{bounded_f64, CliError};

#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// Simulated seconds of the full online loop measurement.
    #[arg(long, default_value_t = 120.0, value_parser = bounded_f64(10.0, 1e5))]
    pub loop_seconds: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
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
    qlmpvic_control::linalg::enable_flush_to_zero();
    println!("qlmpvic bench (one core, release build)");
    let mut rng = Rng::new(a.seed);
    let net = Mlp::new(&[5, 512, 512, 512, 512, 512, 3], Activation::Relu, Activation::Identity, &mut rng);
    let mut tape = Tape::default();
    for batch in [15, 75, 150] {
        let x: Vec<f32> = (0..batch * 5).map(|_| rng.normal() as f32).collect();
        let t = time_per_call(50, || net.forward(&x, batch, &mut tape));
        let gflops = 2.0 * batch as f64 * (net.num_params() as f64) / t / 1e9;
        println!("  ensemble member forward, batch {batch:>3}: {:>8.3} ms  ({gflops:.0} GFLOP/s)", t * 1e3);
    }
    {
        let mut net = net.clone();
        let mut adam = Adam::new(net.num_params());
        let mut grad = vec![0.0; net.num_params()];
        let x: Vec<f32> = (0..32 * 5).map(|_| rng.normal() as f32).collect();
        let y: Vec<f32> = (0..32 * 3).map(|_| rng.normal() as f32).collect();
        let mut d = Vec::new();
        let t = time_per_call(30, || {
            net.forward(&x, 32, &mut tape);
            mse_loss(tape.output(), &y, &mut d);
            net.backward(&mut tape, &d, &mut grad);
            adam.step(net.params_mut(), &grad, 1e-3);
        });
        println!("  ensemble member train step (fwd+bwd+Adam), batch 32: {:>8.3} ms", t * 1e3);
    }
    // A controller with some experience, from a short lab run.
    let scene = LabScene::lift();
    let mut q = Qlmpc::new(scene.controller_config(a.seed));
    let warm = LabOptions { seconds: 20.0, seed: a.seed, ..LabOptions::default() };
    lab::simulate(&scene, &warm, &mut q, &mut |_| {});
    let z = [0.1, 0.5, 8.0];
    let t = time_per_call(100_000, || {
        std::hint::black_box(q.actor_action(std::hint::black_box(z)));
    });
    println!("  actor inference: {:>8.2} us", t * 1e6);
    let states = [(z, [0.5, 1.0]); 5];
    let t1 = time_per_call(10, || {
        q.plan(&states[..1]);
    });
    let t5 = time_per_call(10, || {
        q.plan(&states);
    });
    println!("  CEM call (1 state, 15 x 7 x 4, both members): {:>8.2} ms", t1 * 1e3);
    println!("  CEM for a training event (5 states batched):  {:>8.2} ms", t5 * 1e3);
    // The full online loop on the lab plant, as fast as it runs.
    let mut q = Qlmpc::new(scene.controller_config(a.seed));
    let opts = LabOptions { seconds: a.loop_seconds, seed: a.seed, ..LabOptions::default() };
    let out = lab::simulate(&scene, &opts, &mut q, &mut |_| {});
    let st = q.stats();
    println!("  training event (ensemble + critic + 5 CEM + actor): {:>8.2} ms mean", st.mean_train_event_ms());
    println!(
        "  full online loop, {} sim s in {:.2} s wall: {:.1} Hz control, {:.1} Hz training ({:.1}x the paper's 6 Hz / 1.2 Hz)",
        out.sim_seconds,
        out.wall_seconds,
        st.control_steps as f64 / out.wall_seconds,
        st.train_events as f64 / out.wall_seconds,
        (st.train_events as f64 / out.wall_seconds) / 1.2
    );
    Ok(())
}
