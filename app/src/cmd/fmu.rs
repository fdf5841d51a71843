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
use qlmpvic_fmi::panda::PandaPlantModel;
use qlmpvic_fmi::{description, Model};
use qlmpvic_sim::lab::{self, LabScene};
use qlmpvic_sim::plant::RunOptions;

use crate::output::{ensure_dir, write_atomic};
use crate::{bounded_f64, CliError};

#[derive(Args, Clone, Debug)]
pub struct FmuArgs {
    /// Output folder: gets the controller qlmpvic.fmu, the plants qlmpvic_lab.fmu and
    /// qlmpvic_panda.fmu (FMI 2.0; -fmi3.fmu the same in FMI 3.0), and lab-loop.ssp and
    /// panda-lift-loop.ssp (the controller wired to each plant, FMI 2.0).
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
    /// The folder holding the FMU libraries libqlmpvic_fmu.so, libqlmpvic_lab_fmu.so and
    /// libqlmpvic_panda_fmu.so (default: beside this program, built with cargo when missing).
    #[arg(long)]
    pub library_dir: Option<PathBuf>,
    /// Folder with panda/panda.urdf and scenes/, packed into the Panda FMU (default: the
    /// checkout's assets/).
    #[arg(long)]
    pub assets: Option<PathBuf>,
}

/// The FMUs' libraries: (model identifier, file name) of each.
const LIBRARIES: [(&str, &str); 3] = [
    (Controller::INFO.identifier, "libqlmpvic_fmu.so"),
    (LabPlantModel::INFO.identifier, "libqlmpvic_lab_fmu.so"),
    (PandaPlantModel::INFO.identifier, "libqlmpvic_panda_fmu.so"),
];

/// The one-axis scenes the Panda FMU carries.
const PANDA_SCENES: [&str; 2] = ["lift", "sealing-gun"];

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
        cmd.current_dir(&workspace).args(["build", "--quiet", "-p", "qlmpvic-fmu", "-p", "qlmpvic-fmu-lab", "-p", "qlmpvic-fmu-panda"]);
        if release {
            cmd.arg("--release");
        }
        if let Some(target) = dir.parent() {
            cmd.env("CARGO_TARGET_DIR", target);
        }
        match cmd.status() {
            Ok(s) if s.success() => {}
            Ok(_) => return Err(CliError::io("cargo build -p qlmpvic-fmu -p qlmpvic-fmu-lab -p qlmpvic-fmu-panda (the FMU libraries) failed")),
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
    let opts = RunOptions { seconds: a.train_seconds, seed: a.seed, ..RunOptions::default() };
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

/// The files the Panda FMU carries under resources/: the URDF and the one-axis scenes.
fn panda_resources(assets: &Path) -> Result<Vec<(String, Vec<u8>)>, CliError> {
    let mut files = vec!["panda/panda.urdf".to_string()];
    files.extend(PANDA_SCENES.iter().map(|s| format!("scenes/{s}.toml")));
    files
        .into_iter()
        .map(|f| {
            let p = assets.join(&f);
            std::fs::read(&p).map(|b| (f, b)).map_err(|e| CliError::usage(format!("--assets: {}: {e}", p.display())))
        })
        .collect()
}

/// Writes `ssd` and `fmus` (file name, archive bytes) as the SSP archive `path`.
fn write_ssp(path: &Path, ssd: &str, fmus: &[(&str, &[u8])]) -> Result<(), CliError> {
    let names: Vec<String> = fmus.iter().map(|(f, _)| format!("resources/{f}")).collect();
    let mut files: Vec<(&str, &[u8])> = vec![("SystemStructure.ssd", ssd.as_bytes())];
    files.extend(names.iter().map(String::as_str).zip(fmus.iter().map(|(_, b)| *b)));
    write_atomic(path, &zip_archive(&files)?)
}

pub fn fmu(a: FmuArgs) -> Result<(), CliError> {
    let dir = match &a.library_dir {
        Some(p) if p.is_dir() => p.clone(),
        Some(p) => return Err(CliError::usage(format!("--library-dir {}: no such folder", p.display()))),
        None => library_dir()?,
    };
    let assets = crate::setup::assets_dir(a.assets.as_deref())?;
    let controller_lib = library(&dir, Controller::INFO.identifier)?;
    let lab_lib = library(&dir, LabPlantModel::INFO.identifier)?;
    let panda_lib = library(&dir, PandaPlantModel::INFO.identifier)?;
    let panda_files = panda_resources(&assets)?;
    let panda_res: Vec<(&str, &[u8])> = panda_files.iter().map(|(n, b)| (n.as_str(), b.as_slice())).collect();
    let lift = qlmpvic_sim::panda::scene::PandaScene::load(&assets, "lift").map_err(|e| CliError::usage(format!("--assets: {e}")))?;
    let bounds = lift.axis_configs(&Default::default(), a.seed).map_err(CliError::usage)?[0].base.setpoint_bounds;
    let weights = trained_weights(&a)?;
    ensure_dir(&a.out)?;
    // (file name, archive) of every FMU; the FMI 2.0 ones go into the SSP files too.
    let mut archives: Vec<(String, Vec<u8>)> = Vec::new();
    for fmi3 in [false, true] {
        archives.push((fmu_name::<Controller>(fmi3), archive::<Controller>(fmi3, &controller_lib, &[(DEFAULT_WEIGHTS, &weights)])?));
        archives.push((fmu_name::<LabPlantModel>(fmi3), archive::<LabPlantModel>(fmi3, &lab_lib, &[])?));
        archives.push((fmu_name::<PandaPlantModel>(fmi3), archive::<PandaPlantModel>(fmi3, &panda_lib, &panda_res)?));
    }
    let mut written = Vec::new();
    for (name, bytes) in &archives {
        let f = a.out.join(name);
        write_atomic(&f, bytes)?;
        written.push(f);
    }
    let remove_all = |w: &[PathBuf]| w.iter().for_each(|f| drop(std::fs::remove_file(f)));
    // Self-check: every archive loads, initialises and takes a step through the project's master.
    for f in &written {
        qlmpvic_fmi::master::check_loads(f).map_err(|e| {
            remove_all(&written);
            CliError::io(format!("{} does not load: {e}", f.display()))
        })?;
    }
    let fmi2 = |name: &str| archives.iter().find(|(n, _)| n == name).map(|(n, b)| (n.as_str(), b.as_slice())).expect("packed above");
    let (c, lab, panda) = (fmi2(&fmu_name::<Controller>(false)), fmi2(&fmu_name::<LabPlantModel>(false)), fmi2(&fmu_name::<PandaPlantModel>(false)));
    let lab_ssp = a.out.join("lab-loop.ssp");
    write_ssp(&lab_ssp, &qlmpvic_fmi::ssp::lab_loop(c.0, lab.0, a.seed), &[c, lab])?;
    let panda_ssp = a.out.join("panda-lift-loop.ssp");
    write_ssp(&panda_ssp, &qlmpvic_fmi::ssp::panda_lift_loop(c.0, panda.0, a.seed, (bounds.lo, bounds.hi)), &[c, panda])?;
    for f in written.iter().chain([&lab_ssp, &panda_ssp]) {
        eprintln!("wrote {}", f.display());
    }
    eprintln!("every FMU loads, initialises and steps; the SSP files wire the controller to each plant");
    Ok(())
}
