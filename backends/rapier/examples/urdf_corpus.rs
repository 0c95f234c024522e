//! Runs every URDF below a folder through the Rapier loader and a short random-torque rollout,
//! printing one line per robot: whether it loaded (or why not), whether it stayed within the
//! watchdog's bounds and above the floor for the whole rollout (or when and on what it
//! diverged, or when it was driven more than 5 cm into the floor), and the physics steps per
//! second of wall time.
//!
//! ```text
//! bash scripts/urdf-corpus.sh                # downloads the corpus, then runs this
//! cargo run --release -p mac-rapier --example urdf_corpus -- SHARE_DIR [--seconds 10] [--seed 0]
//!     [--only NAME]... [--armature A] [--damping D] [--iterations N] [--pgs-iterations N]
//!     [--timestep DT] [--soft-ccd D] [--fuse] [--fast] [--max-hull-vertices N|none]
//!     [--drive torque|rated_speed] [--rated-acceleration A|none]
//! ```
//! `SHARE_DIR` is searched recursively for `*.urdf` and is the package path of `package://` URIs.
//! A robot gets a floating base on a floor when it looks legged (two or more limbs hang off its
//! root), reaches more than 10 cm below its root and has no `world` link, else a fixed base. Controls are uniform in `[-1, 1]` (times
//! each joint's `<limit effort>`, the default gear), redrawn every 0.05 s, from a fixed seed.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use mac_rapier::{Base, Drive, RapierOptions, RapierPhysics};
use mac_rl::physics::{Physics, PhysicsError};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Physics steps per control step (0.05 s at the default 0.01 s timestep).
const SUBSTEPS: usize = 5;

/// How far (m) below the root origin a legged-looking robot must reach, with its root at the
/// origin, to be taken as standing on legs.
const LEG_DROP: f64 = 0.1;

/// Height (m) above the floor at which a fixed-base robot that would start on or through the
/// floor is mounted instead.
const FIXED_CLEARANCE: f64 = 0.01;

/// Depth (m) of a collision shape's lowest point below the floor, read after every control
/// step, beyond which a rollout counts as driven through the floor: deeper than the transient
/// penetration of Rapier's soft contacts under a falling or kicking robot.
const FLOOR_DEPTH: f64 = 0.05;

/// The options, printed by `--help` and after a bad argument.
const USAGE: &str = "usage: urdf_corpus SHARE_DIR [--seconds 10] [--seed 0] [--only NAME]... \
    [--armature A] [--damping D] [--iterations N] [--pgs-iterations N] [--timestep DT] \
    [--soft-ccd D] [--fuse] [--fast] [--max-hull-vertices N|none] \
    [--drive torque|rated_speed] [--rated-acceleration A|none]";

struct Args {
    share: PathBuf,
    seconds: f64,
    seed: u64,
    /// Only robots whose path contains one of these.
    only: Vec<String>,
    /// Changes to the default options, for stability experiments.
    tuning: Tuning,
}

/// Option changes tried on the whole corpus (`--armature`, `--damping`, `--iterations`,
/// `--pgs-iterations`, `--timestep`, `--soft-ccd`, ...); none by default.
#[derive(Default)]
struct Tuning {
    armature: Option<f64>,
    damping: Option<f64>,
    iterations: Option<usize>,
    pgs_iterations: Option<usize>,
    timestep: Option<f64>,
    soft_ccd: Option<f64>,
    /// `--rated-acceleration A` (`none` for no effort-scaled armature).
    rated_acceleration: Option<Option<f64>>,
    /// `--drive torque`: explicit torques instead of the default rated-speed motors.
    torque: bool,
    /// `--fuse`: merge links on fixed joints into their parents (`fuse_fixed_links`).
    fuse: bool,
    /// `--fast`: start from `RapierOptions::fast()` instead of the defaults.
    fast: bool,
    /// `--max-hull-vertices N|none`.
    max_hull_vertices: Option<Option<usize>>,
}

fn parse_args() -> Result<Args> {
    let mut it = std::env::args().skip(1);
    let mut share = None;
    let (mut seconds, mut seed) = (10.0, 0);
    let mut only = Vec::new();
    let mut tuning = Tuning::default();
    while let Some(a) = it.next() {
        let mut value = || it.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--seconds" => seconds = value()?.parse()?,
            "--seed" => seed = value()?.parse()?,
            "--only" => only.push(value()?),
            "--armature" => tuning.armature = Some(value()?.parse()?),
            "--damping" => tuning.damping = Some(value()?.parse()?),
            "--iterations" => tuning.iterations = Some(value()?.parse()?),
            "--pgs-iterations" => tuning.pgs_iterations = Some(value()?.parse()?),
            "--fuse" => tuning.fuse = true,
            "--fast" => tuning.fast = true,
            "--max-hull-vertices" => {
                let v = value()?;
                tuning.max_hull_vertices = Some(if v == "none" { None } else { Some(v.parse()?) });
            }
            "--timestep" => tuning.timestep = Some(value()?.parse()?),
            "--soft-ccd" => tuning.soft_ccd = Some(value()?.parse()?),
            "--rated-acceleration" => {
                let v = value()?;
                tuning.rated_acceleration = Some(if v == "none" { None } else { Some(v.parse()?) });
            }
            "--drive" => match value()?.as_str() {
                "torque" => tuning.torque = true,
                "rated_speed" => tuning.torque = false,
                other => bail!("--drive takes `torque` or `rated_speed`, not `{other}`"),
            },
            "--help" | "-h" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            _ if a.starts_with("--") => bail!("unknown option {a}\n{USAGE}"),
            _ => share = Some(PathBuf::from(a)),
        }
    }
    let share = share.context(USAGE)?;
    Ok(Args {
        share,
        seconds,
        seed,
        only,
        tuning,
    })
}

/// Every `*.urdf` below `dir`, sorted.
fn urdfs(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("reading {}", d.display()))? {
            let p = e?.path();
            if p.is_dir() {
                todo.push(p);
            } else if p.extension().is_some_and(|x| x == "urdf") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// How one robot fared.
enum Outcome {
    /// Not loaded: the loader's error.
    Refused(String),
    /// Loaded but has no actuator to drive.
    NoActuator,
    /// Ran: `diverged` is `Some((time, reason))` when the watchdog stopped it, `through`
    /// `Some((first time, deepest))` when a collision shape went deeper than [`FLOOR_DEPTH`] into
    /// the floor.
    Ran {
        diverged: Option<(f64, String)>,
        through: Option<(f64, f64)>,
        steps: usize,
        seconds: f64,
    },
}

/// Loads `path` with the base it suggests.
fn load(path: &Path, share: &Path, tuning: &Tuning) -> Result<(RapierPhysics, Base), PhysicsError> {
    let defaults = if tuning.fast {
        RapierOptions::fast()
    } else {
        RapierOptions::default()
    };
    let fixed = RapierOptions {
        package_paths: vec![share.to_path_buf()],
        default_armature: tuning.armature.unwrap_or(defaults.default_armature),
        default_damping: tuning.damping.unwrap_or(defaults.default_damping),
        solver_iterations: tuning.iterations.unwrap_or(defaults.solver_iterations),
        pgs_iterations: tuning.pgs_iterations.unwrap_or(defaults.pgs_iterations),
        fuse_fixed_links: defaults.fuse_fixed_links || tuning.fuse,
        max_hull_vertices: tuning
            .max_hull_vertices
            .unwrap_or(defaults.max_hull_vertices),
        timestep: tuning.timestep.unwrap_or(defaults.timestep),
        soft_ccd: tuning.soft_ccd.unwrap_or(defaults.soft_ccd),
        rated_acceleration: tuning
            .rated_acceleration
            .unwrap_or(defaults.rated_acceleration),
        drive: if tuning.torque {
            Drive::Torque
        } else {
            defaults.drive
        },
        ..defaults
    };
    let physics = RapierPhysics::from_urdf_file(path, fixed.clone())?;
    let world_link = physics.body_names().contains(&"world");
    // Legs hang below the root; a hand's fingers or an arm pair on a torso need not.
    let hangs = physics.lowest_point().is_some_and(|z| z < -LEG_DROP);
    if physics.looks_legged() && !world_link && hangs {
        let floating = RapierOptions {
            base: Base::Floating,
            ..fixed
        };
        return Ok((
            RapierPhysics::from_urdf_file(path, floating)?,
            Base::Floating,
        ));
    }
    // An arm or hand fixed at the origin may hang through the floor: mount it higher, as it
    // would be on a real stand, rather than let the floor's contacts throw its links. One that
    // only touches it is mounted too: welded to the world, a mobile base's wheels pressed on
    // the floor are over-constrained, and Rapier's contact solve then throws the wheel angles
    // by 10⁶ rad within a step (TIAGo; on a floating base the same robot drives stably).
    if let Some(low) = physics.lowest_point().filter(|z| *z < FIXED_CLEARANCE) {
        let mut lifted = fixed;
        lifted.base_pose.position[2] = FIXED_CLEARANCE - low;
        return Ok((RapierPhysics::from_urdf_file(path, lifted)?, Base::Fixed));
    }
    Ok((physics, Base::Fixed))
}

/// Random torques for `seconds` of simulated time.
fn rollout(physics: &mut RapierPhysics, seconds: f64, seed: u64) -> Outcome {
    let nu = physics.n_actuators();
    if nu == 0 {
        return Outcome::NoActuator;
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let control_steps = (seconds / (physics.timestep() * SUBSTEPS as f64)).round() as usize;
    let start = Instant::now();
    let mut steps = 0;
    let mut diverged = None;
    let mut through = None;
    for _ in 0..control_steps {
        let u: Vec<f64> = (0..nu).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let r = physics
            .set_control(&u)
            .and_then(|()| physics.step(SUBSTEPS));
        match r {
            Ok(()) => steps += SUBSTEPS,
            Err(PhysicsError::Diverged { time, reason }) => {
                diverged = Some((time, reason));
                break;
            }
            Err(e) => {
                diverged = Some((physics.time(), e.to_string()));
                break;
            }
        }
        // A fixed base can press a link through the floor without any bound tripping. The run
        // goes on, so that the table still says whether the watchdog holds for the full time.
        if let Some(low) = physics.lowest_point().filter(|z| *z < -FLOOR_DEPTH) {
            let (first, deepest) = through.unwrap_or((physics.time(), 0.0));
            through = Some((first, f64::max(deepest, -low)));
        }
    }
    Outcome::Ran {
        diverged,
        through,
        steps,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// The first clause of a loader or watchdog message (hints after `;` dropped), on one line,
/// with the corpus folder left out of file paths (the table names files relative to it).
fn short(message: &str, share: &Path) -> String {
    let first = message.split("; ").next().unwrap_or(message);
    let prefix = format!("{}/", share.display());
    first
        .replace(&prefix, "")
        .replace('\n', " ")
        .replace('|', "/")
}

fn main() -> Result<()> {
    let args = parse_args()?;
    // Each robot's seed is its index in the whole corpus, so `--only` reruns the same rollout.
    let files: Vec<(usize, PathBuf)> = urdfs(&args.share)?
        .into_iter()
        .enumerate()
        .filter(|(_, f)| {
            args.only.is_empty()
                || args
                    .only
                    .iter()
                    .any(|o| f.to_string_lossy().contains(o.as_str()))
        })
        .collect();
    if files.is_empty() {
        bail!("no .urdf file below {}", args.share.display());
    }
    println!(
        "| robot | base | dofs | result | simulated | steps/s | note |\n|---|---|---|---|---|---|---|"
    );
    let (mut loaded, mut stable, mut ran) = (0, 0, 0);
    for (i, path) in &files {
        let name = path
            .strip_prefix(&args.share)
            .unwrap_or(path)
            .display()
            .to_string();
        let (base, dofs, outcome, notes, defect) = match load(path, &args.share, &args.tuning) {
            Err(e) => ("-", String::new(), Outcome::Refused(e.to_string()), 0, None),
            Ok((mut physics, base)) => {
                let notes = physics.loader_notes().len();
                // A note that names a defect of the file is the likely cause of a failure.
                let defect = physics
                    .loader_notes()
                    .iter()
                    .find(|n| n.contains("likely a defect"))
                    .map(|n| short(n, &args.share));
                let dofs = physics.qvel().len().to_string();
                let b = if base == Base::Floating {
                    "floating"
                } else {
                    "fixed"
                };
                (
                    b,
                    dofs,
                    rollout(&mut physics, args.seconds, args.seed + *i as u64),
                    notes,
                    defect,
                )
            }
        };
        let note = if notes > 0 {
            format!("{notes} loader note(s)")
        } else {
            String::new()
        };
        // The loader notes after a failure's own text, led by one naming a defect of the file.
        let and_note = match (&defect, note.is_empty()) {
            (Some(d), _) => format!("; {d}; {note}"),
            (None, true) => String::new(),
            (None, false) => format!("; {note}"),
        };
        let row = match outcome {
            Outcome::Refused(why) => format!("not loaded | | | {}", short(&why, &args.share)),
            Outcome::NoActuator => {
                loaded += 1;
                "loaded, no actuator | | | ".to_string() + &note
            }
            Outcome::Ran {
                diverged,
                through,
                steps,
                seconds,
            } => {
                loaded += 1;
                let rate = format!("{:.0}", steps as f64 / seconds.max(1e-9));
                match (diverged, through) {
                    (None, Some((t, depth))) => {
                        ran += 1;
                        format!(
                            "through the floor | {:.1} s | {rate} | a collision shape down to {depth:.2} m below it, first at {t:.2} s{and_note}",
                            args.seconds
                        )
                    }
                    (None, None) => {
                        stable += 1;
                        ran += 1;
                        format!("stable | {:.1} s | {rate} | {note}", args.seconds)
                    }
                    (Some((t, why)), _) => format!(
                        "diverged | {t:.2} s | {rate} | {}{and_note}",
                        short(&why, &args.share)
                    ),
                }
            }
        };
        println!("| {name} | {base} | {dofs} | {row} |");
    }
    println!(
        "\n{} URDF files: {loaded} loaded, {ran} ran {} s of simulated time without tripping the \
         watchdog, {stable} of them stable and above the floor",
        files.len(),
        args.seconds
    );
    Ok(())
}
