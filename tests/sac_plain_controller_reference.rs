//! Plain controllers are reference policies too: a hand-written PD controller (as a struct and
//! as a closure) drives MAC on a robot whose x actuator is reversed, where the controller alone
//! runs away from the goal.

use std::sync::Arc;

use mac_rl::env::Environment;
use mac_rl::model::Context;
use mac_rl::physics::{Perturbation, TaskParams};
use mac_rl::planner::{Mac, MacConfig, Planner};
use mac_rl::policy::{FnPolicy, Policy, evaluate};
use mac_rl::testing::{Switch, ToyModel, ToyParams, ToyReach, toy_env};

const GOAL: [f64; 2] = [1.0, 0.5];

/// A PD controller towards the goal, designed for the nominal robot.
struct Pd {
    kp: f64,
    kd: f64,
}

impl Policy for Pd {
    fn observation_dim(&self) -> usize {
        4
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn act(&self, o: &[f64]) -> Vec<f64> {
        (0..2)
            .map(|i| (self.kp * (GOAL[i] - o[i]) - self.kd * o[2 + i]).clamp(-1.0, 1.0))
            .collect()
    }
}

fn mac_return(policy: Arc<dyn Policy>, params: &TaskParams) -> f64 {
    let task = Arc::new(ToyReach::default());
    let mut env = toy_env(task.clone(), params).expect("env");
    // Exact toy dynamics: the nominal robot for the reference context, the perturbed one
    // otherwise.
    let model = Switch {
        reference: ToyModel::new(ToyParams::default(), 4),
        current: ToyModel::new(ToyParams::from_task(params).expect("params"), 4),
    };
    let reference = Switch::<ToyModel, ToyModel>::reference_context();
    let cfg = MacConfig {
        population: 256,
        elites: 32,
        horizon: 8,
        seed: 1,
        ..MacConfig::default()
    };
    let mut mac = Mac::new(cfg, task, policy, reference).expect("mac");
    let mut obs = env.reset(Some(5)).expect("reset");
    let ctx = Context::default();
    let mut total = 0.0;
    loop {
        let a = mac.plan(&obs, &model, &ctx).expect("plan");
        let st = env.step(&a).expect("step");
        total += st.reward;
        if st.done() {
            return total;
        }
        obs = st.obs;
    }
}

#[test]
fn pd_controller_is_a_reference_policy_for_mac() {
    let reversed = TaskParams::nominal().with(Perturbation::ActuatorGain {
        index: 0,
        gain: -1.0,
    });
    let pd: Arc<dyn Policy> = Arc::new(Pd { kp: 2.0, kd: 0.6 });
    let closure: Arc<dyn Policy> = Arc::new(FnPolicy::new(4, 2, |o: &[f64]| {
        (0..2)
            .map(|i| (2.0 * (GOAL[i] - o[i]) - 0.6 * o[2 + i]).clamp(-1.0, 1.0))
            .collect()
    }));

    let mut nominal = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).expect("env");
    let mut broken = toy_env(Arc::new(ToyReach::default()), &reversed).expect("env");
    let pd_nominal = evaluate(&*pd, &mut nominal, 1, 5, 200).expect("eval")[0];
    let pd_broken = evaluate(&*pd, &mut broken, 1, 5, 200).expect("eval")[0];
    let closure_nominal = evaluate(&*closure, &mut nominal, 1, 5, 200).expect("eval")[0];
    assert_eq!(pd_nominal, closure_nominal);

    let mac_pd = mac_return(pd, &reversed);
    let mac_closure = mac_return(closure, &reversed);
    eprintln!(
        "PD nominal {pd_nominal:.1}, PD reversed {pd_broken:.1}, MAC(PD) {mac_pd:.1}, MAC(closure) {mac_closure:.1}"
    );
    assert!(
        pd_nominal > -25.0,
        "the PD controller works on the nominal robot: {pd_nominal}"
    );
    assert!(
        pd_broken < -100.0,
        "alone it fails on the reversed robot: {pd_broken}"
    );
    assert!(
        mac_pd > -60.0,
        "MAC with the PD reference reaches the goal: {mac_pd}"
    );
    assert!(
        mac_closure > -60.0,
        "and so with the closure: {mac_closure}"
    );
}
