//! HalfCheetah-pier: a block moves when the cheetah lands on it, and less with more damping.

mod common;

use mac_mujoco::robots;
use mac_rl::physics::Physics;
use mac_rl::task::cheetah::{PIER_BLOCKS, block_dampings};

struct Landing {
    /// Largest sink of block 1 (under the cheetah) below its rest height.
    sink: f64,
    /// Sink 3 substeps after the first contact.
    early_sink: f64,
    /// Fastest downward speed of block 1.
    speed: f64,
    /// Largest motion of any block the cheetah does not touch.
    others: f64,
}

fn drop_cheetah(damping: f64) -> Landing {
    let mut p = robots::half_cheetah_pier().expect("pier");
    p.apply(&block_dampings([damping; PIER_BLOCKS]))
        .expect("task applies");
    // Blocks start at their rest height under their own weight (m g / k), so only the cheetah
    // moves them; the cheetah starts 1 m up, above block 1 (centred at x = 0).
    let mass = p.body_mass("block_1").expect("block");
    let rest = -mass * 9.81 / 150.0;
    let mut q = p.qpos0();
    q[..PIER_BLOCKS].fill(rest);
    p.set_state(&q, &[0.0; 17]).expect("state");
    p.set_control(&[0.0; 6]).expect("control");
    let mut out = Landing {
        sink: 0.0,
        early_sink: 0.0,
        speed: 0.0,
        others: 0.0,
    };
    let mut contact = None;
    for k in 0..150_usize {
        p.step(1).expect("step");
        let (q, v) = (p.qpos(), p.qvel());
        let sink = rest - q[1];
        if contact.is_none() && sink > 1e-4 {
            contact = Some(k);
        }
        if contact == Some(k.saturating_sub(3)) {
            out.early_sink = sink;
        }
        out.sink = out.sink.max(sink);
        out.speed = out.speed.max(-v[1]);
        for (b, qb) in q[..PIER_BLOCKS].iter().enumerate() {
            if b != 1 {
                out.others = out.others.max((qb - rest).abs());
            }
        }
    }
    assert!(contact.is_some(), "the cheetah must land on block 1");
    out
}

#[test]
fn block_moves_under_the_cheetah_and_damping_slows_it() {
    let soft = drop_cheetah(0.01);
    assert!(
        soft.sink > 0.05,
        "block 1 sinks {} m under the cheetah",
        soft.sink
    );
    assert!(
        soft.others < 1e-9,
        "untouched blocks stay still ({})",
        soft.others
    );
    let mut previous = soft;
    for damping in [5.0, 10.0, 50.0] {
        let l = drop_cheetah(damping);
        assert!(l.sink > 0.05, "damping {damping}: the block still moves");
        assert!(
            l.speed < previous.speed && l.early_sink < previous.early_sink,
            "damping {damping}: speed {} (before {}), early sink {} (before {})",
            l.speed,
            previous.speed,
            l.early_sink,
            previous.early_sink
        );
        previous = l;
    }
}
