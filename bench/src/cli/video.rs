//! `mac-bench video`: finished meta-test episodes replayed and drawn, an MP4 and a contact sheet
//! each.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use mac_bench::Method;
use mac_bench::video::{VideoOptions, find_episode, render_episode, stem};

/// Arguments of `mac-bench video`.
#[derive(Debug, Args)]
pub struct VideoArgs {
    /// The finished run folder (its `manifest.json` names the meta-test stages).
    dir: PathBuf,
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
    /// Output folder. Default `<dir>/videos`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Find the episodes and check that they can be replayed (actions recorded), then exit
    /// without drawing.
    #[arg(long)]
    check: bool,
}

/// `mac-bench video`.
pub fn cmd_video(args: &VideoArgs) -> Result<()> {
    let manifest_path = args.dir.join("manifest.json");
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&manifest_path)
            .with_context(|| format!("reading {}", manifest_path.display()))?,
    )
    .with_context(|| format!("parsing {}", manifest_path.display()))?;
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
            .filter(|m| {
                manifest["stages"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .any(|s| {
                        s["family"] == family.as_str()
                            && s["stage"] == format!("meta-test {}", m.as_str()).as_str()
                    })
            })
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
            args.dir.display()
        );
    }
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
    let out = args.out.clone().unwrap_or_else(|| args.dir.join("videos"));
    for m in methods {
        let found = find_episode(
            &args.dir,
            args.cache.as_deref(),
            &family,
            m,
            args.task,
            args.seed,
        )?;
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
        let files = render_episode(&found, &out, &stem(ep), &opts)?;
        println!(
            "{} {} task {} seed {}: {} frames, total {:.1} (the recorded rewards, to the bit), \
             {:.1} s → {}{}",
            family,
            m.label(),
            ep.task,
            ep.seed,
            files.frames,
            files.total,
            start.elapsed().as_secs_f64(),
            files.sheet.display(),
            files
                .mp4
                .as_ref()
                .map(|p| format!(", {}", p.display()))
                .unwrap_or_default()
        );
    }
    Ok(())
}
