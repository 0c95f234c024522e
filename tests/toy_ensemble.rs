//! The ensemble (PETS's model half) on the toy robot: members trained on bootstrapped data
//! disagree far from the data and agree on it; every propagation keeps the row contract; and a
//! pessimistic TS∞ planner (`mean − κ·std`) stops exploiting an error one member makes, where
//! the same planner on the members' mean still exploits it.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::meta::ReptileConfig;
use mac_rl::model::{
    Context, DynamicsModel, Ensemble, EnsembleConfig, ModelConfig, Propagation, Window,
};
use mac_rl::planner::{Planner, RandomShooting, ShootingConfig};
use mac_rl::prelude::Environment;
use mac_rl::task::Task;
use mac_rl::testing::{FnModel, ToyModel, ToyParams, ToyRun, toy_datasets, toy_env, toy_family};

/// Five 2 × 64 MLP members meta-trained for 300 REPTILE iterations on the toy's training tasks.
fn trained(propagation: Propagation) -> (Ensemble, Window) {
    let fam = toy_family();
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let data = toy_datasets(task, &fam, 8, 100, 1).unwrap();
    let model = ModelConfig {
        hidden: vec![64, 64],
        embedding_dim: 0,
        seed: 3,
        ..ModelConfig::default()
    };
    let config = EnsembleConfig {
        propagation,
        ..EnsembleConfig::default()
    };
    let mut ens = Ensemble::new(2, 2, data.len(), &model, config).unwrap();
    let reptile = ReptileConfig {
        iterations: 300,
        inner_steps: 10,
        inner_lr: 0.01,
        seed: 4,
        ..ReptileConfig::default()
    };
    let losses = ens.train(&data, &reptile, |_, _| true).unwrap();
    assert_eq!(losses.len(), 5);
    let mut w = Window::new(16);
    let d = &data[0];
    for i in 0..16 {
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let t = d.get(i);
        w.push(&f(&t.state), &f(&t.action), &f(&t.next_state));
    }
    (ens, w)
}

#[test]
fn members_disagree_far_from_the_data_and_agree_on_it() {
    let (ens, w) = trained(Propagation::Expectation);
    let ctx = ens.adapt(&w).unwrap();
    assert_eq!(ctx.members.len(), 5);
    let data = toy_datasets(Arc::new(ToyRun), &toy_family(), 2, 100, 9).unwrap();
    let d = &data[0];
    let n = d.len();
    let spread = |states: &[f32]| {
        let (mut mean, mut std) = (vec![0.0; n * 2], vec![0.0; n * 2]);
        ens.mean_and_std(&ctx, states, &d.actions, &mut mean, &mut std)
            .unwrap();
        std.iter().sum::<f32>() / std.len() as f32
    };
    let on_data = spread(&d.states);
    // The same actions from speeds ten times anything the data holds.
    let far: Vec<f32> = d.states.iter().map(|v| 10.0 * v + 8.0).collect();
    let off_data = spread(&far);
    eprintln!("mean member std: on the data {on_data:.4}, far from it {off_data:.4}");
    assert!(
        off_data > 5.0 * on_data,
        "disagreement far from the data {off_data} vs on it {on_data}"
    );
}

#[test]
fn every_propagation_predicts_each_row_alone() {
    for propagation in [
        Propagation::Expectation,
        Propagation::Ts1,
        Propagation::TsInf,
    ] {
        let (ens, w) = trained(propagation);
        let ctx = ens.adapt(&w).unwrap();
        let n = 41;
        let states: Vec<f32> = (0..2 * n)
            .map(|i| ((i * 37) % 23) as f32 / 7.0 - 1.5)
            .collect();
        let actions: Vec<f32> = (0..2 * n)
            .map(|i| ((i * 11) % 19) as f32 / 9.0 - 1.0)
            .collect();
        let mut all = vec![0.0f32; 2 * n];
        ens.predict(&ctx, &states, &actions, &mut all).unwrap();
        // Rows one at a time, in reverse order, give the same bits.
        for i in (0..n).rev() {
            let mut one = [0.0f32; 2];
            ens.predict(
                &ctx,
                &states[2 * i..2 * i + 2],
                &actions[2 * i..2 * i + 2],
                &mut one,
            )
            .unwrap();
            assert_eq!(one[..], all[2 * i..2 * i + 2], "{propagation:?} row {i}");
        }
        if propagation == Propagation::Ts1 {
            // Each row is one member's own prediction, and more than one member is used.
            let mut used = [false; 5];
            for i in 0..n {
                let (s, a) = (&states[2 * i..2 * i + 2], &actions[2 * i..2 * i + 2]);
                let k = (0..5)
                    .find(|&k| {
                        let mut o = [0.0f32; 2];
                        ens.predict_member(&ctx, k, s, a, &mut o).unwrap();
                        o[..] == all[2 * i..2 * i + 2]
                    })
                    .expect("a member's prediction");
                used[k] = true;
            }
            assert!(used.iter().filter(|&&u| u).count() >= 3, "{used:?}");
        }
    }
}

/// Sideways speed beyond which one member is wrong.
const REGION_VY: f32 = 0.5;

/// Real reward over 60 steps and the share of them where the wrong member is wrong.
fn run(planner: &mut dyn Planner, model: &dyn DynamicsModel) -> (f64, f64) {
    let mut env = toy_env(Arc::new(ToyRun), &mac_rl::physics::TaskParams::nominal()).unwrap();
    let mut obs = env.reset(Some(5)).unwrap();
    let ctx = model.adapt(&Window::new(1)).unwrap();
    let (mut reward, mut inside) = (0.0, 0);
    for _ in 0..60 {
        let a = planner.plan(&obs, model, &ctx).unwrap();
        let s = env.step(&a).unwrap();
        reward += s.reward;
        inside += usize::from(s.obs[1] > f64::from(REGION_VY));
        obs = s.obs;
    }
    (reward, inside as f64 / 60.0)
}

#[test]
fn pessimistic_ts_inf_stops_exploiting_one_members_error() {
    type Row = Box<dyn Fn(&[f32], &[f32], &mut [f32]) + Send + Sync>;
    let member = |wrong: bool| {
        let truth = ToyModel::new(ToyParams::default(), 2);
        let f: Row = Box::new(move |s: &[f32], a: &[f32], o: &mut [f32]| {
            truth.predict(&Context::default(), s, a, o).unwrap();
            // With a sideways speed above the region's edge this member believes pushing
            // backwards drives the robot forwards.
            if wrong && s[1] > REGION_VY {
                o[0] += 9.0 - 9.0 * a[0];
            }
        });
        FnModel::new(2, 2, f)
    };
    let members = || vec![member(true), member(false), member(false)];
    let ensemble = |propagation, kappa| {
        let config = EnsembleConfig {
            members: 3,
            propagation,
            kappa,
            ..EnsembleConfig::default()
        };
        Ensemble::from_members(members(), config).unwrap()
    };
    let shooting = || {
        let cfg = ShootingConfig {
            population: 300,
            horizon: 8,
            seed: 2,
            ..ShootingConfig::default()
        };
        RandomShooting::new(cfg, Arc::new(ToyRun)).unwrap()
    };
    let (mean_reward, mean_inside) = run(&mut shooting(), &ensemble(Propagation::Expectation, 0.0));
    let (pess_reward, pess_inside) = run(&mut shooting(), &ensemble(Propagation::TsInf, 1.0));
    eprintln!(
        "members' mean: reward {mean_reward:.1}, {:.0}% in the wrong region; TS∞ κ 1: reward \
         {pess_reward:.1}, {:.0}%",
        100.0 * mean_inside,
        100.0 * pess_inside
    );
    assert!(mean_inside > 0.5, "the mean still exploits: {mean_inside}");
    assert!(pess_inside < 0.1, "TS∞ κ 1 keeps out: {pess_inside}");
    assert!(
        pess_reward > mean_reward + 30.0,
        "TS∞ κ 1 reward {pess_reward} vs the mean's {mean_reward}"
    );
}

/// Under TS∞ a candidate stays on one member for the whole horizon: member k moves the robot
/// by 10^k in x per step, so a state member k is asked about must be a multiple of 10^k below
/// 10^k·H (a particle that had gone through another member would carry its digit). Every
/// MPC planner is checked.
#[test]
fn ts_inf_keeps_each_particle_on_its_member_across_the_horizon() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    const H: usize = 6;
    let calls: Arc<Vec<AtomicUsize>> = Arc::new((0..3).map(|_| AtomicUsize::new(0)).collect());
    type Row = Box<dyn Fn(&[f32], &[f32], &mut [f32]) + Send + Sync>;
    let member = |k: usize| {
        let calls = calls.clone();
        let step = 10f32.powi(k as i32);
        let f: Row = Box::new(move |s: &[f32], _a: &[f32], o: &mut [f32]| {
            calls[k].fetch_add(1, Ordering::Relaxed);
            let t = s[0] / step;
            assert!(
                t.fract() == 0.0 && (0.0..H as f32).contains(&t),
                "member {k} asked about x = {}: another member's step is in it",
                s[0]
            );
            o[0] = s[0] + step;
            o[1] = s[1];
        });
        FnModel::new(2, 2, f)
    };
    let config = EnsembleConfig {
        members: 3,
        propagation: Propagation::TsInf,
        ..EnsembleConfig::default()
    };
    let ens = Ensemble::from_members((0..3).map(member).collect(), config).unwrap();
    let ctx = ens.adapt(&Window::new(1)).unwrap();
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let planners: Vec<Box<dyn Planner>> = vec![
        Box::new(
            RandomShooting::new(
                ShootingConfig {
                    population: 50,
                    horizon: H,
                    ..ShootingConfig::default()
                },
                task.clone(),
            )
            .unwrap(),
        ),
        Box::new(
            mac_rl::planner::Cem::new(
                mac_rl::planner::CemConfig {
                    population: 40,
                    horizon: H,
                    iterations: 2,
                    elites: 5,
                    ..mac_rl::planner::CemConfig::default()
                },
                task.clone(),
            )
            .unwrap(),
        ),
        Box::new(
            mac_rl::planner::Mppi::new(
                mac_rl::planner::MppiConfig {
                    population: 40,
                    horizon: H,
                    ..mac_rl::planner::MppiConfig::default()
                },
                task.clone(),
            )
            .unwrap(),
        ),
        Box::new(
            mac_rl::planner::Icem::new(
                mac_rl::planner::IcemConfig {
                    population: 40,
                    horizon: H,
                    elites: 5,
                    ..mac_rl::planner::IcemConfig::default()
                },
                task.clone(),
            )
            .unwrap(),
        ),
    ];
    for mut p in planners {
        p.plan(&[0.0, 0.0], &ens, &ctx).unwrap();
    }
    // Every member rolled candidates out.
    for (k, c) in calls.iter().enumerate() {
        assert!(c.load(Ordering::Relaxed) >= 4 * H, "member {k}");
    }
}

/// Members trained and a TS∞ iCEM plan made on one thread and on two give the same bits.
#[test]
fn an_ensemble_trains_and_plans_alike_on_one_and_two_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (ens, w) = trained(Propagation::TsInf);
            let ctx = ens.adapt(&w).unwrap();
            let mut icem = mac_rl::planner::Icem::new(
                mac_rl::planner::IcemConfig {
                    population: 64,
                    horizon: 5,
                    elites: 8,
                    seed: 3,
                    ..mac_rl::planner::IcemConfig::default()
                },
                Arc::new(ToyRun),
            )
            .unwrap();
            let obs = [0.2, -0.1];
            let actions: Vec<Vec<f64>> = (0..3)
                .map(|_| icem.plan(&obs, &ens, &ctx).unwrap())
                .collect();
            let weights: Vec<Vec<f32>> = ens
                .members()
                .iter()
                .map(|m| m.net().params().to_vec())
                .collect();
            (weights, actions)
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(
        one.0 == two.0,
        "member weights differ between 1 and 2 threads"
    );
    assert_eq!(one.1, two.1);
}
