//! `--split validation` runs the test tasks under seeds the test split never uses, into
//! `<out>/validation/`, and reuses the test run's data and models from `<out>/cache`.

use std::path::Path;
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_mac-bench");

/// Runs the toy preset, small, into `out` with extra arguments.
fn toy(out: &Path, extra: &[&str]) {
    let status = Command::new(EXE)
        .args(["--preset", "toy", "--quiet", "--out"])
        .arg(out)
        .args(["--set", "test.seeds=2", "--set", "test.steps_per_task=40"])
        .args(extra)
        .status()
        .expect("mac-bench starts");
    assert!(status.success(), "mac-bench {extra:?} failed");
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON")
}

#[test]
fn the_validation_split_has_its_own_seeds_and_folder_and_reuses_the_models() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("run");
    toy(&out, &[]);
    toy(&out, &["--split", "validation"]);
    let test = json(&out.join("table.json"));
    let val = json(&out.join("validation/table.json"));

    let stages = val["stages"].as_array().expect("stages");
    for s in stages {
        let stage = s["stage"].as_str().unwrap_or_default();
        let status = s["status"].as_str().unwrap_or_default();
        if stage.starts_with("meta-test") {
            assert_eq!(status, "computed", "{stage}: validation episodes are new");
        } else {
            assert_ne!(status, "computed", "{stage}: shared with the test run");
        }
    }
    let manifest = json(&out.join("validation/manifest.json"));
    let seeds: Vec<u64> = manifest["families"][0]["seeds"]["env"]
        .as_array()
        .expect("env seeds")
        .iter()
        .filter_map(serde_json::Value::as_u64)
        .collect();
    assert_eq!(seeds, vec![1 << 32, (1 << 32) + 1]);
    let totals = |t: &serde_json::Value| -> Vec<f64> {
        t["rows"][0]["methods"]
            .as_array()
            .expect("methods")
            .iter()
            .filter_map(|m| m["total"].as_f64())
            .collect()
    };
    assert_ne!(totals(&test), totals(&val), "other seeds, other episodes");
    let md = std::fs::read_to_string(out.join("validation/table.md")).expect("table.md");
    assert!(
        md.contains("validation split"),
        "the report says which split: {md}"
    );
    // The test run's own report is untouched by the validation run.
    assert!(
        !std::fs::read_to_string(out.join("table.md"))
            .expect("table.md")
            .contains("validation split")
    );
}
