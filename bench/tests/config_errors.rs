//! Configuration mistakes give errors that name the field, the family or the file.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use mac_bench::{ConfigLoader, Provenance, Run, RunConfig, Silent, ToyFactory, run};

fn parse_err(text: &str) -> String {
    RunConfig::from_toml(text, "preset.toml")
        .unwrap_err()
        .to_string()
}

fn contains_all(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{p}` not in: {msg}");
    }
}

#[test]
fn unknown_fields_are_named() {
    contains_all(
        &parse_err("[reptile]\niteration = 3"),
        &["preset.toml", "unknown field", "iteration"],
    );
    contains_all(
        &parse_err("[telemetry]\nx = 1"),
        &["preset.toml", "telemetry"],
    );
    contains_all(
        &parse_err("[overrides.toy.mac]\nhorizn = 3"),
        &["overrides.toy", "horizn"],
    );
    contains_all(&parse_err("families = \"toy\""), &["families"]);
    contains_all(&parse_err("[test]\nmethods = [\"pets\"]"), &["pets"]);
    contains_all(&parse_err("[reptile\n"), &["preset.toml"]);
}

#[test]
fn impossible_values_are_named() {
    contains_all(
        &parse_err("[mac]\npopulation = 10\nelites = 20"),
        &["mac.elites", "10", "20"],
    );
    contains_all(
        &parse_err("[test]\nsteps_per_task = 0"),
        &["test.steps_per_task"],
    );
    contains_all(&parse_err("[test]\nseeds = 0"), &["test.seeds"]);
    contains_all(&parse_err("[data]\nrollouts = 0"), &["data.rollouts"]);
    contains_all(&parse_err("[data]\nhold = 0"), &["data.hold"]);
    contains_all(&parse_err("[model]\nhidden = [64, 0]"), &["model.hidden"]);
    contains_all(
        &parse_err("[model]\nembedding_dim = 0"),
        &["model.embedding_dim"],
    );
    contains_all(
        &parse_err("[model.adapt]\nsteps = 3"),
        &["model.adapt", "[adapt]"],
    );
    contains_all(&parse_err("[rmpc]\nhorizon = 0"), &["rmpc.horizon"]);
    contains_all(
        &parse_err("[test]\nmethods = [\"mac\", \"mac\"]"),
        &["test.methods", "twice"],
    );
    contains_all(&parse_err("families = []"), &["families"]);
    contains_all(
        &parse_err("[fmpc]\npopulation = 10\n[fmpc.cem]\nelites = 20"),
        &["fmpc.cem.elites", "10", "20"],
    );
    contains_all(
        &parse_err("[rmpc.cem]\niterations = 0"),
        &["rmpc.cem.iterations"],
    );
    contains_all(&parse_err("[fmpc.cem]\nalpha = 1.0"), &["fmpc.cem.alpha"]);
    contains_all(
        &parse_err("[aggregate]\nrounds = 2\nrepeat = 0"),
        &["aggregate.repeat"],
    );
    contains_all(
        &parse_err("[fmpc.cem]\nelite = 3"),
        &["unknown field", "elite"],
    );
    // Overrides are checked too, and the family is named.
    contains_all(
        &parse_err("[overrides.ant_gravity.fmpc]\npopulation = 0"),
        &["ant_gravity", "fmpc.population"],
    );
}

#[test]
fn bad_assignments_are_errors() {
    let mut l = ConfigLoader::new();
    assert!(l.set("reptile.iterations").is_err());
    l.set("reptile.iterations=\"many\"").unwrap();
    contains_all(&l.build().unwrap_err().to_string(), &["iterations"]);
    let mut l = ConfigLoader::new();
    l.set("reptile.iterations=3").unwrap();
    contains_all(
        &l.set("reptile.iterations.x=1").unwrap_err().to_string(),
        &["reptile.iterations", "not a table"],
    );
}

fn run_err(text: &str) -> String {
    let cfg = RunConfig::from_toml(text, "preset.toml").unwrap();
    let out = std::env::temp_dir().join(format!("mac-rl-config-{}", std::process::id()));
    let err = run(&Run {
        config: &cfg,
        factory: &ToyFactory,
        out_dir: out.clone(),
        cache_dir: None,
        observer: &Silent,
        provenance: Provenance::default(),
    })
    .unwrap_err()
    .to_string();
    std::fs::remove_dir_all(&out).ok();
    err
}

#[test]
fn unknown_family_backend_and_task_are_named() {
    contains_all(
        &run_err("backend = \"toy\"\nfamilies = [\"walker\"]"),
        &["walker", "toy"],
    );
    contains_all(
        &run_err("backend = \"mujoco\"\nfamilies = [\"toy\"]"),
        &["backend", "mujoco", "toy"],
    );
    contains_all(
        &run_err("backend = \"toy\"\nfamilies = [\"toy\"]\n[test]\ntasks = [7]"),
        &["test.tasks", "7"],
    );
    contains_all(
        &run_err("backend = \"toy\"\nfamilies = [\"toy\"]\n[adapt]\ndefault_task = 99"),
        &["adapt.default_task", "99"],
    );
}
