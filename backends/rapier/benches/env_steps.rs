//! Environment steps per second for the Rapier half-cheetah and ant: `ControlEnv<RapierPhysics>`
//! with the core's `HalfCheetah` and `Ant` tasks (action checks, 5 physics substeps of 0.01 s with
//! torques and the watchdog, observation, reward, termination), random actions, and a reset when
//! an episode ends (1000 steps, or the ant falling). Resets are inside the timed loop but rare.
//!
//! `ant_meshes` is the same ant with every capsule and the torso sphere replaced by an STL mesh
//! of it (16 segments around, 4 rings per cap: 160 vertices a capsule), which become convex
//! hulls: the cost of mesh collisions next to primitive ones.
//!
//! Run with `cargo bench -p mac-rapier --bench env_steps`.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mac_rapier::{RapierOptions, RapierPhysics, robots, write_stl};
use mac_rl::env::{ControlEnv, Environment};
use mac_rl::task::Task;
use mac_rl::task::ant::Ant;
use mac_rl::task::cheetah::HalfCheetah;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Triangles of a capsule along z (radius `r`, cylinder half-length `h`; a sphere for `h = 0`).
fn capsule_triangles(r: f32, h: f32) -> Vec<[[f32; 3]; 3]> {
    const AROUND: usize = 16;
    const RINGS: usize = 4;
    // Rings from the bottom pole to the top one: each cap's rings, then the other cap's.
    let mut rings: Vec<(f32, f32)> = Vec::new();
    for k in 0..=RINGS {
        let a = -std::f32::consts::FRAC_PI_2 * (1.0 - k as f32 / RINGS as f32);
        rings.push((r * a.cos(), r * a.sin() - h));
    }
    for k in 0..=RINGS {
        let a = std::f32::consts::FRAC_PI_2 * k as f32 / RINGS as f32;
        rings.push((r * a.cos(), r * a.sin() + h));
    }
    let point = |ring: usize, i: usize| {
        let (rad, z) = rings[ring];
        let t = std::f32::consts::TAU * i as f32 / AROUND as f32;
        [rad * t.cos(), rad * t.sin(), z]
    };
    let mut tris = Vec::new();
    for ring in 0..rings.len() - 1 {
        for i in 0..AROUND {
            let (a, b) = (point(ring, i), point(ring, i + 1));
            let (c, d) = (point(ring + 1, i), point(ring + 1, i + 1));
            tris.push([a, b, d]);
            tris.push([a, d, c]);
        }
    }
    tris
}

/// The ant with its capsules and torso sphere as STL meshes.
fn mesh_ant() -> RapierPhysics {
    let dir = std::env::temp_dir().join(format!("mac-rapier-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut text = robots::ANT_URDF.to_string();
    let mut n = 0;
    while let Some(start) = text.find("<capsule ").or_else(|| text.find("<sphere ")) {
        let end = start + text[start..].find("/>").expect("closed tag") + 2;
        let tag = text[start..end].to_string();
        let attr = |name: &str| -> f32 {
            tag.split(&format!("{name}=\""))
                .nth(1)
                .and_then(|v| v.split('"').next())
                .map_or(0.0, |v| v.parse().expect("number"))
        };
        let file = format!("shape_{n}.stl");
        write_stl(
            &dir.join(&file),
            &capsule_triangles(attr("radius"), attr("length") / 2.0),
        )
        .expect("write mesh");
        text.replace_range(start..end, &format!("<mesh filename=\"{file}\"/>"));
        n += 1;
    }
    let opts = RapierOptions {
        mesh_dir: Some(dir),
        ..robots::ant_options()
    };
    RapierPhysics::from_urdf_str_named(&text, "ant_meshes", opts).expect("mesh ant loads")
}

fn bench_robot(c: &mut Criterion, robot: &str, task: Arc<dyn Task>) {
    let physics: RapierPhysics = if robot == "ant_meshes" {
        mesh_ant()
    } else {
        robots::load(robot).expect("robot loads")
    };
    let mut env = ControlEnv::new(physics, task).expect("environment");
    let mut rng = StdRng::seed_from_u64(1);
    let actions: Vec<Vec<f64>> = (0..1000)
        .map(|_| {
            (0..env.action_dim())
                .map(|_| rng.random_range(-1.0..=1.0))
                .collect()
        })
        .collect();
    env.reset(Some(0)).expect("reset");
    let mut k = 0;
    let mut group = c.benchmark_group("rapier_env_steps");
    group.throughput(Throughput::Elements(1));
    group.bench_function(robot, |b| {
        b.iter(|| {
            let s = env.step(&actions[k % actions.len()]).expect("step");
            k += 1;
            if s.done() {
                env.reset(None).expect("reset");
            }
            black_box(s.reward)
        })
    });
    group.finish();
}

fn env_steps(c: &mut Criterion) {
    bench_robot(c, "half_cheetah", Arc::new(HalfCheetah::new()));
    bench_robot(c, "ant", Arc::new(Ant::new()));
    bench_robot(c, "ant_meshes", Arc::new(Ant::new()));
}

criterion_group!(benches, env_steps);
criterion_main!(benches);
