//! Fuzzing `Physics::apply`: arbitrary task perturbations are applied or refused, never a panic.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::physics::{Perturbation, Physics, PhysicsError, TaskParams};

/// A value for a perturbation field: mostly ordinary, sometimes zero, NaN, an infinity, huge
/// or subnormal.
fn value(rng: &mut StdRng) -> f64 {
    match rng.random_range(0..10) {
        0 => 0.0,
        1 => f64::NAN,
        2 => f64::INFINITY,
        3 => f64::NEG_INFINITY,
        4 => 1e300,
        5 => -1e-300,
        _ => rng.random_range(-3.0..3.0),
    }
}

/// Random task parameters: 0-3 perturbations of every kind, names drawn from `names` (give real
/// body and joint names of the model and some that exist nowhere), actuator indices up to 11.
pub fn arbitrary_task_params(rng: &mut StdRng, names: &[&str]) -> TaskParams {
    let name = |rng: &mut StdRng| -> String {
        if names.is_empty() {
            String::new()
        } else {
            names[rng.random_range(0..names.len())].to_string()
        }
    };
    let perturbations = (0..rng.random_range(0..4))
        .map(|_| match rng.random_range(0..6) {
            0 => Perturbation::Gravity {
                value: [value(rng), value(rng), value(rng)],
            },
            1 => Perturbation::ActuatorGain {
                index: rng.random_range(0..12),
                gain: value(rng),
            },
            2 => Perturbation::JointDamping {
                joint: name(rng),
                damping: value(rng),
            },
            3 => Perturbation::LimbScale {
                body: name(rng),
                size: value(rng),
                length: value(rng),
            },
            4 => Perturbation::BodyMass {
                body: name(rng),
                scale: value(rng),
            },
            _ => Perturbation::Custom {
                name: name(rng),
                value: value(rng),
            },
        })
        .collect();
    TaskParams { perturbations }
}

/// What [`check_arbitrary_perturbations`] saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PerturbationCounts {
    /// Parameters the backend applied.
    pub applied: usize,
    /// Parameters it refused with an error.
    pub refused: usize,
    /// Applied ones whose simulation then reported divergence.
    pub diverged: usize,
}

/// Applies `cases` arbitrary task parameters ([`arbitrary_task_params`], seeded by `seed`) to
/// fresh engines from `make` and checks the contract of `apply` for each: it applies them or
/// refuses them with an error that says something; a refusal changes neither the compiled
/// model ([`Physics::model_hash`]) nor the state; after an application, 20 steps under a
/// constant control either run with a finite state or report
/// [`PhysicsError::Diverged`]; a non-finite control is refused. Panics (naming the backend and
/// the parameters) on a broken rule; a panic inside the backend fails the same way.
pub fn check_arbitrary_perturbations<P: Physics>(
    mut make: impl FnMut() -> P,
    names: &[&str],
    cases: usize,
    seed: u64,
) -> PerturbationCounts {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut counts = PerturbationCounts::default();
    for _ in 0..cases {
        let params = arbitrary_task_params(&mut rng, names);
        let ctrl = value(&mut rng);
        let mut physics = make();
        let who = physics.backend();
        let (hash, qpos) = (physics.model_hash(), physics.qpos());
        match physics.apply(&params) {
            Err(e) => {
                counts.refused += 1;
                assert!(
                    !e.to_string().is_empty(),
                    "{who}: an empty error for {params:?}"
                );
                assert_eq!(
                    physics.model_hash(),
                    hash,
                    "{who}: refusing {params:?} ({e}) changed the model"
                );
                assert_eq!(
                    physics.qpos(),
                    qpos,
                    "{who}: refusing {params:?} moved the state"
                );
            }
            Ok(()) => {
                counts.applied += 1;
                let n = physics.n_actuators();
                let c = vec![if ctrl.is_finite() { ctrl } else { 0.0 }; n];
                physics
                    .set_control(&c)
                    .unwrap_or_else(|e| panic!("{who}: a finite control refused: {e}"));
                for _ in 0..20 {
                    match physics.step(1) {
                        Ok(()) => assert!(
                            physics.qpos().iter().all(|v| v.is_finite()),
                            "{who}: a non-finite state without an error under {params:?}"
                        ),
                        Err(PhysicsError::Diverged { .. }) => {
                            counts.diverged += 1;
                            break;
                        }
                        Err(e) => panic!("{who}: stepping {params:?}: {e}"),
                    }
                }
            }
        }
        let n = physics.n_actuators();
        assert!(
            physics.set_control(&vec![f64::NAN; n]).is_err(),
            "{who}: a NaN control accepted"
        );
    }
    counts
}
