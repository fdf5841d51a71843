//! Fuzzed weights files: truncated anywhere, bit-flipped, with absurd sizes or NaN
//! numbers, a weights file gives a one-line error or loads a network that acts
//! finitely; never a panic, a hang or a NaN network. Scene files: `sim`'s tests.

use qlmpvic_control::rng::Rng;
use qlmpvic_control::{EnsembleConfig, HighLevelController, Measurement, Qlmpc, QlmpcConfig};

fn small() -> QlmpcConfig {
    QlmpcConfig { train_threads: 0, ensemble: EnsembleConfig { width: 24, hidden_layers: 2, ..EnsembleConfig::default() }, ..QlmpcConfig::default() }
        .with_seed(5)
}

/// Loads `bytes` into a fresh controller: an error must be one line; a success must act.
fn check(bytes: &[u8], what: &str) -> bool {
    let mut q = Qlmpc::new(small());
    match q.load_weights(bytes) {
        Err(e) => {
            assert!(!e.is_empty() && !e.contains('\n'), "{what}: error {e:?}");
            false
        }
        Ok(()) => {
            q.set_learning(false);
            for k in 0..5 {
                let a = q.act(Measurement::new(0.1, 0.5, 4.0 * k as f64));
                assert!(a.setpoint.is_finite() && a.damping_ratio.is_finite(), "{what}: loaded, then acted {a:?}");
            }
            assert_eq!(q.stats().fallback_events, 0, "{what}: loaded a network that is not finite");
            true
        }
    }
}

/// A controller after 40 periods of a varied interaction.
fn trained() -> Qlmpc {
    let mut q = Qlmpc::new(small());
    for k in 0..40 {
        q.act(Measurement::new(0.05 * (k as f64).sin(), 0.5 + 0.1 * (k as f64 * 0.3).sin(), 8.0 * (k as f64 * 0.2).cos()));
    }
    q
}

#[test]
fn fuzzed_weights_files_give_an_error_or_a_network_that_acts() {
    let good = trained().save_weights();
    assert!(check(&good, "the file as saved"));
    let mut rng = Rng::new(77);
    let mut outcomes = [0usize; 2]; // refused, loaded
                                    // Truncated: every length in the headers, then every 4 bytes near each end, then random.
    let mut cuts: Vec<usize> = (0..64.min(good.len())).collect();
    cuts.extend((0..good.len()).step_by(4).filter(|&n| n < 512 || n + 512 > good.len()));
    cuts.extend((0..300).map(|_| rng.below(good.len())));
    for n in cuts {
        assert!(!check(&good[..n], &format!("cut at {n}")), "a file cut at {n} of {} bytes loaded", good.len());
        outcomes[0] += 1;
    }
    // Bit flips anywhere.
    for _ in 0..400 {
        let mut b = good.clone();
        let i = rng.below(b.len());
        b[i] ^= 1 << rng.below(8);
        outcomes[check(&b, &format!("bit flip at {i}")) as usize] += 1;
    }
    // Absurd sizes and NaN / Inf numbers at 4- and 8-byte boundaries.
    for _ in 0..400 {
        let mut b = good.clone();
        let i = rng.below(b.len() / 4 - 2) * 4;
        match rng.below(4) {
            0 => b[i..i + 8].copy_from_slice(&u64::MAX.to_le_bytes()),
            1 => b[i..i + 8].copy_from_slice(&(1u64 << 40).to_le_bytes()),
            2 => b[i..i + 4].copy_from_slice(&f32::NAN.to_le_bytes()),
            _ => b[i..i + 4].copy_from_slice(&f32::INFINITY.to_le_bytes()),
        }
        outcomes[check(&b, &format!("overwritten at {i}")) as usize] += 1;
    }
    // Trailing garbage and an empty file.
    let mut b = good.clone();
    b.extend_from_slice(b"garbage");
    outcomes[check(&b, "trailing bytes") as usize] += 1;
    outcomes[check(&[], "empty") as usize] += 1;
    let [refused, loaded] = outcomes;
    eprintln!("{} bytes: {refused} variants refused, {loaded} loaded and acted finitely", good.len());
    assert!(refused > 700, "{refused}");
}

/// The same for a safetensors file: a damaged header, truncation, flipped bits in the
/// JSON or the data, NaN numbers: an error or a network that acts.
#[test]
fn fuzzed_safetensors_files_give_an_error_or_a_network_that_acts() {
    let good = trained().save_safetensors();
    assert!(check(&good, "the file as saved"));
    let header = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize + 8;
    let mut rng = Rng::new(78);
    let mut refused = 0;
    for n in (0..header.min(2000)).step_by(7).chain((0..200).map(|_| rng.below(good.len()))) {
        assert!(!check(&good[..n], &format!("cut at {n}")), "a file cut at {n} of {} bytes loaded", good.len());
        refused += 1;
    }
    for _ in 0..300 {
        let mut b = good.clone();
        // Half in the JSON header, half in the tensors.
        let i = if rng.below(2) == 0 { rng.below(header) } else { header + rng.below(good.len() - header) };
        b[i] ^= 1 << rng.below(8);
        refused += !check(&b, &format!("bit flip at {i}")) as usize;
    }
    for _ in 0..100 {
        let mut b = good.clone();
        let i = header + rng.below((good.len() - header) / 4) * 4;
        b[i..i + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        check(&b, &format!("NaN at {i}"));
    }
    assert!(refused > 250, "{refused}");
}
