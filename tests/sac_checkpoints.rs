//! SAC files: save → load gives identical actions, damaged files are rejected with an error
//! naming the file, and training resumes from the last checkpoint after an interruption.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mac_rl::env::{BoxSpace, ControlEnv, Environment};
use mac_rl::physics::TaskParams;
use mac_rl::policy::{Policy, Sac, SacConfig, SacError, SacPolicy, TrainConfig, TrainEvent};
use mac_rl::testing::{ToyPhysics, ToyReach, toy_env};

fn small() -> SacConfig {
    SacConfig {
        hidden: vec![32, 32],
        batch_size: 64,
        warmup_steps: 200,
        seed: 3,
        ..SacConfig::default()
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mac-rl-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn probe_obs() -> Vec<f32> {
    (0..4 * 50).map(|i| (i as f32 * 0.61).sin() * 2.0).collect()
}

fn actions(p: &dyn Policy) -> Vec<f32> {
    let mut out = vec![0.0; 2 * 50];
    p.act_batch(&probe_obs(), &mut out);
    out
}

fn weights_file(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .expect("dir")
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("sac-weights-"))
        })
        .expect("weights file")
}

fn trained(dir: &Path, steps: usize) -> Sac {
    let mut env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).expect("env");
    let mut sac = Sac::for_env(&env, small()).expect("sac");
    let tc = TrainConfig {
        total_steps: steps,
        checkpoint_dir: Some(dir.to_path_buf()),
        ..TrainConfig::default()
    };
    sac.train(&mut env, &tc, |_| ControlFlow::Continue(()))
        .expect("train");
    sac
}

/// A fresh checkpoint folder, the toy environment and its action space, for a resume test.
fn resume_setup(name: &str) -> (PathBuf, ControlEnv<ToyPhysics>, BoxSpace) {
    let env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).expect("env");
    let space = env.action_space().clone();
    (scratch(name), env, space)
}

#[test]
fn save_then_load_gives_identical_actions() {
    let dir = scratch("sac-roundtrip");
    let sac = trained(&dir, 400);
    let live = sac.policy().expect("policy");
    let loaded = SacPolicy::load(&dir).expect("load policy");
    assert_eq!(actions(&live), actions(&loaded));
    assert_eq!(loaded, live);
    let obs = [0.3, -0.2, 0.1, 0.0];
    assert_eq!(live.act(&obs), loaded.act(&obs));

    // The full learner round-trips too (weights, counters, replay buffer).
    let again = Sac::load(&dir).expect("load learner");
    assert_eq!(again.step(), 400);
    assert_eq!(again.updates(), sac.updates());
    assert_eq!(again.replay(), sac.replay());
    assert_eq!(again.history(), sac.history());
    assert_eq!(again.alpha().expect("alpha"), sac.alpha().expect("alpha"));
    assert_eq!(actions(&again.policy().expect("policy")), actions(&live));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn damaged_files_are_rejected_naming_the_file() {
    let dir = scratch("sac-damaged");
    trained(&dir, 300);
    let weights = weights_file(&dir);
    let original = std::fs::read(&weights).expect("read");
    let names = |e: &SacError, p: &Path| e.to_string().contains(&p.display().to_string());

    // A flipped bit in the tensor data.
    let mut bytes = original.clone();
    let i = bytes.len() - 17;
    bytes[i] ^= 0x04;
    std::fs::write(&weights, &bytes).expect("write");
    let e = SacPolicy::load(&dir).expect_err("corrupted weights must be rejected");
    assert!(
        matches!(e, SacError::File { .. }) && names(&e, &weights),
        "{e}"
    );
    assert!(e.to_string().contains("corrupted"), "{e}");

    // A truncated file.
    std::fs::write(&weights, &original[..original.len() / 2]).expect("write");
    let e = Sac::load(&dir).expect_err("truncated weights must be rejected");
    assert!(
        names(&e, &weights) && e.to_string().contains("truncated"),
        "{e}"
    );
    std::fs::write(&weights, &original).expect("write");
    assert!(SacPolicy::load(&dir).is_ok());

    // Broken or foreign metadata.
    let meta = dir.join("sac.json");
    let json = std::fs::read_to_string(&meta).expect("read");
    std::fs::write(&meta, &json[..json.len() / 3]).expect("write");
    let e = SacPolicy::load(&dir).expect_err("truncated metadata must be rejected");
    assert!(names(&e, &meta), "{e}");
    let mut foreign: serde_json::Value = serde_json::from_str(&json).expect("json");
    foreign["format"] = serde_json::json!(99);
    std::fs::write(&meta, foreign.to_string()).expect("write");
    let e = SacPolicy::load(&dir).expect_err("unknown format must be rejected");
    assert!(names(&e, &meta) && e.to_string().contains("format"), "{e}");

    // Metadata that does not match the weights (another network size).
    let mut v: serde_json::Value = serde_json::from_str(&json).expect("json");
    v["config"]["hidden"] = serde_json::json!([16, 16]);
    std::fs::write(&meta, v.to_string()).expect("write");
    let e = SacPolicy::load(&dir).expect_err("mismatched shapes must be rejected");
    assert!(
        names(&e, &weights) && e.to_string().contains("shape"),
        "{e}"
    );
    std::fs::write(&meta, &json).expect("write");
    assert!(Sac::load(&dir).is_ok());

    // A folder without a learner.
    let e = SacPolicy::load(&dir.join("nothing-here")).expect_err("missing folder");
    assert!(matches!(e, SacError::File { .. }), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resuming_with_another_environment_or_config_is_a_mismatch() {
    let dir = scratch("sac-mismatch");
    let sac = trained(&dir, 250);
    let space = BoxSpace {
        low: vec![-1.0; 2],
        high: vec![1.0; 2],
    };
    let e = Sac::resume_or_new(&dir, 5, &space, small()).expect_err("observation mismatch");
    assert!(matches!(e, SacError::Mismatch { .. }), "{e}");
    let other = SacConfig {
        gamma: 0.9,
        ..small()
    };
    let e = Sac::resume_or_new(&dir, 4, &space, other).expect_err("config mismatch");
    assert!(matches!(e, SacError::Mismatch { .. }), "{e}");
    let ok = Sac::resume_or_new(&dir, 4, &space, small()).expect("same setup resumes");
    assert_eq!(ok.step(), sac.step());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resumed_run_takes_the_evaluation_its_checkpoint_came_before() {
    // Episodes of the toy end every 100 steps. With checkpoints every 40 steps, the one due at
    // 40 waits for an episode end until the episode outlasts another period: it is written
    // mid-episode at step 80, after the evaluation period of 50 ended but before that
    // evaluation (taken at the episode end of step 100).
    let (dir, mut env, space) = resume_setup("sac-resume-eval");
    let tc = TrainConfig {
        total_steps: 300,
        checkpoint_every: 40,
        checkpoint_dir: Some(dir.clone()),
        eval_every: 50,
        eval_episodes: 1,
        ..TrainConfig::default()
    };
    let mut sac = Sac::resume_or_new(&dir, 4, &space, small()).expect("new");
    sac.train(&mut env, &tc, |e| match e {
        TrainEvent::Step { step: 90, .. } => ControlFlow::Break(()),
        _ => ControlFlow::Continue(()),
    })
    .expect("train");
    assert!(sac.history().evals.is_empty());
    drop(sac);

    let mut sac = Sac::resume_or_new(&dir, 4, &space, small()).expect("resume");
    assert_eq!(sac.step(), 80, "the mid-episode checkpoint");
    sac.train(&mut env, &tc, |_| ControlFlow::Continue(()))
        .expect("resume training");
    let evals: Vec<usize> = sac.history().evals.iter().map(|e| e.step).collect();
    // The owed one at the first episode end after resuming (step 180), then the next period's.
    assert_eq!(evals, [180, 280]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_resumed_at_an_episode_end_is_the_uninterrupted_run() {
    let tc = |dir: &Path| TrainConfig {
        total_steps: 1000,
        checkpoint_every: 300,
        checkpoint_dir: Some(dir.to_path_buf()),
        eval_every: 250,
        eval_episodes: 1,
        ..TrainConfig::default()
    };
    let (whole_dir, mut env, space) = resume_setup("sac-exact-whole");
    let mut whole = Sac::resume_or_new(&whole_dir, 4, &space, small()).expect("new");
    whole
        .train(&mut env, &tc(&whole_dir), |_| ControlFlow::Continue(()))
        .expect("train");

    // Interrupted after the checkpoint of step 600 (an episode end), resumed, finished.
    let (dir, mut env, _) = resume_setup("sac-exact-resumed");
    let mut first = Sac::resume_or_new(&dir, 4, &space, small()).expect("new");
    first
        .train(&mut env, &tc(&dir), |e| match e {
            TrainEvent::Step { step: 750, .. } => ControlFlow::Break(()),
            _ => ControlFlow::Continue(()),
        })
        .expect("train");
    drop(first);
    let mut resumed = Sac::resume_or_new(&dir, 4, &space, small()).expect("resume");
    assert_eq!(resumed.step(), 600);
    resumed
        .train(&mut env, &tc(&dir), |_| ControlFlow::Continue(()))
        .expect("resume training");
    assert_eq!(resumed.updates(), whole.updates());
    assert_eq!(resumed.replay(), whole.replay());
    assert_eq!(resumed.history(), whole.history());
    assert_eq!(
        actions(&resumed.policy().expect("policy")),
        actions(&whole.policy().expect("policy")),
        "the resumed learner differs from the uninterrupted one"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&whole_dir);
}

#[test]
fn training_resumes_from_the_last_checkpoint_after_an_interruption() {
    let (dir, mut env, space) = resume_setup("sac-resume");
    let tc = TrainConfig {
        total_steps: 1000,
        checkpoint_every: 300,
        checkpoint_dir: Some(dir.clone()),
        ..TrainConfig::default()
    };

    // First run: "killed" at step 750, after the checkpoint of step 600.
    let mut sac = Sac::resume_or_new(&dir, 4, &space, small()).expect("new");
    let mut at_600 = None;
    sac.train(&mut env, &tc, |e| match e {
        TrainEvent::Checkpoint { step: 600, .. } => {
            at_600 = Some(());
            ControlFlow::Continue(())
        }
        TrainEvent::Step { step: 750, .. } => ControlFlow::Break(()),
        _ => ControlFlow::Continue(()),
    })
    .expect("train");
    assert!(at_600.is_some());
    assert_eq!(sac.step(), 750);
    let checkpoint_policy = SacPolicy::load(&dir).expect("checkpoint");
    drop(sac);

    // Second run: picks up the step-600 state and finishes at the same total.
    let mut sac = Sac::resume_or_new(&dir, 4, &space, small()).expect("resume");
    assert_eq!(sac.step(), 600);
    assert_eq!(sac.replay().len(), 600);
    assert_eq!(
        actions(&sac.policy().expect("policy")),
        actions(&checkpoint_policy)
    );
    let episodes_before = sac.history().episodes.len();
    assert_eq!(episodes_before, 6);
    let mut first_step = None;
    sac.train(&mut env, &tc, |e| {
        if let TrainEvent::Step { step, .. } = e {
            first_step.get_or_insert(*step);
        }
        ControlFlow::Continue(())
    })
    .expect("resume training");
    assert_eq!(first_step, Some(601));
    assert_eq!(sac.step(), 1000);
    assert!(sac.history().episodes.len() > episodes_before);
    let finished = Sac::load(&dir).expect("final checkpoint");
    assert_eq!(finished.step(), 1000);
    assert_eq!(finished.replay().len(), 1000);
    // Only the latest checkpoint's data files remain.
    let data_files = std::fs::read_dir(&dir)
        .expect("dir")
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".safetensors"))
        .count();
    assert_eq!(data_files, 2);
    let _ = std::fs::remove_dir_all(&dir);
}
