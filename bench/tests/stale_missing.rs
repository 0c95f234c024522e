//! A run that finishes after `mac-bench report` listed what it lacked is complete: the stale
//! `missing.txt` goes, and the run can be published.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::process::{Command, Stdio};

const EXE: &str = env!("CARGO_BIN_EXE_mac-bench");

fn mac_bench(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    Command::new(EXE)
        .args(args)
        .arg(dir)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .output()
        .unwrap()
}

#[test]
fn finishing_a_run_clears_its_missing_list() {
    let base = tempfile::tempdir().unwrap();
    let out = base.path().join("run");
    let o = mac_bench(
        &[
            "--preset", "toy", "--quiet", "--stage", "data", "--family", "toy", "--out",
        ],
        &out,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mac_bench(&["report"], &out);
    assert_eq!(o.status.code(), Some(2), "an unfinished folder");
    assert!(out.join("missing.txt").is_file());
    let results = base.path().join("results");
    let publish = |o: &std::path::Path| {
        Command::new(EXE)
            .args(["publish", "--as", "toy", "--results"])
            .arg(&results)
            .arg(o)
            .stderr(Stdio::piped())
            .output()
            .unwrap()
    };
    assert!(
        !publish(&out).status.success(),
        "incomplete runs are not published"
    );
    let o = mac_bench(&["--preset", "toy", "--quiet", "--out"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !out.join("missing.txt").exists(),
        "the finished run's list is gone"
    );
    let p = publish(&out);
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    assert!(results.join("toy/test/toy/table.json").is_file());
}
