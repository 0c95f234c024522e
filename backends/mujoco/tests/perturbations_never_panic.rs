//! Arbitrary task perturbations (the model edits of the task families) never panic the
//! Mujoco backend: on every shipped robot, lists of perturbations with any values (NaN,
//! infinities, negative or huge factors, unknown bodies and joints, out-of-range actuators) are
//! applied or refused with a typed error, a refusal changes nothing, and stepping an accepted
//! one works or reports divergence ([`check_arbitrary_perturbations`]).

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use mac_mujoco::robots;
use mac_rl::testing::check_arbitrary_perturbations;

/// Real names of the robots' bodies and joints, and some that exist nowhere.
const NAMES: [&str; 10] = [
    "torso",
    "bthigh",
    "fshin",
    "ffoot",
    "bfoot",
    "hip_1",
    "ankle_4",
    "aux_3_geom",
    "",
    "no_such",
];

#[test]
fn any_perturbation_is_applied_or_refused() {
    for (i, robot) in robots::ROBOTS.iter().enumerate() {
        let counts =
            check_arbitrary_perturbations(|| robots::load(robot).unwrap(), &NAMES, 64, i as u64);
        eprintln!("{robot}: {counts:?}");
        assert!(
            counts.applied > 0 && counts.refused > 0,
            "{robot}: {counts:?}"
        );
    }
}
