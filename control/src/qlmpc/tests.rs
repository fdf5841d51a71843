//! Unit tests of the controller: acting, learning, weights and the safety paths.

use super::*;
use crate::config::EnsembleConfig;

fn small(seed: u64) -> QlmpcConfig {
    QlmpcConfig { ensemble: EnsembleConfig { width: 32, hidden_layers: 2, ..EnsembleConfig::default() }, ..QlmpcConfig::default() }.with_seed(seed)
}

fn wave(k: usize) -> Measurement {
    let t = k as f64 * 0.17;
    Measurement::new(0.2 * t.cos(), 0.5 + 0.15 * t.sin(), 12.0 * (0.7 * t).sin())
}

#[test]
fn commands_do_not_depend_on_where_or_on_how_many_threads_training_runs() {
    let run = |threads: usize| {
        let mut q = Qlmpc::new(QlmpcConfig {
            warmup_transitions: 20,
            train_threads: threads,
            ensemble: EnsembleConfig { members: 3, ..small(8).ensemble },
            ..small(8)
        });
        let u: Vec<Action> = (0..120).map(|k| q.act(wave(k))).collect();
        (u, q.stats().train_events, q.save_weights())
    };
    let inline = run(0);
    assert!(inline.1 >= 20, "{} training events", inline.1);
    for threads in [1, 2] {
        let r = run(threads);
        assert!(r.0 == inline.0 && r.1 == inline.1, "{threads} training threads changed the commands");
        assert!(r.2 == inline.2, "{threads} training threads changed the weights");
    }
}

/// Every entry a host calls gives it back its MXCSR, inline training included and
/// whatever mode the host had.
#[test]
fn the_callers_floating_point_mode_survives_every_entry() {
    let host = crate::linalg::mxcsr();
    let mut q = Qlmpc::new(QlmpcConfig { warmup_transitions: 20, train_threads: 0, ensemble: EnsembleConfig { members: 2, ..small(3).ensemble }, ..small(3) });
    assert_eq!(crate::linalg::mxcsr(), host, "new");
    for k in 0..60 {
        q.act(wave(k));
        assert_eq!(crate::linalg::mxcsr(), host, "act {k}");
    }
    assert!(q.stats().train_events >= 5, "{} training events", q.stats().train_events);
    q.plan(&[PlanState::new([0.5, 0.0, 5.0], [0.5, 0.7])]);
    let state = q.save_state();
    q.load_state(&state).unwrap();
    q.actor_action([0.5, 0.0, 5.0]);
    assert_eq!(crate::linalg::mxcsr(), host, "plan, state, actor");
    let _ftz = crate::linalg::flush_to_zero();
    let flushed = crate::linalg::mxcsr();
    assert_ne!(flushed, host);
    q.act(wave(61));
    assert_eq!(crate::linalg::mxcsr(), flushed, "a host that flushes keeps flushing");
}

#[test]
fn a_training_event_lands_n_h_periods_after_it_started() {
    // No warm-up: the first event starts at period 5, with the 5th state.
    let mut q = Qlmpc::new(QlmpcConfig { warmup_transitions: 0, ..small(9) });
    let before = q.save_weights();
    for k in 0..9 {
        q.act(wave(k));
        assert_eq!(q.stats().train_events, 0, "landed early, at period {}", k + 1);
        assert!(q.save_weights() == before, "the acting networks changed before the landing");
    }
    q.act(wave(9));
    assert_eq!(q.stats().train_events, 1, "the event started at period 5 lands at period 10");
    assert!(q.save_weights() != before);
    // Learning off lands the event in progress at once.
    for k in 10..14 {
        q.act(wave(k));
    }
    q.set_learning(false);
    assert_eq!(q.stats().train_events, 2);
}

#[test]
fn diagnostics_off_changes_no_action_and_leaves_the_stats_nan() {
    let cfg = QlmpcConfig { warmup_transitions: 20, train_every: 5, ..small(6) };
    let mut on = Qlmpc::new(cfg.clone());
    let mut off = Qlmpc::new(QlmpcConfig { diagnostics: false, ..cfg });
    for k in 0..90 {
        let t = k as f64 * 0.17;
        let z = Measurement::new(0.2 * t.cos(), 0.5 + 0.15 * t.sin(), 12.0 * (0.7 * t).sin());
        let (a, b) = (on.act(z), off.act(z));
        assert_eq!(a, b, "step {k}");
    }
    assert!(on.stats().train_events > 10, "{}", on.stats().train_events);
    assert!(on.stats().lyapunov_value.is_finite() && on.stats().predicted_f_h.is_finite());
    assert!(off.stats().lyapunov_value.is_nan() && off.stats().predicted_f_h.is_nan() && off.stats().sontag_h[0].is_nan());
}

#[test]
fn the_wall_brake_overrides_a_low_warm_up_damping_near_a_wall_and_counts_it() {
    // The lab's subject 70 at 14.17 s: 62 mm above the lower wall at 0.88 m/s.
    let z = Measurement::new(-0.88, 0.362, -30.0);
    let first = |periods: f64, seed: u64| {
        let mut q = Qlmpc::new(
            QlmpcConfig { wall_brake_periods: periods, ensemble: EnsembleConfig { width: 16, ..EnsembleConfig::default() }, ..QlmpcConfig::default() }
                .with_seed(seed),
        );
        (q.act(z).damping_ratio, q.stats().wall_brake_events)
    };
    let low: Vec<u64> = (0..40).filter(|&s| first(0.0, s).0 < 0.3).collect();
    assert!(low.len() >= 5, "seeds whose warm-up draws below 0.3: {low:?}");
    for s in low {
        let (d, events) = first(1.0, s);
        assert!(d > 0.5 && events == 1, "seed {s}: {d} ({events} events)");
    }
    // In the middle of the walls the draw goes out as it is.
    let mid = Measurement::new(-0.2, 0.5, -10.0);
    let mut q = Qlmpc::new(QlmpcConfig { ensemble: EnsembleConfig { width: 16, ..EnsembleConfig::default() }, ..QlmpcConfig::default() }.with_seed(1));
    q.act(mid);
    assert_eq!(q.stats().wall_brake_events, 0);
}

#[test]
fn warmup_damping_is_held_and_log_uniform_in_the_bounds() {
    let mut q = Qlmpc::new(small(4));
    let range = q.cfg.learned_damping();
    assert_eq!((range.lo, range.hi), (0.1, 1.5), "the default learned range");
    let mut draws = Vec::new();
    for k in 0..600 {
        let d = q.warmup_damping();
        assert!(range.contains(d), "{d}");
        if k % q.cfg.warmup_damping_hold == 0 {
            draws.push(d);
        } else {
            assert_eq!(d, *draws.last().unwrap(), "changed inside a hold");
        }
        q.observed += 1;
    }
    // Log-uniform on [0.1, 1.5]: the median is near the geometric mean 0.39, and a
    // quarter of the draws lie below 0.1 * 15^(1/4) = 0.20.
    draws.sort_by(f64::total_cmp);
    let median = draws[draws.len() / 2];
    assert!((0.28..0.55).contains(&median), "median {median}");
    let low = draws.iter().filter(|&&d| d < 0.197).count() as f64 / draws.len() as f64;
    assert!((0.15..0.35).contains(&low), "share below 0.20: {low}");
}

#[test]
fn lyapunov_bounds_apply_outside_the_region_only() {
    let q = Qlmpc::new(small(5));
    // A model in which a setpoint lead lowers the force and raising damping raises it.
    let m = AffineModel { u0: [0.5, 1.0], f: [0.01, 0.002, 3.0], g: [[2.0, 0.3, -150.0], [-0.02, 0.0, 2.0]] };
    let sat = q.cfg.learned_saturation();
    let inside = q.analyse([0.05, 0.5, 10.0], &m);
    assert_eq!(inside.bounds, sat, "|f_h| = 10 N < f_rho = 15 N: free");
    let outside = q.analyse([0.2, 0.5, 30.0], &m);
    assert!(outside.bounds[0].lo > 0.5, "pushed up hard: the setpoint must lead, {:?}", outside.bounds);
    assert!(outside.bounds[1].hi < sat[1].hi, "and the damping may not rise, {:?}", outside.bounds);
}

#[test]
fn the_executed_u_bar_binds_only_as_far_as_every_member_binds() {
    let cfg = QlmpcConfig { warmup_transitions: 20, train_threads: 0, ..small(4) };
    let mut q = Qlmpc::new(cfg.clone());
    for k in 0..400 {
        q.act(wave(k));
    }
    let sat = cfg.learned_saturation();
    let (mut bound, mut free) = (0, 0);
    for k in 0..40 {
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        let z = [0.3 * (0.7 * k as f64).sin(), 0.5 + 0.01 * k as f64, s * (20.0 + k as f64)];
        let h = history_of(&z);
        let agreed = monitor::executed_bounds(&cfg, &mut q.ensemble_mut(), z, h);
        let members = q.ensemble_mut().member_affine_over(z, h, cfg.lyapunov.lie_periods);
        let each: Vec<LyapunovAnalysis> = members.iter().map(|m| analyse(&cfg, z, m)).collect();
        for i in 0..2 {
            for a in &each {
                assert!(agreed[i].lo <= a.bounds[i].lo && agreed[i].hi >= a.bounds[i].hi, "tighter than a member: {agreed:?} {:?}", a.bounds);
            }
            let up = each.iter().filter(|a| a.lie.b[i] > 0.0).count();
            if up != 0 && up != each.len() {
                assert_eq!(agreed[i], sat[i], "input {i}: the members' Lie derivatives differ in sign, so it is free");
                free += 1;
            } else if agreed[i] != sat[i] {
                bound += 1;
            }
        }
    }
    // Measured (AVX2): 56 bound, 24 free by disagreement.
    assert!(bound >= 20 && free >= 4, "of 80 inputs the agreed bound binds {bound}, disagreement frees {free}");
}

#[test]
fn a_new_episode_clears_the_damping_floor_only_when_configured_to() {
    for reset in [false, true] {
        let mut cfg = small(5).with_learning(false);
        cfg.supervisor.episode_reset = reset;
        let mut q = Qlmpc::new(cfg);
        // A 1.5 Hz wobble sampled at 6 Hz raises the floor.
        for k in 0..12 {
            q.act(Measurement::new(if (k / 2) % 2 == 0 { 0.03 } else { -0.03 }, 0.5, 0.0));
        }
        let raised = q.supervisor.floor;
        assert!(raised >= 0.7, "floor after the wobble: {raised}");
        q.begin_episode();
        let u = q.act(Measurement::new(0.0, 0.5, 0.0));
        let floor = q.supervisor.floor;
        if reset {
            assert!(floor < 0.2, "reset: floor {floor} from {raised}");
        } else {
            assert!(floor > 0.99 * raised && u.damping_ratio >= floor, "kept: floor {floor} from {raised}, damping {}", u.damping_ratio);
        }
    }
}

#[test]
fn the_learned_damping_range_bounds_the_learner_and_not_the_supervisor() {
    let cfg = QlmpcConfig { warmup_transitions: 30, ..small(5) };
    let paper = QlmpcConfig { learned_damping_max: None, ..cfg.clone() };
    // The same untrained network maps its output log-uniformly onto [0.1, 1.5] instead of
    // [0.1, 5]: ln(d / 0.1) shrinks by ln 15 / ln 50 = 0.69.
    let z = [0.1, 0.5, 8.0];
    let untrained = |cfg: QlmpcConfig| Qlmpc::new(cfg).actor_action(z)[1];
    let (narrow, full) = (untrained(cfg.clone()), untrained(paper));
    let shrink = (narrow / 0.1).ln() / (full / 0.1).ln();
    assert!((shrink - 0.69).abs() < 0.03, "untrained actors' damping {narrow} and {full}");
    let wobble = |cfg: QlmpcConfig| {
        let mut q = Qlmpc::new(cfg);
        let mut highest_warmup = 0.0f64;
        for k in 0..60 {
            highest_warmup = highest_warmup.max(q.warmup_damping());
            q.act(wave(k));
        }
        assert!(q.stats().train_events >= 5, "{} training events", q.stats().train_events);
        assert!(highest_warmup <= 1.5 && highest_warmup > 0.6, "warm-up draws up to {highest_warmup}");
        for k in 0..40 {
            let d = q.actor_action(wave(k).as_array())[1];
            assert!((0.1..=1.5).contains(&d), "actor's damping ratio {d}");
        }
        // A wobble raises the supervisor's floor: the highest damping ratio commanded.
        (0..30).map(|k| q.act(Measurement::new(if (k / 2) % 2 == 0 { 0.05 } else { -0.05 }, 0.5, 5.0)).damping_ratio).fold(0.0f64, f64::max)
    };
    // The floor is capped at the learner's range by default, and only by its own cap.
    let capped = wobble(cfg.clone());
    assert!(capped > 1.2 && capped <= 1.5 + 1e-9, "the default floor's cap: {capped}");
    let mut uncapped = cfg;
    uncapped.supervisor.max_floor = Some(f64::INFINITY);
    let top = wobble(uncapped);
    assert!(top > 1.6, "the floor stopped at the learner's range: {top}");
}
