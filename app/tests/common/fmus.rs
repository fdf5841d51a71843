//! What the FMU tests share: a Python with FMPy and libcosimpy, and the FMUs built
//! once per test binary.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use super::qlmpvic;

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

pub fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{cmd:?} failed:\n{text}");
    text
}

/// A Python with FMPy 0.3.32, libcosimpy, safetensors and NumPy.
pub fn python() -> &'static Path {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        if let Some(p) = std::env::var_os("QLMPVIC_PYTHON") {
            return PathBuf::from(p);
        }
        let venv = workspace().join(".venv");
        let py = venv.join("bin/python");
        let has_fmpy = |py: &Path| Command::new(py).args(["-c", "import fmpy, libcosimpy, safetensors, numpy"]).output().is_ok_and(|o| o.status.success());
        if !has_fmpy(&py) {
            if !venv.join("bin/pip").exists() {
                run_ok(Command::new("python3").args(["-m", "venv"]).arg(&venv));
            }
            run_ok(Command::new(venv.join("bin/pip")).args(["install", "--quiet", "fmpy==0.3.32", "libcosimpy==0.0.6", "safetensors==0.4.5", "numpy"]));
        }
        assert!(has_fmpy(&py), "FMPy, libcosimpy, safetensors or NumPy is not importable from {}", py.display());
        py
    })
}

pub struct Built {
    pub dir: PathBuf,
    pub weights: PathBuf,
}

impl Built {
    /// The controller FMU of FMI `version`.
    pub fn fmu(&self, version: u32) -> PathBuf {
        self.dir.join(if version == 2 { "qlmpvic.fmu" } else { "qlmpvic-fmi3.fmu" })
    }

    /// The lab plant FMU of FMI `version`.
    pub fn plant(&self, version: u32) -> PathBuf {
        self.dir.join(if version == 2 { "qlmpvic_lab.fmu" } else { "qlmpvic_lab-fmi3.fmu" })
    }

    /// The Panda plant FMU of FMI `version`.
    pub fn panda(&self, version: u32) -> PathBuf {
        self.dir.join(if version == 2 { "qlmpvic_panda.fmu" } else { "qlmpvic_panda-fmi3.fmu" })
    }
}

/// Both FMUs, built once per test binary from the weights of a short lab run.
pub fn built() -> &'static Built {
    static B: OnceLock<Built> = OnceLock::new();
    B.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fmu-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let weights = dir.join("trained.weights");
        run_ok(qlmpvic().args(["run", "--seconds", "20", "--seed", "2", "--save-weights"]).arg(&weights).arg("--out").arg(dir.join("train")));
        run_ok(qlmpvic().args(["fmu", "--weights"]).arg(&weights).arg("--out").arg(&dir));
        Built { dir, weights }
    })
}
