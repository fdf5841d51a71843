//! Outputs never leave the bounds, also under NaN/Inf/huge inputs, for every controller.

use qlmpvic_control::{ControllerKind, Measurement, QlmpcConfig};

#[test]
fn outputs_stay_in_bounds_under_garbage_inputs() {
    let cfg = QlmpcConfig { seed: 3, ..QlmpcConfig::default() };
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, 1e6];
    for kind in ControllerKind::ALL {
        let mut c = kind.build(cfg.clone());
        let mut unsafe_expected = 0;
        for i in 0..60u32 {
            let k = i as usize;
            let good = Measurement::new(0.1 * ((k % 7) as f64 - 3.0), 0.3 + 0.4 * ((k % 5) as f64 / 4.0), 10.0 * ((k % 9) as f64 - 4.0));
            let z = if i % 3 == 0 {
                unsafe_expected += 1;
                let b = bad[k % bad.len()];
                match k % 3 {
                    0 => Measurement { xdot: b, ..good },
                    1 => Measurement { x: b, ..good },
                    _ => Measurement { f_h: b, ..good },
                }
            } else {
                good
            };
            let a = c.act(z);
            assert!(a.setpoint.is_finite() && a.damping_ratio.is_finite() && a.stiffness.is_finite(), "{}: {a:?}", c.name());
            assert!(cfg.setpoint_bounds.contains(a.setpoint), "{}: setpoint {}", c.name(), a.setpoint);
            assert!(cfg.damping_bounds.contains(a.damping_ratio), "{}: damping {}", c.name(), a.damping_ratio);
            assert!(a.stiffness >= 50.0 && a.stiffness <= 1000.0);
        }
        assert_eq!(c.stats().unsafe_input_events, unsafe_expected, "{}", c.name());
    }
}
