//! The controller's model, as the paper shows it (Figs. 2-4, 6, 7): Q-LMPVIC learns on the
//! lab for `minutes` against one subject while its ensemble's one-step error is measured
//! on its own recent data (train) and on held-out data (test: a fixed-impedance run with
//! another subject); then, with the final model, the measured and predicted next force
//! on the test data, Sontag's law h1, h2 over (xdot, x) at a fixed human force, and the
//! closed-loop field of the actor on the model with streamlines.
//!
//! Our choices: errors are the mean squared one-step errors divided per component by
//! (0.1 m/s, 0.01 m, 10 N) and summed; the (xdot, x) maps hold f_h at 10 N (the human
//! pushing), since the state is three-dimensional and the figures are planes.

use qlmpvic_control::replay::{history_of, model_row, History, ModelRow, Transition};
use qlmpvic_control::{Action, ControllerStats, FixedImpedance, HighLevelController, Measurement, Qlmpc, QlmpcConfig};
use qlmpvic_sim::lab::{self, LabScene};
use qlmpvic_sim::plant::RunOptions;

/// Error scales of (xdot, x, f_h).
pub const ERROR_SCALE: [f64; 3] = [0.1, 0.01, 10.0];
/// The human force the (xdot, x) maps are drawn at [N].
pub const MAP_FORCE: f64 = 10.0;
/// Grid points per axis of the maps.
pub const GRID: usize = 25;

/// A controller that records what it saw and did.
struct Recorder<'a> {
    inner: &'a mut dyn HighLevelController,
    log: Vec<(Measurement, Action)>,
}

impl HighLevelController for Recorder<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn control_period(&self) -> f64 {
        self.inner.control_period()
    }
    fn act(&mut self, z: Measurement) -> Action {
        let a = self.inner.act(z);
        self.log.push((z, a));
        a
    }
    fn set_learning(&mut self, on: bool) {
        self.inner.set_learning(on)
    }
    fn stats(&self) -> ControllerStats {
        self.inner.stats()
    }
}

/// The log's transitions, each with the history of its state (the first its own).
fn transitions(log: &[(Measurement, Action)]) -> Vec<Transition> {
    let z = |k: usize| log[k].0.as_array();
    (1..log.len())
        .map(|k| {
            let (p, u) = (k - 1, log[k - 1].1);
            Transition { z: z(p), u: [u.setpoint, u.damping_ratio], z_next: z(k), h: history_of(&z(p.saturating_sub(1))) }
        })
        .collect()
}

#[derive(Clone, Debug, Default)]
pub struct ModelStudy {
    /// (minutes of learning, train error, test error).
    pub losses: Vec<(f64, f64, f64)>,
    /// (t, measured next f_h, predicted next f_h) on the test data.
    pub prediction: Vec<(f64, f64, f64)>,
    /// Grid axes and Sontag's h1 (setpoint), h2 (damping ratio) at [i_x][i_v].
    pub xs: Vec<f64>,
    pub vs: Vec<f64>,
    pub h1: Vec<Vec<f64>>,
    pub h2: Vec<Vec<f64>>,
    /// Field arrows ((x, xdot), (dx, dxdot) per control period) and streamlines.
    pub field: Vec<((f64, f64), (f64, f64))>,
    pub streams: Vec<Vec<(f64, f64)>>,
}

/// Learns for `minutes` (in chunks of 30 s) with the controller `base` configures and
/// studies its model; deterministic in `seed`.
pub fn study(scene: &LabScene, base: &QlmpcConfig, seed: u64, minutes: f64) -> ModelStudy {
    let mut fixed = FixedImpedance::new(scene.controller_config(seed).base);
    let mut rec = Recorder { inner: &mut fixed, log: Vec::new() };
    lab::simulate(scene, &RunOptions { seconds: 60.0, seed: seed.wrapping_add(555), ..RunOptions::default() }, &mut rec, &mut |_| {});
    let test = transitions(&rec.log);
    let mut q = Qlmpc::new(scene.controller_config_on(base, seed));
    let mut s = ModelStudy::default();
    let chunks = ((minutes * 60.0) / 30.0).ceil().max(1.0) as usize;
    for k in 0..chunks {
        lab::simulate(scene, &RunOptions { seconds: 30.0, seed: seed.wrapping_add(k as u64), ..RunOptions::default() }, &mut q, &mut |_| {});
        let recent: Vec<Transition> = {
            let b = q.buffer();
            (b.len().saturating_sub(500)..b.len()).map(|i| *b.get(i)).collect()
        };
        let train = q.ensemble_mut().prediction_error(&recent, ERROR_SCALE);
        let test_err = q.ensemble_mut().prediction_error(&test, ERROR_SCALE);
        s.losses.push(((k + 1) as f64 * 0.5, train, test_err));
    }
    let rows: Vec<ModelRow> = test.iter().map(|t| t.input()).collect();
    let mut d = vec![[0.0; 3]; rows.len()];
    q.ensemble_mut().predict(&rows, &mut d, None);
    let dt = q.config().base.control_period;
    s.prediction = test.iter().zip(&d).enumerate().map(|(k, (t, d))| (k as f64 * dt, t.z_next[2], t.z[2] + d[2])).collect();
    let (lo, hi) = (scene.walls.lo, scene.walls.hi);
    s.xs = (0..GRID).map(|i| lo + (hi - lo) * i as f64 / (GRID - 1) as f64).collect();
    s.vs = (0..GRID).map(|j| -0.5 + j as f64 / (GRID - 1) as f64).collect();
    let states: Vec<[f64; 3]> = s.xs.iter().flat_map(|&x| s.vs.iter().map(move |&v| [v, x, MAP_FORCE])).collect();
    let lie_periods = q.config().lyapunov.lie_periods;
    // At rest on the map: each state's history its own.
    let histories: Vec<History> = states.iter().map(history_of).collect();
    let models = q.ensemble_mut().affine_over(&states, &histories, lie_periods);
    let h: Vec<[f64; 2]> = states
        .iter()
        .zip(&models)
        .map(|(z, m)| {
            let a = q.analyse(*z, m);
            [a.sontag_u[0] - m.u0[0], a.sontag_u[1] - m.u0[1]]
        })
        .collect();
    s.h1 = (0..GRID).map(|i| (0..GRID).map(|j| h[i * GRID + j][0]).collect()).collect();
    s.h2 = (0..GRID).map(|i| (0..GRID).map(|j| h[i * GRID + j][1]).collect()).collect();
    // The closed loop: the actor's input on the model, one period per arrow.
    let step = |x: f64, v: f64, q: &mut Qlmpc| -> (f64, f64) {
        let z = [v, x, MAP_FORCE];
        let u = q.actor_action(z);
        let mut d = [[0.0; 3]];
        q.ensemble_mut().predict(&[model_row(&z, &u, &history_of(&z))], &mut d, None);
        (d[0][1], d[0][0])
    };
    for &x in s.xs.iter().step_by(2) {
        for &v in s.vs.iter().step_by(2) {
            let d = step(x, v, &mut q);
            s.field.push(((x, v), d));
        }
    }
    for k in 0..8 {
        let (mut x, mut v) = (lo + (hi - lo) * (k as f64 + 0.5) / 8.0, if k % 2 == 0 { -0.4 } else { 0.4 });
        let mut line = vec![(x, v)];
        for _ in 0..40 {
            let (dx, dv) = step(x, v, &mut q);
            x = (x + dx).clamp(lo, hi);
            v = (v + dv).clamp(-0.5, 0.5);
            line.push((x, v));
        }
        s.streams.push(line);
    }
    s
}
