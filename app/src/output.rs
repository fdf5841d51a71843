//! Writing run outputs: every file goes to a temporary name first and is renamed
//! into place, so an interrupted run never leaves a half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

use qlmpvic_sim::metrics::TraceRow;
use qlmpvic_sim::panda::plant::ArmSample;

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
