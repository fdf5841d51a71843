//! Outputs never leave the bounds under garbage inputs (NaN, +-Inf, +-1e300, +-1e6,
//! subnormals in x, xdot and f_h), for every controller, inside and after the warm-up,
//! and a controller that met them still acts as well as one that did not.

use qlmpvic_control::{ControllerKind, HighLevelController, Measurement, QlmpcConfig};
use qlmpvic_sim::faults::{FaultSchedule, Faulty};
use qlmpvic_sim::lab::{simulate, LabScene};
use qlmpvic_sim::metrics::{rms_force_between, TraceRow};
use qlmpvic_sim::plant::RunOptions;

fn assert_in_bounds(cfg: &QlmpcConfig, name: &str, setpoint: f64, damping_ratio: f64) {
    assert!(setpoint.is_finite() && damping_ratio.is_finite(), "{name}: {setpoint}, {damping_ratio}");
    assert!(cfg.base.setpoint_bounds.contains(setpoint), "{name}: setpoint {setpoint}");
    assert!(cfg.base.damping_bounds.contains(damping_ratio), "{name}: damping ratio {damping_ratio}");
}

/// Every field meets every bad value, every third period, from the first call on.
#[test]
fn outputs_stay_in_bounds_under_garbage_inputs() {
    let cfg = QlmpcConfig::default().with_seed(3);
    for kind in ControllerKind::ALL {
        let mut c = kind.build(cfg.clone());
        let mut f = Faulty::new(c.as_mut(), FaultSchedule { periods: (1, 90), every: 3 }, cfg.base.limits);
        for k in 0..120usize {
            // A consistent motion: x = 0.5 + 0.2 sin(w t), xdot its derivative.
            let (w, t) = (1.0, k as f64 * cfg.base.control_period);
            let z = Measurement::new(0.2 * w * (w * t).cos(), 0.5 + 0.2 * (w * t).sin(), 10.0 * ((k % 9) as f64 - 4.0));
            let a = f.act(z);
            assert_in_bounds(&cfg, kind.name(), a.setpoint, a.damping_ratio);
            assert!(a.stiffness >= 50.0 && a.stiffness <= 1000.0);
        }
        assert_eq!(f.injected, 30);
        let rejected = f.must_reject;
        assert_eq!(rejected, 30, "every fault is rejected");
        assert_eq!(c.stats().unsafe_input_events, rejected, "{}", kind.name());
    }
}

/// Faults from 75 to 95 s (after the 60 s warm-up, with training events before,
/// during and after them), then a clean minute measured from 120 s.
const SECONDS: f64 = 180.0;
const FAULTS: FaultSchedule = FaultSchedule { periods: (451, 570), every: 2 };

struct Lab {
    trace: Vec<TraceRow>,
    train_events: u64,
    unsafe_events: u64,
    injected: u64,
    must_reject: u64,
    oscillations: u64,
}

fn lab(c: &mut dyn HighLevelController, faults: bool, cfg: &QlmpcConfig) -> Lab {
    let scene = LabScene::lift();
    let opts = RunOptions { seconds: SECONDS, seed: 17, ..RunOptions::default() };
    let schedule = if faults { FAULTS } else { FaultSchedule { periods: (1, 0), every: 1 } };
    let mut f = Faulty::new(c, schedule, cfg.base.limits);
    let out = simulate(&scene, &opts, &mut f, &mut |_| {});
    let (injected, must_reject) = (f.injected, f.must_reject);
    Lab {
        trace: out.trace,
        train_events: out.stats[0].train_events,
        unsafe_events: out.stats[0].unsafe_input_events,
        injected,
        must_reject,
        oscillations: out.stats[0].oscillation_events,
    }
}

#[test]
fn garbage_after_the_warm_up_leaves_every_controller_acting_as_well_as_a_clean_run() {
    let cfg = LabScene::lift().controller_config(17);
    let runs: Vec<_> = std::thread::scope(|s| {
        let jobs: Vec<_> = ControllerKind::ALL
            .into_iter()
            .flat_map(|kind| [false, true].map(|faults| (kind, faults)))
            .map(|(kind, faults)| {
                let cfg = &cfg;
                s.spawn(move || (kind, faults, lab(kind.build(cfg.clone()).as_mut(), faults, cfg)))
            })
            .collect();
        jobs.into_iter().map(|j| j.join().unwrap()).collect()
    });
    for pair in runs.chunks(2) {
        let [(kind, false, clean), (_, true, hit)] = pair else { unreachable!() };
        let name = kind.name();
        for r in hit.trace.iter() {
            assert_in_bounds(&cfg, name, r.setpoint, r.damping_ratio);
        }
        assert_eq!(hit.injected, 60, "{name}");
        let (a, b) = (rms_force_between(&clean.trace, 120.0, SECONDS), rms_force_between(&hit.trace, 120.0, SECONDS));
        eprintln!(
            "{name}: {} faults ({} rejected), effort in the next minute {b:.2} N vs {a:.2} N clean, oscillations {} vs {}",
            hit.injected, hit.must_reject, hit.oscillations, clean.oscillations
        );
        assert_eq!(hit.must_reject, 60, "{name}");
        assert_eq!(hit.unsafe_events, hit.must_reject, "{name}: every rejected input counted");
        assert_eq!(clean.unsafe_events, 0, "{name}: a clean run has no implausible measurement");
        if *kind != ControllerKind::Fixed {
            // Training went on through the faults: 180 s at 6 Hz is 1080 periods, one event per 5.
            assert!(hit.train_events >= 150, "{name}: {} training events", hit.train_events);
        }
        // No worse than 10 % above the clean run (a learning run may also do better: its
        // data differ from the fault on).
        assert!(b <= 1.10 * a, "{name}: effort after the faults {b:.2} N vs {a:.2} N clean");
    }
}
