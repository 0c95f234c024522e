//! The pages with generated blocks (README's headline, docs/results.md, docs/deviations.md,
//! docs/analysis/quick-preset.md, docs/performance.md, the URDF corpus of
//! backends/rapier/README.md, docs/analysis/beyond.md)
//! are what `mac-bench docs` renders from `results/` and the presets: no figure is typed.

use std::path::Path;

#[test]
fn the_committed_pages_are_the_generated_ones() {
    let repo = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let pages = mac_bench::results::generated_pages(repo).expect("pages render");
    assert_eq!(pages.len(), 9);
    let stale: Vec<String> = pages
        .iter()
        .filter(|(rel, text)| {
            std::fs::read_to_string(repo.join(rel)).ok().as_deref() != Some(text.as_str())
        })
        .map(|(rel, _)| rel.display().to_string())
        .collect();
    assert!(
        stale.is_empty(),
        "out of date: {stale:?}; run `cargo run --release -p mac-bench -- docs` and commit"
    );
}
