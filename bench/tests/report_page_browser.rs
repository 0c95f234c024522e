//! A run's `index.html` as a browser draws it: headless Chromium (Debian's
//! `chromium-headless-shell`, installed by `scripts/setup-chromium.sh`) loads the page of a toy
//! run from disk, takes a screenshot, and the pixels show the table and the plots drawn. Without
//! a browser the test is skipped, except under `CI=true`, where it must run.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const EXE: &str = env!("CARGO_BIN_EXE_mac-bench");

/// The first headless browser on the PATH.
fn browser() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    ["chromium-headless-shell", "chromium"]
        .iter()
        .find_map(|b| {
            std::env::split_paths(&path)
                .map(|d| d.join(b))
                .find(|p| p.is_file())
        })
}

/// Runs the browser headless on `page` with `args` (a screenshot or a DOM dump).
fn chromium(browser: &Path, page: &Path, args: &[&str]) -> std::process::Output {
    Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1200,4000",
        ])
        .args(args)
        .arg(format!("file://{}", page.display()))
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// Count of pixels of `png` equal to `rgb`, and the share of pixels that are not white.
fn pixels(png: &Path, rgbs: &[[u8; 3]]) -> (Vec<usize>, f64) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{:?}", info.color_type);
    let mut counts = vec![0; rgbs.len()];
    let (mut inked, mut all) = (0usize, 0usize);
    for px in buf[..info.buffer_size()].chunks(channels) {
        all += 1;
        if px[..3] != [255, 255, 255] {
            inked += 1;
        }
        for (c, rgb) in counts.iter_mut().zip(rgbs) {
            if px[..3] == rgb[..] {
                *c += 1;
            }
        }
    }
    (counts, inked as f64 / all.max(1) as f64)
}

#[test]
fn the_report_page_draws_its_table_and_plots_in_a_browser() {
    let Some(browser) = browser() else {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "no headless browser under CI=true (scripts/setup-chromium.sh installs one)"
        );
        eprintln!("skipped: no headless browser (bash scripts/setup-chromium.sh)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = Command::new(EXE)
        .args(["--preset", "toy", "--quiet", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = out.join("index.html");
    // The document as the browser built it: the table and the inline plots, no images to fetch.
    let dom = chromium(&browser, &page, &["--dump-dom"]);
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(dom.contains("<table>") && dom.contains("<svg"), "{dom}");
    assert!(
        !dom.contains("<img"),
        "an image the page would have to fetch"
    );
    let shot = dir.path().join("page.png");
    let s = chromium(
        &browser,
        &page,
        &[&format!("--screenshot={}", shot.display())],
    );
    assert!(shot.is_file(), "{}", String::from_utf8_lossy(&s.stderr));
    // The table's header cells (#eee), MAC's bars and points (#2ca02c) and RMPC's (#1f77b4).
    let (counts, inked) = pixels(
        &shot,
        &[[0xee, 0xee, 0xee], [0x2c, 0xa0, 0x2c], [0x1f, 0x77, 0xb4]],
    );
    assert!(inked > 0.02, "a blank page: {inked:.4} of the pixels drawn");
    assert!(counts[0] > 2_000, "no table header drawn: {counts:?}");
    assert!(
        counts[1] > 2_000 && counts[2] > 2_000,
        "no plot drawn: {counts:?}"
    );
}
