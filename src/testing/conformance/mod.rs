//! The conformance suite every backend runs on its own engine: [`check_physics`] (the
//! [`Physics`] contract), [`check_physics_with`] (the same and what a backend claims on one
//! model: its perturbations, free fall, passivity), [`check_arbitrary_perturbations`] (arbitrary
//! task parameters are applied or refused, never a panic), [`check_environment`] (what
//! Gymnasium's env checker does for Python envs) and [`check_reward_batch`]. Each panics with a message
//! that starts with the backend's name (for environments,
//! [`Environment::name`](crate::env::Environment::name)) and names the
//! broken rule.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::physics::{Perturbation, Physics, PhysicsError, Snapshot, TaskParams};
use crate::testing::ToyPhysics;

/// Panics with `name: message` unless `cond`.
macro_rules! ensure {
    ($name:expr, $cond:expr, $($msg:tt)+) => {
        let holds: bool = $cond;
        if !holds {
            panic!("{}: {}", $name, format!($($msg)+));
        }
    };
}

mod environment;
mod perturbations;

pub use environment::{check_environment, check_reward_batch};
pub use perturbations::{PerturbationCounts, arbitrary_task_params, check_arbitrary_perturbations};

/// What a backend claims on one model beyond the common contract, for [`check_physics_with`].
pub struct PhysicsClaims<P> {
    /// One perturbation of each kind the backend supports on this model, with names and indices
    /// the model has: each must apply, change [`Physics::model_hash`] and change the dynamics.
    pub perturbations: Vec<Perturbation>,
    /// A body that falls freely, to check that gravity acts along its vector.
    pub free_fall: Option<FreeFall>,
    /// The system's energy, when the backend can compute it: under zero gravity and zero
    /// control it must not grow from one step to the next (a passive system).
    pub energy: Option<fn(&P) -> f64>,
}

impl<P> Default for PhysicsClaims<P> {
    /// A gravity perturbation with three non-zero components (every backend supports gravity,
    /// and a planar one sees at least two of them), no free fall, no energy.
    fn default() -> Self {
        Self {
            perturbations: vec![Perturbation::Gravity {
                value: [1.0, -2.0, -3.0],
            }],
            free_fall: None,
            energy: None,
        }
    }
}

/// A free fall for [`PhysicsClaims`]: under `gravity`, started at rest from `qpos` (the model's
/// `qpos0` when `None`) with zero control, `body`'s velocity must change by `gravity · t`
/// (within 10 %) over `steps` substeps. Choose a start and a duration without contact.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeFall {
    /// The body whose frame velocity is measured.
    pub body: String,
    /// The gravity to drop it under (world frame, Z up).
    pub gravity: [f64; 3],
    /// The start positions (`None`: `qpos0`).
    pub qpos: Option<Vec<f64>>,
    /// Substeps of the fall.
    pub steps: usize,
}

/// The value of `result`, or a panic `name: what failed: error`.
fn ok<T, E: std::fmt::Display>(name: &str, result: Result<T, E>, what: &str) -> T {
    result.unwrap_or_else(|e| panic!("{name}: {what} failed: {e}"))
}

/// Whether `a` and `b` agree component by component within `tol` relative to `1 + |x|`.
fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())))
}

fn assert_close(name: &str, a: &[f64], b: &[f64], tol: f64, what: &str) {
    ensure!(
        name,
        close(a, b, tol),
        "{what}: {a:?} vs {b:?} (tolerance {tol})"
    );
}

/// `qpos` then `qvel`.
fn state<P: Physics>(p: &P) -> Vec<f64> {
    let mut s = p.qpos();
    s.extend(p.qvel());
    s
}

/// Sets `ctrl`, steps `steps` substeps and returns the state.
fn run<P: Physics>(p: &mut P, ctrl: &[f64], steps: usize) -> Vec<f64> {
    let name = p.backend();
    ok(name, p.set_control(ctrl), "set_control");
    ok(name, p.step(steps), "step");
    state(p)
}

/// Checks the [`Physics`] contract (see its documentation) on instances made by `make`, with
/// the default claims ([`PhysicsClaims::default`]: gravity is the one perturbation claimed).
pub fn check_physics<P: Physics>(make: impl FnMut() -> P) {
    check_physics_with(make, &PhysicsClaims::default());
}

/// Checks the [`Physics`] contract on instances made by `make` (with whatever perturbation
/// `make` applied, which the first checks keep), and what `claims` says about the model:
/// - timestep positive; `reset` to `qpos0` at rest at time 0; control validation;
/// - stepping keeps the sizes and finiteness and advances time by `n · timestep`; `step(n)`
///   equals `n` × `step(1)`; snapshot → steps → restore → the same steps repeats;
/// - `set_state` keeps time and zeroes controls and hidden state (stepping afterwards equals
///   a fresh instance put in the same state); `model_hash` unchanged by stepping, `set_state`,
///   `reset` and `restore`, and equal on two instances; foreign snapshots refused;
/// - `apply` resets; each claimed perturbation applies, changes `model_hash` and the dynamics,
///   and makes the snapshots of the nominal model foreign; `apply` replaces earlier
///   perturbations (the nominal hash and dynamics come back, and a perturbation's hash does not
///   depend on what was applied before); unknown names and an actuator index out of range are
///   refused alike and leave the model as it was;
/// - with a [`FreeFall`], gravity accelerates the body along its vector; with an energy, the
///   passive system does not gain energy.
pub fn check_physics_with<P: Physics>(mut make: impl FnMut() -> P, claims: &PhysicsClaims<P>) {
    let mut p = make();
    let name = p.backend();
    let dt = p.timestep();
    ensure!(name, dt > 0.0, "timestep must be positive, got {dt}");
    let hash = p.model_hash();
    ok(name, p.reset(), "reset");
    assert_close(
        name,
        &p.qpos(),
        &p.qpos0(),
        1e-9,
        "qpos after reset must be qpos0",
    );
    ensure!(
        name,
        p.qvel().iter().all(|v| *v == 0.0),
        "qvel after reset must be zero, got {:?}",
        p.qvel()
    );
    ensure!(name, p.time().abs() < 1e-12, "time after reset must be 0");
    ensure!(
        name,
        p.model_hash() == hash,
        "reset must keep the perturbation `make` applied (model_hash changed)"
    );
    let nu = p.n_actuators();
    ensure!(
        name,
        matches!(
            p.set_control(&vec![0.0; nu + 1]),
            Err(PhysicsError::Length { .. })
        ),
        "a control of the wrong length must be a Length error"
    );
    if nu > 0 {
        let mut bad = vec![0.0; nu];
        bad[nu - 1] = f64::NAN;
        ensure!(
            name,
            matches!(p.set_control(&bad), Err(PhysicsError::NonFinite { .. })),
            "a NaN control must be a NonFinite error"
        );
    }
    let (nq, nv) = (p.qpos().len(), p.qvel().len());
    let mut rng = StdRng::seed_from_u64(3);
    let mut draw = |n: usize, scale: f64| -> Vec<f64> {
        (0..n)
            .map(|_| scale * rng.random_range(-1.0..1.0))
            .collect()
    };
    let ctrl = draw(nu, 1.0);
    run(&mut p, &ctrl, 3);
    ensure!(
        name,
        (p.time() - 3.0 * dt).abs() < 1e-9,
        "step(3) must advance time by 3 timesteps ({}), got {}",
        3.0 * dt,
        p.time()
    );
    ensure!(name, p.qpos().len() == nq, "qpos length changed");
    ensure!(name, p.qvel().len() == nv, "qvel length changed");
    ensure!(
        name,
        state(&p).iter().all(|v| v.is_finite()),
        "the state must stay finite"
    );
    ensure!(
        name,
        p.model_hash() == hash,
        "stepping must not change model_hash"
    );

    // Snapshot, steps, restore, the same steps.
    let snap = p.snapshot();
    let (t0, s0) = (p.time(), state(&p));
    let ctrl2 = draw(nu, 1.0);
    let replay = run(&mut p, &ctrl2, 10);
    ok(name, p.restore(&snap), "restore");
    ensure!(
        name,
        (p.time() - t0).abs() < 1e-12,
        "restore must restore time"
    );
    assert_close(
        name,
        &state(&p),
        &s0,
        1e-12,
        "restore must restore qpos and qvel",
    );
    assert_close(
        name,
        &run(&mut p, &ctrl2, 10),
        &replay,
        1e-9,
        "snapshot → step → restore → step must repeat the steps (qpos, qvel)",
    );
    ensure!(
        name,
        p.model_hash() == hash,
        "restore must not change model_hash"
    );

    // step(n) is n × step(1); step(0) changes nothing.
    ok(name, p.restore(&snap), "restore");
    ok(name, p.step(0), "step(0)");
    ensure!(
        name,
        state(&p) == s0 && p.time() == t0,
        "step(0) must change nothing"
    );
    let four = run(&mut p, &ctrl2, 4);
    ok(name, p.restore(&snap), "restore");
    ok(name, p.set_control(&ctrl2), "set_control");
    for _ in 0..4 {
        ok(name, p.step(1), "step(1)");
    }
    assert_close(
        name,
        &state(&p),
        &four,
        1e-12,
        "step(4) must equal four calls of step(1) (qpos, qvel)",
    );

    // set_state keeps time, zeroes controls and hidden state. It sets the state to the engine's
    // precision (an f32 engine renormalises quaternions in f32).
    let (q, v) = (p.qpos(), p.qvel());
    ok(name, p.set_control(&ctrl), "set_control");
    let t = p.time();
    ok(name, p.set_state(&q, &v), "set_state");
    ensure!(
        name,
        p.time() == t,
        "set_state must keep time ({t} → {})",
        p.time()
    );
    ensure!(
        name,
        p.model_hash() == hash,
        "set_state must not change model_hash"
    );
    assert_close(
        name,
        &state(&p),
        &[q.clone(), v.clone()].concat(),
        1e-5,
        "set_state must set qpos and qvel",
    );
    ok(name, p.step(5), "step");
    let mut fresh = make();
    ensure!(
        name,
        fresh.model_hash() == hash,
        "two instances of the same model and parameters must have the same model_hash"
    );
    ok(name, fresh.set_state(&q, &v), "set_state");
    ok(name, fresh.step(5), "step");
    assert_close(
        name,
        &state(&p),
        &state(&fresh),
        1e-9,
        "set_state must zero the controls and the hidden state: stepping after it must equal a \
         fresh instance put in the same state (qpos, qvel)",
    );
    ensure!(
        name,
        matches!(
            fresh.restore(&Snapshot::new(0u8)),
            Err(PhysicsError::ForeignSnapshot)
        ),
        "a foreign snapshot must be refused"
    );

    check_apply(&mut make, claims, &mut draw);
}

/// The `apply` half of [`check_physics_with`], on an instance of its own.
fn check_apply<P: Physics>(
    make: &mut impl FnMut() -> P,
    claims: &PhysicsClaims<P>,
    draw: &mut impl FnMut(usize, f64) -> Vec<f64>,
) {
    let mut p = make();
    let name = p.backend();
    let nominal = TaskParams::nominal();
    let nu = p.n_actuators();
    let half = vec![0.5; nu];
    let v_test = draw(p.qvel().len(), 0.5);

    // apply resets.
    run(&mut p, &half, 5);
    ok(name, p.apply(&nominal), "nominal apply");
    assert_close(
        name,
        &p.qpos(),
        &p.qpos0(),
        1e-9,
        "apply must reset: qpos must be qpos0",
    );
    ensure!(
        name,
        p.qvel().iter().all(|v| *v == 0.0) && p.time().abs() < 1e-12,
        "apply must reset: qvel {:?} and time {} must be zero",
        p.qvel(),
        p.time()
    );
    let h_nom = p.model_hash();
    // The nominal dynamics from a moving start, and a snapshot of the nominal model.
    let q0 = p.qpos0();
    let trajectory = |p: &mut P| -> Vec<f64> {
        ok(name, p.set_state(&q0, &v_test), "set_state");
        run(p, &half, 10)
    };
    let nominal_run = trajectory(&mut p);
    let snap = p.snapshot();

    let mut hashes = Vec::new();
    for pert in &claims.perturbations {
        let params = nominal.clone().with(pert.clone());
        ok(
            name,
            p.apply(&params),
            &format!("claimed perturbation {pert:?}: apply"),
        );
        let h = p.model_hash();
        ensure!(
            name,
            h != h_nom,
            "claimed perturbation {pert:?} must change model_hash"
        );
        let perturbed = trajectory(&mut p);
        ensure!(
            name,
            !close(&perturbed, &nominal_run, 1e-9),
            "claimed perturbation {pert:?} must change the dynamics (the same start and controls \
             gave the same state)"
        );
        ensure!(
            name,
            matches!(p.restore(&snap), Err(PhysicsError::ForeignSnapshot)),
            "a snapshot of the nominal model must be foreign after {pert:?} changed model_hash"
        );
        hashes.push(h);
    }
    ok(name, p.apply(&nominal), "nominal apply");
    ensure!(
        name,
        p.model_hash() == h_nom,
        "apply must replace earlier perturbations: the nominal model_hash did not come back"
    );
    assert_close(
        name,
        &trajectory(&mut p),
        &nominal_run,
        1e-9,
        "apply must replace earlier perturbations: the nominal dynamics did not come back",
    );
    ok(
        name,
        p.restore(&snap),
        "restoring a snapshot after re-applying its parameters",
    );
    // A perturbation's hash does not depend on what was applied before it.
    for (pert, h) in claims.perturbations.iter().zip(&hashes).rev() {
        ok(name, p.apply(&nominal.clone().with(pert.clone())), "apply");
        ensure!(
            name,
            p.model_hash() == *h,
            "apply must replace earlier perturbations: {pert:?} hashed differently after others"
        );
    }

    // Unknown names and indices out of range: refused alike, the model kept.
    ok(name, p.apply(&nominal), "nominal apply");
    run(&mut p, &half, 2);
    let before = (p.model_hash(), state(&p));
    let refusals = [
        (
            Perturbation::ActuatorGain {
                index: nu,
                gain: 0.5,
            },
            "actuator",
        ),
        (
            Perturbation::JointDamping {
                joint: "no_such_joint".into(),
                damping: 1.0,
            },
            "joint",
        ),
        (
            Perturbation::LimbScale {
                body: "no_such_body".into(),
                size: 0.5,
                length: 1.0,
            },
            "body",
        ),
    ];
    for (pert, kind) in refusals {
        let r = p.apply(&nominal.clone().with(pert.clone()));
        ensure!(
            name,
            matches!(&r, Err(PhysicsError::UnknownName { kind: k, .. }) if *k == kind)
                || matches!(&r, Err(PhysicsError::Unsupported { .. })) && kind != "actuator",
            "{pert:?} must be an UnknownName error of kind {kind:?} (or Unsupported when the \
             backend has no such perturbation), got {r:?}"
        );
        ensure!(
            name,
            (p.model_hash(), state(&p)) == before,
            "a refused apply ({pert:?}) must leave the model and its state as they were"
        );
    }
    ensure!(
        name,
        matches!(
            p.body_position("no_such_body"),
            Err(PhysicsError::UnknownName { kind: "body", .. })
        ),
        "an unknown body must be an UnknownName error of kind \"body\""
    );

    if let Some(fall) = &claims.free_fall {
        check_free_fall(&mut p, fall);
    }
    if let Some(energy) = claims.energy {
        let zero_g = nominal
            .clone()
            .with(Perturbation::Gravity { value: [0.0; 3] });
        ok(name, p.apply(&zero_g), "zero-gravity apply");
        ok(name, p.set_state(&q0, &v_test), "set_state");
        ok(name, p.set_control(&vec![0.0; nu]), "set_control");
        let mut e = energy(&p);
        for k in 0..50 {
            ok(name, p.step(1), "step");
            let e2 = energy(&p);
            ensure!(
                name,
                e2 <= e + 1e-9 * (1.0 + e.abs()),
                "energy must not grow without input on a passive system: {e} → {e2} at step {k}"
            );
            e = e2;
        }
    }
}

/// Gravity acts: `fall.body` gains `gravity · t` of velocity.
fn check_free_fall<P: Physics>(p: &mut P, fall: &FreeFall) {
    let name = p.backend();
    let params = TaskParams::nominal().with(Perturbation::Gravity {
        value: fall.gravity,
    });
    ok(name, p.apply(&params), "gravity apply");
    let qpos = fall.qpos.clone().unwrap_or_else(|| p.qpos0());
    let zero_v = vec![0.0; p.qvel().len()];
    ok(name, p.set_state(&qpos, &zero_v), "set_state");
    let v0 = ok(name, p.body_linear_velocity(&fall.body), "body velocity");
    run(p, &vec![0.0; p.n_actuators()], fall.steps);
    let v1 = ok(name, p.body_linear_velocity(&fall.body), "body velocity");
    let t = fall.steps as f64 * p.timestep();
    let want = fall.gravity.map(|g| g * t);
    let err: f64 = (0..3)
        .map(|i| (v1[i] - v0[i] - want[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let size = want.iter().map(|w| w * w).sum::<f64>().sqrt();
    ensure!(
        name,
        err <= 0.1 * size,
        "gravity must act: body {:?} falling for {t} s under {:?} gained velocity {:?}, expected {want:?}",
        fall.body,
        fall.gravity,
        [v1[0] - v0[0], v1[1] - v0[1], v1[2] - v0[2]]
    );
}

/// What the toy backend ([`ToyPhysics`]) claims: an actuator gain, a joint damping and gravity
/// change its dynamics; the point mass falls freely under an in-plane gravity; its kinetic
/// energy `½‖qvel‖²` (unit mass, no potential under zero gravity) never grows without input.
pub fn toy_claims() -> PhysicsClaims<ToyPhysics> {
    PhysicsClaims {
        perturbations: vec![
            Perturbation::ActuatorGain {
                index: 0,
                gain: 0.5,
            },
            Perturbation::JointDamping {
                joint: "y".into(),
                damping: 4.0,
            },
            Perturbation::Gravity {
                value: [1.0, -2.0, -3.0],
            },
            Perturbation::BodyMass {
                body: "mass".into(),
                scale: 2.0,
            },
        ],
        free_fall: Some(FreeFall {
            body: "mass".into(),
            gravity: [0.0, -9.81, 0.0],
            qpos: None,
            steps: 5,
        }),
        energy: Some(|p: &ToyPhysics| {
            0.5 * p.params().mass * p.qvel().iter().map(|v| v * v).sum::<f64>()
        }),
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::testing::{ToyReach, ToyRun, toy_env, toy_family};

    #[test]
    fn toy_physics_survives_arbitrary_perturbations() {
        let c = check_arbitrary_perturbations(ToyPhysics::default, &["x", "y", "no_such"], 64, 3);
        assert!(c.applied > 0 && c.refused > 0, "{c:?}");
    }

    #[test]
    fn toy_physics_conforms() {
        check_physics(ToyPhysics::default);
        check_physics_with(ToyPhysics::default, &toy_claims());
        // With a perturbation applied by `make`, which the suite keeps.
        let params = toy_family().test[0].params.clone();
        check_physics_with(
            || {
                let mut p = ToyPhysics::default();
                p.apply(&params).expect("test task applies");
                p
            },
            &toy_claims(),
        );
    }

    #[test]
    fn toy_environments_conform() {
        let fam = toy_family();
        for mt in fam.train.iter().chain(&fam.test) {
            check_environment(|| toy_env(Arc::new(ToyRun), &mt.params).expect("env"), 500);
            check_environment(
                || toy_env(Arc::new(ToyReach::default()), &mt.params).expect("env"),
                500,
            );
        }
    }

    #[test]
    fn reward_batch_matches_environment() {
        let mut env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).unwrap();
        check_reward_batch(&mut env, 300, 4, 1e-5);
        let mut env = toy_env(Arc::new(ToyRun), &toy_family().test[0].params).unwrap();
        check_reward_batch(&mut env, 300, 4, 1e-5);
    }
}
