//! Batched REPTILE (`meta_batch` > 1): the same result on one thread as on two (inner loops in
//! parallel, products large enough to be split across threads), and it learns.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::prelude::*;
use mac_rl::testing::{ToyRun, toy_datasets, toy_family};

fn train(
    threads: usize,
    meta_batch: usize,
    hidden: usize,
    iterations: usize,
) -> (Vec<f32>, NeuralModel) {
    let fam = toy_family();
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let data = toy_datasets(task, &fam, 4, 50, 3).unwrap();
    let cfg = ModelConfig {
        hidden: vec![hidden, hidden],
        embedding_dim: 3,
        seed: 5,
        ..ModelConfig::default()
    };
    let mut model = NeuralModel::new(2, 2, fam.train.len(), cfg).unwrap();
    let rc = ReptileConfig {
        iterations,
        inner_steps: 5,
        inner_lr: 0.01,
        batch_size: 64,
        meta_batch,
        seed: 9,
        ..ReptileConfig::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let losses = pool.install(|| reptile_train(&mut model, &data, &rc, 0, |_, _| true).unwrap());
    (losses, model)
}

#[test]
fn batched_reptile_is_independent_of_the_thread_count() {
    // 64 rows × 256 × 256 is above the size at which a product is split across threads.
    let (l1, m1) = train(1, 2, 256, 4);
    let (l2, m2) = train(2, 2, 256, 4);
    assert_eq!(l1, l2, "losses differ between 1 and 2 threads");
    assert_eq!(m1.net().params(), m2.net().params());
    assert_eq!(m1.embeddings(), m2.embeddings());
    let (l_serial, _) = train(2, 1, 256, 4);
    assert_ne!(l1, l_serial, "meta_batch 2 trains two tasks per iteration");
}

#[test]
fn batched_reptile_learns() {
    let mean = |l: &[f32]| l.iter().sum::<f32>() / l.len() as f32;
    let (batched, _) = train(2, 2, 32, 100);
    let (serial, _) = train(2, 1, 32, 100);
    let (first, last) = (mean(&batched[..10]), mean(&batched[90..]));
    // Measured: 0.96 -> 0.64 (serial 0.99 -> 0.65).
    assert!(last < 0.8 * first, "inner loss {first} -> {last}");
    // Twice the tasks per iteration: at least as far along as the serial algorithm.
    assert!(
        last <= 1.1 * mean(&serial[90..]),
        "batched {last}, serial {}",
        mean(&serial[90..])
    );
}
