//! `qlmpvic fmu`: packs the controller as FMI 2.0 and FMI 3.0 co-simulation FMUs.
//!
//! Each archive holds modelDescription.xml (from `qlmpvic_control::fmi::description`),
//! the shared library as binaries/<platform>/qlmpvic.so (this workspace's
//! qlmpvic-control cdylib, built on demand) and resources/qlmpvic.weights, the trained
//! weights the `weights_file` parameter points to by default. Without --weights the
//! weights come from a lab run of --train-seconds with the Q-LMPVIC learning online.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use qlmpvic_control::fmi::{description, DEFAULT_WEIGHTS, MODEL_IDENTIFIER};
use qlmpvic_control::Qlmpc;
use qlmpvic_sim::lab::{self, LabOptions, LabScene};

use crate::output::{ensure_dir, write_atomic};
use crate::{bounded_f64, CliError};

#[derive(Args, Clone, Debug)]
pub struct FmuArgs {
    /// Output folder: gets qlmpvic.fmu (FMI 2.0) and qlmpvic-fmi3.fmu (FMI 3.0).
    #[arg(long, default_value = "out/fmu")]
    pub out: PathBuf,
    /// Ship these weights (from `qlmpvic run --save-weights`) instead of training.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Seconds of lab learning (scene lift) that produce the shipped weights.
    #[arg(long, default_value_t = 120.0, value_parser = bounded_f64(1.0, 1e5))]
    pub train_seconds: f64,
    /// Seed of the training run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The shared library to ship (default: libqlmpvic_control.so beside this program,
    /// built with cargo when missing).
    #[arg(long)]
    pub library: Option<PathBuf>,
}

/// The FMU library: in a source checkout it is (re)built with cargo first, so the
/// archive never ships a library older than this program's variable table; an
/// installed program uses the libqlmpvic_control.so beside it.
fn find_library() -> Result<PathBuf, CliError> {
    let exe = std::env::current_exe().map_err(|e| CliError::io(format!("cannot locate this program: {e}")))?;
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    // Test binaries live in target/<profile>/deps; the library is one level up.
    let dir = if dir.ends_with("deps") { dir.parent().map(Path::to_path_buf).unwrap_or(dir) } else { dir };
    let lib = dir.join("libqlmpvic_control.so");
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default();
    if workspace.join("control/Cargo.toml").is_file() {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = std::process::Command::new(cargo);
        cmd.current_dir(&workspace).args(["build", "--quiet", "-p", "qlmpvic-control", "--lib"]);
        if release {
            cmd.arg("--release");
        }
        if let Some(target) = dir.parent() {
            cmd.env("CARGO_TARGET_DIR", target);
        }
        match cmd.status() {
            Ok(s) if s.success() => {}
            Ok(_) => return Err(CliError::io("cargo build -p qlmpvic-control (the FMU library) failed")),
            Err(e) if lib.is_file() => eprintln!("warning: cannot run cargo ({e}); shipping {} as it is", lib.display()),
            Err(e) => return Err(CliError::io(format!("cannot run cargo to build the FMU library: {e}"))),
        }
    }
    if !lib.is_file() {
        return Err(CliError::usage(format!("--library: {} not found; pass the FMU library's path", lib.display())));
    }
    Ok(lib)
}

fn trained_weights(a: &FmuArgs) -> Result<Vec<u8>, CliError> {
    let scene = LabScene::lift();
    let mut c = Qlmpc::new(scene.controller_config(a.seed));
    if let Some(p) = &a.weights {
        let bytes = std::fs::read(p).map_err(|e| CliError::usage(format!("--weights {}: {e}", p.display())))?;
        c.load_weights(&bytes).map_err(|e| CliError::usage(format!("--weights {}: {e}", p.display())))?;
        return Ok(bytes);
    }
    let bar = ProgressBar::new(a.train_seconds.ceil() as u64);
    bar.set_style(ProgressStyle::with_template("train weights [{bar:40}] {pos}/{len} sim s, eta {eta}").unwrap().progress_chars("=> "));
    let opts = LabOptions { seconds: a.train_seconds, seed: a.seed, ..LabOptions::default() };
    lab::simulate(&scene, &opts, &mut c, &mut |t| bar.set_position(t as u64));
    bar.finish_and_clear();
    Ok(c.save_weights())
}

/// The bytes of one .fmu archive.
fn archive(xml: &str, platform: &str, library: &[u8], weights: &[u8]) -> Result<Vec<u8>, CliError> {
    let zerr = |e: zip::result::ZipError| CliError::io(format!("packing the FMU: {e}"));
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut z = zip::ZipWriter::new(&mut buf);
        // A fixed timestamp keeps the archive the same bytes for the same inputs.
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated).last_modified_time(zip::DateTime::default());
        let so = format!("binaries/{platform}/{MODEL_IDENTIFIER}.so");
        let res = format!("resources/{DEFAULT_WEIGHTS}");
        for (name, bytes) in [("modelDescription.xml", xml.as_bytes()), (so.as_str(), library), (res.as_str(), weights)] {
            z.start_file(name, opts).map_err(zerr)?;
            z.write_all(bytes).map_err(|e| CliError::io(format!("packing the FMU: {e}")))?;
        }
        z.finish().map_err(zerr)?;
    }
    Ok(buf.into_inner())
}

pub fn fmu(a: FmuArgs) -> Result<(), CliError> {
    let library_path = match &a.library {
        Some(p) if p.is_file() => p.clone(),
        Some(p) => return Err(CliError::usage(format!("--library {}: no such file", p.display()))),
        None => find_library()?,
    };
    let library = std::fs::read(&library_path).map_err(|e| CliError::io(format!("{}: {e}", library_path.display())))?;
    let weights = trained_weights(&a)?;
    ensure_dir(&a.out)?;
    let two = a.out.join(format!("{MODEL_IDENTIFIER}.fmu"));
    let three = a.out.join(format!("{MODEL_IDENTIFIER}-fmi3.fmu"));
    write_atomic(&two, &archive(&description::fmi2(), "linux64", &library, &weights)?)?;
    write_atomic(&three, &archive(&description::fmi3(), "x86_64-linux", &library, &weights)?)?;
    // Self-check: both archives load and initialise through the simulator's master.
    for f in [&two, &three] {
        qlmpvic_sim::fmu::FmuController::load(f, &LabScene::lift().controller_config(a.seed), None).map_err(|e| {
            let _ = (std::fs::remove_file(&two), std::fs::remove_file(&three));
            CliError::io(format!("{} does not load: {e}", f.display()))
        })?;
    }
    eprintln!("wrote {} (FMI 2.0) and {} (FMI 3.0); both load and initialise", two.display(), three.display());
    Ok(())
}
