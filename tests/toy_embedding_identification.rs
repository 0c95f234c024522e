//! After REPTILE meta-training on the toy family, the most likely embedding names the true
//! training task from `o` transitions in at least 90% of trials; on an unseen task, adaptation
//! lowers the window prediction error.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::prelude::*;
use mac_rl::testing::{ToyRun, toy_datasets, toy_env, toy_family, trained_small_enn};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn trained() -> (NeuralModel, TaskFamily) {
    let fam = toy_family();
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let data = toy_datasets(task, &fam, 16, 100, 1).expect("data");
    let model = trained_small_enn((2, 2), &data, 20, 800);
    (model, fam)
}

fn window_in(params: &TaskParams, seed: u64, o: usize) -> Window {
    let mut env = toy_env(Arc::new(ToyRun), params).expect("env");
    let mut rng = StdRng::seed_from_u64(seed);
    let mut obs = env.reset(Some(seed)).expect("reset");
    let mut w = Window::new(o);
    // Skip a few steps so the window is not all start states.
    for k in 0..(o + 5) {
        let a = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        let s = env.step(&a).expect("step");
        if k >= 5 {
            w.push(&obs, &a, &s.obs);
        }
        obs = s.obs;
    }
    w
}

#[test]
fn most_likely_embedding_identifies_training_tasks_and_adaptation_helps() {
    let (model, fam) = trained();
    let trials_per_task = 10;
    let mut hits = 0;
    let mut total = 0;
    for (i, mt) in fam.train.iter().enumerate() {
        for trial in 0..trials_per_task {
            let w = window_in(&mt.params, 1000 + trial, 16);
            let ctx = model.adapt(&w).expect("adapt");
            total += 1;
            if ctx.likely_task != Some(i) {
                eprintln!("miss: task {i} -> {:?}", ctx.likely_task);
            }
            if ctx.likely_task == Some(i) {
                hits += 1;
            }
        }
    }
    let rate = hits as f64 / total as f64;
    eprintln!("identified {hits}/{total}");
    assert!(rate >= 0.9, "identified {hits}/{total} = {rate:.2}");

    for mt in &fam.test {
        let w = window_in(&mt.params, 77, 16);
        let ctx = model.adapt(&w).expect("adapt");
        let (before, after) = (ctx.loss_before.unwrap(), ctx.loss_after.unwrap());
        eprintln!("{}: window loss {before} -> {after}", mt.name);
        assert!(
            after < 0.8 * before,
            "{}: window loss {before} -> {after}",
            mt.name
        );
        // The planner's network must carry the adaptation (the released code trains a stale copy):
        // its predictions on the window beat θ* with the chosen embedding.
        let unadapted = model.task_context(ctx.likely_task.unwrap()).unwrap();
        let d = w.to_dataset(2, 2);
        let err = |c: &Context| {
            let mut out = vec![0.0; d.states.len()];
            model.predict(c, &d.states, &d.actions, &mut out).unwrap();
            out.iter()
                .zip(&d.next_states)
                .map(|(p, t)| (p - t).powi(2))
                .sum::<f32>()
        };
        let (e0, e1) = (err(&unadapted), err(&ctx));
        eprintln!("{}: planner-network window error {e0} -> {e1}", mt.name);
        assert!(
            e1 < 0.8 * e0,
            "{}: planner network error {e0} -> {e1}",
            mt.name
        );
    }
}
