//! The runner on the MuJoCo backend at a tiny scale: HalfCheetah-disabled and Ant-disabled
//! through every stage (SAC reference included), with a model hash per perturbed robot and the
//! Ant's upside-down / rolling count.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::collections::BTreeSet;

use mac_bench::{Provenance, Run, RunConfig, Silent, backends, run};

const TINY: &str = r#"
backend = "mujoco"
families = ["half_cheetah_disabled", "ant_disabled"]
[data]
rollouts = 2
rollout_len = 50
[model]
hidden = [16, 16]
embedding_dim = 2
[reptile]
iterations = 10
inner_steps = 2
[adapt]
window = 4
steps = 1
[rmpc]
population = 16
horizon = 2
[fmpc]
population = 16
horizon = 2
[mac]
population = 16
horizon = 2
elites = 4
[mac_paper]
population = 16
horizon = 2
elites = 4
[reference]
steps = 120
eval_episodes = 1
eval_max_steps = 20
[reference.sac]
hidden = [16, 16]
batch_size = 16
warmup_steps = 60
buffer_capacity = 200
[test]
steps_per_task = 8
seeds = 1
"#;

#[test]
fn the_pipeline_runs_on_mujoco_robots() {
    let cfg = RunConfig::from_toml(TINY, "tiny").unwrap();
    let factory = backends::mujoco();
    let out = std::env::temp_dir().join(format!("mac-rl-runner-mujoco-{}", std::process::id()));
    std::fs::remove_dir_all(&out).ok();
    let s = run(&Run {
        config: &cfg,
        factory: &factory,
        out_dir: out.clone(),
        cache_dir: None,
        observer: &Silent,
        provenance: Provenance::default(),
    })
    .unwrap();
    // 2 test tasks (HalfCheetah) + 1 (Ant), 4 methods, 1 seed.
    assert_eq!(s.episodes_computed, 12);
    let md = &s.table_markdown;
    assert!(
        md.contains("| HalfCheetah-disabled | 2 | 16 (paper 5000) |"),
        "{md}"
    );
    assert!(md.contains("| Ant-disabled | 1 | 8 (paper 2500) |"), "{md}");
    assert!(md.contains("upside down or rolling"), "{md}");
    assert!(
        md.contains("MAC (paper) ≥ FMPC"),
        "both MAC columns get the ordering: {md}"
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["backend_versions"][0][1], "3.17.0");
    for fam in manifest["families"].as_array().unwrap() {
        // Every perturbed robot compiles to a different model.
        let hashes: BTreeSet<&str> = fam["train"]
            .as_array()
            .unwrap()
            .iter()
            .chain(fam["test"].as_array().unwrap())
            .map(|t| t["model_hash"].as_str().unwrap())
            .collect();
        let n = fam["train"].as_array().unwrap().len() + fam["test"].as_array().unwrap().len();
        assert_eq!(hashes.len(), n, "{}", fam["name"]);
    }
    let ant = std::fs::read_to_string(out.join("rewards/ant_disabled.csv")).unwrap();
    let up_z: f64 = ant
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(9)
        .unwrap()
        .parse()
        .unwrap();
    assert!(up_z > 0.5, "the Ant starts upright: up_z = {up_z}");
    std::fs::remove_dir_all(&out).ok();
}
