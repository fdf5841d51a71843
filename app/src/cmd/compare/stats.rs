//! Summary statistics and the paired test of the comparison.

use qlmpvic_control::rng::Rng;

/// Mean and sample standard deviation of the finite values (NaN when none).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let x: Vec<f64> = v.iter().copied().filter(|a| a.is_finite()).collect();
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    let s = if x.len() > 1 { (x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt() } else { 0.0 };
    (m, s)
}

/// Two-sided paired sign-flip permutation test of mean(a - b) = 0 over the pairs where
/// both are finite: exact for up to 16 pairs, else 65536 random flips from `seed`.
/// Returns (mean difference, p-value); both NaN with no pairs (a contender not run).
pub fn paired_sign_flip(a: &[f64], b: &[f64], seed: u64) -> (f64, f64) {
    let d: Vec<f64> = a.iter().zip(b).filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| x - y).collect();
    let n = d.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let observed = d.iter().sum::<f64>().abs();
    let tol = 1e-12 * (1.0 + observed);
    let (mut hits, mut total) = (0u64, 0u64);
    let mut count = |signs: &dyn Fn(usize) -> bool| {
        let s: f64 = d.iter().enumerate().map(|(i, v)| if signs(i) { -v } else { *v }).sum();
        total += 1;
        if s.abs() >= observed - tol {
            hits += 1;
        }
    };
    if n <= 16 {
        for mask in 0u32..(1 << n) {
            count(&|i| mask >> i & 1 == 1);
        }
    } else {
        let mut rng = Rng::new(seed);
        for _ in 0..65536 {
            let bits: Vec<bool> = (0..n).map(|_| rng.uniform() < 0.5).collect();
            count(&|i| bits[i]);
        }
    }
    (d.iter().sum::<f64>() / n as f64, hits as f64 / total as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_and_the_sign_flip_test() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0, f64::NAN]);
        assert_eq!((m, s), (2.0, 1.0));
        // Ten pairs all better by about 1: only the two all-same-sign flips reach it.
        let a: Vec<f64> = (0..10).map(|i| 5.0 + 0.01 * i as f64).collect();
        let b: Vec<f64> = (0..10).map(|i| 4.0 + 0.011 * i as f64).collect();
        let (d, p) = paired_sign_flip(&a, &b, 0);
        assert!((d - 0.9955).abs() < 1e-9, "{d}");
        assert!((p - 2.0 / 1024.0).abs() < 1e-12, "{p}");
        // No difference at all: p = 1; no pairs (one side not run): no test.
        assert_eq!(paired_sign_flip(&a, &a, 0).1, 1.0);
        let (d, p) = paired_sign_flip(&a, &[], 0);
        assert!(d.is_nan() && p.is_nan(), "{d} {p}");
    }
}
