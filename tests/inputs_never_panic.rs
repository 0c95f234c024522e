//! Observations, windows and buffers of any length and any value (NaN, infinities) give a typed
//! error or a finite answer from the planners, the model and the environment: never a panic.

use std::sync::{Arc, OnceLock};

use mac_rl::model::ModelError;
use mac_rl::prelude::*;
use mac_rl::testing::{
    ToyRun, toy_datasets, toy_env, toy_family, toy_reference_policy, trained_small_enn,
};
use proptest::prelude::*;

/// One small ENN for every case (training it per case would take the suite's time).
fn enn() -> &'static NeuralModel {
    static ENN: OnceLock<NeuralModel> = OnceLock::new();
    ENN.get_or_init(|| {
        let data = toy_datasets(Arc::new(ToyRun), &toy_family(), 4, 50, 0).expect("data");
        trained_small_enn((2, 2), &data, 2, 20)
    })
}

/// Values that break arithmetic, beside ordinary ones.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -10.0f64..10.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
    ]
}

fn vector(max_len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(value(), 0..max_len)
}

fn planners() -> Vec<Box<dyn Planner>> {
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let shooting = ShootingConfig {
        population: 16,
        horizon: 3,
        ..ShootingConfig::default()
    };
    let mac = MacConfig {
        population: 16,
        horizon: 3,
        elites: 4,
        ..MacConfig::default()
    };
    let policy = Arc::new(toy_reference_policy());
    vec![
        Box::new(RandomShooting::new(shooting.clone(), task.clone()).expect("shooting")),
        Box::new(
            Cem::new(
                CemConfig {
                    population: 16,
                    horizon: 3,
                    iterations: 2,
                    elites: 4,
                    ..CemConfig::default()
                },
                task.clone(),
            )
            .expect("cem"),
        ),
        Box::new(
            Mppi::new(
                MppiConfig {
                    population: 16,
                    horizon: 3,
                    iterations: 2,
                    ..MppiConfig::default()
                },
                task.clone(),
            )
            .expect("mppi"),
        ),
        Box::new(
            Icem::new(
                IcemConfig {
                    population: 16,
                    horizon: 3,
                    iterations: 2,
                    elites: 4,
                    ..IcemConfig::default()
                },
                task.clone(),
            )
            .expect("icem"),
        ),
        Box::new(Mac::for_model(mac, task.clone(), policy.clone(), enn(), 0).expect("mac")),
        Box::new(PolicyPlanner::new(task, policy).expect("policy planner")),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// A planner answers a finite action of the task's length for a valid observation, and an
    /// observation error for a wrong length or a non-finite component.
    #[test]
    fn planners_refuse_bad_observations(obs in vector(5)) {
        let model = enn();
        let ctx = model.task_context(0).expect("context");
        let valid = obs.len() == 2 && obs.iter().all(|v| v.is_finite());
        for mut p in planners() {
            match p.plan(&obs, model, &ctx) {
                Ok(a) => {
                    prop_assert!(valid, "accepted {obs:?}");
                    prop_assert_eq!(a.len(), 2);
                    prop_assert!(a.iter().all(|x| x.is_finite() && x.abs() <= 1.0), "{a:?}");
                }
                Err(PlanError::Observation(msg)) => prop_assert!(!valid && !msg.is_empty()),
                Err(e) => prop_assert!(false, "{obs:?}: unexpected error {e}"),
            }
        }
    }

    /// Adaptation on a window holding anything ends with a context that predicts finite states
    /// or an error; it never panics.
    #[test]
    fn adaptation_survives_any_window(
        rows in prop::collection::vec((vector(4), vector(4), vector(4)), 0..6),
    ) {
        let model = enn();
        let mut window = Window::new(16);
        for (s, a, s2) in &rows {
            window.push(s, a, s2);
        }
        if let Ok(ctx) = model.adapt(&window) {
            let mut out = [0.0f32; 2];
            if model.predict(&ctx, &[0.1, 0.2], &[0.3, -0.4], &mut out).is_ok() {
                let clean = rows.iter().all(|(s, a, s2)| {
                    [s, a, s2].iter().all(|v| v.len() == 2 && v.iter().all(|x| x.is_finite() && x.abs() < 1e30))
                });
                prop_assert!(!clean || out.iter().all(|x| x.is_finite()), "{out:?}");
            }
        }
    }

    /// Batches of the wrong size are shape errors.
    #[test]
    fn predict_checks_buffer_sizes(n_s in 0usize..7, n_a in 0usize..7, n_o in 0usize..7) {
        let model = enn();
        let ctx = model.task_context(0).expect("context");
        let (s, a) = (vec![0.5f32; n_s], vec![0.5f32; n_a]);
        let mut out = vec![0.0f32; n_o];
        let fits = n_s % 2 == 0 && n_s == n_a && n_s == n_o;
        match model.predict(&ctx, &s, &a, &mut out) {
            Ok(()) => prop_assert!(fits),
            Err(ModelError::Shape { .. }) => prop_assert!(!fits),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    /// The environment refuses an action of the wrong length or with a non-finite value and
    /// stays usable.
    #[test]
    fn the_environment_refuses_bad_actions(action in vector(4)) {
        let mut env = toy_env(Arc::new(ToyRun), &TaskParams::nominal()).expect("env");
        env.reset(Some(0)).expect("reset");
        let valid = action.len() == 2 && action.iter().all(|v| v.is_finite());
        match env.step(&action) {
            Ok(step) => prop_assert!(valid && step.obs.iter().all(|x| x.is_finite())),
            Err(_) => prop_assert!(!valid),
        }
        prop_assert!(env.step(&[0.0, 0.0]).is_ok(), "usable after {action:?}");
    }
}
