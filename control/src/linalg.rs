//! Row-major f32 matrix products on the `gemm` crate, plus the FPU set-up the
//! learning loops need.
//!
//! `gemm` was picked by measurement (`qlmpvic bench`):
//! with its `x86-v4` feature it dispatches at run time to AVX-512 (AVX2 fallback)
//! and beat candle and nalgebra/matrixmultiply on the batch sizes used here
//! (1 to 150 rows of 512-wide layers). Tiny products (actor inference) take a plain
//! loop instead: gemm's packing overhead dominates below a few thousand MACs.

/// Strided view description of a row-major or transposed operand.
#[derive(Clone, Copy, Debug)]
pub struct Strides {
    pub row: isize,
    pub col: isize,
}

impl Strides {
    /// A row-major `rows x cols` matrix.
    pub const fn row_major(cols: usize) -> Self {
        Strides { row: cols as isize, col: 1 }
    }
    /// The transpose of a row-major matrix that has `cols` columns.
    pub const fn transposed(cols: usize) -> Self {
        Strides { row: 1, col: cols as isize }
    }
}

/// `c = a * b` (or `c += a * b` with `accumulate`), `a` is `m x k`, `b` is `k x n`, `c` is `m x n` row-major.
///
/// # Panics
/// If a slice is too short for the given shape and strides.
#[allow(clippy::too_many_arguments)]
pub fn matmul(m: usize, n: usize, k: usize, c: &mut [f32], accumulate: bool, a: &[f32], sa: Strides, b: &[f32], sb: Strides) {
    assert!(c.len() >= m * n, "matmul: output too short");
    let need = |s: Strides, r: usize, cl: usize| {
        if r == 0 || cl == 0 {
            0
        } else {
            ((r - 1) as isize * s.row + (cl - 1) as isize * s.col) as usize + 1
        }
    };
    assert!(a.len() >= need(sa, m, k), "matmul: lhs too short");
    assert!(b.len() >= need(sb, k, n), "matmul: rhs too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            c[..m * n].fill(0.0);
        }
        return;
    }
    if m * n * k <= 4096 {
        small_matmul(m, n, k, c, accumulate, a, sa, b, sb);
        return;
    }
    // SAFETY: the asserts above guarantee every strided access is in bounds, and
    // `c` does not alias `a` or `b` (distinct borrows).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            sa.col,
            sa.row,
            b.as_ptr(),
            sb.col,
            sb.row,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

#[allow(clippy::too_many_arguments)]
fn small_matmul(m: usize, n: usize, k: usize, c: &mut [f32], accumulate: bool, a: &[f32], sa: Strides, b: &[f32], sb: Strides) {
    for i in 0..m {
        let row = &mut c[i * n..(i + 1) * n];
        if !accumulate {
            row.fill(0.0);
        }
        for p in 0..k {
            let av = a[(i as isize * sa.row + p as isize * sa.col) as usize];
            let base = p as isize * sb.row;
            if sb.col == 1 {
                let brow = &b[base as usize..base as usize + n];
                for (cv, bv) in row.iter_mut().zip(brow) {
                    *cv += av * bv;
                }
            } else {
                for (j, cv) in row.iter_mut().enumerate() {
                    *cv += av * b[(base + j as isize * sb.col) as usize];
                }
            }
        }
    }
}

/// The calling thread's SSE control register (MXCSR), restored when dropped.
///
/// Adam's second moments decay geometrically and end as denormals, which made one
/// Adam pass about 20x slower; every learning entry point therefore runs with
/// flush-to-zero and denormals-are-zero ([`flush_to_zero`]). The mode belongs to the
/// caller: the guard gives it back on every return, including unwinding from a panic,
/// so a host (an FMI master, a Python process) never computes differently after a call.
/// A no-op off x86-64.
#[must_use = "the floating-point mode is restored when the guard is dropped"]
pub struct FloatMode {
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    saved: u32,
}

impl FloatMode {
    /// Saves the mode and leaves it as it is (for entry points that call others).
    pub fn keep() -> Self {
        FloatMode { saved: read_mxcsr() }
    }
}

impl Drop for FloatMode {
    fn drop(&mut self) {
        set_mxcsr(self.saved);
    }
}

/// The default mode (round to nearest, every exception masked, no flush-to-zero, no
/// denormals-are-zero: MXCSR 0x1F80) until the guard drops: what a library entry uses
/// so that its numbers do not depend on the mode its caller runs with.
pub fn standard() -> FloatMode {
    let guard = FloatMode::keep();
    set_mxcsr(0x1F80);
    guard
}

/// Flush-to-zero (bit 15) and denormals-are-zero (bit 6) until the guard drops.
pub fn flush_to_zero() -> FloatMode {
    let guard = FloatMode::keep();
    set_mxcsr(guard.saved | 0x8040);
    guard
}

/// The calling thread's floating-point control bits: MXCSR without its sticky
/// exception flags (rounding, exception masks, FTZ, DAZ; 0 off x86-64).
pub fn mxcsr() -> u32 {
    read_mxcsr() & !0x3F
}

fn read_mxcsr() -> u32 {
    #[allow(unused_mut)]
    let mut csr: u32 = 0;
    #[cfg(target_arch = "x86_64")]
    // SAFETY: stmxcsr only writes the SSE control register's value to `csr`.
    unsafe {
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
    }
    csr
}

fn set_mxcsr(csr: u32) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: ldmxcsr only loads the SSE control register; every value passed here
    // was read from it (with at most FTZ and DAZ added), so no reserved bit is set.
    unsafe {
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack));
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = csr;
}

#[cfg(test)]
mod tests {
    use super::*;
    fn naive(m: usize, n: usize, k: usize, a: &[f32], sa: Strides, b: &[f32], sb: Strides) -> Vec<f32> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0;
                for p in 0..k {
                    s += a[(i as isize * sa.row + p as isize * sa.col) as usize] * b[(p as isize * sb.row + j as isize * sb.col) as usize];
                }
                c[i * n + j] = s;
            }
        }
        c
    }
    /// The guard restores the mode on return and when a panic unwinds through it.
    #[test]
    fn the_float_mode_guard_restores_on_return_and_on_panic() {
        let host = mxcsr();
        let tiny = || std::hint::black_box(5e-324_f64) * std::hint::black_box(1.0);
        assert!(tiny() > 0.0);
        {
            let _g = flush_to_zero();
            if cfg!(target_arch = "x86_64") {
                assert_eq!(tiny(), 0.0);
            }
        }
        assert_eq!(mxcsr(), host);
        assert!(tiny() > 0.0);
        let r = std::panic::catch_unwind(|| {
            let _g = flush_to_zero();
            panic!("inside the guard");
        });
        assert!(r.is_err());
        assert_eq!(mxcsr(), host);
    }

    #[test]
    fn matmul_matches_naive_for_all_layouts_and_sizes() {
        let mut r = crate::rng::Rng::new(3);
        for &(m, n, k) in &[(1, 2, 3), (5, 64, 3), (30, 512, 512), (7, 3, 512)] {
            let a: Vec<f32> = (0..m * k).map(|_| r.normal() as f32).collect();
            let b: Vec<f32> = (0..k * n).map(|_| r.normal() as f32).collect();
            for (sa, sb) in [(Strides::row_major(k), Strides::row_major(n)), (Strides::transposed(m), Strides::transposed(k))] {
                let want = naive(m, n, k, &a, sa, &b, sb);
                let mut c = vec![1.0; m * n];
                matmul(m, n, k, &mut c, false, &a, sa, &b, sb);
                for (x, y) in c.iter().zip(&want) {
                    assert!((x - y).abs() < 1e-3 * (1.0 + y.abs()), "{m}x{n}x{k}: {x} vs {y}");
                }
                matmul(m, n, k, &mut c, true, &a, sa, &b, sb);
                for (x, y) in c.iter().zip(&want) {
                    assert!((x - 2.0 * y).abs() < 2e-3 * (1.0 + y.abs()));
                }
            }
        }
    }
}
