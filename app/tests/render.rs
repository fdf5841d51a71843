//! `qlmpvic render` and `qlmpvic demo` from the command line: outputs, resume, errors,
//! and the window under Xvfb.

use std::path::Path;
use std::process::{Child, Command};

mod common;
use common::{assert_ok, qlmpvic, read_json, tmpdir};

fn render(out: &Path, extra: &[&str]) -> std::process::Output {
    let scene: &[&str] = if extra.contains(&"--scene") { &[] } else { &["--scene", "lift"] };
    qlmpvic()
        .args(["render", "--controller", "fixed", "--seconds", "1", "--fps", "6", "--width", "160", "--height", "90", "--seed", "3"])
        .args(scene)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn render_writes_whole_frames_run_json_and_trace_and_resumes() {
    let out = tmpdir("render", "frames");
    let st = render(&out, &[]);
    assert_ok(&st);
    let dir = out.join("lift");
    let frames: Vec<Vec<u8>> = (0..6).map(|i| std::fs::read(dir.join(format!("frame_{i:05}.png"))).unwrap()).collect();
    assert!(!dir.join("frame_00006.png").exists());
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().filter(|e| e.file_name().to_string_lossy().contains(".tmp")).collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let img = image::load_from_memory(&frames[3]).unwrap();
    assert_eq!((img.width(), img.height()), (160, 90));
    let json = read_json(&dir.join("run.json"));
    assert_eq!(json["frames"], 6);
    assert_eq!(json["frames_drawn"], 6);
    assert_eq!((json["width"].as_u64(), json["height"].as_u64()), (Some(160), Some(90)));
    for key in ["backend", "adapter", "render_fps", "rms_force_n", "real_time_factor"] {
        assert!(json.get(key).is_some(), "run.json lacks {key}");
    }
    assert!(json["render_fps"].as_f64().unwrap() > 0.0);
    let csv = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("tcp_z"));
    assert_eq!(csv.lines().count(), 1 + 100);
    // An interrupted render: the last two frames are missing and a temporary is left.
    std::fs::remove_file(dir.join("frame_00004.png")).unwrap();
    std::fs::remove_file(dir.join("frame_00005.png")).unwrap();
    std::fs::write(dir.join("frame_00004.png.tmp"), b"half").unwrap();
    let st = render(&out, &["--resume"]);
    assert_ok(&st);
    let json = read_json(&dir.join("run.json"));
    assert_eq!(json["frames_drawn"], 2);
    for (i, before) in frames.iter().enumerate() {
        let now = std::fs::read(dir.join(format!("frame_{i:05}.png"))).unwrap();
        assert!(&now == before, "frame {i} differs after --resume");
    }
    // Without --resume the folder starts over (and the stray temporary is gone).
    let st = render(&out, &[]);
    assert!(st.status.success());
    assert!(!dir.join("frame_00004.png.tmp").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn render_with_no_scene_draws_both_use_cases_after_pre_training() {
    let out = tmpdir("render", "use-cases");
    // What `qlmpvic render` does with no arguments, shortened (the real one: 120 s of
    // pre-training, 20 and 32 s at 1280x720).
    let st = qlmpvic()
        .args(["render", "--seconds", "0.5", "--pretrain-seconds", "1", "--fps", "4", "--width", "96", "--height", "54"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    for scene in ["gear-assembly", "deposition"] {
        assert!(err.contains(&format!("{scene}: 1 s of pre-training")), "{err}");
        // The main job makes the video, or says why not.
        let video = out.join(format!("{scene}/{scene}.mp4"));
        assert!(video.is_file() || err.contains(&format!("{scene}: ffmpeg is not installed")), "{err}");
        let dir = out.join(scene);
        assert!(dir.join("frame_00001.png").is_file() && !dir.join("frame_00002.png").exists(), "{scene}");
        let json = read_json(&dir.join("run.json"));
        assert_eq!((json["scene"].as_str(), json["controller"].as_str(), json["pretrain_seconds"].as_f64()), (Some(scene), Some("qlmpvic"), Some(1.0)));
    }
    let gear: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("gear-assembly/run.json")).unwrap()).unwrap();
    assert!(gear["insertion_success"].is_number() && gear["final_depth_error_m"].as_f64().unwrap() > 0.01, "{gear}");
    assert!(!out.join("lift").exists());
}

#[test]
fn mp4_is_encoded_or_its_absence_is_said() {
    let out = tmpdir("render", "mp4");
    let st = render(&out, &["--mp4"]);
    assert_ok(&st);
    let have_ffmpeg = Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    let video = out.join("lift/lift.mp4");
    if have_ffmpeg {
        assert!(std::fs::metadata(&video).unwrap().len() > 1000);
        assert!(!out.join("lift/lift.tmp.mp4").exists(), "the unfinished video was left behind");
        // Every frame drawn is in the video (1 s at 6 frames/s), fed as it was drawn.
        let probe = Command::new("ffprobe")
            .args(["-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0"])
            .arg(&video)
            .output();
        if let Some(p) = probe.ok().filter(|p| p.status.success()) {
            assert_eq!(String::from_utf8_lossy(&p.stdout).trim(), "160,90,6", "ffprobe: width, height, frames");
        }
    } else {
        assert!(!video.exists());
        assert!(String::from_utf8_lossy(&st.stderr).contains("ffmpeg is not installed"), "{}", String::from_utf8_lossy(&st.stderr));
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_render_arguments_exit_2_naming_them() {
    let out = tmpdir("render", "bad");
    for (args, expect) in [
        (vec!["--mesh-root", "/nonexistent/franka"], "--mesh-root"),
        (vec!["--backend", "metal9"], "--backend"),
        (vec!["--scene", "nope"], "unknown scene 'nope'"),
        (vec!["--plant", "lab"], "--plant lab"),
        (vec!["--width", "0"], "--width"),
    ] {
        let st = render(&out, &args);
        let err = String::from_utf8_lossy(&st.stderr);
        assert_eq!(st.status.code(), Some(2), "{args:?}: {err}");
        let last = err.lines().filter(|l| !l.contains("XDG_RUNTIME_DIR")).collect::<Vec<_>>();
        assert_eq!(last.len(), 1, "{args:?}: not one line: {err}");
        assert!(last[0].contains(expect), "{args:?}: {err}");
    }
    assert!(!out.join("lift").exists(), "a bad render left output behind");
}

#[test]
fn no_adapter_is_an_error_naming_the_debian_package() {
    let out = tmpdir("render", "noadapter");
    // A Vulkan loader that finds no driver.
    let st = qlmpvic()
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .args(["render", "--scene", "lift", "--backend", "vulkan", "--controller", "fixed", "--seconds", "1", "--width", "64", "--height", "64"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success(), "rendered without a Vulkan driver: {err}");
    assert!(err.contains("no graphics adapter") && err.contains("apt-get install mesa-vulkan-drivers"), "{err}");
    assert!(!out.join("lift").exists());
}

/// An X display: $DISPLAY, or an Xvfb started for the test (killed on drop).
struct Display {
    name: String,
    server: Option<Child>,
}

impl Drop for Display {
    fn drop(&mut self) {
        if let Some(c) = self.server.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn display(k: u32) -> Display {
    if let Ok(d) = std::env::var("DISPLAY") {
        if !d.is_empty() {
            return Display { name: d, server: None };
        }
    }
    // One server per test (tests run in parallel in one process).
    let name = format!(":{}", 100 + (std::process::id() % 400) * 4 + k);
    let server = Command::new("Xvfb")
        .args([name.as_str(), "-screen", "0", "1280x800x24", "-nolisten", "tcp"])
        .spawn()
        .expect("no $DISPLAY and no Xvfb to start (apt-get install xvfb)");
    std::thread::sleep(std::time::Duration::from_millis(800));
    Display { name, server: Some(server) }
}

/// Runs `demo --controller fixed` with `args` on display `k`, its run written under
/// `dir`; the screenshot it took on exit.
fn demo(k: u32, dir: &Path, args: &[&str]) -> image::RgbaImage {
    let display = display(k);
    let shot = dir.join("shot.png");
    let st = qlmpvic()
        .env("DISPLAY", &display.name)
        .args(["demo", "--controller", "fixed"])
        .args(args)
        .arg("--screenshot")
        .arg(&shot)
        .arg("--out")
        .arg(dir.join("run"))
        .output()
        .unwrap();
    assert_ok(&st);
    image::open(&shot).unwrap().to_rgba8()
}

#[test]
fn demo_under_xvfb_writes_a_screenshot_of_the_scene_with_its_hud() {
    let dir = tmpdir("render", "demo");
    std::fs::create_dir_all(&dir).unwrap();
    let img = demo(0, &dir, &["--width", "960", "--height", "540", "--exit-after", "2"]);
    assert_eq!(img.dimensions(), (960, 540));
    // Not blank: many distinct colours, the HUD's dark panel in the top-left corner, the
    // white arm left of the side panel.
    let mut colours: Vec<[u8; 4]> = img.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(colours.len() > 500, "{} colours", colours.len());
    let panel = img.get_pixel(16, 60).0;
    assert!(panel[0] < 70 && panel[1] < 70 && panel[2] < 80, "no HUD panel at (16, 60): {panel:?}");
    let bright = (150..650).flat_map(|x| (40..360).map(move |y| (x, y))).filter(|&(x, y)| img.get_pixel(x, y).0[..3].iter().all(|&c| c > 200)).count();
    assert!(bright > 500, "only {bright} white pixels where the arm should be");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_drag_script_pushes_the_hand_up_through_the_mouse_path() {
    let dir = tmpdir("render", "drag");
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("drag.txt");
    // Grab the hand at 0.5 s and pull the cursor 200 px up (about 40 cm on the drag plane,
    // past the upper wall at 0.7 m) over 1.5 s; hold: the spring keeps pulling at the wall.
    std::fs::write(&script, "0.5 @ 0 0\n0.8 @ 0 -50\n1.1 @ 0 -100\n1.4 @ 0 -150\n1.7 @ 0 -200\n9 @ 0 -200\n").unwrap();
    let (w, h) = (1024u32, 576u32);
    let img = demo(1, &dir, &["--width", &w.to_string(), "--height", &h.to_string(), "--exit-after", "3.5", "--drag-script", script.to_str().unwrap()]);
    let csv = std::fs::read_to_string(dir.join("run/trace.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (zc, fc) = (col("tcp_z"), col("f_h"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let z0 = rows[0][zc];
    let z_end = rows.last().unwrap()[zc];
    assert!(z_end - z0 > 0.10, "the hand rose {:.3} m", z_end - z0);
    assert!(rows.iter().any(|r| r[fc] > 20.0), "no upward pull in the trace");
    assert_eq!(img.dimensions(), (w, h));
    // The panel on the right: egui's dark grey.
    let panel = img.get_pixel(w - 20, h / 2).0;
    assert!(panel[0] < 60 && panel[1] < 60 && panel[2] < 60, "no panel at the right edge: {panel:?}");
    // The force arrow (unlit orange) in the 3D view, away from the HUD's orange text.
    let orange = (260..w - 300)
        .flat_map(|x| (0..h - 180).map(move |y| (x, y)))
        .filter(|&(x, y)| {
            let p = img.get_pixel(x, y).0;
            p[0] > 200 && (40..120).contains(&p[1]) && p[2] < 70
        })
        .count();
    assert!(orange > 40, "only {orange} force-arrow pixels");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scene's `[defaults]` set a render's duration and pre-training where the command
/// line does not, and the command line still wins.
#[test]
fn a_scene_files_defaults_set_the_renders_duration_unless_given() {
    let out = tmpdir("render", "defaults");
    std::fs::create_dir_all(&out).unwrap();
    let lift = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/lift.toml")).unwrap();
    let scene = out.join("short.toml");
    std::fs::write(&scene, lift.replacen("[controller]", "[defaults]\nseconds = 0.5\npretrain_seconds = 0.25\n\n[controller]", 1)).unwrap();
    let frames = |extra: &[&str]| {
        let dir = out.join(format!("run{}", extra.len()));
        let st = qlmpvic()
            .args(["render", "--controller", "fixed", "--fps", "10", "--width", "64", "--height", "64", "--scene"])
            .arg(&scene)
            .args(extra)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert_ok(&st);
        let json = read_json(&dir.join("lift/run.json"));
        (json["frames"].as_u64().unwrap(), json["pretrain_seconds"].as_f64())
    };
    assert_eq!(frames(&[]), (5, Some(0.25)), "0.5 s at 10 frames/s after the scene's 0.25 s of pre-training");
    assert_eq!(frames(&["--seconds", "0.3"]).0, 3, "--seconds wins over the scene's default");
    let _ = std::fs::remove_dir_all(&out);
}
