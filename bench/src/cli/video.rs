//! `mac-bench video`: finished meta-test episodes replayed and drawn, an MP4 and a contact sheet
//! each.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use mac_bench::Method;
use mac_bench::video::urdf::{UrdfEpisode, UrdfSource, render_urdf};
use mac_bench::video::{
    VideoOptions, find_episode, metatest_key, render_episode, run_manifest, stem,
};
use mac_rapier::CustomRobot;

/// Arguments of `mac-bench video`.
#[derive(Debug, Args)]
pub struct VideoArgs {
    /// The finished run folder (its `manifest.json` names the meta-test stages).
    #[arg(required_unless_present = "urdf")]
    dir: Option<PathBuf>,
    /// Draw a URDF robot on Rapier instead of a run's episode: `--episode` replays an episode
    /// `custom_urdf --save-episodes` saved, otherwise `--steps` seeded random controls.
    #[arg(long, conflicts_with = "dir")]
    urdf: Option<PathBuf>,
    /// With --urdf: the episode file to replay (load the robot with the flags `custom_urdf`
    /// was given; the replay checks its rewards to the bit).
    #[arg(long, requires = "urdf")]
    episode: Option<PathBuf>,
    /// With --urdf: the root moves freely (as `custom_urdf --floating`).
    #[arg(long, requires = "urdf")]
    floating: bool,
    /// With --urdf: height of the root at the start, metres.
    #[arg(long, requires = "urdf")]
    height: Option<f64>,
    /// With --urdf: folders of `package://` mesh URIs (comma-separated).
    #[arg(long, value_delimiter = ',', requires = "urdf")]
    package_path: Vec<PathBuf>,
    /// With --urdf: joints to actuate (comma-separated; default the URDF's).
    #[arg(long, value_delimiter = ',', requires = "urdf")]
    actuate: Vec<String>,
    /// With --urdf: torque or force per unit control (0: the URDF's effort limits).
    #[arg(long, default_value_t = 0.0, requires = "urdf")]
    gear: f64,
    /// With --urdf and no --episode: random-control steps.
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// Stage cache folder. Default `<dir>/cache` (a validation folder: its run's).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// The family. Default the run's first.
    #[arg(long)]
    family: Option<String>,
    /// Methods, comma-separated (`rmpc`, `fmpc`, `mac_paper`, `mac`, `reference`). Default
    /// every method the run meta-tested.
    #[arg(long, value_delimiter = ',')]
    method: Vec<String>,
    /// Test task (index). Default the first recorded.
    #[arg(long)]
    task: Option<usize>,
    /// Environment seed. Default the first recorded.
    #[arg(long)]
    seed: Option<u64>,
    /// Frame size, `WIDTHxHEIGHT` (at most 640x480 for the paper's models).
    #[arg(long, default_value = "640x360")]
    size: String,
    /// Draw every N-th control step (the video still plays in real time).
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Frames on the contact sheet.
    #[arg(long, default_value_t = 12)]
    frames: usize,
    /// Write the contact sheet only (no ffmpeg needed).
    #[arg(long)]
    no_mp4: bool,
    /// Output folder. Default `<dir>/videos` (with --urdf: `runs/videos`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Find the episodes and check that they can be replayed (actions recorded), then exit
    /// without drawing.
    #[arg(long)]
    check: bool,
}

/// `mac-bench video`.
pub fn cmd_video(args: &VideoArgs) -> Result<()> {
    let (width, height) = args
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .with_context(|| format!("--size {}: expected WIDTHxHEIGHT", args.size))?;
    let opts = VideoOptions {
        width,
        height,
        every: args.every.max(1),
        sheet_frames: args.frames,
        mp4: !args.no_mp4,
        ..VideoOptions::default()
    };
    match (&args.dir, &args.urdf) {
        (_, Some(urdf)) => urdf_video(args, urdf, &opts),
        (Some(dir), None) => run_videos(args, dir, &opts),
        (None, None) => bail!("give a run folder or --urdf FILE"),
    }
}

/// `mac-bench video --urdf FILE`.
fn urdf_video(args: &VideoArgs, urdf: &std::path::Path, opts: &VideoOptions) -> Result<()> {
    let robot = CustomRobot {
        floating: args.floating,
        height: args.height,
        package_paths: args.package_path.clone(),
        actuate: args.actuate.clone(),
        gear: args.gear,
    };
    let name = urdf.file_stem().and_then(|s| s.to_str()).unwrap_or("robot");
    let (source, stem) = match &args.episode {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let ep: UrdfEpisode = serde_json::from_str(&text)
                .with_context(|| format!("parsing {}", path.display()))?;
            let file = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("episode");
            (UrdfSource::Episode(ep), format!("{name}-{file}"))
        }
        None => {
            let seed = args.seed.unwrap_or(0);
            (
                UrdfSource::Random {
                    steps: args.steps,
                    seed,
                },
                format!("{name}-random-seed{seed}"),
            )
        }
    };
    if args.check {
        robot
            .load(urdf)
            .with_context(|| format!("loading {}", urdf.display()))?;
        println!("video ok: {} loads on Rapier", urdf.display());
        return Ok(());
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/videos"));
    let start = std::time::Instant::now();
    let files = render_urdf(urdf, &robot, &source, &out, &stem, opts)?;
    println!(
        "{}: {} frames, total {:.2}, {:.1} s → {}",
        urdf.display(),
        files.frames,
        files.total,
        start.elapsed().as_secs_f64(),
        files.listed()
    );
    Ok(())
}

/// `mac-bench video RUN_DIR`.
fn run_videos(args: &VideoArgs, dir: &std::path::Path, opts: &VideoOptions) -> Result<()> {
    let manifest = run_manifest(dir)?;
    let family = match &args.family {
        Some(f) => f.clone(),
        None => manifest["families"][0]["name"]
            .as_str()
            .context("the manifest lists no family")?
            .to_string(),
    };
    let methods: Vec<Method> = if args.method.is_empty() {
        Method::ALL
            .into_iter()
            .filter(|&m| metatest_key(&manifest, &family, m).is_some())
            .collect()
    } else {
        args.method
            .iter()
            .map(|m| m.parse::<Method>().map_err(anyhow::Error::from))
            .collect::<Result<_>>()?
    };
    if methods.is_empty() {
        bail!(
            "the run in {} meta-tested nothing on {family}",
            dir.display()
        );
    }
    let out = args.out.clone().unwrap_or_else(|| dir.join("videos"));
    for m in methods {
        let found = find_episode(dir, args.cache.as_deref(), &family, m, args.task, args.seed)?;
        let ep = &found.episode;
        if ep.actions.len() != ep.rewards.len() {
            bail!(
                "{}: recorded before episodes kept their actions; run the meta-test again to \
                 replay it",
                found.path.display()
            );
        }
        if args.check {
            println!(
                "video ok: {} ({} steps, {} backend)",
                found.path.display(),
                ep.rewards.len(),
                found.backend
            );
            continue;
        }
        let start = std::time::Instant::now();
        let files = render_episode(&found, &out, &stem(ep), opts)?;
        println!(
            "{} {} task {} seed {}: {} frames, total {:.1} (the recorded rewards, to the bit), \
             {:.1} s → {}",
            family,
            m.label(),
            ep.task,
            ep.seed,
            files.frames,
            files.total,
            start.elapsed().as_secs_f64(),
            files.listed()
        );
    }
    if !args.check && out == dir.join("videos") && dir.join("table.md").is_file() {
        mac_bench::report::write_page(dir)?;
        println!(
            "the run's page shows them: {}",
            dir.join("index.html").display()
        );
    }
    Ok(())
}
