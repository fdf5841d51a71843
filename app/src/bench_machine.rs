//! What `qlmpvic bench` says about the machine on every line: the CPU model, the matrix
//! kernels the build dispatched to on it, and one core's measured f32 FMA peak.

use std::time::Instant;

/// The CPU's model name with its family and model numbers (`/proc/cpuinfo`; a virtual
/// machine's name may not say the generation, "AMD EPYC" for Zen 3 and Zen 5 alike), or
/// the architecture where there is none.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| describe_cpu(&s)).unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

fn describe_cpu(cpuinfo: &str) -> Option<String> {
    let field = |key: &str| cpuinfo.lines().filter_map(|l| l.split_once(':')).find(|(k, _)| k.trim() == key).map(|(_, v)| v.trim().to_string());
    let name = field("model name")?;
    Some(match (field("cpu family"), field("model")) {
        (Some(f), Some(m)) => format!("{name} (family {f} model {m})"),
        _ => name,
    })
}

/// The f32 gemm kernel `gemm` 0.19 (feature x86-v4) picks at run time here.
pub fn gemm_path() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") {
            return "AVX-512";
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            return "AVX2+FMA";
        }
        "SSE2"
    }
    #[cfg(not(target_arch = "x86_64"))]
    "scalar/NEON"
}

/// The ensemble's inference path (`qlmpvic_control::bf16`).
pub fn bf16_path() -> &'static str {
    if qlmpvic_control::bf16::uses_amx() {
        "bf16 AMX tiles"
    } else {
        "bf16-rounded f32 gemm"
    }
}

/// The tag every bench line ends with.
pub fn tag() -> &'static str {
    static TAG: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TAG.get_or_init(|| format!("[{}; gemm {}; inference {}]", cpu_model(), gemm_path(), bf16_path()))
}

/// One core's f32 FMA throughput [GFLOP/s] at the widest vectors the gemm kernels use
/// here (`gemm_path`): 12 independent FMA chains, 16-wide with AVX-512, 8-wide with
/// AVX2, best of 5 rounds; with the chains' name. `None` where the CPU has no FMA.
pub fn fma_peak_gflops() -> Option<(f64, &'static str)> {
    #[cfg(target_arch = "x86_64")]
    {
        let (lanes, name, chains): (f64, &'static str, unsafe fn(u64) -> f32) = if is_x86_feature_detected!("avx512f") {
            (16.0, "12 AVX-512 chains", fma_chains_512)
        } else if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            (8.0, "12 AVX2 chains", fma_chains)
        } else {
            return None;
        };
        let iters = 20_000_000u64;
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t0 = Instant::now();
            // SAFETY: the features of the kernel chosen were detected above.
            std::hint::black_box(unsafe { chains(iters) });
            best = best.min(t0.elapsed().as_secs_f64());
        }
        Some((iters as f64 * 12.0 * lanes * 2.0 / best / 1e9, name))
    }
    #[cfg(not(target_arch = "x86_64"))]
    None
}

/// `$name(iters)`: 12 independent chains of `iters` FMAs each on `$lanes`-wide vectors of
/// f32 (`$set1`, `$fma`, `$add`), their sum returned so nothing is optimised away.
macro_rules! fma_chains {
    ($name:ident, $feature:literal, $lanes:literal, $set1:ident, $fma:ident, $add:ident, $store:ident) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name(iters: u64) -> f32 {
            use std::arch::x86_64::*;
            let mut acc = [$set1(0.0); 12];
            let a = $set1(std::hint::black_box(0.999_999));
            let b = $set1(std::hint::black_box(1e-7));
            for _ in 0..iters / 1000 {
                for _ in 0..1000 {
                    for v in acc.iter_mut() {
                        *v = $fma(*v, a, b);
                    }
                }
                std::hint::black_box(&mut acc);
            }
            let mut s = $set1(0.0);
            for v in acc {
                s = $add(s, v);
            }
            let mut out = [0.0f32; $lanes];
            $store(out.as_mut_ptr(), s);
            out.iter().sum()
        }
    };
}
fma_chains!(fma_chains, "avx2,fma", 8, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_add_ps, _mm256_storeu_ps);
fma_chains!(fma_chains_512, "avx512f", 16, _mm512_set1_ps, _mm512_fmadd_ps, _mm512_add_ps, _mm512_storeu_ps);

/// Floating-point operations of one training event on `cfg` (multiply-adds count 2):
/// the CEM rollouts of the N_h states, the Lie-derivative rollouts, the ensemble's
/// training steps (forward + backward = 3 forwards); the small actor and critic are left out.
pub fn training_event_flops(cfg: &qlmpvic_control::QlmpcConfig) -> f64 {
    let (w, l) = (cfg.ensemble.width as f64, cfg.ensemble.hidden_layers as f64);
    let params = 5.0 * w + (l - 1.0) * w * w + w * 3.0;
    let members = cfg.ensemble.members as f64;
    let states = cfg.train_every as f64;
    let forward = |rows: f64| 2.0 * rows * params * members;
    let cem = (cfg.cem.iterations * cfg.cem.horizon) as f64 * forward(states * cfg.cem.samples as f64);
    let lie = cfg.lyapunov.lie_periods as f64 * forward(3.0 * states);
    let train = cfg.ensemble.steps as f64 * 3.0 * forward(cfg.batch_size as f64);
    cem + lie + train
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_cpu_is_named_with_its_family_and_model() {
        let info = "processor\t: 0\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: AMD EPYC\nflags\t\t: fpu\n";
        assert_eq!(super::describe_cpu(info).as_deref(), Some("AMD EPYC (family 25 model 1)"));
        assert_eq!(super::describe_cpu("model name\t: Some CPU\n").as_deref(), Some("Some CPU"));
        assert_eq!(super::describe_cpu("processor\t: 0\n"), None);
    }
}
