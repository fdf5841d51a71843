//! bf16 matrix products for the ensemble's inference (the MPC rollouts).
//!
//! The rollouts of a training event are about 9 GFLOP of layer products with the paper's
//! 512-unit layers (a quarter with the default 256)
//! (README, "Speed"); in f32 they cannot reach a 70 ms training event on one core of the
//! machines here (AVX-512 FMA peak 174-187 GFLOP/s). So the ensemble's inference
//! (`Ensemble::predict`: the rollouts, the Lie derivatives, the diagnostics) rounds
//! the weights and activations of its hidden x hidden layers to bfloat16 (round to nearest
//! even) and multiplies them with f32 accumulation: by AMX `TDPBF16PS` tiles on a CPU
//! that has them (Sapphire Rapids and later, Linux), elsewhere by the f32 `gemm` of
//! the rounded operands. Training stays in f32 (`crate::mlp`).
//!
//! The two paths agree to about 1e-6 relative but not bit for bit: `TDPBF16PS` sums
//! its 32 products per instruction in an internal order that no f32 emulation we tried
//! reproduces (measured on this machine: 4-33 % of the outputs differ in the last bit
//! from any sequential or tree-ordered f32 sum). Each path is deterministic, so the same
//! seed gives the same numbers on the same kind of CPU; `QLMPVIC_NO_AMX=1` forces the
//! f32 path (the tests pass on both).

use crate::linalg::{matmul, Strides};

/// f32 -> bf16, round to nearest even (NaN stays NaN). Branch-free, so conversion
/// loops vectorise.
#[inline]
pub fn to_bf16(v: f32) -> u16 {
    let b = v.to_bits();
    let rounded = (b.wrapping_add(0x7FFF + ((b >> 16) & 1)) >> 16) as u16;
    let quiet = ((b >> 16) | 0x40) as u16;
    if v.is_nan() {
        quiet
    } else {
        rounded
    }
}

#[inline]
pub fn from_bf16(h: u16) -> f32 {
    f32::from_bits((h as u32) << 16)
}

/// f32 rounded to the nearest bf16, as f32.
#[inline]
pub fn round_bf16(v: f32) -> f32 {
    from_bf16(to_bf16(v))
}

/// Whether this process multiplies with AMX tiles.
pub fn uses_amx() -> bool {
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    return amx::available();
    #[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
    false
}

/// One layer's `k x n` weights (row-major `in x out`) rounded to bf16, laid out for the
/// path in use: for AMX in 1 KiB tiles of 32 k by 16 columns, pair-interleaved as
/// `TDPBF16PS` reads them (see `amx::b_index`), contiguous so a tile loads with a 64-byte
/// stride; otherwise as row-major f32.
#[derive(Clone, Debug)]
pub struct Bf16Weights {
    k: usize,
    n: usize,
    layout: Layout,
}

#[derive(Clone, Debug)]
enum Layout {
    /// AMX tiles; only built when `amx::available()`.
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    Tiles(Aligned<u16>),
    /// Row-major f32 of the rounded weights, for `gemm`.
    Rounded(Vec<f32>),
}

/// Reusable buffers of the bf16 products (what changes each call).
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    a16: Aligned<u16>,
    a32: Vec<f32>,
    c: Aligned<f32>,
}

/// A buffer whose start is 64-byte aligned: a tile row is one cache line (tile loads
/// from 16-byte-aligned rows took twice as long here).
#[derive(Clone, Debug, Default)]
struct Aligned<T: Copy + Default> {
    lines: Vec<Line>,
    len: usize,
    _t: std::marker::PhantomData<T>,
}

#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Line([u64; 8]);

impl<T: Copy + Default> Aligned<T> {
    /// Resizes to `len` elements, every one `T::default()` (all bits zero for u16, f32).
    fn zeroed(&mut self, len: usize) {
        let lines = (len * std::mem::size_of::<T>()).div_ceil(64);
        self.lines.clear();
        self.lines.resize(lines, Line::default());
        self.len = len;
    }
    fn as_slice(&self) -> &[T] {
        // SAFETY: the lines hold at least `len` T (plain numbers, any bits valid), aligned
        // to 64 >= align_of::<T>().
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr() as *const T, self.len) }
    }
    fn as_mut_slice(&mut self) -> &mut [T] {
        // SAFETY: as in `as_slice`, uniquely borrowed.
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr() as *mut T, self.len) }
    }
}

/// Rows are padded to a multiple of this (two 16-row tiles).
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
const ROW_BLOCK: usize = 32;

impl Bf16Weights {
    /// Layers whose widths are multiples of 32 take the bf16 path.
    pub fn supports(k: usize, n: usize) -> bool {
        k > 0 && n > 0 && k % 32 == 0 && n % 32 == 0
    }

    pub fn new(w: &[f32], k: usize, n: usize) -> Self {
        Self::for_path(w, k, n, uses_amx())
    }

    fn for_path(w: &[f32], k: usize, n: usize, amx: bool) -> Self {
        assert!(Self::supports(k, n) && w.len() >= k * n, "bf16 weights: bad shape {k} x {n}");
        #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
        if amx {
            let mut pairs = Aligned::default();
            pairs.zeroed(k * n);
            let p = pairs.as_mut_slice();
            for kk in 0..k {
                for j in 0..n {
                    p[amx::b_index(k, kk, j)] = to_bf16(w[kk * n + j]);
                }
            }
            return Bf16Weights { k, n, layout: Layout::Tiles(pairs) };
        }
        let _ = amx;
        Bf16Weights { k, n, layout: Layout::Rounded(w[..k * n].iter().map(|&v| round_bf16(v)).collect()) }
    }

    /// `y += round(x) * self` for `m` rows of `x` (`m x k`) and `y` (`m x n`, holding
    /// the bias on entry), both row-major.
    pub fn matmul_acc(&self, m: usize, x: &[f32], y: &mut [f32], s: &mut Scratch) {
        let (k, n) = (self.k, self.n);
        assert!(x.len() >= m * k && y.len() >= m * n, "bf16 matmul: operand too short");
        if m == 0 {
            return;
        }
        let rounded = match &self.layout {
            #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
            Layout::Tiles(pairs) => return self.tiles_acc(pairs, m, x, y, s),
            Layout::Rounded(r) => r,
        };
        s.a32.clear();
        s.a32.extend(x[..m * k].iter().map(|&v| round_bf16(v)));
        matmul(m, n, k, y, true, &s.a32, Strides::row_major(k), rounded, Strides::row_major(n));
    }

    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    fn tiles_acc(&self, pairs: &Aligned<u16>, m: usize, x: &[f32], y: &mut [f32], s: &mut Scratch) {
        let (k, n) = (self.k, self.n);
        let mp = m.div_ceil(ROW_BLOCK) * ROW_BLOCK;
        s.a16.zeroed(mp * k);
        let a16 = s.a16.as_mut_slice();
        for (r, row) in x[..m * k].chunks_exact(k).enumerate() {
            for (kb, part) in row.chunks_exact(32).enumerate() {
                let at = amx::a_index(k, r, kb * 32);
                for (o, &v) in a16[at..at + 32].iter_mut().zip(part) {
                    *o = to_bf16(v);
                }
            }
        }
        s.c.zeroed(mp * n);
        s.c.as_mut_slice()[..m * n].copy_from_slice(&y[..m * n]);
        // SAFETY: `Layout::Tiles` is only built when `amx::available()` (AMX enabled
        // for this process); the shapes are tile multiples and the buffers hold
        // mp x k, (k / 2) x n x 2 and mp x n elements.
        unsafe { amx::matmul_acc(mp, n, k, s.c.as_mut_slice().as_mut_ptr(), s.a16.as_slice().as_ptr(), pairs.as_slice().as_ptr()) };
        y[..m * n].copy_from_slice(&s.c.as_slice()[..m * n]);
    }
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
mod amx {
    use std::arch::asm;
    use std::sync::OnceLock;

    /// True when the CPU has AMX-BF16 and Linux granted this process the tile state
    /// (arch_prctl ARCH_REQ_XCOMP_PERM for XTILEDATA). `QLMPVIC_NO_AMX=1` turns it off.
    pub fn available() -> bool {
        static ON: OnceLock<bool> = OnceLock::new();
        *ON.get_or_init(|| {
            if std::env::var_os("QLMPVIC_NO_AMX").is_some_and(|v| v != "0") {
                return false;
            }
            let max = std::arch::x86_64::__cpuid(0).eax;
            let id = std::arch::x86_64::__cpuid_count(7, 0);
            if max < 7 || id.edx & (1 << 22) == 0 || id.edx & (1 << 24) == 0 {
                return false;
            }
            let ret: i64;
            // SAFETY: arch_prctl(ARCH_REQ_XCOMP_PERM = 0x1023, XFEATURE_XTILEDATA = 18)
            // only changes this process's permitted xsave features.
            unsafe {
                asm!("syscall", inlateout("rax") 158i64 => ret, in("rdi") 0x1023i64, in("rsi") 18i64,
                     lateout("rcx") _, lateout("r11") _, options(nostack));
            }
            ret == 0
        })
    }

    #[repr(C, align(64))]
    struct TileConfig {
        palette: u8,
        start_row: u8,
        reserved: [u8; 14],
        colsb: [u16; 16],
        rows: [u8; 16],
    }

    /// Tiles 0-3: C (16 x 16 f32), 4-5: A (16 x 32 bf16), 6-7: B (16 pairs x 16 columns).
    fn config() -> TileConfig {
        let mut c = TileConfig { palette: 1, start_row: 0, reserved: [0; 14], colsb: [0; 16], rows: [0; 16] };
        for t in 0..8 {
            c.colsb[t] = 64;
            c.rows[t] = 16;
        }
        c
    }

    /// Where A's element (row `m`, column `kk`) lies: 1 KiB tiles of 16 rows by 32
    /// columns, row blocks outer.
    #[inline]
    pub fn a_index(k: usize, m: usize, kk: usize) -> usize {
        ((m / 16) * (k / 32) + kk / 32) * 512 + (m % 16) * 32 + kk % 32
    }

    /// Where B's element (row `kk`, column `j`) lies: 1 KiB tiles of 32 rows (16 pairs)
    /// by 16 columns, column blocks outer; inside a tile, row `(kk % 32) / 2` holds the
    /// 16 columns' pairs (kk even, kk odd).
    #[inline]
    pub fn b_index(k: usize, kk: usize, j: usize) -> usize {
        ((j / 16) * (k / 32) + kk / 32) * 512 + ((kk % 32) / 2) * 32 + (j % 16) * 2 + kk % 2
    }

    /// `c += a * b`: `c` row-major `m x n` f32, `a` and `b` tiled as [`a_index`] and
    /// [`b_index`] say.
    ///
    /// # Safety
    /// AMX available; `m` a multiple of 32, `n` and `k` multiples of 32; `c`, `a`, `b`
    /// valid for m x n f32, m x k bf16 and k x n bf16.
    pub unsafe fn matmul_acc(m: usize, n: usize, k: usize, c: *mut f32, a: *const u16, b: *const u16) {
        let cfg = config();
        let (sc, st) = (n * 4, 64usize);
        let kbs = k / 32;
        asm!("ldtilecfg [{}]", in(reg) &cfg, options(nostack, readonly));
        // Column blocks outer: a block's 32 KiB of B stays in L1 across the row blocks.
        for n0 in (0..n).step_by(32) {
            let b_cols = b.add((n0 / 16) * kbs * 512);
            for m0 in (0..m).step_by(32) {
                let a_rows = a.add((m0 / 16) * kbs * 512);
                let c00 = c.add(m0 * n + n0);
                let c01 = c00.add(16);
                let c10 = c00.add(16 * n);
                let c11 = c10.add(16);
                asm!(
                    "tileloadd tmm0, [{c00} + {s}*1]",
                    "tileloadd tmm1, [{c01} + {s}*1]",
                    "tileloadd tmm2, [{c10} + {s}*1]",
                    "tileloadd tmm3, [{c11} + {s}*1]",
                    c00 = in(reg) c00, c01 = in(reg) c01, c10 = in(reg) c10, c11 = in(reg) c11, s = in(reg) sc,
                    options(nostack, readonly)
                );
                for kb in 0..kbs {
                    let a0 = a_rows.add(kb * 512);
                    let a1 = a0.add(kbs * 512);
                    let b0 = b_cols.add(kb * 512);
                    let b1 = b0.add(kbs * 512);
                    asm!(
                        "tileloadd tmm4, [{a0} + {st}*1]",
                        "tileloadd tmm6, [{b0} + {st}*1]",
                        "tdpbf16ps tmm0, tmm4, tmm6",
                        "tileloadd tmm7, [{b1} + {st}*1]",
                        "tdpbf16ps tmm1, tmm4, tmm7",
                        "tileloadd tmm5, [{a1} + {st}*1]",
                        "tdpbf16ps tmm2, tmm5, tmm6",
                        "tdpbf16ps tmm3, tmm5, tmm7",
                        a0 = in(reg) a0, a1 = in(reg) a1, b0 = in(reg) b0, b1 = in(reg) b1, st = in(reg) st,
                        options(nostack, readonly)
                    );
                }
                asm!(
                    "tilestored [{c00} + {s}*1], tmm0",
                    "tilestored [{c01} + {s}*1], tmm1",
                    "tilestored [{c10} + {s}*1], tmm2",
                    "tilestored [{c11} + {s}*1], tmm3",
                    c00 = in(reg) c00, c01 = in(reg) c01, c10 = in(reg) c10, c11 = in(reg) c11, s = in(reg) sc,
                    options(nostack)
                );
            }
        }
        asm!("tilerelease", options(nostack, nomem));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn bf16_rounds_to_nearest_even() {
        assert_eq!(to_bf16(1.0), 0x3F80);
        assert_eq!(round_bf16(1.0 + 1.0 / 256.0), 1.0, "a tie rounds to even");
        assert_eq!(round_bf16(1.0 + 3.0 / 256.0), 1.0 + 4.0 / 256.0);
        assert_eq!(round_bf16(-2.5), -2.5);
        assert!(round_bf16(f32::NAN).is_nan());
    }

    /// Both paths (AMX where the CPU has it) give the exact product of the rounded
    /// operands to f32 accuracy, for row counts that are and are not tile multiples.
    #[test]
    fn both_paths_give_the_product_of_the_rounded_operands() {
        let _mode = crate::linalg::flush_to_zero();
        let mut paths = vec![false];
        if uses_amx() {
            paths.push(true);
        }
        for (m, k, n) in [(32, 32, 32), (75, 512, 512), (3, 64, 128)] {
            let mut r = Rng::new((m + k + n) as u64);
            let x: Vec<f32> = (0..m * k).map(|_| r.normal() as f32).collect();
            let w: Vec<f32> = (0..k * n).map(|_| (r.normal() * 0.05) as f32).collect();
            let bias: Vec<f32> = (0..m * n).map(|i| (i % 7) as f32 * 0.1).collect();
            let mut outs = Vec::new();
            for &amx in &paths {
                let mut y = bias.clone();
                Bf16Weights::for_path(&w, k, n, amx).matmul_acc(m, &x, &mut y, &mut Scratch::default());
                for i in 0..m {
                    for j in (0..n).step_by(3) {
                        let exact = bias[i * n + j] as f64 + (0..k).map(|p| round_bf16(x[i * k + p]) as f64 * round_bf16(w[p * n + j]) as f64).sum::<f64>();
                        let e = (y[i * n + j] as f64 - exact).abs();
                        assert!(e < 2e-6 * (k as f64).sqrt() * (1.0 + exact.abs()), "amx {amx} {m}x{k}x{n} ({i},{j}): {e}");
                    }
                }
                outs.push(y);
            }
            if let [a, b] = &outs[..] {
                let worst = a.iter().zip(b).map(|(p, q)| (p - q).abs() / (1.0 + q.abs())).fold(0.0f32, f32::max);
                assert!(worst < 1e-5, "AMX and f32 paths differ by {worst}");
            }
        }
    }
}
