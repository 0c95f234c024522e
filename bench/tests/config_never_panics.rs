//! The preset reader and `--set` never panic: arbitrary text, mutated shipped presets and
//! arbitrary assignments each give a configuration or a typed error that names what is wrong.

use std::path::Path;

use mac_bench::{ConfigLoader, RunnerError};
use proptest::prelude::*;

fn presets() -> Vec<String> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../presets"));
    ["quick", "cpu", "paper", "toy"]
        .iter()
        .map(|p| std::fs::read_to_string(dir.join(format!("{p}.toml"))).expect("preset"))
        .collect()
}

/// Builds `text` with `sets`, then resolves every family it names: each step either works or
/// says what is wrong in a configuration error.
fn load(text: &str, sets: &[String]) -> Result<(), String> {
    let check = |e: RunnerError| -> String {
        let msg = e.to_string();
        assert!(
            matches!(
                e,
                RunnerError::Config(_) | RunnerError::UnknownFamily { .. }
            ),
            "not a configuration error: {msg}"
        );
        assert!(msg.len() > "configuration: ".len(), "an empty message");
        msg
    };
    let mut loader = ConfigLoader::from_toml(text, "mutated.toml").map_err(check)?;
    for s in sets {
        loader.set(s).map_err(check)?;
    }
    let cfg = loader.build().map_err(check)?;
    for family in &cfg.families {
        cfg.resolve(family).map_err(check)?;
    }
    Ok(())
}

/// Values that break fields in different ways.
fn odd_value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("-1".to_string()),
        Just("0".to_string()),
        Just("1e308".to_string()),
        Just("nan".to_string()),
        Just("-inf".to_string()),
        Just("18446744073709551616".to_string()),
        Just("\"text\"".to_string()),
        Just("[]".to_string()),
        Just("[1, \"a\"]".to_string()),
        Just("{ a = 1 }".to_string()),
        Just("true".to_string()),
        Just("".to_string()),
        "[a-z0-9_.\\[\\]\"=-]{0,12}",
    ]
}

/// One edit of a preset's lines: replace a value, drop a line, duplicate a line, or rename a key.
fn mutate(text: &str, line: usize, kind: u8, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return value.to_string();
    }
    let i = line % lines.len();
    match kind % 4 {
        0 => {
            if let Some((k, _)) = lines[i].split_once('=') {
                lines[i] = format!("{k}= {value}");
            }
        }
        1 => {
            lines.remove(i);
        }
        2 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        _ => {
            if let Some((k, v)) = lines[i].split_once('=') {
                lines[i] = format!("{}x ={v}", k.trim_end());
            }
        }
    }
    lines.join("\n")
}

/// Key paths the presets use, for assignments that reach real fields.
const KEYS: [&str; 14] = [
    "reptile.iterations",
    "reptile.inner_lr",
    "model.hidden",
    "model.embedding_dim",
    "mac.population",
    "mac.elites",
    "mac.horizon",
    "fmpc.cem.iterations",
    "test.seeds",
    "test.split",
    "adapt.window",
    "data.rollouts",
    "overrides.half_cheetah_disabled.mac.horizon",
    "families",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_is_refused_or_read(text in "\\PC{0,200}") {
        let _ = load(&text, &[]);
    }

    #[test]
    fn mutated_presets_are_refused_or_read(
        preset in 0usize..4,
        edits in prop::collection::vec((0usize..400, 0u8..4, odd_value()), 1..4),
    ) {
        let mut text = presets()[preset].clone();
        for (line, kind, value) in &edits {
            text = mutate(&text, *line, *kind, value);
        }
        let _ = load(&text, &[]);
    }

    #[test]
    fn assignments_are_refused_or_applied(
        preset in 0usize..4,
        sets in prop::collection::vec(
            prop_oneof![
                (0usize..KEYS.len(), odd_value()).prop_map(|(k, v)| format!("{}={v}", KEYS[k])),
                "\\PC{0,40}",
            ],
            1..4,
        ),
    ) {
        let _ = load(&presets()[preset], &sets);
    }
}

#[test]
fn a_wrong_value_names_its_field() {
    let err = load(&presets()[0], &["mac.population=-1".to_string()]).expect_err("refused");
    assert!(err.contains("population"), "{err}");
    let err =
        load(&presets()[0], &["reptile.iterations=\"many\"".to_string()]).expect_err("refused");
    assert!(err.contains("iterations"), "{err}");
    let err = load("[mac]\npopulaton = 3\n", &[]).expect_err("refused");
    assert!(err.contains("populaton"), "{err}");
}
