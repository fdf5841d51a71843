//! Screenshot regression: the lift and sealing-gun scenes and the two use-cases at
//! fixed simulated times against tests/golden/*.png.
//!
//! Re-bless after an intended change of the picture:
//!   QLMPVIC_BLESS=1 cargo test --release -p qlmpvic golden
//! On a failure the actual image and a diff are written under target/golden/ and their
//! paths printed.

use std::path::{Path, PathBuf};

use super::gpu::{Backend, Gpu};
use super::renderer::Antialias;
use super::snapshot::{compare, snapshot, Comparison};
use crate::output::write_png;

const SIZE: (u32, u32) = (480, 270);
const SHOTS: [(&str, f64); 2] = [("lift", 2.0), ("sealing-gun", 3.0)];
/// The deposition use-case before, during and after the seam (bead growing).
/// The gear-assembly over the shaft, pushed on, let go.
const USE_CASE_SHOTS: [(&str, f64); 6] =
    [("deposition", 2.0), ("deposition", 12.0), ("deposition", 24.0), ("gear-assembly", 5.0), ("gear-assembly", 8.5), ("gear-assembly", 12.0)];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn assets() -> PathBuf {
    root().join("assets")
}

fn golden_path(scene: &str, t: f64) -> PathBuf {
    root().join("tests/golden").join(format!("{scene}_t{t:.1}.png"))
}

fn read_png(path: &Path) -> Vec<u8> {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e} (bless: QLMPVIC_BLESS=1 cargo test --release -p qlmpvic golden)", path.display()));
    assert_eq!((img.width(), img.height()), SIZE, "{}: golden of another size", path.display());
    img.to_rgba8().into_raw()
}

fn gpu() -> Gpu {
    Gpu::headless(Backend::Auto).expect("a wgpu adapter (Mesa's llvmpipe or lavapipe on a machine without a GPU)")
}

/// Writes the actual image and the diff under target/golden/ and returns a message.
fn report(name: &str, actual: &[u8], diff: &[u8], c: &Comparison) -> String {
    let dir = root().join("target/golden");
    std::fs::create_dir_all(&dir).unwrap();
    let (a, d) = (dir.join(format!("{name}-actual.png")), dir.join(format!("{name}-diff.png")));
    write_png(&a, SIZE, actual).unwrap();
    write_png(&d, SIZE, diff).unwrap();
    format!(
        "{name}: {} pixels differ ({:.3} %), mean difference {:.2} levels; actual {} diff {}",
        c.different_pixels,
        100.0 * c.share,
        c.mean_difference,
        a.display(),
        d.display()
    )
}

#[test]
fn golden_lift_sealing_gun_deposition_and_gear_assembly_match() {
    let gpu = gpu();
    // Bless only on QLMPVIC_BLESS=1 (a 0 or an empty value does not).
    let bless = std::env::var("QLMPVIC_BLESS").as_deref() == Ok("1");
    let mut failures = Vec::new();
    for (scene, t) in SHOTS.into_iter().chain(USE_CASE_SHOTS) {
        let actual = snapshot(&gpu, &assets(), scene, 1, t, SIZE, Antialias::Auto, |_, _| {}).unwrap();
        let path = golden_path(scene, t);
        if bless {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            write_png(&path, SIZE, &actual).unwrap();
            eprintln!("blessed {}", path.display());
            continue;
        }
        let (c, diff) = compare(&read_png(&path), &actual, SIZE);
        eprintln!("{scene} at {t} s on {}: {c:?}", gpu.info);
        if !c.passes() {
            failures.push(report(&format!("{scene}_t{t:.1}"), &actual, &diff, &c));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn golden_fails_on_a_shifted_pose_a_missing_light_or_no_hud() {
    let gpu = gpu();
    let (scene, t) = SHOTS[0];
    let golden = read_png(&golden_path(scene, t));
    let shifted = snapshot(&gpu, &assets(), scene, 1, t, SIZE, Antialias::Auto, |v, _| {
        for (_, p) in v.links.iter_mut() {
            p.translation.vector.z += 0.01;
        }
    })
    .unwrap();
    let (c, _) = compare(&golden, &shifted, SIZE);
    eprintln!("shifted 1 cm: {c:?}");
    assert!(!c.passes(), "a 1 cm shift of the arm passed: {c:?}");
    let dark = snapshot(&gpu, &assets(), scene, 1, t, SIZE, Antialias::Auto, |_, l| l.key_light = false).unwrap();
    let (c, _) = compare(&golden, &dark, SIZE);
    eprintln!("no key light: {c:?}");
    assert!(!c.passes(), "no key light passed: {c:?}");
    // The HUD shows another time and force: a HUD that does not follow the loop.
    let stale = snapshot(&gpu, &assets(), scene, 1, t, SIZE, Antialias::Auto, |v, _| {
        v.t = 0.0;
        v.f_h = [0.0; 3];
        v.setpoint = v.reference;
    })
    .unwrap();
    let (c, _) = compare(&golden, &stale, SIZE);
    eprintln!("stale HUD: {c:?}");
    assert!(!c.passes(), "a stale HUD passed: {c:?}");
}

#[test]
fn the_same_seed_gives_the_same_pixels() {
    let gpu = gpu();
    let a = snapshot(&gpu, &assets(), "lift", 4, 1.5, SIZE, Antialias::Auto, |_, _| {}).unwrap();
    let b = snapshot(&gpu, &assets(), "lift", 4, 1.5, SIZE, Antialias::Auto, |_, _| {}).unwrap();
    assert!(a == b, "two renders of seed 4 differ in {} bytes", a.iter().zip(&b).filter(|(x, y)| x != y).count());
    let c = snapshot(&gpu, &assets(), "lift", 4, 2.5, SIZE, Antialias::Auto, |_, _| {}).unwrap();
    assert!(a != c, "the scene did not move between 1.5 s and 2.5 s");
}

#[test]
fn llvmpipe_gl_and_lavapipe_vulkan_agree_within_the_tolerance() {
    let (Ok(vk), Ok(gl)) = (Gpu::headless(Backend::Vulkan), Gpu::headless(Backend::Gl)) else {
        // .ci/run installs both (mesa-vulkan-drivers, libegl-mesa0).
        panic!("this test needs both a Vulkan and a GL adapter: apt-get install mesa-vulkan-drivers libegl-mesa0 libgl1-mesa-dri");
    };
    let (scene, t) = SHOTS[1];
    let a = snapshot(&vk, &assets(), scene, 1, t, SIZE, Antialias::Auto, |_, _| {}).unwrap();
    let b = snapshot(&gl, &assets(), scene, 1, t, SIZE, Antialias::Auto, |_, _| {}).unwrap();
    let (c, diff) = compare(&a, &b, SIZE);
    eprintln!("{} vs {}: {c:?}", vk.info, gl.info);
    assert!(c.passes(), "{}", report("vulkan-vs-gl", &b, &diff, &c));
}

#[test]
fn msaa_and_fxaa_draw_the_same_scene_within_a_smoothing_tolerance() {
    let gpu = gpu();
    let (scene, t) = USE_CASE_SHOTS[4];
    let fxaa = snapshot(&gpu, &assets(), scene, 1, t, SIZE, Antialias::Fxaa, |_, _| {}).unwrap();
    let msaa = snapshot(&gpu, &assets(), scene, 1, t, SIZE, Antialias::Msaa, |_, _| {}).unwrap();
    let (c, diff) = compare(&fxaa, &msaa, SIZE);
    eprintln!("fxaa vs 4x msaa on {}: {c:?}", gpu.info);
    // The two differ along edges only (measured on lavapipe: 1.0 % of the pixels by more
    // than 24 levels, 0.64 levels on average).
    assert!(c.mean_difference > 0.0, "FXAA and MSAA gave the same image: one of them did not run");
    assert!(c.share < 0.04 && c.mean_difference < 2.5, "{}", report("fxaa-vs-msaa", &msaa, &diff, &c));
}
