//! A pendulum's small-angle period matches 2π√(L/g) within 2%, at the nominal gravity and at a
//! perturbed one (so `Perturbation::Gravity` really changes the dynamics).

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use mac_rapier::{JointExtras, RapierOptions, robots};
use mac_rl::physics::{Perturbation, Physics, TaskParams};

/// Mean period from the upward zero crossings of the angle over `t_end` seconds.
fn measured_period(g: f64) -> f64 {
    let opts = RapierOptions {
        // No damping: the period of the ideal pendulum.
        joints: BTreeMap::from([(
            "hinge".to_string(),
            JointExtras {
                damping: Some(0.0),
                ..JointExtras::default()
            },
        )]),
        ..robots::pendulum_options()
    };
    let mut p = robots::pendulum_with(opts).unwrap();
    p.apply(&TaskParams::nominal().with(Perturbation::Gravity {
        value: [0.0, 0.0, -g],
    }))
    .unwrap();
    p.set_state(&[0.05], &[0.0]).unwrap();
    let mut crossings = Vec::new();
    let mut prev = p.qpos()[0];
    while p.time() < 12.0 {
        p.step(1).unwrap();
        let q = p.qpos()[0];
        if prev < 0.0 && q >= 0.0 {
            // Linear interpolation of the crossing time within the step.
            let frac = -prev / (q - prev);
            crossings.push(p.time() - p.timestep() * (1.0 - frac));
        }
        prev = q;
    }
    assert!(crossings.len() >= 3, "too few oscillations: {crossings:?}");
    (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
}

#[test]
fn small_angle_period_matches_the_formula() {
    for g in [9.81f64, 4.0] {
        let expected = 2.0 * std::f64::consts::PI * (1.0 / g).sqrt();
        let t = measured_period(g);
        let err = (t - expected).abs() / expected;
        eprintln!(
            "g = {g}: period {t:.4} s, formula {expected:.4} s, error {:.3}%",
            100.0 * err
        );
        assert!(err < 0.02, "g = {g}: period {t} vs {expected}");
    }
}
