//! `qlmpvic fmu`: packs the controller and the lab plant as FMI 2.0 and FMI 3.0
//! co-simulation FMUs, and the SSP files that connect them.
//!
//! Each archive holds modelDescription.xml (from `qlmpvic_fmi::description`) and the
//! shared library as binaries/<platform>/<modelIdentifier>.so (this workspace's
//! `fmu/controller` and `fmu/lab` cdylibs, built on demand); the controller's also
//! holds resources/qlmpvic.weights, the trained weights the `weights_file` parameter
//! points to by default. Without --weights the weights come from a lab run of
//! --train-seconds with the Q-LMPVIC learning online.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use qlmpvic_control::Qlmpc;
use qlmpvic_fmi::controller::{Controller, DEFAULT_WEIGHTS};
use qlmpvic_fmi::lab::LabPlantModel;
use qlmpvic_fmi::{description, Model};
use qlmpvic_sim::lab::{self, LabOptions, LabScene};

use crate::output::{ensure_dir, write_atomic};
use crate::{bounded_f64, CliError};

#[derive(Args, Clone, Debug)]
pub struct FmuArgs {
    /// Output folder: gets qlmpvic.fmu and qlmpvic_lab.fmu (FMI 2.0), qlmpvic-fmi3.fmu and
    /// qlmpvic_lab-fmi3.fmu (FMI 3.0), and lab-loop.ssp (the two FMI 2.0 FMUs connected).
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
    /// The folder holding the FMU libraries libqlmpvic_fmu.so and libqlmpvic_lab_fmu.so
    /// (default: beside this program, built with cargo when missing).
    #[arg(long)]
    pub library_dir: Option<PathBuf>,
}

/// The FMUs' libraries: (model identifier, file name) of each.
const LIBRARIES: [(&str, &str); 2] = [(Controller::INFO.identifier, "libqlmpvic_fmu.so"), (LabPlantModel::INFO.identifier, "libqlmpvic_lab_fmu.so")];

/// The folder of the FMU libraries: in a source checkout they are (re)built with cargo
/// first, so an archive never ships a library older than this program's variable
/// tables; an installed program uses the libraries beside it.
fn library_dir() -> Result<PathBuf, CliError> {
    let exe = std::env::current_exe().map_err(|e| CliError::io(format!("cannot locate this program: {e}")))?;
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    // Test binaries live in target/<profile>/deps; the libraries are one level up.
    let dir = if dir.ends_with("deps") { dir.parent().map(Path::to_path_buf).unwrap_or(dir) } else { dir };
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default();
    let present = LIBRARIES.iter().all(|(_, f)| dir.join(f).is_file());
    if workspace.join("fmu/controller/Cargo.toml").is_file() {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = std::process::Command::new(cargo);
        cmd.current_dir(&workspace).args(["build", "--quiet", "-p", "qlmpvic-fmu", "-p", "qlmpvic-fmu-lab"]);
        if release {
            cmd.arg("--release");
        }
        if let Some(target) = dir.parent() {
            cmd.env("CARGO_TARGET_DIR", target);
        }
        match cmd.status() {
            Ok(s) if s.success() => {}
            Ok(_) => return Err(CliError::io("cargo build -p qlmpvic-fmu -p qlmpvic-fmu-lab (the FMU libraries) failed")),
            Err(e) if present => eprintln!("warning: cannot run cargo ({e}); shipping the libraries in {} as they are", dir.display()),
            Err(e) => return Err(CliError::io(format!("cannot run cargo to build the FMU libraries: {e}"))),
        }
    }
    Ok(dir)
}

/// The bytes of the library of `identifier` in `dir`.
fn library(dir: &Path, identifier: &str) -> Result<Vec<u8>, CliError> {
    let file = LIBRARIES.iter().find(|(id, _)| *id == identifier).map(|(_, f)| *f).unwrap_or_default();
    let p = dir.join(file);
    if !p.is_file() {
        return Err(CliError::usage(format!("--library-dir: {} not found", p.display())));
    }
    std::fs::read(&p).map_err(|e| CliError::io(format!("{}: {e}", p.display())))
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

/// The bytes of a zip archive of `files` (name, bytes), deflated, with a fixed
/// timestamp so that the same inputs give the same bytes.
pub fn zip_archive(files: &[(&str, &[u8])]) -> Result<Vec<u8>, CliError> {
    let zerr = |e: zip::result::ZipError| CliError::io(format!("packing an archive: {e}"));
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut z = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated).last_modified_time(zip::DateTime::default());
        for (name, bytes) in files {
            z.start_file(*name, opts).map_err(zerr)?;
            z.write_all(bytes).map_err(|e| CliError::io(format!("packing an archive: {e}")))?;
        }
        z.finish().map_err(zerr)?;
    }
    Ok(buf.into_inner())
}

/// The bytes of one .fmu archive of model `M`, with `resources` (name, bytes).
fn archive<M: Model>(fmi3: bool, library: &[u8], resources: &[(&str, &[u8])]) -> Result<Vec<u8>, CliError> {
    let (xml, platform) = if fmi3 { (description::fmi3::<M>(), "x86_64-linux") } else { (description::fmi2::<M>(), "linux64") };
    let so = format!("binaries/{platform}/{}.so", M::INFO.identifier);
    let names: Vec<String> = resources.iter().map(|(n, _)| format!("resources/{n}")).collect();
    let mut files: Vec<(&str, &[u8])> = vec![("modelDescription.xml", xml.as_bytes()), (so.as_str(), library)];
    files.extend(names.iter().zip(resources).map(|(n, (_, b))| (n.as_str(), *b)));
    zip_archive(&files)
}

/// The file name of model `M`'s FMU.
pub fn fmu_name<M: Model>(fmi3: bool) -> String {
    format!("{}{}.fmu", M::INFO.identifier, if fmi3 { "-fmi3" } else { "" })
}

pub fn fmu(a: FmuArgs) -> Result<(), CliError> {
    let dir = match &a.library_dir {
        Some(p) if p.is_dir() => p.clone(),
        Some(p) => return Err(CliError::usage(format!("--library-dir {}: no such folder", p.display()))),
        None => library_dir()?,
    };
    let controller_lib = library(&dir, Controller::INFO.identifier)?;
    let lab_lib = library(&dir, LabPlantModel::INFO.identifier)?;
    let weights = trained_weights(&a)?;
    ensure_dir(&a.out)?;
    let mut written = Vec::new();
    for fmi3 in [false, true] {
        let c = a.out.join(fmu_name::<Controller>(fmi3));
        write_atomic(&c, &archive::<Controller>(fmi3, &controller_lib, &[(DEFAULT_WEIGHTS, &weights)])?)?;
        let p = a.out.join(fmu_name::<LabPlantModel>(fmi3));
        write_atomic(&p, &archive::<LabPlantModel>(fmi3, &lab_lib, &[])?)?;
        written.extend([c, p]);
    }
    let remove_all = |w: &[PathBuf]| w.iter().for_each(|f| drop(std::fs::remove_file(f)));
    // Self-check: every archive loads and initialises through the project's master.
    for f in &written {
        qlmpvic_fmi::master::check_loads(f).map_err(|e| {
            remove_all(&written);
            CliError::io(format!("{} does not load: {e}", f.display()))
        })?;
    }
    let ssp = a.out.join("lab-loop.ssp");
    let controller_fmu = std::fs::read(&written[0]).map_err(|e| CliError::io(format!("{}: {e}", written[0].display())))?;
    let plant_fmu = std::fs::read(&written[1]).map_err(|e| CliError::io(format!("{}: {e}", written[1].display())))?;
    let ssd = qlmpvic_fmi::ssp::lab_loop(&fmu_name::<Controller>(false), &fmu_name::<LabPlantModel>(false), a.seed);
    let (cr, pr) = (format!("resources/{}", fmu_name::<Controller>(false)), format!("resources/{}", fmu_name::<LabPlantModel>(false)));
    let files: [(&str, &[u8]); 3] = [("SystemStructure.ssd", ssd.as_bytes()), (&cr, &controller_fmu), (&pr, &plant_fmu)];
    write_atomic(&ssp, &zip_archive(&files)?)?;
    for f in &written {
        eprintln!("wrote {}", f.display());
    }
    eprintln!("wrote {} (the controller FMU wired to the lab plant FMU); every FMU loads and initialises", ssp.display());
    Ok(())
}
