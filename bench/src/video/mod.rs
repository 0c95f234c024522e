//! Episode videos (feature `video`): a finished meta-test episode replayed from its recorded
//! actions and drawn frame by frame with MuJoCo's own renderer, headless over EGL, into an MP4
//! (Debian's `ffmpeg`) and a contact sheet PNG of evenly spaced frames.
//!
//! On MuJoCo the renderer draws the simulated model itself. A Rapier run is replayed on Rapier
//! and drawn by MuJoCo as posed shapes: one mocap body per Rapier body, carrying the colliders
//! Rapier simulates ([`rapier`]), so any URDF robot the Rapier backend loads gets a picture.
//!
//! The replay checks itself: the rewards it earns must equal the recorded ones to the bit, or the
//! command fails naming the first step that differs (the video would show another episode).

pub mod rapier;
mod text;
pub mod urdf;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use mac_mujoco::MujocoPhysics;
use mac_mujoco::render::{CameraView, Renderer};
use mac_rl::env::{ControlEnv, Environment};
use mac_rl::physics::{Physics, TaskParams};

use crate::store::read_json;
use crate::{EnvFactory, EpisodeResult, Method, RunnerError, RunnerResult, replay};

/// How to draw an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoOptions {
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// Draw every `every`-th control step (1: all); the video plays in real time either way.
    pub every: usize,
    /// Frames on the contact sheet.
    pub sheet_frames: usize,
    /// Columns of the contact sheet.
    pub sheet_columns: usize,
    /// Also encode the MP4 (needs `ffmpeg`); the contact sheet is always written.
    pub mp4: bool,
}

impl Default for VideoOptions {
    fn default() -> Self {
        Self {
            width: 640,
            height: 360,
            every: 1,
            sheet_frames: 12,
            sheet_columns: 4,
            mp4: true,
        }
    }
}

/// What a rendering wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoFiles {
    /// The MP4, when encoded.
    pub mp4: Option<PathBuf>,
    /// The contact sheet.
    pub sheet: PathBuf,
    /// Frames drawn.
    pub frames: usize,
    /// Control steps replayed (their rewards equal the recorded ones).
    pub steps: usize,
    /// Total reward of the replay (the recorded total).
    pub total: f64,
}

impl VideoFiles {
    /// The files written, for a message: the sheet, then the MP4 when there is one.
    pub fn listed(&self) -> String {
        match &self.mp4 {
            Some(m) => format!("{}, {}", self.sheet.display(), m.display()),
            None => self.sheet.display().to_string(),
        }
    }
}

/// A recorded episode found in a run folder.
#[derive(Debug, Clone, PartialEq)]
pub struct FoundEpisode {
    /// Its file.
    pub path: PathBuf,
    /// The record.
    pub episode: EpisodeResult,
    /// The run's backend (`mujoco` or `rapier`).
    pub backend: String,
}

/// The manifest of the finished run folder `run_dir`.
pub fn run_manifest(run_dir: &Path) -> RunnerResult<serde_json::Value> {
    let path = run_dir.join("manifest.json");
    read_json(&path)?.ok_or_else(|| {
        RunnerError::Config(format!(
            "{} is missing: is {} a finished run folder (`mac-bench report` writes it)?",
            path.display(),
            run_dir.display()
        ))
    })
}

/// The stage key of `method`'s meta-test of `family` in a run's manifest, if it ran.
pub fn metatest_key<'m>(
    manifest: &'m serde_json::Value,
    family: &str,
    method: Method,
) -> Option<&'m str> {
    let stage = format!("meta-test {}", method.as_str());
    manifest["stages"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|s| s["family"] == family && s["stage"] == stage.as_str())
        .and_then(|s| s["key"].as_str())
}

/// The meta-test episode of `method` on `family` in the run folder `run_dir` (stages in
/// `cache`, default `<run_dir>/cache`; a validation folder reads its run's cache): the stage
/// the run's manifest names, then task `task` and seed `seed`, each default the first recorded.
pub fn find_episode(
    run_dir: &Path,
    cache: Option<&Path>,
    family: &str,
    method: Method,
    task: Option<usize>,
    seed: Option<u64>,
) -> RunnerResult<FoundEpisode> {
    let manifest = run_manifest(run_dir)?;
    let backend = manifest["backend"].as_str().unwrap_or("mujoco").to_string();
    let key = metatest_key(&manifest, family, method).ok_or_else(|| {
        RunnerError::Config(format!(
            "the run in {} has no {} meta-test of {family} (see its manifest's stages)",
            run_dir.display(),
            method.as_str()
        ))
    })?;
    let cache = match cache {
        Some(c) => c.to_path_buf(),
        None if run_dir.join("cache").is_dir() => run_dir.join("cache"),
        None => run_dir
            .parent()
            .map(|p| p.join("cache"))
            .unwrap_or_else(|| run_dir.join("cache")),
    };
    let dir = cache
        .join(family)
        .join(format!("metatest-{}-{key}", method.as_str()));
    let mut episodes: Vec<(usize, u64, PathBuf)> = std::fs::read_dir(&dir)
        .map_err(|e| RunnerError::Config(format!("{}: {e} (pass --cache)", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_stem()?.to_str()?.to_string();
            let (t, s) = name.strip_prefix("task")?.split_once("-seed")?;
            Some((t.parse().ok()?, s.parse().ok()?, p))
        })
        .filter(|(t, s, _)| task.is_none_or(|x| x == *t) && seed.is_none_or(|x| x == *s))
        .collect();
    episodes.sort();
    let (_, _, path) = episodes.into_iter().next().ok_or_else(|| {
        RunnerError::Config(format!(
            "no episode of task {} seed {} in {}",
            task.map_or("any".into(), |t| t.to_string()),
            seed.map_or("any".into(), |s| s.to_string()),
            dir.display()
        ))
    })?;
    let episode = read_json::<EpisodeResult>(&path)?
        .ok_or_else(|| RunnerError::Config(format!("{} vanished", path.display())))?;
    Ok(FoundEpisode {
        path,
        episode,
        backend,
    })
}

/// The parameters of the episode's task: the family's test tasks, then its validation tasks
/// (as a validation run indexes them).
pub fn episode_params(factory: &dyn EnvFactory, ep: &EpisodeResult) -> RunnerResult<TaskParams> {
    let spec = factory.family(&ep.family)?;
    let tasks: Vec<_> = spec.family.test.iter().chain(&spec.validation).collect();
    let t = tasks.get(ep.task).ok_or_else(|| {
        RunnerError::Config(format!(
            "episode task {} but {} has {} test and validation tasks",
            ep.task,
            ep.family,
            tasks.len()
        ))
    })?;
    if t.name != ep.task_name {
        return Err(RunnerError::Config(format!(
            "episode task {} is `{}` but the family's task {} is now `{}`",
            ep.task, ep.task_name, ep.task, t.name
        )));
    }
    Ok(t.params.clone())
}

/// Replays `found` on its engine and writes `<out>/<stem>.mp4` and `<out>/<stem>.png`.
pub fn render_episode(
    found: &FoundEpisode,
    out: &Path,
    stem: &str,
    opts: &VideoOptions,
) -> RunnerResult<VideoFiles> {
    let ep = &found.episode;
    match found.backend.as_str() {
        "mujoco" => {
            let factory = crate::backends::mujoco();
            let params = episode_params(&factory, ep)?;
            let mut env = factory.make_env(&ep.family, &params)?;
            check_model(ep, &env)?;
            let mut renderer =
                Renderer::new(env.physics(), opts.width, opts.height, camera(&ep.family))
                    .map_err(render_err)?;
            record(
                ep,
                &mut env,
                out,
                stem,
                opts,
                &captions(ep),
                |env: &ControlEnv<MujocoPhysics>| {
                    renderer
                        .render(env.physics())
                        .map(<[u8]>::to_vec)
                        .map_err(render_err)
                },
            )
        }
        "rapier" => {
            let factory = crate::backends::rapier();
            let params = episode_params(&factory, ep)?;
            let mut env = factory.make_env(&ep.family, &params)?;
            check_model(ep, &env)?;
            // The drawn floor is checkered: it shows motion without marks.
            let view = CameraView {
                floor_marks: None,
                ..camera(&ep.family)
            };
            let mut draw = rapier::RapierDrawing::new(env.physics(), opts, view)?;
            record(ep, &mut env, out, stem, opts, &captions(ep), |env| {
                draw.frame(env.physics())
            })
        }
        other => Err(RunnerError::Config(format!(
            "videos are drawn for the mujoco and rapier backends, not `{other}`"
        ))),
    }
}

/// The camera of a paper family: a side view following the torso, farther for the Ant, with
/// distance marks on the floor (the paper's models have a plain floor at height 0).
pub fn camera(family: &str) -> CameraView {
    let ant = family.starts_with("ant");
    let mut v = CameraView::side("torso", if ant { 5.0 } else { 4.0 });
    v.floor_marks = Some(0.0);
    if ant {
        v.elevation = -25.0;
    }
    v
}

fn render_err(e: mac_mujoco::render::RenderError) -> RunnerError {
    RunnerError::Config(format!("video: {e}"))
}

/// Refuses a replay on a robot that is not the one the episode ran.
fn check_model<P: Physics>(ep: &EpisodeResult, env: &ControlEnv<P>) -> RunnerResult<()> {
    let now = format!("{:016x}", env.physics().model_hash());
    if !ep.model_hash.is_empty() && now != ep.model_hash {
        return Err(RunnerError::Config(format!(
            "the robot of {} task {} compiles to model {now}, the episode ran on {}: the robot \
             files changed since the run, so the replay would show another robot",
            ep.family, ep.task, ep.model_hash
        )));
    }
    Ok(())
}

/// The two caption lines of a meta-test episode: environment, method and seed; the task.
pub fn captions(ep: &EpisodeResult) -> [String; 2] {
    [
        format!(
            "{}  {}  seed {}",
            crate::paper::title(&ep.family),
            ep.method.label(),
            ep.seed
        ),
        format!("task {}: {}", ep.task, ep.task_name),
    ]
}

/// Replays `ep` in `env`, drawing every `opts.every`-th step with `draw`, captioning it with
/// `caption` and the step's reward, and writing the MP4 and the contact sheet.
pub fn record<E: Environment>(
    ep: &EpisodeResult,
    env: &mut E,
    out: &Path,
    stem: &str,
    opts: &VideoOptions,
    caption: &[String; 2],
    mut draw: impl FnMut(&E) -> RunnerResult<Vec<u8>>,
) -> RunnerResult<VideoFiles> {
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let n = ep.rewards.len();
    let every = opts.every.max(1);
    let is_drawn = |t: usize| t % every == every - 1 || t + 1 == n;
    let drawn: Vec<usize> = (0..n).filter(|&t| is_drawn(t)).collect();
    let keep = sheet_steps(&drawn, opts.sheet_frames);
    let fps = 1.0 / (env.control_dt() * every as f64);
    let mp4 = out.join(format!("{stem}.mp4"));
    let mut encoder = if opts.mp4 {
        Some(Encoder::start(&mp4, opts.width, opts.height, fps)?)
    } else {
        // An MP4 of an earlier drawing would sit beside this sheet as if it were its video.
        std::fs::remove_file(&mp4).ok();
        None
    };
    let resets: std::collections::BTreeSet<usize> = ep.resets.iter().copied().collect();
    let mut sheet = Vec::new();
    let mut total = 0.0;
    let mut frames = 0;
    let rewards = replay(ep, env, |t, r, env| {
        total += r;
        if !is_drawn(t) {
            return Ok(());
        }
        let mut rgb = draw(env)?;
        let mut status = format!("step {}/{n}  reward {r:+.2}  total {total:.0}", t + 1);
        if resets.contains(&t) {
            status.push_str("  reset");
        }
        text::caption(
            &mut rgb,
            opts.width,
            opts.height,
            &[&caption[0], &caption[1], &status],
        );
        if let Some(enc) = encoder.as_mut() {
            enc.frame(&rgb)?;
        }
        if keep.contains(&t) {
            sheet.push(rgb);
        }
        frames += 1;
        Ok(())
    })?;
    if let Some(enc) = encoder.take() {
        enc.finish()?;
    }
    if let Some(t) = (0..n).find(|&t| rewards[t].to_bits() != ep.rewards[t].to_bits()) {
        return Err(RunnerError::Config(format!(
            "the replay of {} {} task {} seed {} earned {} at step {t}, the episode {}: the \
             engine, its build or the robot's options differ from the recording's, so the video would show another episode",
            ep.family,
            ep.method.as_str(),
            ep.task,
            ep.seed,
            rewards[t],
            ep.rewards[t]
        )));
    }
    let sheet_path = out.join(format!("{stem}.png"));
    write_sheet(
        &sheet_path,
        &sheet,
        opts.width,
        opts.height,
        opts.sheet_columns.max(1),
    )?;
    Ok(VideoFiles {
        mp4: opts.mp4.then_some(mp4),
        sheet: sheet_path,
        frames,
        steps: n,
        total,
    })
}

/// `k` evenly spaced entries of `drawn`, first and last included.
fn sheet_steps(drawn: &[usize], k: usize) -> std::collections::BTreeSet<usize> {
    let n = drawn.len();
    if n == 0 || k == 0 {
        return Default::default();
    }
    let k = k.min(n);
    (0..k)
        .map(|i| drawn[if k == 1 { 0 } else { i * (n - 1) / (k - 1) }])
        .collect()
}

fn io_err(path: &Path, e: std::io::Error) -> RunnerError {
    RunnerError::Config(format!("{}: {e}", path.display()))
}

/// Whether `ffmpeg` runs here.
pub fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// An `ffmpeg` process reading raw RGB frames on its standard input into an H.264 MP4.
struct Encoder {
    child: Child,
    path: PathBuf,
}

impl Encoder {
    fn start(path: &Path, width: usize, height: usize, fps: f64) -> RunnerResult<Self> {
        if !ffmpeg_available() {
            return Err(RunnerError::Config(
                "video: ffmpeg is not installed (Debian: apt-get install ffmpeg, or `bash \
                 scripts/setup-video.sh`); --no-mp4 writes the contact sheet alone"
                    .into(),
            ));
        }
        let child = Command::new("ffmpeg")
            .args([
                "-loglevel",
                "error",
                "-y",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
            ])
            .args(["-s", &format!("{width}x{height}")])
            .args(["-framerate", &format!("{fps}")])
            .args(["-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
            .args([
                "-preset",
                "veryfast",
                "-crf",
                "23",
                "-movflags",
                "+faststart",
            ])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| RunnerError::Config(format!("video: starting ffmpeg: {e}")))?;
        Ok(Self {
            child,
            path: path.to_path_buf(),
        })
    }

    fn frame(&mut self, rgb: &[u8]) -> RunnerResult<()> {
        let stdin = self
            .child
            .stdin
            .as_mut()
            .ok_or_else(|| RunnerError::Config("video: ffmpeg's input is closed".into()))?;
        stdin
            .write_all(rgb)
            .map_err(|e| RunnerError::Config(format!("video: ffmpeg stopped reading: {e}")))
    }

    fn finish(mut self) -> RunnerResult<()> {
        drop(self.child.stdin.take());
        let out = self
            .child
            .wait_with_output()
            .map_err(|e| RunnerError::Config(format!("video: waiting for ffmpeg: {e}")))?;
        if !out.status.success() {
            return Err(RunnerError::Config(format!(
                "video: ffmpeg failed writing {}: {}",
                self.path.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        Ok(())
    }
}

/// Writes `frames` (each `width × height` RGB) at half size into a grid of `columns`.
fn write_sheet(
    path: &Path,
    frames: &[Vec<u8>],
    width: usize,
    height: usize,
    columns: usize,
) -> RunnerResult<()> {
    let (tw, th) = (width / 2, height / 2);
    let cols = columns.min(frames.len()).max(1);
    let rows = frames.len().div_ceil(cols).max(1);
    let (sw, sh) = (cols * tw, rows * th);
    let mut sheet = vec![255u8; sw * sh * 3];
    for (i, f) in frames.iter().enumerate() {
        let (ox, oy) = ((i % cols) * tw, (i / cols) * th);
        for y in 0..th {
            for x in 0..tw {
                for c in 0..3 {
                    // The mean of the 2 × 2 block: a box filter keeps the caption legible.
                    let at = |dx: usize, dy: usize| {
                        u32::from(f[((2 * y + dy) * width + 2 * x + dx) * 3 + c])
                    };
                    let v = (at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1) + 2) / 4;
                    sheet[((oy + y) * sw + ox + x) * 3 + c] = v as u8;
                }
            }
        }
    }
    let file = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), sw as u32, sh as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let png_err = |e: png::EncodingError| RunnerError::Config(format!("{}: {e}", path.display()));
    enc.write_header()
        .and_then(|mut w| w.write_image_data(&sheet))
        .map_err(png_err)
}

/// A file stem naming an episode: `<family>-<method>-task<T>-seed<S>`.
pub fn stem(ep: &EpisodeResult) -> String {
    format!(
        "{}-{}-task{}-seed{}",
        ep.family,
        ep.method.as_str(),
        ep.task,
        ep.seed
    )
}
