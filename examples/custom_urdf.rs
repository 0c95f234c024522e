//! Bring your own robot: load a URDF, meta-train an ENN with REPTILE on a gravity family, and run
//! MAC on unseen gravities, on the pure-Rust Rapier backend.
//!
//! ```text
//! cargo run --release --example custom_urdf -- robots/urdf/two_link_arm.urdf
//! cargo run --release --example custom_urdf -- my_robot.urdf --actuate shoulder,elbow --gear 5
//! cargo run --release --example custom_urdf -- my_legged.urdf --floating
//! cargo run --release --example custom_urdf -- my_legged.urdf --floating --height 0.6
//! cargo run --release --example custom_urdf -- robots/urdf/two_link_arm.urdf --save-episodes runs/arm
//! ```
//! `--save-episodes` keeps each MAC episode, and prints the `mac-bench video` command that
//! replays it on Rapier and draws it (an MP4 and a contact sheet).
//! A floating robot starts with its lowest collision point just above the floor unless
//! `--height` is given. STL and OBJ collision meshes load; `package://` URIs are looked up in
//! `--package-path` folders, `ROS_PACKAGE_PATH` and the folders above the URDF. Mimic joints
//! follow their leaders and ball joints are passive; neither is an actuator.
//! The task holds every joint half a radian (or metre) from its start position (`JointReach`).
//! MAC's reference behaviour is a joint-space PD controller tuned for the nominal gravity: MAC
//! reproduces what it does at 9.81 m/s² under other gravities, using the adapted model.

use std::sync::Arc;

use anyhow::{Context as _, Result, bail};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use mac_rapier::tasks::{gravity_family, joint_reach};
use mac_rapier::{CustomRobot, RapierPhysics};
use mac_rl::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[derive(Parser, Debug)]
#[command(about = "Meta-train on a gravity family of your URDF robot and run MAC")]
struct Args {
    /// The URDF file.
    urdf: std::path::PathBuf,
    /// Comma-separated joints to actuate (default: every revolute and prismatic joint).
    #[arg(long, value_delimiter = ',')]
    actuate: Vec<String>,
    /// Torque (N·m) or force (N) per unit control; 0 keeps the URDF's `<limit effort>`.
    #[arg(long, default_value_t = 0.0)]
    gear: f64,
    /// The robot's root moves freely (legged robots) instead of being fixed to the world.
    #[arg(long)]
    floating: bool,
    /// Height of the root at the start, in metres (default: 0 for a fixed base; a floating
    /// robot starts with its lowest point just above the floor).
    #[arg(long)]
    height: Option<f64>,
    /// Folders holding the packages of `package://` mesh URIs (comma-separated).
    #[arg(long, value_delimiter = ',')]
    package_path: Vec<std::path::PathBuf>,
    /// Training gravities (m/s², downwards).
    #[arg(long, value_delimiter = ',', default_value = "6,9.81,13")]
    train: Vec<f64>,
    /// Unseen test gravities.
    #[arg(long, value_delimiter = ',', default_value = "8,11.5")]
    test: Vec<f64>,
    /// Random-action rollouts per training task.
    #[arg(long, default_value_t = 10)]
    rollouts: usize,
    /// REPTILE meta-iterations.
    #[arg(long, default_value_t = 1000)]
    iterations: usize,
    /// Control steps per test episode.
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Master seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Save every MAC test episode (task, seed, actions, rewards) as JSON into this folder, for
    /// `mac-bench video --urdf FILE --episode FILE.json` to replay and draw.
    #[arg(long)]
    save_episodes: Option<std::path::PathBuf>,
}

fn bar(len: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} {elapsed_precise}")
            .expect("static template")
            .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

/// Writes one MAC episode as the JSON `mac-bench video --urdf` replays, and says how to draw it.
fn save_episode(
    dir: &std::path::Path,
    args: &Args,
    task: &str,
    params: &TaskParams,
    recs: &[StepRecord],
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    // "g = 11.5" → "g_11_5": one underscore per run of other characters.
    let file = task
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join("_");
    let path = dir.join(format!("{file}.json"));
    let json = serde_json::json!({
        "task": task,
        "params": params,
        "seed": args.seed,
        "actions": recs.iter().map(|r| &r.action).collect::<Vec<_>>(),
        "rewards": recs.iter().map(|r| r.reward).collect::<Vec<_>>(),
    });
    std::fs::write(&path, serde_json::to_string(&json)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    let mut flags = String::new();
    if args.floating {
        flags.push_str(" --floating");
    }
    if let Some(h) = args.height {
        flags.push_str(&format!(" --height {h}"));
    }
    let list = |v: Vec<String>| v.join(",");
    if !args.package_path.is_empty() {
        let p = args.package_path.iter().map(|p| p.display().to_string());
        flags.push_str(&format!(" --package-path {}", list(p.collect())));
    }
    if !args.actuate.is_empty() {
        flags.push_str(&format!(" --actuate {}", list(args.actuate.clone())));
    }
    if args.gear > 0.0 {
        flags.push_str(&format!(" --gear {}", args.gear));
    }
    println!(
        "saved {}; draw it: cargo run --release -p mac-bench -- video --urdf {}{flags} --episode {}",
        path.display(),
        args.urdf.display(),
        path.display()
    );
    Ok(())
}

fn main() -> Result<()> {
    let args = Args::parse();
    let robot = CustomRobot {
        floating: args.floating,
        height: args.height,
        package_paths: args.package_path.clone(),
        actuate: args.actuate.clone(),
        gear: args.gear,
    };
    let physics = robot
        .load(&args.urdf)
        .with_context(|| format!("loading {}", args.urdf.display()))?;
    for note in physics.loader_notes() {
        println!("note: {note}");
    }
    if !physics.is_floating() && physics.looks_legged() {
        println!(
            "note: the robot looks legged but its base is fixed to the world at height {:.2} m; \
             if it walks, run with --floating (and --height if it should not start on the floor)",
            args.height.unwrap_or(0.0)
        );
    }
    if physics.n_actuators() == 0 {
        bail!("{}: no actuated joint", args.urdf.display());
    }
    println!(
        "{}: {} joints {:?}, actuators {:?}, {:.2} kg",
        physics.source_label(),
        physics.joint_names().len(),
        physics.joint_names(),
        physics.actuator_joints(),
        physics.total_mass()
    );
    if !physics.mimic_joints().is_empty() || !physics.ball_joints().is_empty() {
        println!(
            "mimic joints (follow their leaders) {:?}, ball joints (passive) {:?}",
            physics.mimic_joints(),
            physics.ball_joints()
        );
    }
    if physics.is_floating() {
        println!("the root starts at height {:.3} m", physics.qpos0()[2]);
    }
    let reach = joint_reach(&physics, None);
    let target = reach.target.clone();
    let task: Arc<dyn Task> = Arc::new(reach);
    let family = gravity_family("custom_gravity", &args.train, &args.test);
    let make_env = |params: &TaskParams| -> Result<ControlEnv<RapierPhysics>> {
        Ok(ControlEnv::with_params(
            physics.clone(),
            task.clone(),
            params.clone(),
        )?)
    };

    // 1. Random-action data in every training task.
    let pb = bar((family.train.len() * args.rollouts) as u64, "collect");
    let mut data = Vec::new();
    for (i, mt) in family.train.iter().enumerate() {
        let mut env = make_env(&mt.params)?;
        let cfg = CollectConfig {
            rollouts: args.rollouts,
            rollout_len: 100,
            seed: args.seed.wrapping_add(i as u64 * 7919),
            ..CollectConfig::default()
        };
        data.push(collect_random(&mut env, &cfg, |_, _| pb.inc(1))?);
    }
    pb.finish();

    // 2. REPTILE meta-training of an ENN (one embedding per training gravity).
    let (sd, ad) = (task.observation_dim(), task.action_dim());
    let cfg = ModelConfig {
        hidden: vec![128, 128],
        embedding_dim: 4,
        seed: args.seed,
        ..ModelConfig::default()
    };
    let mut model = NeuralModel::new(sd, ad, family.train.len(), cfg)?;
    let rc = ReptileConfig {
        iterations: args.iterations,
        inner_steps: 10,
        inner_lr: 0.01,
        outer_lr: 0.5,
        seed: args.seed,
        ..ReptileConfig::default()
    };
    let pb = bar(args.iterations as u64, "meta-train");
    let losses = reptile_train(&mut model, &data, &rc, 0, |_, p| {
        pb.set_position(p.iteration as u64 + 1);
        true
    })?;
    pb.finish();
    println!(
        "meta-training loss {:.4} -> {:.4}",
        losses.first().copied().unwrap_or(f32::NAN),
        losses.last().copied().unwrap_or(f32::NAN)
    );

    // 3. The reference behaviour: joint-space PD towards the target, clamped to the controls.
    // Observation indices of each actuated joint's position and velocity (after the root).
    let n = target.len();
    let (qo, vo) = if physics.is_floating() {
        (7, 6)
    } else {
        (0, 0)
    };
    let offsets = physics.joint_offsets();
    let acts: Vec<(usize, usize)> = physics
        .actuator_joints()
        .iter()
        .filter_map(|a| physics.joint_names().iter().position(|j| j == a))
        .map(|j| (offsets[j].0 - qo, offsets[j].1 - vo))
        .collect();
    let policy = Arc::new(FnPolicy::new(sd, ad, move |o: &[f64]| {
        acts.iter()
            .map(|&(q, v)| (2.0 * (target[q] - o[q]) - 0.3 * o[n + v]).clamp(-1.0, 1.0))
            .collect()
    }));
    let reference = family
        .reference_index()
        .context("the reference gravity is one of the training tasks")?;

    // 4. MAC on the unseen gravities, against random actions.
    for mt in &family.test {
        let mac_cfg = MacConfig {
            population: 512,
            horizon: 8,
            elites: 32,
            seed: args.seed,
            ..MacConfig::default()
        };
        let mut mac = Mac::for_model(mac_cfg, task.clone(), policy.clone(), &model, reference)?;
        let mut env = make_env(&mt.params)?;
        let obs = env.reset(Some(args.seed))?;
        let mut agent = Agent::with_window(&model, &mut mac, 16);
        let pb = bar(args.steps as u64, &mt.name);
        let recs = agent.run(&mut env, obs, args.steps, |_| pb.inc(1))?;
        pb.finish();
        let mac_return: f64 = recs.iter().map(|r| r.reward).sum();
        let likely = recs.last().and_then(|r| r.likely_task);
        if let Some(dir) = &args.save_episodes {
            save_episode(dir, &args, &mt.name, &mt.params, &recs)?;
        }

        let mut env = make_env(&mt.params)?;
        env.reset(Some(args.seed))?;
        let mut rng = StdRng::seed_from_u64(args.seed);
        let mut random_return = 0.0;
        for _ in 0..recs.len() {
            let a: Vec<f64> = (0..ad).map(|_| rng.random_range(-1.0..=1.0)).collect();
            let s = env.step(&a)?;
            random_return += s.reward;
            if s.done() {
                break;
            }
        }
        println!(
            "{}: MAC return {mac_return:.2}, random actions {random_return:.2}; \
             most likely training task {:?}",
            mt.name,
            likely.map(|i| family.train[i].name.as_str())
        );
    }
    Ok(())
}
