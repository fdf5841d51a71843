//! `qlmpvic bench --soak-minutes N`: Q-LMPVIC learning for a long run on the lab (N
//! simulated minutes) and on the Panda lift (N / 6), reporting what must stay bounded:
//! resident memory over the run, the replay buffer, NaN / fallback / unsafe counts and the
//! operator's effort per ten minutes (which must not drift up).

use qlmpvic_control::{HighLevelController, Qlmpc};
use qlmpvic_sim::lab::{simulate, LabScene};
use qlmpvic_sim::metrics::{rms_force_between, TraceRow};
use qlmpvic_sim::plant::RunOptions;

use crate::bench_machine::tag;
use crate::output::progress_bar;
use crate::CliError;

/// Resident and peak resident memory of this process [MiB] (Linux; NaN elsewhere).
fn memory_mib() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// The RMS force of each `window` of the run, "a, b, c" [N].
fn effort_per_window(trace: &[TraceRow], seconds: f64, window: f64) -> String {
    let windows = (seconds / window).ceil() as usize;
    let rms = (0..windows).map(|k| format!("{:.2}", rms_force_between(trace, k as f64 * window, ((k + 1) as f64 * window).min(seconds))));
    rms.collect::<Vec<_>>().join(", ")
}

/// The least and the most reading of `samples` (time, MiB).
fn range(samples: &[(f64, f64)]) -> (f64, f64) {
    samples.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, m)| (lo.min(*m), hi.max(*m)))
}

/// Least-squares slope of the resident memory after `from` seconds [MiB per ten minutes],
/// with its range: what "bounded" is judged on.
fn memory_trend(rss: &[(f64, f64)], from: f64) -> String {
    let tail: Vec<(f64, f64)> = rss.iter().copied().filter(|(t, m)| *t >= from && m.is_finite()).collect();
    if tail.len() < 3 {
        return "too short to tell".into();
    }
    let n = tail.len() as f64;
    let (mt, mm) = (tail.iter().map(|p| p.0).sum::<f64>() / n, tail.iter().map(|p| p.1).sum::<f64>() / n);
    let cov: f64 = tail.iter().map(|(t, m)| (t - mt) * (m - mm)).sum();
    let var: f64 = tail.iter().map(|(t, _)| (t - mt).powi(2)).sum();
    let (lo, hi) = range(&tail);
    format!("{lo:.0}-{hi:.0} MiB, trend {:+.1} MiB per ten minutes", cov / var * 600.0)
}

fn non_finite(trace: &[TraceRow]) -> usize {
    trace.iter().filter(|r| !(r.setpoint.is_finite() && r.damping_ratio.is_finite() && r.x.is_finite())).count()
}

pub fn soak(minutes: f64, seed: u64) -> Result<(), CliError> {
    println!("qlmpvic soak on {}", tag());
    let scene = LabScene::lift();
    let seconds = minutes * 60.0;
    let mut q = Qlmpc::new(scene.controller_config(seed));
    let opts = RunOptions { seconds, seed, trace_every: 100, ..RunOptions::default() };
    let bar = progress_bar(seconds);
    bar.set_message("soak, lab");
    let mut rss = Vec::new();
    let mut next = 0.0;
    let out = simulate(&scene, &opts, &mut q, &mut |t| {
        bar.set_position(t as u64);
        if t >= next {
            rss.push((t, memory_mib().0));
            next += 60.0;
        }
    });
    bar.finish_and_clear();
    let s = &out.stats[0];
    println!("  lab, {minutes} simulated minutes with learning in {:.0} s ({:.1}x real time):", out.wall_seconds, out.sim_seconds / out.wall_seconds);
    // Sampled each minute; training events allocate for a moment, so each window's least
    // reading is the baseline and its most a transient.
    let memory: Vec<String> = rss
        .chunks(10)
        .map(|w| {
            let (lo, hi) = range(w);
            format!("{lo:.0}-{hi:.0}")
        })
        .collect();
    println!("    resident memory per ten minutes, least-most [MiB]: {}; peak {:.0}", memory.join(", "), memory_mib().1);
    let filled = q.config().replay_capacity as f64 * q.config().base.control_period;
    println!("    after the replay buffer filled ({:.1} min): {}", filled / 60.0, memory_trend(&rss, filled));
    println!(
        "    replay buffer {} transitions (capacity {}), {} training events, {} late",
        q.buffer().len(),
        q.config().replay_capacity,
        s.train_events,
        s.late_train_events
    );
    println!(
        "    non-finite commands {}, fallback events {}, unsafe inputs {}, oscillation events {}",
        non_finite(&out.trace),
        s.fallback_events,
        s.unsafe_input_events,
        s.oscillation_events
    );
    println!("    operator's RMS force per ten minutes [N]: {}", effort_per_window(&out.trace, seconds, 600.0));
    panda(minutes / 6.0, seed)
}

fn panda(minutes: f64, seed: u64) -> Result<(), CliError> {
    use qlmpvic_sim::panda::closed_loop::simulate;
    use qlmpvic_sim::panda::scene::PandaScene;
    use qlmpvic_sim::plant::RunOptions;
    let assets = crate::setup::assets_dir(None)?;
    let scene = PandaScene::load(&assets, "lift").map_err(CliError::usage)?;
    let seconds = minutes * 60.0;
    // As `run --plant panda` builds its controllers.
    let base = qlmpvic_control::QlmpcConfig { diagnostics: false, ..Default::default() };
    let configs = scene.axis_configs(&base, seed).map_err(CliError::usage)?;
    let mut c: Vec<Box<dyn HighLevelController>> = configs.into_iter().map(|cfg| Box::new(Qlmpc::new(cfg)) as Box<dyn HighLevelController>).collect();
    let opts = RunOptions { seconds, seed, ..RunOptions::default() };
    let bar = progress_bar(seconds);
    bar.set_message("panda");
    let out = simulate(&assets, &scene, &opts, &mut c, &mut |t| bar.set_position(t as u64)).map_err(|e| CliError::io(e.to_string()))?;
    bar.finish_and_clear();
    let s = c[0].stats();
    println!("  panda lift, {minutes:.1} simulated minutes with learning in {:.0} s ({:.1}x real time):", out.wall_seconds, out.sim_seconds / out.wall_seconds);
    println!("    peak resident memory {:.0} MiB; {} training events, {} late", memory_mib().1, s.train_events, s.late_train_events);
    println!("    fallback events {}, unsafe inputs {}, oscillation events {}", s.fallback_events, s.unsafe_input_events, s.oscillation_events);
    println!("    operator's RMS force per two minutes [N]: {}", effort_per_window(&out.trace, seconds, 120.0));
    Ok(())
}
