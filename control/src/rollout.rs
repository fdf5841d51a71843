//! Batched ensemble rollouts of candidate input sequences: the inner loop of both
//! MPCs (Q-LMPVIC's Algorithm 2 and the MBRLC baseline).
//!
//! All sequences of all problems advance together, one ensemble prediction (one
//! matrix product per layer and member) per horizon step. Predicted states are kept
//! inside the measurement limits so a poor early model cannot produce overflowing
//! costs.

use crate::config::MeasurementLimits;
use crate::ensemble::Ensemble;
use crate::impedance::LeadLaw;
use crate::replay::{history_of, model_row, History, ModelRow};

#[derive(Default, Debug, Clone)]
pub struct Rollout {
    z: Vec<[f64; 3]>,
    h: Vec<History>,
    inputs: Vec<ModelRow>,
    delta: Vec<[f64; 3]>,
    disagreement: Vec<f64>,
}

/// What a batch of rollouts shares: the problems' start states, how many sequences each
/// has, the horizon, the discount of the stage costs and the limits predictions stay in.
#[derive(Clone, Copy, Debug)]
pub struct Batch<'a> {
    pub starts: &'a [[f64; 3]],
    /// The start states' histories.
    pub histories: &'a [History],
    pub samples: usize,
    pub horizon: usize,
    pub discount: f64,
    pub limits: &'a MeasurementLimits,
    /// Where set, a sequence's first input is the lead gain G of the setpoint law and
    /// each step's setpoint is x_t + G f_h,t / K from the predicted state (`CemConfig::lead_law`).
    pub lead: Option<LeadLaw>,
    /// Weight of the members' disagreement subtracted from each stage (`CemConfig::optimism`).
    pub optimism: f64,
}

impl Rollout {
    /// Rolls every sequence out from its problem's start state and writes
    /// `sum_t discount^t stage(z_t+1)` into `out`. `seqs` is laid out as in
    /// [`crate::cem::Cem::solve`]; sequence `r` starts from `batch.starts[r / samples]`.
    /// Returns `discount^horizon`, the weight of a terminal cost.
    pub fn run(&mut self, ensemble: &mut Ensemble, batch: &Batch, seqs: &[[f64; 2]], stage: &dyn Fn(&[f64; 3]) -> f64, out: &mut [f64]) -> f64 {
        let Batch { starts, histories, samples, horizon, discount, limits, lead, optimism } = *batch;
        let rows = starts.len() * samples;
        assert_eq!(seqs.len(), rows * horizon);
        assert_eq!(histories.len(), starts.len());
        self.z.clear();
        self.z.extend((0..rows).map(|r| starts[r / samples]));
        self.h.clear();
        self.h.extend((0..rows).map(|r| histories[r / samples]));
        self.inputs.resize(rows, [0.0; 7]);
        self.delta.resize(rows, [0.0; 3]);
        self.disagreement.resize(rows, 0.0);
        out[..rows].fill(0.0);
        let mut disc = 1.0;
        for t in 0..horizon {
            for r in 0..rows {
                let (z, u) = (self.z[r], seqs[r * horizon + t]);
                let setpoint = lead.map_or(u[0], |law| law.setpoint(&z, u[0]));
                self.inputs[r] = model_row(&z, &[setpoint, u[1]], &self.h[r]);
            }
            let spread = (optimism > 0.0).then_some(&mut self.disagreement[..]);
            ensemble.predict(&self.inputs, &mut self.delta, spread);
            for r in 0..rows {
                let z = &mut self.z[r];
                self.h[r] = history_of(z);
                z[0] = (z[0] + self.delta[r][0]).clamp(-limits.max_speed, limits.max_speed);
                z[1] = limits.position.clamp(z[1] + self.delta[r][1]);
                z[2] = (z[2] + self.delta[r][2]).clamp(-limits.max_force, limits.max_force);
                out[r] += disc * (stage(z) - if optimism > 0.0 { optimism * self.disagreement[r] } else { 0.0 });
            }
            disc *= discount;
        }
        disc
    }

    /// The states reached at the end of the last rollout.
    pub fn terminal_states(&self) -> &[[f64; 3]] {
        &self.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ensemble::input_prior;
    use crate::interval::Interval;
    use crate::rng::Rng;

    #[test]
    fn optimism_takes_the_members_disagreement_off_each_stage() {
        let mut rng = Rng::new(3);
        let prior = input_prior(Interval::new(0.3, 0.7), (0.0, 0.05), Interval::new(0.1, 5.0));
        let mut ensemble = Ensemble::new(2, 2, 16, 1e-3, prior, true, false, &mut rng);
        let limits = MeasurementLimits::default();
        let starts = [[0.1, 0.5, 8.0]];
        let seqs = [[0.52, 0.3], [0.55, 2.0]];
        let stage = |z: &[f64; 3]| z[2] * z[2];
        let cost = |optimism: f64, ensemble: &mut Ensemble| {
            let batch =
                Batch { starts: &starts, histories: &[history_of(&starts[0])], samples: 2, horizon: 1, discount: 0.9, limits: &limits, lead: None, optimism };
            let mut out = [0.0; 2];
            Rollout::default().run(ensemble, &batch, &seqs, &stage, &mut out);
            out
        };
        let (plain, hopeful) = (cost(0.0, &mut ensemble), cost(2.0, &mut ensemble));
        let rows: Vec<ModelRow> = seqs.iter().map(|u| model_row(&starts[0], u, &history_of(&starts[0]))).collect();
        let (mut delta, mut spread) = (vec![[0.0; 3]; 2], vec![0.0; 2]);
        ensemble.predict(&rows, &mut delta, Some(&mut spread));
        for r in 0..2 {
            // Two members with their own random weights never agree exactly.
            assert!(spread[r] > 1e-4, "{spread:?}");
            assert!((plain[r] - hopeful[r] - 2.0 * spread[r]).abs() < 1e-9 * plain[r].abs().max(1.0), "{plain:?} {hopeful:?} {spread:?}");
        }
    }
}
