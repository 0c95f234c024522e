//! Every planner ranks a predicted fall below a living sequence, even when the living steps
//! score negative and the fall would end the horizon with the better sum (and even when the fall
//! is what the reference policy does, for MAC).

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::model::{Context, DynamicsModel, ModelError, Window};
use mac_rl::physics::{Physics, PhysicsResult};
use mac_rl::planner::{Cem, CemConfig, Mac, MacConfig, Planner, RandomShooting, ShootingConfig};
use mac_rl::policy::FnPolicy;
use mac_rl::task::Task;
use mac_rl::testing::Switch;
use rand::RngCore;

/// One coordinate `s`, moved by the action (`s' = s + a`, `a ∈ [−1, 1]`); every step costs 20 (more
/// than MAC's similarity can earn back);
/// the robot falls when `s' > 1`.
struct Ledge;

impl Task for Ledge {
    fn name(&self) -> &str {
        "ledge"
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn control_dt(&self) -> f64 {
        0.05
    }
    fn initialize(&self, _: &mut dyn Physics, _: &mut dyn RngCore) -> PhysicsResult<()> {
        Ok(())
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        Ok(physics.qpos())
    }
    fn reward(&self, _: &[f64], _: &[f64], _: &[f64]) -> f64 {
        -20.0
    }
    fn terminated(&self, next: &[f64]) -> bool {
        next[0] > 1.0
    }
}

struct Move;

impl DynamicsModel for Move {
    fn state_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn predict(
        &self,
        _: &Context,
        s: &[f32],
        a: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        for ((o, s), a) in out.iter_mut().zip(s).zip(a) {
            *o = s + a;
        }
        Ok(())
    }
    fn adapt(&self, _: &Window) -> Result<Context, ModelError> {
        Ok(Context::default())
    }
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
    let task: Arc<dyn Task> = Arc::new(Ledge);
    let shooting = ShootingConfig {
        population: 200,
        horizon: 8,
        seed: 1,
        ..ShootingConfig::default()
    };
    assert_stays(
        "random shooting",
        &mut RandomShooting::new(shooting, task.clone()).unwrap(),
        &Move,
    );
    let cem = CemConfig {
        population: 200,
        horizon: 8,
        elites: 20,
        seed: 1,
        ..CemConfig::default()
    };
    assert_stays("CEM", &mut Cem::new(cem, task.clone()).unwrap(), &Move);

    // The reference policy jumps: the most similar rows are the falling ones.
    let jump = Arc::new(FnPolicy::new(1, 1, |_: &[f64]| vec![1.0]));
    let model = Switch {
        reference: Move,
        current: Move,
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
        let reference = Switch::<Move, Move>::reference_context();
        let mut mac = Mac::new(cfg, task.clone(), jump.clone(), reference).unwrap();
        assert_stays(name, &mut mac, &model);
    }
}
