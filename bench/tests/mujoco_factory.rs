//! The MuJoCo factory builds every paper benchmark and reports the robots' posture.

use mac_bench::{EnvFactory, RunnerError, backends};
use mac_rl::task::paper::BENCHMARKS;

#[test]
fn factory_builds_every_family_and_names_unknown_ones() {
    let f = backends::mujoco();
    assert_eq!(f.backend(), "mujoco");
    assert_eq!(f.families(), BENCHMARKS.map(String::from).to_vec());
    for name in f.families() {
        let spec = f.family(&name).expect("family");
        let mut hashes = Vec::new();
        for mt in spec.family.train.iter().chain(&spec.family.test) {
            let mut built = f.make(&name, &mt.params).expect("environment");
            let obs = built.env.reset(Some(3)).expect("reset");
            assert_eq!(obs.len(), spec.task.observation_dim());
            // The Ant's free torso and the cheetah's pitch are both upright after a reset.
            let p = f
                .posture(&name, &obs)
                .expect("every paper robot has a probe");
            assert!(p.up_z > 0.9, "{name}: upright after reset ({})", p.up_z);
            hashes.push(built.model_hash);
        }
        // Every meta-task of a family is a different robot (or a different control mask).
        let n = hashes.len();
        hashes.sort_unstable();
        hashes.dedup();
        assert_eq!(hashes.len(), n, "{name}: meta-tasks must hash differently");
    }
    assert!(matches!(
        f.family("walker"),
        Err(RunnerError::UnknownFamily { .. })
    ));
    assert!(f.versions().iter().any(|(_, v)| v == "3.17.0"));
}
