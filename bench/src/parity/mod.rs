//! One robot on two engines: the model quantities MuJoCo and Rapier compiled for a paper robot,
//! side by side (`mac-bench parity`).
//!
//! What has to agree for the robot to behave alike: the time step and the engine's sub-steps,
//! gravity, every body's mass and principal inertia, every joint's range, damping, armature and
//! spring, every actuator's gear and control range, and the contact friction. Each table marks
//! the rows where the engines differ by more than [`TOLERANCE`] (relative). Then behaviour: the
//! torso's response to the same random actions from the same start on both engines
//! ([`open_loop`]), and statistics of random-action rollouts on both ([`rollouts`]).

use std::fmt::Write as _;

use mac_rl::physics::{ModelQuantities, Physics, TaskParams};
use serde::{Deserialize, Serialize};

use crate::{RunnerError, RunnerResult};

pub mod rollouts;
pub mod transfer;

pub use rollouts::{RolloutStats, random_rollouts};

/// Relative difference beyond which two quantities count as different.
pub const TOLERANCE: f64 = 1e-3;

/// The model quantities of both engines for one robot and task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parity {
    /// The commit the quantities were read at (`None` outside a git checkout).
    #[serde(default)]
    pub commit: Option<String>,
    /// The robot's file stem.
    pub robot: String,
    /// The task whose perturbations both engines applied (its name).
    pub task: String,
    /// MuJoCo's.
    pub mujoco: ModelQuantities,
    /// Rapier's.
    pub rapier: ModelQuantities,
    /// MuJoCo's open-loop response to [`OPEN_LOOP_SEED`]'s actions (absent in files saved
    /// before it existed).
    #[serde(default)]
    pub mujoco_open_loop: Option<Trajectory>,
    /// Rapier's response to the same actions from the same start.
    #[serde(default)]
    pub rapier_open_loop: Option<Trajectory>,
    /// MuJoCo's random-rollout statistics ([`random_rollouts`]; absent in older files).
    #[serde(default)]
    pub mujoco_rollouts: Option<RolloutStats>,
    /// Rapier's, under the same actions.
    #[serde(default)]
    pub rapier_rollouts: Option<RolloutStats>,
}

/// Seed of the uniform random actions both engines receive in the open-loop comparison.
pub const OPEN_LOOP_SEED: u64 = 0;

/// Control steps of the open-loop comparison, each `control_dt` long.
pub const OPEN_LOOP_STEPS: usize = 20;

/// A torso's response to an action sequence from a start state, after each control
/// step.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Simulated time, s.
    pub time: Vec<f64>,
    /// Torso height (world z), m.
    pub height: Vec<f64>,
    /// Torso pitch (rotation about the world y axis), rad.
    pub pitch: Vec<f64>,
    /// Torso forward speed (world x), m/s.
    pub forward_speed: Vec<f64>,
}

/// A robot's state, `(qpos, qvel)`, in the layout both engines share.
pub type Start = (Vec<f64>, Vec<f64>);

/// Resets `p`, then, with `start`, sets that state (the same start on both engines: their
/// nominal poses differ where MuJoCo starts a joint outside its range and lets the soft limit
/// push it in, the Ant's ankles).
pub fn start_from(p: &mut dyn Physics, start: Option<&Start>) -> RunnerResult<()> {
    let backend = p.backend();
    let err = |e: mac_rl::physics::PhysicsError| RunnerError::Config(format!("{backend}: {e}"));
    p.reset().map_err(err)?;
    if let Some((q, v)) = start {
        p.set_state(q, v).map_err(err)?;
    }
    Ok(())
}

/// Runs `p` from `start` (its nominal pose when `None`) under `actions` (one control vector per
/// control step of `substeps` physics steps) and records the torso after every control step.
pub fn open_loop(
    p: &mut dyn Physics,
    actions: &[Vec<f64>],
    substeps: usize,
    start: Option<&Start>,
) -> RunnerResult<Trajectory> {
    let backend = p.backend();
    let err = |e: mac_rl::physics::PhysicsError| RunnerError::Config(format!("{backend}: {e}"));
    start_from(p, start)?;
    let mut t = Trajectory::default();
    for a in actions {
        p.set_control(a).map_err(err)?;
        p.step(substeps).map_err(err)?;
        let [w, x, y, z] = p.body_orientation("torso").map_err(err)?;
        t.time.push(p.time());
        t.height.push(p.body_position("torso").map_err(err)?[2]);
        t.pitch
            .push((2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin());
        t.forward_speed
            .push(p.body_linear_velocity("torso").map_err(err)?[0]);
    }
    Ok(t)
}

fn quantities(p: &mut dyn Physics, params: &TaskParams) -> RunnerResult<ModelQuantities> {
    let backend = p.backend();
    p.apply(params)
        .map_err(|e| RunnerError::Config(format!("{backend}: {e}")))?;
    p.model_quantities().ok_or_else(|| {
        RunnerError::Config(format!("the {backend} backend does not describe its model"))
    })
}

/// Loads `robot` on both engines, applies `params` on each and reads their model quantities;
/// with `control_dt` (the task's control period), also their open-loop responses to the same
/// [`OPEN_LOOP_STEPS`] uniform random actions ([`OPEN_LOOP_SEED`]).
/// `rapier_solver_iterations` replaces the Rapier robot's solver iterations (its substeps per
/// physics step) when given.
pub fn parity(
    robot: &str,
    task: &str,
    params: &TaskParams,
    control_dt: Option<f64>,
    rapier_solver_iterations: Option<usize>,
) -> RunnerResult<Parity> {
    use rand::{Rng, SeedableRng};
    let load = |e: mac_rl::physics::PhysicsError| RunnerError::Config(format!("{robot}: {e}"));
    let mut mujoco = mac_mujoco::robots::load(robot).map_err(load)?;
    let mut rapier = mac_rapier::robots::load_with(robot, |o| {
        if let Some(k) = rapier_solver_iterations {
            o.solver_iterations = k;
        }
    })
    .map_err(load)?;
    let mut out = Parity {
        commit: None,
        robot: robot.to_string(),
        task: task.to_string(),
        mujoco: quantities(&mut mujoco, params)?,
        rapier: quantities(&mut rapier, params)?,
        mujoco_open_loop: None,
        rapier_open_loop: None,
        mujoco_rollouts: None,
        rapier_rollouts: None,
    };
    if let Some(dt) = control_dt {
        let mut rng = rand::rngs::StdRng::seed_from_u64(OPEN_LOOP_SEED);
        let nu = mujoco.n_actuators();
        let actions: Vec<Vec<f64>> = (0..OPEN_LOOP_STEPS)
            .map(|_| (0..nu).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        let substeps = |p: &dyn Physics| (dt / p.timestep()).round().max(1.0) as usize;
        let (sm, sr) = (substeps(&mujoco), substeps(&rapier));
        // Both from Rapier's nominal state, which starts every joint inside its range.
        rapier
            .reset()
            .map_err(|e| RunnerError::Config(format!("rapier: {e}")))?;
        let start = (rapier.qpos(), rapier.qvel());
        let s = Some(&start);
        out.mujoco_open_loop = Some(open_loop(&mut mujoco, &actions, sm, s)?);
        out.rapier_open_loop = Some(open_loop(&mut rapier, &actions, sr, s)?);
        out.mujoco_rollouts = Some(random_rollouts(&mut mujoco, &out.mujoco, sm, s)?);
        out.rapier_rollouts = Some(random_rollouts(&mut rapier, &out.rapier, sr, s)?);
    }
    Ok(out)
}

/// Whether `a` and `b` differ by more than [`TOLERANCE`] relative to the larger.
pub fn differ(a: f64, b: f64) -> bool {
    let scale = a.abs().max(b.abs());
    (a - b).abs() > TOLERANCE * scale.max(1e-12)
}

fn num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        format!("{:.4}", v)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

fn triple(v: [f64; 3]) -> String {
    format!("{}, {}, {}", num(v[0]), num(v[1]), num(v[2]))
}

fn range(r: Option<[f64; 2]>) -> String {
    r.map_or("none".into(), |[a, b]| format!("[{}, {}]", num(a), num(b)))
}

fn mark(different: bool) -> &'static str {
    if different { "**differs**" } else { "" }
}

/// The report as Markdown: one table per kind of quantity, a row per body, joint or actuator
/// (matched by name; a name one engine lacks shows "–" on its side).
pub fn parity_markdown(p: &Parity) -> String {
    let (m, r) = (&p.mujoco, &p.rapier);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## {}: MuJoCo against Rapier, task {}\n\nRows where the engines differ by more than \
         {} (relative) are marked.\n",
        p.robot, p.task, TOLERANCE
    );
    let total = |q: &ModelQuantities| q.bodies.iter().map(|b| b.mass).sum::<f64>();
    let _ = writeln!(s, "| quantity | MuJoCo | Rapier | |\n|---|---|---|---|");
    let scalar = |s: &mut String, what: &str, a: f64, b: f64| {
        let _ = writeln!(
            s,
            "| {what} | {} | {} | {} |",
            num(a),
            num(b),
            mark(differ(a, b))
        );
    };
    scalar(&mut s, "time step (s)", m.timestep, r.timestep);
    let _ = writeln!(
        s,
        "| solver sub-steps per step | {} | {} | |",
        m.engine_substeps, r.engine_substeps
    );
    let g_differ = (0..3).any(|i| differ(m.gravity[i], r.gravity[i]));
    let _ = writeln!(
        s,
        "| gravity (m/s²) | {} | {} | {} |",
        triple(m.gravity),
        triple(r.gravity),
        mark(g_differ)
    );
    scalar(&mut s, "total mass (kg)", total(m), total(r));
    let friction = |q: &ModelQuantities| {
        let mut v: Vec<String> = q.friction.iter().map(|(_, f)| num(*f)).collect();
        v.sort();
        v.dedup();
        v.join(", ")
    };
    let _ = writeln!(
        s,
        "| contact friction (distinct values) | {} | {} | |",
        friction(m),
        friction(r)
    );

    let _ = writeln!(
        s,
        "\n### Bodies\n\n| body | mass MuJoCo | mass Rapier | inertia MuJoCo | inertia Rapier | |\n\
         |---|---|---|---|---|---|"
    );
    let mut names: Vec<&str> = m.bodies.iter().map(|b| b.name.as_str()).collect();
    let extra: Vec<&str> = r
        .bodies
        .iter()
        .map(|b| b.name.as_str())
        .filter(|n| !names.contains(n))
        .collect();
    names.extend(extra);
    for name in names {
        let (a, b) = (
            m.bodies.iter().find(|x| x.name == name),
            r.bodies.iter().find(|x| x.name == name),
        );
        let different = match (a, b) {
            (Some(a), Some(b)) => {
                differ(a.mass, b.mass) || (0..3).any(|i| differ(a.inertia[i], b.inertia[i]))
            }
            _ => true,
        };
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {} | {} | {} |",
            a.map_or("–".into(), |x| num(x.mass)),
            b.map_or("–".into(), |x| num(x.mass)),
            a.map_or("–".into(), |x| triple(x.inertia)),
            b.map_or("–".into(), |x| triple(x.inertia)),
            mark(different)
        );
    }

    let _ = writeln!(
        s,
        "\n### Joints\n\n| joint | range MuJoCo | range Rapier | damping | armature | stiffness | |\n\
         |---|---|---|---|---|---|---|"
    );
    for a in &m.joints {
        let Some(b) = r.joints.iter().find(|x| x.name == a.name) else {
            let _ = writeln!(
                s,
                "| {} | {} | – | – | – | – | **differs** |",
                a.name,
                range(a.range)
            );
            continue;
        };
        let range_differ = match (a.range, b.range) {
            (Some(x), Some(y)) => differ(x[0], y[0]) || differ(x[1], y[1]),
            (None, None) => false,
            _ => true,
        };
        let different = range_differ
            || differ(a.damping, b.damping)
            || differ(a.armature, b.armature)
            || differ(a.stiffness, b.stiffness);
        let pair = |x: f64, y: f64| format!("{} / {}", num(x), num(y));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            a.name,
            range(a.range),
            range(b.range),
            pair(a.damping, b.damping),
            pair(a.armature, b.armature),
            pair(a.stiffness, b.stiffness),
            mark(different)
        );
    }
    for b in r
        .joints
        .iter()
        .filter(|b| !m.joints.iter().any(|a| a.name == b.name))
    {
        let _ = writeln!(
            s,
            "| {} | – | {} | – | – | – | **differs** |",
            b.name,
            range(b.range)
        );
    }

    let _ = writeln!(
        s,
        "\n### Actuators (control order)\n\n| # | joint MuJoCo | joint Rapier | gear MuJoCo | gear Rapier | control range MuJoCo | control range Rapier | |\n\
         |---|---|---|---|---|---|---|---|"
    );
    for i in 0..m.actuators.len().max(r.actuators.len()) {
        let (a, b) = (m.actuators.get(i), r.actuators.get(i));
        let different = match (a, b) {
            (Some(a), Some(b)) => {
                a.joint != b.joint
                    || differ(a.gear, b.gear)
                    || (0..2).any(|k| differ(a.ctrl_range[k], b.ctrl_range[k]))
            }
            _ => true,
        };
        let _ = writeln!(
            s,
            "| {i} | {} | {} | {} | {} | {} | {} | {} |",
            a.map_or("–", |x| x.joint.as_str()),
            b.map_or("–", |x| x.joint.as_str()),
            a.map_or("–".into(), |x| num(x.gear)),
            b.map_or("–".into(), |x| num(x.gear)),
            a.map_or("–".into(), |x| range(Some(x.ctrl_range))),
            b.map_or("–".into(), |x| range(Some(x.ctrl_range))),
            mark(different)
        );
    }
    if let (Some(a), Some(b)) = (&p.mujoco_open_loop, &p.rapier_open_loop) {
        let _ = writeln!(
            s,
            "\n### Open loop: the same random actions from the same start\n\n{} control steps \
             of uniform random actions (seed {}) from the same start (Rapier's nominal state, which \
             holds every joint inside its range); the torso every second \
             step.\n\n| time (s) | height MuJoCo | height Rapier | pitch MuJoCo | pitch Rapier | \
             forward speed MuJoCo | forward speed Rapier |\n|---|---|---|---|---|---|---|",
            OPEN_LOOP_STEPS, OPEN_LOOP_SEED
        );
        for i in (1..a.time.len().min(b.time.len())).step_by(2) {
            let _ = writeln!(
                s,
                "| {:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
                a.time[i],
                a.height[i],
                b.height[i],
                a.pitch[i],
                b.pitch[i],
                a.forward_speed[i],
                b.forward_speed[i]
            );
        }
    }
    if let (Some(a), Some(b)) = (&p.mujoco_rollouts, &p.rapier_rollouts) {
        s.push_str(&rollouts::markdown(a, b));
    }
    s
}

/// The file a comparison is saved to under `results/parity/`: robot and task, the task's name
/// reduced to letters, digits and dashes.
pub fn file_name(p: &Parity) -> String {
    let slug: String = p
        .task
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    let slug = slug
        .split('-')
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join("-");
    format!("{}-{slug}.json", p.robot)
}

/// The docs block of every comparison saved in `dir` (`mac-bench parity … --save`), in file
/// order, each with the commit it was read at.
pub fn page_block(dir: &std::path::Path) -> RunnerResult<String> {
    let files = crate::results::saved_files(dir, "json")?;
    if files.is_empty() {
        return Ok("No comparison is saved yet (`mac-bench parity … --save`).\n".into());
    }
    let mut out = String::new();
    for (path, text) in files {
        let p: Parity = serde_json::from_str(&text).map_err(|e| RunnerError::File {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let md = parity_markdown(&p)
            .replacen("## ", "### ", 1)
            .replace("\n### ", "\n#### ");
        let _ = writeln!(
            out,
            "{md}\nRead at commit `{}` (`results/parity/{}`).\n",
            p.commit.as_deref().unwrap_or("unknown"),
            path.file_name()
                .map(|f| f.to_string_lossy())
                .unwrap_or_default()
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mac_rl::physics::{BodyQuantities, JointQuantities};

    #[test]
    fn differences_are_relative_and_marked_per_row() {
        assert!(!differ(1000.0, 1000.5));
        assert!(differ(1.0, 1.01));
        assert!(!differ(0.0, 0.0));
        let body = |name: &str, mass| BodyQuantities {
            name: name.into(),
            mass,
            inertia: [0.1, 0.2, 0.3],
        };
        let joint = |armature| JointQuantities {
            name: "j".into(),
            range: Some([-1.0, 1.0]),
            damping: 6.0,
            armature,
            stiffness: 0.0,
        };
        let q = |mass, armature| ModelQuantities {
            timestep: 0.01,
            engine_substeps: 1,
            gravity: [0.0, 0.0, -9.81],
            bodies: vec![body("torso", mass), body("leg", 1.0)],
            joints: vec![joint(armature)],
            ..ModelQuantities::default()
        };
        let p = Parity {
            commit: None,
            robot: "r".into(),
            task: "nominal".into(),
            mujoco: q(6.25, 0.1),
            rapier: q(6.25, 0.0),
            mujoco_open_loop: None,
            rapier_open_loop: None,
            mujoco_rollouts: None,
            rapier_rollouts: None,
        };
        let md = parity_markdown(&p);
        assert!(md.contains("| torso | 6.25 | 6.25 |"), "{md}");
        assert!(
            !md.contains("| torso | 6.25 | 6.25 | 0.1, 0.2, 0.3 | 0.1, 0.2, 0.3 | **differs**")
        );
        assert!(
            md.contains("| j | [-1, 1] | [-1, 1] | 6 / 6 | 0.1 / 0 | 0 / 0 | **differs** |"),
            "{md}"
        );
    }
}
