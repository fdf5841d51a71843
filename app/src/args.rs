//! The argument groups the commands share: `run`'s (which `render`, `demo`, `train` and
//! `compare` flatten: the plant, the scene, the controller, the subject, the protocol and
//! the output folder) and the renderer's view (size, backend, meshes).

use std::path::PathBuf;

use clap::Args;
use qlmpvic_control::ControllerKind;
use qlmpvic_sim::plant::PlantKind;

use crate::bounded_f64;
use crate::render::gpu::Backend;
use crate::render::renderer::Antialias;

#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// Plant: `panda` (the Franka Emika Panda in rapier, 1 kHz admittance and IK) or
    /// `lab` (the 1-DoF pHRC model of the paper's section 2.2).
    #[arg(long, default_value = "panda", value_parser = PlantKind::ALL.map(PlantKind::name))]
    pub plant: String,
    /// Scene: `lift` (the paper's scenario i); on the panda also `sealing-gun`
    /// (scenario ii), the use-cases `deposition` and `gear-assembly`, or a scene file
    /// (.toml, see assets/scenes/).
    #[arg(long, default_value = "lift")]
    pub scene: String,
    /// Panda: do not apply the human's force to the hand body in rapier (it then only
    /// reaches the controller through the force sensor).
    #[arg(long)]
    pub no_human_force_on_arm: bool,
    /// Folder with panda/panda.urdf and scenes/ (default: the checkout's assets/).
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// High-level controller: qlmpvic, mbrlc or fixed.
    #[arg(long, default_value = "qlmpvic", value_parser = ControllerKind::ALL.map(ControllerKind::name))]
    pub controller: String,
    /// Damping ratio of `--controller fixed`.
    #[arg(long, default_value_t = 0.7, value_parser = bounded_f64(0.1, 5.0))]
    pub fixed_damping_ratio: f64,
    /// Lead gain G of `--controller fixed`'s setpoint law x_d = x + G f_h / K.
    #[arg(long, default_value_t = 0.1, value_parser = bounded_f64(0.0, 2.0))]
    pub fixed_lead_gain: f64,
    /// Simulated seconds of the measured run.
    #[arg(long, default_value_t = 60.0, value_parser = bounded_f64(0.001, 1e6))]
    pub seconds: f64,
    /// Seed of the subject, the sensor noise and the controller's networks.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Human arm stiffness K_h before per-subject variation [N/m].
    #[arg(long, value_parser = bounded_f64(1.0, 1e5))]
    pub human_stiffness: Option<f64>,
    /// Human arm damping D_h before per-subject variation [N s/m].
    #[arg(long, value_parser = bounded_f64(0.0, 1e4))]
    pub human_damping: Option<f64>,
    /// Draw the subject of `--seed` as `compare` does (the wide evaluation population,
    /// `Subject::population`; on a use-case scene that sets the task's arm, around it)
    /// instead of around the defaults; --human-stiffness and --human-damping then do
    /// not apply.
    #[arg(long, conflicts_with_all = ["human_stiffness", "human_damping"])]
    pub population: bool,
    /// Controller parameters NAME=VALUE (QlmpcConfig's field names, e.g.
    /// setpoint_rate_limit=0.04); repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Seconds of learning with another subject before the measured run.
    #[arg(long, default_value_t = 0.0, value_parser = bounded_f64(0.0, 1e6))]
    pub pretrain_seconds: f64,
    /// Use the controller inside this FMU (qlmpvic.fmu or qlmpvic-fmi3.fmu from
    /// `qlmpvic fmu`) through its C API, instead of --controller.
    #[arg(long, conflicts_with = "controller")]
    pub controller_fmu: Option<PathBuf>,
    /// Start from weights saved by --save-weights, either format (qlmpvic and --controller-fmu only).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Save the learned weights here at the end (qlmpvic only); a name ending in
    /// .safetensors gets safetensors (networks, normalisers, Adam moments) for ML tools.
    #[arg(long)]
    pub save_weights: Option<PathBuf>,
    /// Freeze learning during the measured run (act with the current networks).
    #[arg(long)]
    pub freeze: bool,
    /// Output folder.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
}

impl RunArgs {
    /// `run`'s defaults, as its command line has them (one source: the clap attributes).
    pub fn defaults() -> RunArgs {
        #[derive(clap::Parser)]
        struct Only {
            #[command(flatten)]
            run: RunArgs,
        }
        <Only as clap::Parser>::parse_from(["qlmpvic"]).run
    }
}

/// What every front-end of the renderer takes: image size, backend, meshes.
#[derive(Args, Clone, Debug)]
pub struct ViewArgs {
    /// Image (or window) width [px].
    #[arg(long, default_value_t = 1280, value_parser = clap::value_parser!(u32).range(16..=8192))]
    pub width: u32,
    /// Image (or window) height [px].
    #[arg(long, default_value_t = 720, value_parser = clap::value_parser!(u32).range(16..=8192))]
    pub height: u32,
    /// Graphics backend: auto (a GPU, else Mesa's lavapipe or llvmpipe), vulkan or gl.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Draw the robot with the franka_description meshes under DIR (package:// paths
    /// resolved against it; STL, DAE, OBJ) instead of our own geometry.
    #[arg(long)]
    pub mesh_root: Option<PathBuf>,
    /// Edge smoothing: auto (FXAA on a CPU rasteriser such as lavapipe, where 4x MSAA
    /// halves the frame rate; 4x MSAA on a GPU), msaa or fxaa.
    #[arg(long, value_enum, default_value_t = Antialias::Auto)]
    pub antialias: Antialias,
}
