//! Cross-entropy method over input sequences (Algorithm 2).
//!
//! Several independent problems (e.g. the 5 buffered states of a training event)
//! are solved together: each iteration draws `samples` sequences of `horizon`
//! two-dimensional inputs per problem and hands *all* of them to one cost call, so
//! the model rollout runs as one batched matrix product per horizon step.
//!
//! Our reading of the paper's parameters:
//! * Samples are Gaussian around the current mean and saturated: the first input of
//!   a sequence to U-bar (the Lyapunov bounds at the problem's state, eq. 85-87), later
//!   inputs to the saturation box; then each input to the rate window around the
//!   previous one where a rate limit is set. The rate window wins: where U-bar lies
//!   beyond it, the sample goes as far toward U-bar as the rate allows, so the answer
//!   is always a command the robot may actually receive.
//! * The first sample of the first iteration is the warm start itself, so the
//!   answer is never worse than the actor's proposal under the model.
//! * Smoothing 0.9 is the weight of the new elite statistics:
//!   mean <- 0.9 mean_elite + 0.1 mean_old (likewise the std). With only 4
//!   iterations a weight of 0.1 on the elites would barely move the distribution.
//! * The answer is the best sample seen over all iterations, not the final mean.
//! * The std never falls below 5 % of an input's width: with 15 samples and 4 elites
//!   the distribution otherwise collapses early on about one problem in five.

use crate::interval::Interval;
use crate::rng::Rng;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CemConfig {
    pub samples: usize,
    pub horizon: usize,
    pub iterations: usize,
    pub elites: usize,
    /// Weight of the new elite statistics in the mean/std update.
    pub smoothing: f64,
    /// Initial std as a fraction of each input's saturation width.
    pub init_std_fraction: f64,
    /// Floor of the std as a fraction of the width, against premature collapse.
    pub min_std_fraction: f64,
    /// Inputs drawn once per sequence and held over the horizon (one decision, not
    /// `horizon` independent ones). Ours, for the damping ratio: with a draw per step
    /// only the first is labelled and the clamped others pull the elites' mean up.
    pub hold: [bool; 2],
    /// Inputs searched in log space (mean, std, bounds and widths of ln u), so that a
    /// spread is a factor, not an offset that the lower bound clamps.
    pub log_space: [bool; 2],
    /// Initial std per input, as a fraction of its width in its search space
    /// (overrides `init_std_fraction` where set).
    pub init_std: [Option<f64>; 2],
    /// Q-LMPVIC's setpoint searched as the lead gain G of x_d = x + G f_h / K, in
    /// [0, max_lead_gain], each step's setpoint from the predicted state (ours, off; the
    /// paper searches the setpoint itself). `--set cem.lead_law=true` also holds G over
    /// the horizon. See docs/decisions.md.
    pub lead_law: bool,
    /// Weight of the ensemble's disagreement subtracted from each stage cost (ours; 0,
    /// off): optimism where the model is unsure, so the search tries the inputs the data
    /// lack (docs/decisions.md).
    pub optimism: f64,
}

impl Default for CemConfig {
    /// Q-LMPVIC's values (section 2.7): 15 samples, horizon 7, 4 iterations, 4 elites, 0.9.
    fn default() -> Self {
        CemConfig {
            samples: 15,
            horizon: 7,
            iterations: 4,
            elites: 4,
            smoothing: 0.9,
            init_std_fraction: 0.35,
            min_std_fraction: 0.05,
            hold: [false, true],
            log_space: [false, true],
            init_std: [None, Some(0.15)],
            lead_law: false,
            optimism: 0.0,
        }
    }
}

impl CemConfig {
    /// Every input drawn per step, in its own units, from one initial std fraction:
    /// Algorithm 2 as the paper states it (MBRLC's search too).
    pub fn plain(mut self) -> Self {
        self.hold = [false; 2];
        self.log_space = [false; 2];
        self.init_std = [None; 2];
        self.lead_law = false;
        self
    }

    fn to_space(&self, i: usize, v: f64) -> f64 {
        if self.log_space[i] {
            v.max(1e-9).ln()
        } else {
            v
        }
    }

    fn from_space(&self, i: usize, y: f64) -> f64 {
        if self.log_space[i] {
            y.exp()
        } else {
            y
        }
    }

    fn interval_in_space(&self, i: usize, b: Interval) -> Interval {
        Interval::new(self.to_space(i, b.lo), self.to_space(i, b.hi))
    }
}

/// One planning problem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CemProblem {
    /// Bounds of the first input (U-bar at the current state).
    pub first_bounds: [Interval; 2],
    /// Bounds of the later inputs (saturation).
    pub bounds: [Interval; 2],
    /// Largest change per step of each input (`f64::INFINITY` for none).
    pub rate_limit: [f64; 2],
    /// The input applied before the sequence starts (for the rate limit).
    pub previous: [f64; 2],
    /// Warm start, held over the horizon.
    pub init_mean: [f64; 2],
}

#[derive(Clone, Debug, PartialEq)]
pub struct CemSolution {
    /// Best sequence found (`horizon` inputs).
    pub best: Vec<[f64; 2]>,
    pub best_cost: f64,
}

/// Reusable buffers of the solver (no allocation per call once warm).
#[derive(Default, Debug, Clone)]
pub struct Cem {
    seqs: Vec<[f64; 2]>,
    costs: Vec<f64>,
    mean: Vec<[f64; 2]>,
    std: Vec<[f64; 2]>,
    order: Vec<usize>,
}

impl Cem {
    /// Solves every problem; `cost` receives all sequences (problem-major, then sample,
    /// then time: index `(p * samples + s) * horizon + t`) and writes one cost per sequence.
    pub fn solve(&mut self, cfg: &CemConfig, problems: &[CemProblem], rng: &mut Rng, cost: &mut dyn FnMut(&[[f64; 2]], &mut [f64])) -> Vec<CemSolution> {
        let (s_n, h_n) = (cfg.samples.max(1), cfg.horizon.max(1));
        let elites = cfg.elites.clamp(1, s_n);
        let p_n = problems.len();
        self.seqs.resize(p_n * s_n * h_n, [0.0; 2]);
        self.costs.resize(p_n * s_n, 0.0);
        self.mean.clear();
        self.std.clear();
        for p in problems {
            for t in 0..h_n {
                let b = if t == 0 { p.first_bounds } else { p.bounds };
                let mut m = [b[0].clamp(p.init_mean[0]), b[1].clamp(p.init_mean[1])];
                for i in 0..2 {
                    let r = p.rate_limit[i];
                    if t == 0 && r.is_finite() {
                        m[i] = m[i].clamp(p.previous[i] - r, p.previous[i] + r);
                    }
                }
                self.mean.push([cfg.to_space(0, m[0]), cfg.to_space(1, m[1])]);
                let sd = |i: usize| cfg.init_std[i].unwrap_or(cfg.init_std_fraction) * cfg.interval_in_space(i, p.bounds[i]).width();
                self.std.push([sd(0), sd(1)]);
            }
        }
        let mut best: Vec<CemSolution> = (0..p_n).map(|_| CemSolution { best: self.mean[..h_n].to_vec(), best_cost: f64::INFINITY }).collect();
        for it in 0..cfg.iterations.max(1) {
            for (p, prob) in problems.iter().enumerate() {
                for s in 0..s_n {
                    let mut prev = prob.previous;
                    for t in 0..h_n {
                        let m = self.mean[p * h_n + t];
                        let sd = self.std[p * h_n + t];
                        let b = if t == 0 { prob.first_bounds } else { prob.bounds };
                        let mut u = [0.0; 2];
                        for i in 0..2 {
                            if cfg.hold[i] && t > 0 {
                                u[i] = prev[i];
                                continue;
                            }
                            let raw = if it == 0 && s == 0 { m[i] } else { m[i] + sd[i] * rng.normal() };
                            let r = prob.rate_limit[i];
                            u[i] = cfg.from_space(i, cfg.interval_in_space(i, b[i]).clamp(raw)).clamp(b[i].lo, b[i].hi);
                            if r.is_finite() {
                                // The rate window is the hard limit: it wins over the bounds.
                                u[i] = u[i].clamp(prev[i] - r, prev[i] + r);
                            }
                        }
                        self.seqs[(p * s_n + s) * h_n + t] = u;
                        prev = u;
                    }
                }
            }
            cost(&self.seqs, &mut self.costs);
            for p in 0..p_n {
                self.order.clear();
                self.order.extend(0..s_n);
                let costs = &self.costs[p * s_n..(p + 1) * s_n];
                self.order.sort_by(|&a, &b| {
                    let (ca, cb) = (sanitize(costs[a]), sanitize(costs[b]));
                    ca.partial_cmp(&cb).unwrap().then(a.cmp(&b))
                });
                let top = self.order[0];
                if sanitize(costs[top]) < best[p].best_cost || best[p].best_cost.is_infinite() {
                    best[p].best_cost = sanitize(costs[top]);
                    let off = (p * s_n + top) * h_n;
                    best[p].best.copy_from_slice(&self.seqs[off..off + h_n]);
                }
                for t in 0..h_n {
                    for i in 0..2 {
                        let vals = self.order[..elites].iter().map(|&s| cfg.to_space(i, self.seqs[(p * s_n + s) * h_n + t][i]));
                        let mu = vals.clone().sum::<f64>() / elites as f64;
                        let var = vals.map(|v| (v - mu) * (v - mu)).sum::<f64>() / elites as f64;
                        let a = cfg.smoothing;
                        let k = p * h_n + t;
                        self.mean[k][i] = a * mu + (1.0 - a) * self.mean[k][i];
                        let floor = cfg.min_std_fraction * cfg.interval_in_space(i, problems[p].bounds[i]).width();
                        self.std[k][i] = (a * var.sqrt() + (1.0 - a) * self.std[k][i]).max(floor);
                    }
                }
            }
        }
        best
    }
}

fn sanitize(c: f64) -> f64 {
    if c.is_nan() {
        f64::MAX
    } else {
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(init: [f64; 2]) -> CemProblem {
        let b = [Interval::new(0.3, 0.7), Interval::new(0.1, 5.0)];
        CemProblem { first_bounds: b, bounds: b, rate_limit: [f64::INFINITY; 2], previous: init, init_mean: init }
    }

    fn quadratic(horizon: usize, target: [f64; 2]) -> impl FnMut(&[[f64; 2]], &mut [f64]) {
        move |seqs: &[[f64; 2]], out: &mut [f64]| {
            for (c, seq) in out.iter_mut().zip(seqs.chunks(horizon)) {
                *c = seq.iter().map(|u| 100.0 * (u[0] - target[0]).powi(2) + (u[1] - target[1]).powi(2)).sum();
            }
        }
    }

    #[test]
    fn finds_the_minimum_of_a_convex_cost() {
        // One decision (horizon 1) with the paper's sample and iteration counts, from
        // warm starts 1 to 2 initial stds away. CEM is a stochastic search: at least
        // 90 % of the solves land within the tolerance, and every one improves.
        let target = [0.42, 1.7];
        let starts = [[0.5, 3.0], [0.35, 0.8], [0.55, 2.5], [0.32, 1.0]];
        let (mut hits, mut total) = (0, 0);
        // Both the held, log-space damping search and the paper's plain one.
        let configs = [CemConfig { horizon: 1, ..CemConfig::default() }, CemConfig { horizon: 1, ..CemConfig::default() }.plain()];
        for (cfg, seed) in configs.iter().flat_map(|c| (0..10).map(move |s| (c, s))) {
            let mut rng = Rng::new(seed);
            let probs: Vec<CemProblem> = starts.iter().map(|&s| problem(s)).collect();
            let sol = Cem::default().solve(cfg, &probs, &mut rng, &mut quadratic(1, target));
            for (s, st) in sol.iter().zip(&starts) {
                let start_cost = 100.0 * (st[0] - target[0]).powi(2) + (st[1] - target[1]).powi(2);
                assert!(s.best_cost < start_cost);
                let (e0, e1) = ((s.best[0][0] - target[0]).abs(), (s.best[0][1] - target[1]).abs());
                hits += (e0 < 0.03 && e1 < 0.5) as usize;
                total += 1;
            }
        }
        assert!(hits * 10 >= total * 9, "{hits} of {total} within tolerance");
    }

    #[test]
    fn reduces_a_convex_cost_over_the_full_horizon() {
        // 14 decisions, 60 evaluations: CEM cannot converge, but must cut the cost well
        // below the warm start's and never return worse than it.
        let cfg = CemConfig::default();
        let target = [0.42, 1.7];
        let warm_cost = 7.0 * (100.0 * 0.18f64.powi(2) + 2.3f64.powi(2));
        for seed in 0..10 {
            let mut rng = Rng::new(seed);
            let sol = Cem::default().solve(&cfg, &[problem([0.6, 4.0])], &mut rng, &mut quadratic(7, target));
            assert!(sol[0].best_cost < 0.75 * warm_cost, "seed {seed}: {} vs {warm_cost}", sol[0].best_cost);
        }
    }

    /// The geometric mean of the answers' damping ratio over many solves of a cost that
    /// does not depend on it, from a warm start of 0.2.
    fn damping_drift(cfg: &CemConfig) -> f64 {
        let mut logs = 0.0;
        let n = 300;
        for seed in 0..n {
            let mut rng = Rng::new(seed);
            let mut cost = |seqs: &[[f64; 2]], out: &mut [f64]| {
                for (c, seq) in out.iter_mut().zip(seqs.chunks(cfg.horizon)) {
                    *c = seq.iter().map(|u| (u[0] - 0.45).powi(2)).sum();
                }
            };
            let sol = Cem::default().solve(cfg, &[problem([0.5, 0.2])], &mut rng, &mut cost);
            logs += sol[0].best[0][1].ln();
        }
        (logs / n as f64).exp()
    }

    #[test]
    fn a_damping_blind_cost_leaves_the_damping_where_it_started() {
        // The held, log-space search keeps the labelled damping near the warm start...
        let held = damping_drift(&CemConfig::default());
        assert!((0.16..0.25).contains(&held), "held, log-space search: {held}");
        // ...where the paper's per-step search in linear units drifts up (the clamped
        // draws and the six unlabelled steps pull the elites' mean).
        let plain = damping_drift(&CemConfig::default().plain());
        assert!(plain > 0.3, "plain search: {plain}");
    }

    #[test]
    fn a_held_input_is_one_value_per_sequence() {
        let cfg = CemConfig::default();
        let mut rng = Rng::new(2);
        let mut cost = |seqs: &[[f64; 2]], out: &mut [f64]| {
            for (c, seq) in out.iter_mut().zip(seqs.chunks(cfg.horizon)) {
                assert!(seq.iter().all(|u| u[1] == seq[0][1]), "the damping ratio changed inside a sequence");
                *c = (seq[0][1] - 1.3).powi(2);
            }
        };
        let sol = Cem::default().solve(&cfg, &[problem([0.5, 0.5])], &mut rng, &mut cost);
        assert!((sol[0].best[0][1] - 1.3).abs() < 0.3, "{:?}", sol[0].best[0]);
    }

    #[test]
    fn respects_first_bounds_rate_limit_and_saturation() {
        // The setpoint searched as a position, drawn per step.
        let cfg = CemConfig { hold: [false, true], lead_law: false, ..CemConfig::default() };
        let mut p = problem([0.5, 2.0]);
        p.first_bounds = [Interval::new(0.55, 0.6), Interval::new(0.1, 1.0)];
        p.rate_limit = [0.04, f64::INFINITY];
        let mut rng = Rng::new(1);
        let mut seen = 0;
        let mut cost = |seqs: &[[f64; 2]], out: &mut [f64]| {
            for (c, seq) in out.iter_mut().zip(seqs.chunks(cfg.horizon)) {
                // U-bar [0.55, 0.6] lies beyond the rate window [0.46, 0.54]: the window wins.
                assert!((seq[0][0] - 0.54).abs() < 1e-12 && seq[0][1] <= 1.0);
                for w in seq.windows(2) {
                    assert!((w[1][0] - w[0][0]).abs() <= 0.04 + 1e-12);
                }
                assert!(seq.iter().all(|u| (0.3..=0.7).contains(&u[0]) && (0.1..=5.0).contains(&u[1])));
                *c = -seq[6][0];
                seen += 1;
            }
        };
        let sol = Cem::default().solve(&cfg, &[p], &mut rng, &mut cost);
        assert_eq!(seen, 15 * 4);
        // The warm start ends at 0.5 (held mean); the best sequence climbs well above it.
        assert!(sol[0].best[6][0] > 0.58, "{:?}", sol[0].best);
    }
}
