//! Ant-disabled: the halved leg's geoms are half size, everything else is unchanged, and the
//! recompiled model keeps the leg attached.

mod common;

use mac_mujoco::robots;
use mac_rl::physics::Physics;
use mac_rl::task::ant::{LEG_HIPS, disabled_family};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn halved_leg_geoms_are_half_size_and_others_unchanged() {
    let nominal = robots::ant().expect("ant");
    let names = nominal.geom_names();
    let fam = disabled_family();
    for (leg, mt) in fam.train.iter().skip(1).chain(&fam.test).enumerate() {
        let mut p = robots::ant().expect("ant");
        p.apply(&mt.params).expect("task applies");
        let hip = LEG_HIPS[leg];
        let lower = format!("lower_leg_{}", leg + 1);
        let mut halved: Vec<String> = p.body_geoms(hip).expect("hip geoms");
        halved.extend(p.body_geoms(&lower).expect("lower geoms"));
        assert_eq!(halved.len(), 2, "thigh and ankle capsules");
        for name in &names {
            let before = nominal.geom_size(name).expect("geom");
            let after = p.geom_size(name).expect("geom");
            if halved.contains(name) {
                assert!(close(after[0], before[0] / 2.0), "{name}: radius halved");
                assert!(
                    close(after[1], before[1] / 2.0),
                    "{name}: half-length halved"
                );
            } else {
                assert_eq!(after, before, "leg {leg}: {name} must be untouched");
            }
        }
        // Mass follows the volume (1/8); the torso and the strut keep theirs.
        for b in [hip, lower.as_str()] {
            let (m0, m1) = (
                nominal.body_mass(b).expect("mass"),
                p.body_mass(b).expect("mass"),
            );
            assert!(close(m1, m0 / 8.0), "{b}: mass {m1} vs {m0}/8");
        }
        assert_eq!(p.body_mass("torso").ok(), nominal.body_mass("torso").ok());
        // The shortened thigh still ends where the lower leg starts.
        let h = p.body_position(hip).expect("hip");
        let l = p.body_position(&lower).expect("lower");
        let h0 = nominal.body_position(hip).expect("hip");
        let l0 = nominal.body_position(&lower).expect("lower");
        assert_eq!(h, h0, "the hip stays where it was");
        for k in 0..3 {
            assert!(
                close(l[k] - h[k], (l0[k] - h0[k]) / 2.0),
                "thigh length halved"
            );
        }
        assert_ne!(p.model_hash(), nominal.model_hash());
    }
}
