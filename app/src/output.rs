//! What commands write and show: run.json, trace.csv, PNGs (every file goes to a
//! temporary name first and is renamed into place, so an interrupted run never leaves a
//! half-written file), the progress bar and the one-line report.

use std::io::Write;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use qlmpvic_control::ControllerStats;
use qlmpvic_sim::human::Subject;
use qlmpvic_sim::metrics::{Metrics, TraceRow};
use qlmpvic_sim::plant::ArmSample;
use serde_json::json;

use crate::args::RunArgs;
use crate::CliError;

/// Creates `dir` (and parents) or fails naming it.
pub fn ensure_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| CliError::usage(format!("--out {}: cannot create folder: {e}", dir.display())))?;
    Ok(())
}

/// Writes `bytes` to `path` through `path.tmp` and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    let tmp: PathBuf = {
        let mut s = path.as_os_str().to_owned();
        s.push(".tmp");
        s.into()
    };
    let res = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CliError::io(format!("{}: cannot write: {e}", path.display()))
    })
}

/// The trace as CSV (header, then one row per sample); with `arm`, the measured TCP
/// position and joint positions of the Panda as extra columns.
pub fn trace_csv(rows: &[TraceRow], arm: Option<&[ArmSample]>) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(rows.len() * 160 + 128);
    s.push_str("t,x,xdot,f_h,x_h,setpoint,damping_ratio,stiffness,f_sensed,dwelling");
    if arm.is_some() {
        s.push_str(",tcp_x,tcp_y,tcp_z,q1,q2,q3,q4,q5,q6,q7");
    }
    s.push('\n');
    for (i, r) in rows.iter().enumerate() {
        let _ = write!(
            s,
            "{:.3},{:.6},{:.6},{:.4},{:.6},{:.6},{:.5},{:.3},{:.4},{}",
            r.t, r.x, r.xdot, r.f_h, r.x_h, r.setpoint, r.damping_ratio, r.stiffness, r.f_sensed, r.dwelling as u8
        );
        if let Some(a) = arm.and_then(|a| a.get(i)) {
            for v in a.tcp.iter().chain(&a.q) {
                let _ = write!(s, ",{v:.6}");
            }
        }
        s.push('\n');
    }
    s.into_bytes()
}

/// Encodes RGBA8 `pixels` as a PNG at `path` (through `path.tmp` and a rename).
pub fn write_png(path: &Path, size: (u32, u32), pixels: &[u8]) -> Result<(), CliError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut bytes = Vec::with_capacity(pixels.len() / 3);
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Fast, FilterType::Sub)
        .write_image(pixels, size.0, size.1, image::ExtendedColorType::Rgba8)
        .map_err(|e| CliError::io(format!("{}: cannot encode: {e}", path.display())))?;
    write_atomic(path, &bytes)
}

/// The run's progress bar on stderr, hidden for runs of a second or less.
pub fn progress_bar(total_seconds: f64) -> ProgressBar {
    let bar = if total_seconds > 1.0 { ProgressBar::new(total_seconds.ceil() as u64) } else { ProgressBar::hidden() };
    bar.set_style(ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} sim s  {elapsed} elapsed, eta {eta}").unwrap().progress_chars("=> "));
    bar
}

/// run.json's fields, common to every plant.
#[allow(clippy::too_many_arguments)]
pub fn summary_json(
    a: &RunArgs,
    scene: &str,
    controller: &str,
    sim_seconds: f64,
    wall_seconds: f64,
    m: &Metrics,
    st: &ControllerStats,
    subject: &Subject,
) -> serde_json::Value {
    json!({
        "scene": scene,
        "plant": a.plant,
        "controller": controller,
        "seed": a.seed,
        "sim_seconds": sim_seconds,
        "pretrain_seconds": a.pretrain_seconds,
        "wall_seconds": wall_seconds,
        "learning": !a.freeze,
        "rms_force_n": m.rms_force_n,
        "mean_abs_force_n": m.mean_abs_force_n,
        "peak_force_n": m.peak_force_n,
        "rms_jerk_m_s3": m.rms_jerk_m_s3,
        "max_wall_violation_m": m.max_wall_violation_m,
        "setpoint_lag_s": m.setpoint_lag_s,
        "oscillations": m.oscillations,
        "control_steps": st.control_steps,
        "train_events": st.train_events,
        "mean_train_event_ms": st.mean_train_event_ms(),
        "max_control_step_ms": st.max_control_step_ms(),
        "p999_control_step_ms": st.act_times.quantile_ms(0.999),
        "late_train_events": st.late_train_events,
        "unsafe_input_events": st.unsafe_input_events,
        "fallback_events": st.fallback_events,
        "oscillation_events": st.oscillation_events,
        "wall_brake_events": st.wall_brake_events,
        "lyapunov_satisfied_share": st.lyapunov_satisfied_share(),
        "lyapunov_bound_events": st.lyapunov_bound_events,
        "subject": {
            "stiffness": subject.stiffness, "damping": subject.damping, "mass": subject.mass,
            "reaction_delay_s": subject.reaction_delay, "fatigue_per_min": subject.fatigue_per_min,
            "tempo": subject.tempo, "dwell_scale": subject.dwell_scale,
        },
        "version": env!("CARGO_PKG_VERSION"),
    })
}

/// The one-line summary on stderr.
pub fn report(a: &RunArgs, scene: &str, controller: &str, m: &Metrics, st: &ControllerStats) {
    eprintln!(
        "{controller} on {}/{scene}: rms force {:.2} N, peak {:.1} N, oscillations {}, {} train events ({:.1} ms each) -> {}",
        a.plant,
        m.rms_force_n,
        m.peak_force_n,
        m.oscillations,
        st.train_events,
        st.mean_train_event_ms(),
        a.out.display()
    );
}
