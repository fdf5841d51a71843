//! The controller FMU as the high-level controller of a simulation. Each `act` sets the
//! inputs x, xdot, f_h, calls doStep over one control period and reads the outputs:
//! the FMU acts once per such step (see [`crate::controller`]), exactly as the
//! in-process controller does.

use std::path::Path;

use qlmpvic_control::{Action, ControllerStats, HighLevelController, Measurement, QlmpcConfig};

use super::{Fmu, Vr};

/// The controller behind an FMU's C API.
pub struct FmuController {
    fmu: Fmu,
    period: f64,
    vr_in: [Vr; 3],
    vr_out: [Vr; 6],
    vr_counts: [Vr; 3],
    stats: ControllerStats,
    /// Measurements the FMU refused at SetReal (non-finite values): counted with the
    /// ones it rejected inside as unsafe input events.
    refused_inputs: u64,
    /// The last command that came out, held when a call fails.
    last: Action,
}

impl FmuController {
    /// Loads `fmu`, sets the parameters from `cfg` (control period, setpoint bounds,
    /// seed, learning) and the weights file (`None`: the FMU's own), and initialises.
    pub fn load(fmu: &Path, cfg: &QlmpcConfig, weights: Option<&Path>) -> Result<Self, String> {
        let mut fmu = Fmu::load(fmu)?;
        let d = &fmu.desc;
        let vr = |n: &str| d.vr(n);
        let vr_in = [vr("x")?, vr("xdot")?, vr("f_h")?];
        let vr_out = [vr("setpoint")?, vr("damping_ratio")?, vr("sontag_h1")?, vr("sontag_h2")?, vr("predicted_f_h")?, vr("ensemble_disagreement")?];
        let vr_counts = [vr("train_events")?, vr("unsafe_input_events")?, vr("control_steps")?];
        fmu.set_reals(
            &[vr("control_period")?, vr("setpoint_min")?, vr("setpoint_max")?],
            &[cfg.base.control_period, cfg.base.setpoint_bounds.lo, cfg.base.setpoint_bounds.hi],
        )?;
        let seed = i32::try_from(cfg.base.seed).map_err(|_| format!("seed {} does not fit the FMU's Int32", cfg.base.seed))?;
        fmu.set_ints(&[vr("seed")?], &[seed])?;
        fmu.set_bool(vr("learning")?, cfg.base.learning)?;
        if let Some(w) = weights {
            let abs = std::fs::canonicalize(w).map_err(|e| format!("{}: {e}", w.display()))?;
            fmu.set_string(vr("weights_file")?, &abs.display().to_string())?;
        }
        fmu.initialise()?;
        Ok(FmuController {
            fmu,
            period: cfg.base.control_period,
            vr_in,
            vr_out,
            vr_counts,
            stats: ControllerStats::default(),
            refused_inputs: 0,
            last: Action { setpoint: cfg.base.setpoint_bounds.mid(), damping_ratio: cfg.base.impedance.damping_ratio, stiffness: cfg.base.impedance.stiffness },
        })
    }

    /// One control period through the C API.
    fn step(&mut self, z: Measurement) -> Result<Action, String> {
        if let Err(e) = self.fmu.set_reals(&self.vr_in, &[z.x, z.xdot, z.f_h]) {
            self.refused_inputs += 1;
            self.stats.unsafe_input_events += 1;
            return Err(e);
        }
        self.fmu.do_step(self.period)?;
        let mut out = [0.0f64; 6];
        self.fmu.get_reals(&self.vr_out, &mut out)?;
        let mut counts = [0i32; 3];
        self.fmu.get_ints(&self.vr_counts, &mut counts)?;
        self.stats.sontag_h = [out[2], out[3]];
        self.stats.predicted_f_h = out[4];
        self.stats.ensemble_disagreement = out[5];
        self.stats.train_events = counts[0].max(0) as u64;
        self.stats.unsafe_input_events = counts[1].max(0) as u64 + self.refused_inputs;
        self.stats.control_steps = counts[2].max(0) as u64;
        Ok(Action { setpoint: out[0], damping_ratio: out[1], stiffness: self.last.stiffness })
    }
}

impl HighLevelController for FmuController {
    fn name(&self) -> &'static str {
        "qlmpvic-fmu"
    }

    fn control_period(&self) -> f64 {
        self.period
    }

    /// A failing FMU call is reported and the last command is held; a measurement the
    /// FMU refused is held silently (counted as an unsafe input, the period not stepped).
    fn act(&mut self, z: Measurement) -> Action {
        let t0 = std::time::Instant::now();
        let refused = self.refused_inputs;
        let u = match self.step(z) {
            Ok(u) if u.setpoint.is_finite() && u.damping_ratio.is_finite() => u,
            Ok(_) => self.last,
            Err(_) if self.refused_inputs > refused => self.last,
            Err(e) => {
                eprintln!("FMU controller: {e}");
                self.last
            }
        };
        self.last = u;
        self.stats.act_times.record(t0.elapsed().as_secs_f64() * 1e3);
        u
    }

    fn set_learning(&mut self, on: bool) {
        if let Ok(vr) = self.fmu.desc.vr("learning") {
            if let Err(e) = self.fmu.set_bool(vr, on) {
                eprintln!("FMU controller: {e}");
            }
        }
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }
}
