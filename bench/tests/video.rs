//! Episode videos: a recorded episode replays to the bit on both engines, and is drawn into an
//! MP4 and a contact sheet. Drawing needs headless EGL (Mesa) and ffmpeg, installed by
//! `scripts/setup-video.sh`; without them the drawing tests are skipped, except under `CI=true`,
//! where they must run. The replays need neither.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

use mac_bench::video::urdf::{UrdfSource, render_urdf};
use mac_bench::video::{FoundEpisode, VideoOptions, ffmpeg_available, render_episode};
use mac_bench::{EnvFactory, EpisodeResult, EpisodeSpec, Method, backends, replay};
use mac_rapier::CustomRobot;
use mac_rl::env::Environment;
use mac_rl::policy::FnPolicy;

/// `steps` control steps of a state-feedback controller (no randomness: the same states give
/// the same actions) on task `task` of `family`, recorded as a meta-test would.
fn episode(factory: &dyn EnvFactory, family: &str, task: usize, steps: usize) -> EpisodeResult {
    let spec_family = factory.family(family).unwrap();
    let t = &spec_family.family.test[task];
    let built = factory.make(family, &t.params).unwrap();
    let (n_obs, n_act) = (built.env.observation_dim(), built.env.action_dim());
    let policy = FnPolicy::new(n_obs, n_act, move |o: &[f64]| {
        (0..n_act)
            .map(|i| (3.0 * o[(5 * i + 2) % n_obs] + 0.5 * o[(7 * i + 1) % n_obs]).tanh())
            .collect()
    });
    let spec = EpisodeSpec {
        family,
        method: Method::Reference,
        task: (task, &t.name),
        seed: 4,
        planner_seed: 0,
        steps,
        window: 16,
    };
    mac_bench::run_reference_episode(&spec, built, factory, &policy, |_, _| {}).unwrap()
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn episodes_replay_to_the_bit_on_both_engines_and_only_on_their_task() {
    let mujoco = backends::mujoco();
    let rapier = backends::rapier();
    for (factory, name, env_of) in [
        (
            &mujoco as &dyn EnvFactory,
            "mujoco",
            Box::new(|f: &str, p: &_| -> Box<dyn Environment> {
                Box::new(backends::mujoco().make_env(f, p).unwrap())
            }) as Box<dyn Fn(&str, &_) -> Box<dyn Environment>>,
        ),
        (
            &rapier,
            "rapier",
            Box::new(|f: &str, p: &_| -> Box<dyn Environment> {
                Box::new(backends::rapier().make_env(f, p).unwrap())
            }),
        ),
    ] {
        let family = "half_cheetah_disabled";
        let ep = episode(factory, family, 1, 120);
        assert_eq!(ep.actions.len(), 120, "{name}");
        let params = mac_bench::video::episode_params(factory, &ep).unwrap();
        let mut env = env_of(family, &params);
        let rewards = replay(&ep, env.as_mut(), |_, _, _| Ok(())).unwrap();
        assert!(same_bits(&rewards, &ep.rewards), "{name}: replay differs");
        // On another task (another blocked joint) the same actions earn other rewards.
        let other = &factory.family(family).unwrap().family.test[0].params;
        let mut env = env_of(family, other);
        let moved = replay(&ep, env.as_mut(), |_, _, _| Ok(())).unwrap();
        assert!(
            !same_bits(&moved, &ep.rewards),
            "{name}: the task made no difference"
        );
    }
}

/// Whether drawing can run here; panics under `CI=true` when it cannot.
fn can_draw() -> bool {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let egl = std::path::Path::new("/usr/share/glvnd/egl_vendor.d/50_mesa.json").is_file();
    let ok = egl && ffmpeg_available();
    if !ok {
        assert!(
            !ci,
            "CI=true: EGL (Mesa) and ffmpeg must be installed (scripts/setup-video.sh)"
        );
        eprintln!("skipped: no EGL (Mesa) or no ffmpeg (bash scripts/setup-video.sh)");
    }
    ok
}

/// Width, height and the number of distinct colours of a PNG.
fn png_stats(path: &Path) -> (u32, u32, usize) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let colours: std::collections::HashSet<&[u8]> = buf[..info.buffer_size()].chunks(3).collect();
    (info.width, info.height, colours.len())
}

/// Frames in an MP4, as ffprobe counts them.
fn mp4_frames(path: &Path) -> usize {
    let out = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_frames"])
        .args(["-show_entries", "stream=nb_read_frames", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
}

#[test]
fn an_episode_of_each_engine_is_drawn_into_an_mp4_and_a_contact_sheet() {
    if !can_draw() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let opts = VideoOptions {
        width: 320,
        height: 180,
        sheet_frames: 6,
        sheet_columns: 3,
        ..VideoOptions::default()
    };
    for (factory, backend) in [
        (&backends::mujoco() as &dyn EnvFactory, "mujoco"),
        (&backends::rapier(), "rapier"),
    ] {
        let ep = episode(factory, "half_cheetah_disabled", 0, 30);
        let found = FoundEpisode {
            path: dir.path().join("episode.json"),
            episode: ep.clone(),
            backend: backend.into(),
        };
        let files = render_episode(&found, dir.path(), backend, &opts).unwrap();
        assert_eq!((files.frames, files.steps), (30, 30), "{backend}");
        assert_eq!(files.total, ep.total(), "{backend}");
        let (w, h, colours) = png_stats(&files.sheet);
        assert_eq!(
            (w, h),
            (3 * 160, 2 * 90),
            "{backend}: 6 half-size frames in 3 columns"
        );
        // A drawn robot on a floor has shading: far more than a blank frame's few colours.
        assert!(
            colours > 200,
            "{backend}: {colours} colours on the contact sheet"
        );
        assert_eq!(mp4_frames(files.mp4.as_ref().unwrap()), 30, "{backend}");
    }

    // A user's URDF robot: seeded random controls, drawn the same way.
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/urdf/two_link_arm.urdf");
    let source = UrdfSource::Random { steps: 20, seed: 3 };
    let files = render_urdf(
        &urdf,
        &CustomRobot::default(),
        &source,
        dir.path(),
        "arm",
        &opts,
    )
    .unwrap();
    assert_eq!(files.frames, 20);
    let (_, _, colours) = png_stats(&files.sheet);
    assert!(colours > 200, "arm: {colours} colours");

    // The run's page shows the drawings: each sheet inline, each MP4 beside it.
    std::fs::write(dir.path().join("table.md"), "# Table I\n").unwrap();
    std::fs::write(
        dir.path().join("manifest.json"),
        r#"{"outputs": [], "families": [{"title": "HalfCheetah-disabled"}]}"#,
    )
    .unwrap();
    let videos = dir.path().join("videos");
    std::fs::create_dir_all(&videos).unwrap();
    for b in ["mujoco", "rapier"] {
        for ext in ["png", "mp4"] {
            std::fs::rename(
                dir.path().join(format!("{b}.{ext}")),
                videos.join(format!("{b}.{ext}")),
            )
            .unwrap();
        }
    }
    mac_bench::report::write_page(dir.path()).unwrap();
    let page = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert_eq!(page.matches("src=\"data:image/png;base64,").count(), 2);
    assert!(
        page.contains("src=\"videos/mujoco.mp4\"") && page.contains("src=\"videos/rapier.mp4\"")
    );

    // An episode whose recorded rewards the engine does not earn again is refused.
    let mut ep = episode(&backends::mujoco(), "half_cheetah_disabled", 0, 10);
    ep.rewards[7] += 1.0;
    let found = FoundEpisode {
        path: dir.path().join("episode.json"),
        episode: ep,
        backend: "mujoco".into(),
    };
    let no_mp4 = VideoOptions { mp4: false, ..opts };
    let err = render_episode(&found, dir.path(), "bad", &no_mp4).unwrap_err();
    assert!(err.to_string().contains("at step 7"), "{err}");
}
