//! A render's video, `<scene>.mp4` beside its frames, by ffmpeg (libx264, `veryfast`):
//! fed the frames as they are drawn (raw RGBA on its stdin, so nothing is decoded back),
//! or, for a resumed render, read from the PNG frames at the end. Written as
//! `<scene>.tmp.mp4` and renamed when whole; without ffmpeg the render says so and
//! leaves the frames.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use crate::CliError;

/// x264's preset: `veryfast` encodes 720p about twice as fast as the default `medium`
/// and the file is smaller at the same quality setting (CRF 23) for these scenes.
const PRESET: &str = "veryfast";

fn have_ffmpeg() -> bool {
    Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success())
}

fn say_missing(scene: &str, dir: &Path) {
    eprintln!("{scene}: ffmpeg is not installed, no video written (Debian: apt-get install ffmpeg); the frames are in {}", dir.display());
}

fn paths(dir: &Path, scene: &str) -> (PathBuf, PathBuf) {
    (dir.join(format!("{scene}.mp4")), dir.join(format!("{scene}.tmp.mp4")))
}

/// Renames `tmp` to `video` after ffmpeg's `out`, or removes it and says why ffmpeg failed.
fn settle(out: &std::process::Output, tmp: &Path, video: &Path) -> Result<(), CliError> {
    if !out.status.success() {
        let _ = std::fs::remove_file(tmp);
        let msg = String::from_utf8_lossy(&out.stderr);
        return Err(CliError::io(format!("ffmpeg failed: {}", msg.lines().next().unwrap_or("no message"))));
    }
    std::fs::rename(tmp, video).map_err(|e| CliError::io(format!("{}: {e}", video.display())))
}

/// ffmpeg's arguments after its input: H.264 in yuv420p, even dimensions.
fn encoder_args(command: &mut Command) -> &mut Command {
    command.args(["-c:v", "libx264", "-preset", PRESET, "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
}

/// An ffmpeg encoding the frames it is sent.
pub struct VideoPipe {
    child: Option<Child>,
    stdin: Option<ChildStdin>,
    video: PathBuf,
    tmp: PathBuf,
}

impl VideoPipe {
    /// Starts ffmpeg for frames of `size` at `fps` into `dir/<scene>.mp4`; None (and says
    /// so) when ffmpeg is not installed.
    pub fn start(dir: &Path, scene: &str, size: (u32, u32), fps: f64) -> Result<Option<Self>, CliError> {
        if !have_ffmpeg() {
            say_missing(scene, dir);
            return Ok(None);
        }
        let (video, tmp) = paths(dir, scene);
        let mut command = Command::new("ffmpeg");
        command.args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s", &format!("{}x{}", size.0, size.1)]);
        command.args(["-framerate", &format!("{fps}"), "-i", "-"]);
        let mut child = encoder_args(&mut command)
            .arg(&tmp)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| CliError::io(format!("ffmpeg: {e}")))?;
        let stdin = child.stdin.take();
        Ok(Some(VideoPipe { child: Some(child), stdin, video, tmp }))
    }

    /// Sends one frame (RGBA rows, top to bottom).
    pub fn send(&mut self, pixels: &[u8]) -> Result<(), CliError> {
        let stdin = self.stdin.as_mut().expect("open until finish");
        stdin.write_all(pixels).map_err(|e| CliError::io(format!("ffmpeg stopped taking frames: {e}")))
    }

    /// Closes the input, waits for ffmpeg and renames the video into place.
    pub fn finish(mut self) -> Result<PathBuf, CliError> {
        drop(self.stdin.take());
        let child = self.child.take().expect("running until finish");
        let out = child.wait_with_output().map_err(|e| CliError::io(format!("ffmpeg: {e}")))?;
        settle(&out, &self.tmp, &self.video)?;
        Ok(self.video.clone())
    }
}

impl Drop for VideoPipe {
    /// An unfinished video (an error, an interrupt) leaves no file behind.
    fn drop(&mut self) {
        drop(self.stdin.take());
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Encodes the frames in `dir` into `<scene>.mp4`; says so and returns None when ffmpeg
/// is not installed.
pub fn encode_frames(dir: &Path, scene: &str, fps: f64) -> Result<Option<PathBuf>, CliError> {
    if !have_ffmpeg() {
        say_missing(scene, dir);
        return Ok(None);
    }
    let (video, tmp) = paths(dir, scene);
    let mut command = Command::new("ffmpeg");
    command.args(["-y", "-loglevel", "error", "-framerate", &format!("{fps}"), "-i"]).arg(dir.join("frame_%05d.png"));
    let out = encoder_args(&mut command).arg(&tmp).output().map_err(|e| CliError::io(format!("ffmpeg: {e}")))?;
    settle(&out, &tmp, &video)?;
    Ok(Some(video))
}
