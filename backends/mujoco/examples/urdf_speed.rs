//! Steps a URDF robot on MuJoCo the way `mac-rapier`'s `urdf_corpus` example steps it on
//! Rapier, for a speed comparison of the two engines on the same file: MuJoCo's own URDF import
//! (visual meshes discarded), a free joint on the root when `--floating`, a floor plane, one
//! motor per hinge or slide joint with gear = its URDF `<limit effort>`, a 0.01 s step
//! (`--timestep` for another: MuJoCo's own default is 0.002 s), and controls uniform in
//! `[-1, 1]` redrawn every 0.05 s from a fixed seed, and the armature `mac-rapier` gives by
//! default (gear / 1000 rad/s²; `--rated-acceleration none` for none).
//!
//! ```text
//! cargo run --release -p mac-mujoco --example urdf_speed -- ROBOT.urdf [--floating] [--fuse]
//!     [--package-path DIR]
//!     [--seconds 10] [--seed 0] [--integrator Euler|implicitfast] [--print-mjcf]
//!     [--rated-acceleration A|none] [--timestep DT]
//! ```
//! Prints the simulated time reached, whether the state stayed finite, physics steps per
//! second of wall time and simulated seconds per wall second (the figure that compares engines
//! stepping at different time steps). Only robots whose collision shapes are primitives or
//! STL/OBJ meshes load (MuJoCo reads no Collada); `package://` URIs are resolved against
//! `--package-path`.

use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use mac_mujoco::MujocoPhysics;
use mac_rl::physics::Physics;
use mujoco_rs::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The options, printed by `--help` and after a bad argument.
const USAGE: &str = "usage: urdf_speed ROBOT.urdf [--floating] [--fuse] [--package-path DIR] [--seconds 10] [--seed 0] \
    [--integrator Euler|implicitfast] [--print-mjcf] [--rated-acceleration A|none] [--timestep DT]";

/// Seconds between control draws, as in `urdf_corpus` (5 steps of 0.01 s).
const CONTROL_PERIOD: f64 = 0.05;

/// Name and effort limit (1 when absent or 0, the gear `mac-rapier` gives) of every revolute,
/// continuous and prismatic joint, in file order.
fn efforts(robot: &urdf_rs::Robot) -> Vec<(String, f64)> {
    use urdf_rs::JointType::{Continuous, Prismatic, Revolute};
    robot
        .joints
        .iter()
        .filter(|j| matches!(j.joint_type, Revolute | Continuous | Prismatic))
        .map(|j| {
            let e = j.limit.effort;
            (j.name.clone(), if e > 0.0 { e } else { 1.0 })
        })
        .collect()
}

/// The link that is no joint's child (the first such, in file order).
fn root_link(robot: &urdf_rs::Robot) -> Option<String> {
    let children: std::collections::HashSet<&str> =
        robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    robot
        .links
        .iter()
        .map(|l| l.name.clone())
        .find(|l| !children.contains(l.as_str()))
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let (mut path, mut floating, mut seconds, mut seed) = (None, false, 10.0, 0u64);
    let mut fuse = false;
    let mut package_path: Option<String> = None;
    let (mut integrator, mut print) = ("Euler".to_string(), false);
    let mut rated_acceleration = Some(1000.0);
    let mut timestep = 0.01f64;
    while let Some(a) = args.next() {
        let mut value = || args.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--floating" => floating = true,
            "--fuse" => fuse = true,
            "--package-path" => package_path = Some(value()?),
            "--seconds" => seconds = value()?.parse()?,
            "--seed" => seed = value()?.parse()?,
            "--integrator" => integrator = value()?,
            "--print-mjcf" => print = true,
            "--timestep" => timestep = value()?.parse()?,
            "--rated-acceleration" => {
                let v = value()?;
                rated_acceleration = if v == "none" { None } else { Some(v.parse()?) };
            }
            "--help" | "-h" => {
                println!("{USAGE}");
                return Ok(());
            }
            _ if a.starts_with("--") => bail!("unknown option {a}\n{USAGE}"),
            _ => path = Some(a),
        }
    }
    let path = path.context(USAGE)?;
    if !(timestep.is_finite() && timestep > 0.0 && timestep <= CONTROL_PERIOD) {
        bail!("--timestep {timestep}: expected a step in (0, {CONTROL_PERIOD}] s");
    }
    let substeps = ((CONTROL_PERIOD / timestep).round() as usize).max(1);
    let mut urdf = std::fs::read_to_string(&path).with_context(|| format!("reading {path}"))?;
    // MuJoCo reads `package://` as a relative path: point it at the package folder instead.
    if let Some(dir) = &package_path {
        urdf = urdf.replace("package://", &format!("{}/", dir.trim_end_matches('/')));
    }
    let parsed = urdf_rs::read_from_string(&urdf).with_context(|| format!("parsing {path}"))?;
    // MuJoCo's URDF extension: drop visual meshes, make inertias no solid body has physical
    // (`balanceinertia`, as `mac-rapier`'s loader does by its own rule), and keep every link a
    // body unless
    // `--fuse` (MuJoCo's own URDF default, `fusestatic`, merges links on fixed joints into their
    // parents, as `RapierOptions::fuse_fixed_links` does). The free joint goes on the root in
    // the spec, before compiling: a root without a joint would be fused into the world.
    let robot = urdf.find("<robot").context("no <robot> element")?;
    let open = urdf[robot..].find('>').context("unclosed <robot")? + robot + 1;
    let mut text = urdf.clone();
    text.insert_str(
        open,
        &format!(r#"<mujoco><compiler fusestatic="{fuse}" discardvisual="true" balanceinertia="true"/></mujoco>"#),
    );
    let mut spec = MjSpec::from_xml_string(&text).map_err(|e| anyhow::anyhow!("MuJoCo: {e:?}"))?;
    if floating {
        let root = root_link(&parsed).context("no root link in the URDF")?;
        spec.world_body_mut()
            .child_mut(&root)
            .with_context(|| format!("MuJoCo has no body `{root}` under the world"))?
            .add_free_joint()
            .set_name("root")
            .map_err(|e| anyhow::anyhow!("naming the free joint: {e:?}"))?;
    }
    spec.compile()
        .map_err(|e| anyhow::anyhow!("compiling {path}: {e:?}"))?;
    let mut mjcf = spec
        .save_xml_string(1 << 24)
        .map_err(|e| anyhow::anyhow!("saving MJCF: {e:?}"))?;
    // The edits are textual on MuJoCo's own saved MJCF, whose layout is regular.
    let floor = r#"<geom name="floor" type="plane" size="0 0 1"/>"#;
    let world = mjcf.find("<worldbody>").context("no <worldbody>")? + "<worldbody>".len();
    mjcf.insert_str(world, floor);
    // The armature mac-rapier's defaults give (`RapierOptions::rated_acceleration`).
    if let Some(a) = rated_acceleration {
        for (n, e) in efforts(&parsed) {
            let tag = format!("<joint name=\"{n}\"");
            if let Some(k) = mjcf.find(&tag) {
                mjcf.insert_str(k + tag.len(), &format!(" armature=\"{}\"", e / a));
            }
        }
    }
    let motors: String = efforts(&parsed)
        .iter()
        .filter(|(n, _)| mjcf.contains(&format!("name=\"{n}\"")))
        .map(|(n, e)| format!(r#"<motor joint="{n}" gear="{e}" ctrlrange="-1 1"/>"#))
        .collect();
    let close = mjcf.rfind("</mujoco>").context("no </mujoco>")?;
    mjcf.insert_str(close, &format!("<actuator>{motors}</actuator>"));
    let opt = format!(r#"<option timestep="{timestep}" integrator="{integrator}"/>"#);
    let head = mjcf.find('>').context("empty MJCF")? + 1;
    mjcf.insert_str(head, &opt);
    if print {
        println!("{mjcf}");
    }
    let mut physics = MujocoPhysics::from_xml_string(mjcf, path.clone())?;
    let nu = physics.n_actuators();
    let mut rng = StdRng::seed_from_u64(seed);
    let controls = (seconds / (physics.timestep() * substeps as f64)).round() as usize;
    let start = Instant::now();
    let mut steps = 0;
    let mut outcome = "stable".to_string();
    for _ in 0..controls {
        let u: Vec<f64> = (0..nu).map(|_| rng.random_range(-1.0..=1.0)).collect();
        match physics
            .set_control(&u)
            .and_then(|()| physics.step(substeps))
        {
            Ok(()) => steps += substeps,
            Err(e) => {
                // MuJoCo has reset the state (and its clock): the error holds the time.
                let at = match &e {
                    mac_rl::physics::PhysicsError::Diverged { time, .. } => *time,
                    _ => physics.time(),
                };
                outcome = format!("diverged at {at:.2} s: {e}");
                break;
            }
        }
        if !physics.qvel().iter().all(|v| v.is_finite()) {
            outcome = format!("non-finite at {:.2} s", physics.time());
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let simulated = steps as f64 * physics.timestep();
    println!(
        "{path}: {nu} actuators, {} base{}, {integrator}, step {} s: {outcome}, {simulated:.1} s \
         simulated, {:.0} steps/s, {:.1} simulated s per wall s",
        if floating { "floating" } else { "fixed" },
        if fuse { " (fixed links fused)" } else { "" },
        physics.timestep(),
        steps as f64 / wall,
        simulated / wall
    );
    Ok(())
}
