//! The tuned constant baseline (`tuned-fixed`): for each subject, the constant damping
//! ratio Z and lead gain G of the setpoint law x_d = x + G f_h / K with the least effort
//! among those that do not oscillate (dwell reversals within the default fixed
//! impedance's + 1 per minute) and break no wall (5 mm), chosen on a separate seed of the
//! same subject (another sensor-noise draw). An oracle that knows the subject: the
//! reference a learner should approach.

use qlmpvic_control::{ControllerKind, QlmpcConfig};
use qlmpvic_sim::criteria::criteria;
use qlmpvic_sim::human::Subject;

use super::measure;
use qlmpvic_sim::plant::Plant;

/// The grid searched: damping ratios and lead gains.
pub const DAMPING_RATIOS: [f64; 6] = [0.1, 0.15, 0.2, 0.3, 0.5, 0.7];
pub const LEAD_GAINS: [f64; 6] = [0.1, 0.2, 0.3, 0.5, 0.7, 1.0];
/// Largest wall violation a tuned constant may have [m].
pub const WALL_BAR_M: f64 = 0.005;

/// The seed the selection runs on, apart from the measured run's.
pub fn selection_seed(seed: u64) -> u64 {
    seed ^ 0x7475_6E65
}

/// A fixed impedance with damping ratio `z` and lead gain `g` on `cfg` after `base`.
pub fn with(base: impl Fn(&mut QlmpcConfig), cfg: &mut QlmpcConfig, z: f64, g: f64) {
    base(cfg);
    cfg.base.impedance.damping_ratio = z;
    cfg.base.lead_gain = g;
}

/// The (Z, G) of the grid that the tuned baseline takes for `subject`, with the
/// selection's RMS force; the default (0.7, 0.1) when no point qualifies.
pub fn choose(plant: &Plant, base: &dyn Fn(&mut QlmpcConfig), subject: Subject, seed: u64, seconds: f64) -> Result<(f64, f64, f64), String> {
    let sel = selection_seed(seed);
    let walls = plant.walls();
    let measure = |z: f64, g: f64| -> Result<(f64, f64, f64), String> {
        let m = measure(plant, ControllerKind::Fixed, &|c| with(base, c, z, g), subject, sel, seed, None, seconds)?;
        let c = criteria(&m.trace, m.dt, walls);
        Ok((c.effort_rms_n, c.stability_reversals, m.wall_violation_m))
    };
    let (f0, rev0, _) = measure(0.7, 0.1)?;
    let allowed = rev0 + seconds / 60.0;
    let mut best = (0.7, 0.1, f0);
    for &z in &DAMPING_RATIOS {
        for &g in &LEAD_GAINS {
            let Ok((f, rev, wall)) = measure(z, g) else { continue };
            if rev <= allowed && wall <= WALL_BAR_M && f < best.2 {
                best = (z, g, f);
            }
        }
    }
    Ok(best)
}
