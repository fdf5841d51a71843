//! `qlmpvic`: the command line of the Q-LMPVIC project.

mod args;
mod bench_machine;
mod cmd;
mod output;
mod render;
mod results;
mod setup;

use cmd::{bench, compare, demo, fmu, run, train};

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// A failure the user can act on: one line, and the exit code (2 for bad input).
#[derive(Debug)]
pub struct CliError {
    pub message: String,
    pub code: i32,
}

impl CliError {
    pub fn usage(message: impl Into<String>) -> Self {
        CliError { message: message.into(), code: 2 }
    }
    pub fn io(message: impl Into<String>) -> Self {
        CliError { message: message.into(), code: 1 }
    }
}

#[derive(Parser)]
#[command(
    name = "qlmpvic",
    version,
    about = "Q-Learning-based Model Predictive Variable Impedance Control (Roveda, Testa et al. 2022) on simulated pHRC",
    long_about = "Runs the Q-LMPVIC controller and its baselines (MBRLC of reference [20], fixed impedance) \
on a simulated Franka Emika Panda (rapier) or a 1-DoF lab plant, guided by a scripted human; packs the \
controller as FMI 2.0/3.0 FMUs; benchmarks it.\n\n\
Examples:\n  qlmpvic run --scene sealing-gun --pretrain-seconds 300 --seconds 60 --out out/gun\n  \
qlmpvic run --plant lab --controller qlmpvic --seconds 300 --seed 1 --out out/lab\n  qlmpvic bench\n  \
qlmpvic fmu --out out/fmu"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one controller on a plant and write run.json and trace.csv.
    Run(args::RunArgs),
    /// Measure actor inference, one CEM call, one training event and the online loop's rates.
    Bench(bench::BenchArgs),
    /// Pack the controller as FMI 2.0 and 3.0 co-simulation FMUs (with trained weights).
    Fmu(fmu::FmuArgs),
    /// Simulate a Panda scene and draw it offscreen: frame_NNNNN.png, run.json, trace.csv.
    /// With no --scene: both use-cases (gear-assembly, deposition), each after 120 s of
    /// pre-training, into out/<use-case>/.
    #[command(mut_arg("out", |a| a.default_value("out").help("Output folder: each scene's frames, run.json and trace.csv go to OUT/<scene>/")))]
    #[command(mut_arg("seconds", |a| a.help("Simulated seconds of the measured run; where not given, the scene file's [defaults] (gear-assembly 20, deposition 32), else 60")))]
    #[command(mut_arg("pretrain_seconds", |a| a.help("Seconds of learning before the measured run; where not given, the scene file's [defaults] (120 for both use-cases), else 0")))]
    Render(cmd::render::RenderArgs),
    /// Compare qlmpvic, mbrlc, fixed and the best constant per subject (tuned-fixed) on a population of simulated subjects, or ablate Q-LMPVIC (--ablation): results.json, report.md/.html, figures.
    Compare(compare::CompareArgs),
    /// Pre-train Q-LMPVIC on a Panda scene: one weights file per controlled axis.
    Train(train::TrainArgs),
    /// Show a Panda scene in a window in real time (drag orbit, wheel zoom, space pause,
    /// R reset, P screenshot, C next camera).
    Demo(demo::DemoArgs),
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("QLMPVIC_LOG").unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    let parsed = Cli::command().try_get_matches().and_then(|m| Cli::from_arg_matches(&m).map(|c| (c, m)));
    let (cli, matches) = match parsed {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprintln!("{}", one_line(&e.to_string()));
            std::process::exit(2);
        }
    };
    let res = match cli.command {
        Command::Run(a) => run::run(a),
        Command::Bench(a) => bench::bench(a),
        Command::Fmu(a) => fmu::fmu(a),
        Command::Render(a) => {
            let given = |id: &str| matches.subcommand_matches("render").and_then(|m| m.value_source(id)) == Some(clap::parser::ValueSource::CommandLine);
            let defaults = cmd::render::Given { scene: given("scene"), seconds: given("seconds"), pretrain: given("pretrain_seconds") };
            cmd::render::render_main(a, defaults)
        }
        Command::Demo(a) => demo::demo(a),
        Command::Train(a) => train::train(a),
        Command::Compare(a) => compare::compare(a),
    };
    if let Err(e) = res {
        eprintln!("error: {}", e.message);
        std::process::exit(e.code);
    }
}

/// Clap's whole error on one line: what is wrong, the possible values and its tip, without
/// the usage block (`--help` has it).
fn one_line(clap_error: &str) -> String {
    let parts: Vec<&str> = clap_error
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:"))
        .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
        .collect();
    let text = if parts.is_empty() { "error: bad arguments".to_string() } else { parts.join("; ") };
    format!("{text} (see qlmpvic --help)")
}

/// A clap parser for a finite number in [lo, hi].
pub fn bounded_f64(lo: f64, hi: f64) -> impl Fn(&str) -> Result<f64, String> + Clone {
    move |s: &str| {
        let v: f64 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
        if !v.is_finite() || v < lo || v > hi {
            return Err(format!("{v} is outside [{lo}, {hi}]"));
        }
        Ok(v)
    }
}
