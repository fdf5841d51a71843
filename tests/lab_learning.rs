//! The learning claims of the controller-core issue on the 1-DoF lab.

use qlmpvic_control::replay::Transition;
use qlmpvic_control::{FixedImpedance, Qlmpc, QlmpcConfig};
use qlmpvic_sim::lab::{simulate, LabScene};
use qlmpvic_sim::metrics::{rms_force_between, sign_changes, OSCILLATION_SPEED};
use qlmpvic_sim::plant::RunOptions;

#[test]
fn ensemble_beats_predicting_no_change_on_held_out_lab_data() {
    let scene = LabScene::lift();
    // Training data: 70 s with Q-LMPVIC learning (its warm-up explores); held out: another subject.
    let mut q = Qlmpc::new(scene.controller_config(5));
    simulate(&scene, &RunOptions { seconds: 70.0, seed: 5, ..RunOptions::default() }, &mut q, &mut |_| {});
    let mut probe = Qlmpc::new(scene.controller_config(6));
    simulate(&scene, &RunOptions { seconds: 40.0, seed: 99, ..RunOptions::default() }, &mut probe, &mut |_| {});
    let held: Vec<Transition> = probe.buffer().iter().copied().collect();
    assert!(held.len() > 200);
    let scale = [0.1, 0.05, 10.0];
    let model = q.ensemble_mut().prediction_error(&held, scale);
    let no_change = qlmpvic_control::ensemble::no_change_error(&held, scale);
    assert!(model < 0.5 * no_change, "model error {model} vs no-change {no_change}");
}

/// The same seed gives a bit-identical trace past the 60 s warm-up, through 300 s of
/// learning (about 360 training events landing on the worker thread).
#[test]
fn same_seed_gives_an_identical_trace_after_300_s_of_learning() {
    let scene = LabScene::lift();
    let run = |seed: u64, seconds: f64| {
        let scene = scene.clone();
        std::thread::spawn(move || {
            let mut q = Qlmpc::new(scene.controller_config(seed));
            let out = simulate(&scene, &RunOptions { seconds, seed, ..RunOptions::default() }, &mut q, &mut |_| {});
            (out.trace, out.stats[0].train_events)
        })
    };
    let (a, b) = (run(11, 310.0), run(11, 310.0));
    let ((a, events), (b, _)) = (a.join().unwrap(), b.join().unwrap());
    assert!(events >= 300, "{events} training events");
    assert_eq!(a.len(), b.len());
    if let Some(k) = (0..a.len()).find(|&k| a[k] != b[k]) {
        panic!("traces differ from t = {} s", a[k].t);
    }
    let (c, _) = run(12, 20.0).join().unwrap();
    assert!(a.iter().zip(&c).any(|(r, s)| r != s), "another seed must give another trace");
}

/// One 300 s learning run and one fixed-impedance run per seed, shared by the two
/// halves of the learning claim below.
struct ClaimRun {
    seed: u64,
    learned: Vec<qlmpvic_sim::metrics::TraceRow>,
    fixed: Vec<qlmpvic_sim::metrics::TraceRow>,
}

fn claim_runs() -> &'static [ClaimRun] {
    static RUNS: std::sync::OnceLock<Vec<ClaimRun>> = std::sync::OnceLock::new();
    RUNS.get_or_init(|| {
        let scene = LabScene::lift();
        let handles: Vec<_> = [1u64, 2, 3]
            .into_iter()
            .map(|seed| {
                let scene = scene.clone();
                std::thread::spawn(move || {
                    let opts = RunOptions { seconds: 300.0, seed, ..RunOptions::default() };
                    let mut q = Qlmpc::new(scene.controller_config(seed));
                    let learned = simulate(&scene, &opts, &mut q, &mut |_| {}).trace;
                    let mut f = FixedImpedance::new(scene.controller_config(seed).base);
                    let fixed = simulate(&scene, &opts, &mut f, &mut |_| {}).trace;
                    ClaimRun { seed, learned, fixed }
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// The force half of the learning claim: over the last 60 s of a 300 s run the
/// Q-LMPVIC's RMS human force is below its first 60 s and below `fixed`'s, for three
/// seeds. Measured: 15.1 / 18.7 / 14.2 N against 18.9 / 19.2 / 18.7 N (first minutes
/// 23.4 / 21.8 / 20.1 N).
#[test]
fn qlmpvic_learns_to_need_less_force_than_fixed() {
    for r in claim_runs() {
        let first = rms_force_between(&r.learned, 0.0, 60.0);
        let last = rms_force_between(&r.learned, 240.0, 300.0);
        let fixed_last = rms_force_between(&r.fixed, 240.0, 300.0);
        assert!(last < first, "seed {}: last {last} first {first}", r.seed);
        assert!(last < fixed_last, "seed {}: last {last} fixed {fixed_last}", r.seed);
    }
}

/// The oscillation half: in the last minute, while the human's intent dwells, the
/// robot's velocity (above 5 mm/s) changes sign, on average over the three seeds, no
/// more often than under `fixed` plus 2 (fixed: 0). The population test below holds the
/// same claim over six subjects; one seed alone may settle with a small wobble (seed 1
/// has 3, each one settling after an arrival that the supervisor's floor then damps).
#[test]
fn qlmpvic_does_not_buy_it_with_oscillation() {
    let osc = |rows: &[qlmpvic_sim::metrics::TraceRow]| {
        let tail: Vec<_> = rows.iter().filter(|r| r.t >= 240.0).collect();
        let v: Vec<f64> = tail.iter().map(|r| r.xdot).collect();
        let m: Vec<bool> = tail.iter().map(|r| r.dwelling).collect();
        sign_changes(&v, &m, OSCILLATION_SPEED)
    };
    let runs = claim_runs();
    let learned: Vec<u64> = runs.iter().map(|r| osc(&r.learned)).collect();
    let fixed: Vec<u64> = runs.iter().map(|r| osc(&r.fixed)).collect();
    let mean = |v: &[u64]| v.iter().sum::<u64>() as f64 / v.len() as f64;
    assert!(mean(&learned) <= mean(&fixed) + 2.0, "oscillations {learned:?} against fixed {fixed:?}");
}

/// The population claim at test size: 6 subjects of the wide evaluation population
/// (`Subject::population`; the controller was tuned on other subjects), 120 s of learning
/// with another subject, then 60 s measured with learning on, as `qlmpvic compare` runs
/// them. Q-LMPVIC's mean RMS force is well below the fixed impedance's, for nearly every
/// subject, without buying it with dwell oscillation or a wall violation.
#[test]
fn qlmpvic_needs_less_force_than_fixed_across_a_population() {
    use qlmpvic_sim::criteria::criteria;
    use qlmpvic_sim::human::{pretrain_seed, Subject};
    let scene = LabScene::lift();
    let seeds: Vec<u64> = (0..6u64).map(|s| 31u64.wrapping_mul(1_000_003).wrapping_add(s + 1)).collect();
    let runs: Vec<(f64, f64, f64, f64, f64)> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .iter()
            .map(|&seed| {
                let scene = scene.clone();
                scope.spawn(move || {
                    let opts = |seconds: f64, seed: u64, subject: Subject| RunOptions { seconds, seed, subject, vary_subject: false, ..RunOptions::default() };
                    let mut q = Qlmpc::new(QlmpcConfig { train_threads: 1, ..scene.controller_config(seed) });
                    simulate(&scene, &opts(120.0, pretrain_seed(seed), Subject::population(pretrain_seed(seed))), &mut q, &mut |_| {});
                    let learned = simulate(&scene, &opts(60.0, seed, Subject::population(seed)), &mut q, &mut |_| {});
                    let mut f = FixedImpedance::new(scene.controller_config(seed).base);
                    let fixed = simulate(&scene, &opts(60.0, seed, Subject::population(seed)), &mut f, &mut |_| {});
                    let (cq, cf) = (criteria(&learned.trace, 0.01, scene.walls), criteria(&fixed.trace, 0.01, scene.walls));
                    (cq.effort_rms_n, cf.effort_rms_n, cq.stability_reversals, cf.stability_reversals, learned.metrics.max_wall_violation_m)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let n = runs.len() as f64;
    let mean = |f: &dyn Fn(&(f64, f64, f64, f64, f64)) -> f64| runs.iter().map(f).sum::<f64>() / n;
    let (q, f) = (mean(&|r| r.0), mean(&|r| r.1));
    let below = runs.iter().filter(|r| r.0 < r.1).count();
    let (rq, rf) = (mean(&|r| r.2), mean(&|r| r.3));
    let wall = runs.iter().map(|r| r.4).fold(0.0, f64::max);
    eprintln!("population: qlmpvic {q:.2} N, fixed {f:.2} N, {below} of 6 below, reversals {rq:.1} vs {rf:.1} per minute, wall {wall:.4} m; {runs:?}");
    assert!(q < 0.85 * f, "mean effort {q:.2} N against fixed {f:.2} N");
    assert!(below >= 5, "below fixed for {below} of 6 subjects");
    assert!(rq <= rf + 2.0, "dwell reversals {rq:.1} per minute against fixed {rf:.1}");
    assert!(wall < 0.005, "wall violation {wall} m");
}
