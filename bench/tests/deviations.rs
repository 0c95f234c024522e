//! Every field in which a shipped preset differs from the authors' settings has a reason in
//! `presets/reasons.toml`, so the deviations page generated from them cannot go stale.

use std::path::Path;

use mac_bench::RunConfig;
use mac_bench::deviations::{Reasons, deviations};

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn preset(name: &str) -> RunConfig {
    let path = root().join(format!("presets/{name}.toml"));
    let text = std::fs::read_to_string(&path).expect("shipped preset");
    RunConfig::from_toml(&text, name).expect("valid preset")
}

#[test]
fn every_deviation_of_a_shipped_preset_has_a_reason() {
    let text = std::fs::read_to_string(root().join("presets/reasons.toml")).expect("reasons");
    let reasons = Reasons::from_toml(&text, "reasons.toml").expect("valid reasons");
    let paper = preset("paper");
    for name in ["quick", "cpu"] {
        let rows = deviations(name, &preset(name), &paper, &reasons).expect("resolves");
        assert!(
            !rows.is_empty(),
            "{name} should differ from the paper somewhere"
        );
        let missing: Vec<String> = rows
            .iter()
            .filter(|r| r.reason.is_none())
            .map(|r| format!("{} ({})", r.field, r.families.join(", ")))
            .collect();
        assert!(missing.is_empty(), "{name}: no reason for {missing:?}");
    }
}
