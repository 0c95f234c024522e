//! Embedding identification on a MuJoCo family through the presets' own path: the quick preset's
//! HalfCheetah-disabled configuration (its embedding choice, window, model and adaptation,
//! shrunk only in data and REPTILE iterations) runs through the pipeline, and the ENN it
//! trains names the training task a window of random-action transitions comes from, far more
//! often than chance.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

use mac_bench::{ConfigLoader, EnvFactory, backends};
use mac_rl::model::{DynamicsModel, EmbeddingSelection, NeuralModel, Window};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const FAMILY: &str = "half_cheetah_disabled";

mod common;

#[test]
fn the_quick_presets_enn_identifies_the_training_tasks() {
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets/quick.toml");
    let mut l = ConfigLoader::from_file(&preset).unwrap();
    for set in [
        format!(r#"families=["{FAMILY}"]"#),
        "data.rollouts=12".into(),
        "data.rollout_len=200".into(),
        "reptile.iterations=400".into(),
        "test.steps_per_task=2".into(),
        "test.seeds=1".into(),
        r#"test.methods=["fmpc"]"#.into(),
        // Random-action data only, as the test was written for: the preset's policy data and
        // aggregation round would multiply its time.
        "policy_data.rollouts=0".into(),
        "aggregate.rounds=0".into(),
    ] {
        l.set(&set).unwrap();
    }
    let mut cfg = l.build().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    cfg.rebase_input_paths(|p| (!p.is_absolute()).then(|| root.join(p)));
    let fc = cfg.resolve(FAMILY).unwrap();
    assert_eq!(fc.adapt.selection, EmbeddingSelection::Argmax);
    let factory = backends::mujoco();
    let out = std::env::temp_dir().join(format!("mac-bench-ident-{}", std::process::id()));
    std::fs::remove_dir_all(&out).ok();
    common::run_silent(&cfg, &factory, &out);
    // The ENN the pipeline trained, with the preset's adaptation (as the meta-test uses it).
    let dir = common::stage_dir(&out, FAMILY, "model-enn");
    let mut model = NeuralModel::load(&dir.join("model.safetensors")).unwrap();
    *model.adapt_config_mut() = fc.adapt.clone();

    let spec = factory.family(FAMILY).unwrap();
    let (mut hits, mut total) = (0, 0);
    for (i, mt) in spec.family.train.iter().enumerate() {
        for trial in 0..4u64 {
            let mut env = factory.make(FAMILY, &mt.params).unwrap().env;
            let mut rng = StdRng::seed_from_u64(100 * i as u64 + trial);
            let mut obs = env.reset(Some(trial)).unwrap();
            let mut w = Window::new(fc.adapt.window);
            for _ in 0..fc.adapt.window + 10 {
                let a: Vec<f64> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
                let s = env.step(&a).unwrap();
                w.push(&obs, &a, &s.obs);
                obs = s.obs;
            }
            let got = model.adapt(&w).unwrap().likely_task;
            eprintln!("{}: picked {got:?}", mt.name);
            total += 1;
            hits += usize::from(got == Some(i));
        }
    }
    eprintln!("identified {hits}/{total}");
    // Chance is 1 in 5; measured 12 of 20 at this scale (the blocked-joint tasks mostly right, the
    // nominal robot taken for one with a blocked joint), so at least half must be right.
    assert!(hits * 2 >= total, "identified {hits}/{total}");
    std::fs::remove_dir_all(&out).ok();
}
