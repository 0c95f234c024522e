//! Every planner ranks a predicted fall below a living sequence, even when the living steps
//! score negative and the fall would end the horizon with the better sum (and even when the fall
//! is what the reference policy does, for MAC).

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::model::{Context, DynamicsModel};
use mac_rl::planner::{
    Cem, CemConfig, Icem, IcemConfig, Mac, MacConfig, Mppi, MppiConfig, Planner, RandomShooting,
    ShootingConfig,
};
use mac_rl::policy::FnPolicy;
use mac_rl::task::Task;
use mac_rl::testing::{FnModel, RowDynamics, Switch, ToyTask};

/// One coordinate `s`, moved by the action (`s' = s + a`, `a ∈ [−1, 1]`); every step costs 20 (more
/// than MAC's similarity can earn back);
/// the robot falls when `s' > 1`.
fn ledge() -> Arc<dyn Task> {
    Arc::new(
        ToyTask::new("ledge", 1, 1)
            .rewarding(|_, _, _| -20.0)
            .ending_when(|next| next[0] > 1.0),
    )
}

/// The ledge's dynamics: `s' = s + a`.
fn moves() -> FnModel<impl RowDynamics> {
    FnModel::new(1, 1, |s, a, out| out[0] = s[0] + a[0])
}

const START: f64 = 0.5;

/// The first action keeps the robot on the ledge (`s + a ≤ 1`).
fn assert_stays(name: &str, planner: &mut dyn Planner, model: &dyn DynamicsModel) {
    for _ in 0..3 {
        let a = planner.plan(&[START], model, &Context::default()).unwrap();
        assert!(
            START + a[0] <= 1.0,
            "{name} steps off the ledge: a = {}",
            a[0]
        );
    }
}

#[test]
fn planners_prefer_a_costly_life_to_a_cheap_fall() {
    let task = ledge();
    let shooting = ShootingConfig {
        population: 200,
        horizon: 8,
        seed: 1,
        ..ShootingConfig::default()
    };
    assert_stays(
        "random shooting",
        &mut RandomShooting::new(shooting, task.clone()).unwrap(),
        &moves(),
    );
    let cem = CemConfig {
        population: 200,
        horizon: 8,
        elites: 20,
        seed: 1,
        ..CemConfig::default()
    };
    assert_stays("CEM", &mut Cem::new(cem, task.clone()).unwrap(), &moves());
    let mppi = MppiConfig {
        population: 200,
        horizon: 8,
        seed: 1,
        ..MppiConfig::default()
    };
    assert_stays(
        "MPPI",
        &mut Mppi::new(mppi, task.clone()).unwrap(),
        &moves(),
    );
    let icem = IcemConfig {
        population: 200,
        horizon: 8,
        elites: 20,
        seed: 1,
        ..IcemConfig::default()
    };
    assert_stays(
        "iCEM",
        &mut Icem::new(icem, task.clone()).unwrap(),
        &moves(),
    );

    // The reference policy jumps: the most similar rows are the falling ones.
    let jump = Arc::new(FnPolicy::new(1, 1, |_: &[f64]| vec![1.0]));
    let model = Switch {
        reference: moves(),
        current: moves(),
    };
    for (name, cfg) in [
        ("MAC", MacConfig::default()),
        ("MAC (paper)", MacConfig::paper()),
    ] {
        let cfg = MacConfig {
            population: 200,
            horizon: 8,
            elites: 20,
            seed: 1,
            ..cfg
        };
        let reference = Switch::<(), ()>::reference_context();
        let mut mac = Mac::new(cfg, task.clone(), jump.clone(), reference).unwrap();
        assert_stays(name, &mut mac, &model);
    }
}
