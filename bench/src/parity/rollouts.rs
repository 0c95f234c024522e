//! Statistics of random-action rollouts, the same on both engines: where the torso goes, how
//! often it ends upside down, how much of each actuated joint's range it uses.
//!
//! One open-loop trajectory tells whether two engines agree step by step; these statistics tell
//! whether they agree in distribution, which is what a model trained on one engine's random
//! data needs from the other.

use mac_rl::physics::{ModelQuantities, Physics};
use serde::{Deserialize, Serialize};

use crate::stats::quantile;
use crate::{Posture, RunnerError, RunnerResult};

/// Episodes of the random-rollout statistics, each from the same start.
pub const ROLLOUT_EPISODES: usize = 20;

/// Control steps per episode.
pub const ROLLOUT_STEPS: usize = 200;

/// Seed of the uniform random actions (episode `e` draws from `ROLLOUT_SEED + e`).
pub const ROLLOUT_SEED: u64 = 1;

/// Share of a joint's range near either limit that counts as "at the limit".
pub const AT_LIMIT_MARGIN: f64 = 0.02;

/// How the rollouts used one actuated joint.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointUse {
    /// The joint's name.
    pub name: String,
    /// The 5th-95th percentile span of its position as a share of its range.
    pub span: f64,
    /// Share of steps within [`AT_LIMIT_MARGIN`] of the range of either limit.
    pub at_limit: f64,
}

/// Random-action rollout statistics of one engine.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RolloutStats {
    /// Control steps recorded (episodes × steps).
    pub steps: usize,
    /// Mean torso forward speed (world x), m/s.
    pub speed_mean: f64,
    /// 10th, 50th and 90th percentiles of the forward speed, m/s.
    pub speed_quantiles: [f64; 3],
    /// Share of steps with the torso upside down (up axis below the horizontal).
    pub upside_down: f64,
    /// Share of steps with the torso tilting faster than 4 rad/s (rolling or tumbling).
    pub rolling: f64,
    /// Mean torso height, m.
    pub height_mean: f64,
    /// Per actuated joint in control order.
    pub joints: Vec<JointUse>,
}

/// The torso's posture from the robot's state, through the benchmarks' own probes: a free
/// joint (the Ant: `qpos` one longer than `qvel`) or the planar cheetah.
fn posture(qpos: &[f64], qvel: &[f64]) -> Option<Posture> {
    let obs: Vec<f64> = qpos.iter().chain(qvel).copied().collect();
    if qpos.len() == qvel.len() + 1 {
        crate::paper::free_joint_posture(&obs, qpos.len())
    } else {
        crate::paper::planar_posture(&obs)
    }
}

/// Runs [`ROLLOUT_EPISODES`] episodes of [`ROLLOUT_STEPS`] uniform random control steps of
/// `substeps` physics steps each, from `start` (the nominal pose when `None`), and summarises
/// them. The actuated
/// joints are the last `n_actuators` position coordinates (true of both paper robots); their
/// ranges come from `quantities`. A divergence is an error naming the episode and step.
pub fn random_rollouts(
    p: &mut dyn Physics,
    quantities: &ModelQuantities,
    substeps: usize,
    start: Option<&super::Start>,
) -> RunnerResult<RolloutStats> {
    use rand::{Rng, SeedableRng};
    let backend = p.backend();
    let nu = p.n_actuators();
    let mut speeds = Vec::with_capacity(ROLLOUT_EPISODES * ROLLOUT_STEPS);
    let (mut upside, mut rolling, mut height) = (0usize, 0usize, 0.0);
    let mut positions: Vec<Vec<f64>> = vec![Vec::new(); nu];
    let mut action = vec![0.0; nu];
    let probe = crate::PostureConfig::default();
    for e in 0..ROLLOUT_EPISODES {
        let mut rng = rand::rngs::StdRng::seed_from_u64(ROLLOUT_SEED + e as u64);
        super::start_from(p, start)?;
        for t in 0..ROLLOUT_STEPS {
            let err = |err: mac_rl::physics::PhysicsError| {
                RunnerError::Config(format!("{backend}: episode {e}, step {t}: {err}"))
            };
            for a in &mut action {
                *a = rng.random_range(-1.0..1.0);
            }
            p.set_control(&action).map_err(err)?;
            p.step(substeps).map_err(err)?;
            let (qpos, qvel) = (p.qpos(), p.qvel());
            if let Some(pose) = posture(&qpos, &qvel) {
                upside += usize::from(pose.up_z < probe.upside_down_below);
                rolling += usize::from(pose.tilt_rate > probe.rolling_rate);
            }
            speeds.push(p.body_linear_velocity("torso").map_err(err)?[0]);
            height += p.body_position("torso").map_err(err)?[2];
            let first = qpos.len().saturating_sub(nu);
            for (k, q) in qpos[first..].iter().enumerate() {
                positions[k].push(*q);
            }
        }
    }
    let n = speeds.len().max(1) as f64;
    let speed_mean = speeds.iter().sum::<f64>() / n;
    speeds.sort_by(f64::total_cmp);
    let joints = positions
        .iter_mut()
        .enumerate()
        .map(|(k, v)| {
            let name = quantities
                .actuators
                .get(k)
                .map_or(format!("actuator {k}"), |a| a.joint.clone());
            let range = quantities
                .joints
                .iter()
                .find(|j| j.name == name)
                .and_then(|j| j.range);
            v.sort_by(f64::total_cmp);
            match range {
                Some([lo, hi]) if hi > lo => {
                    let width = hi - lo;
                    let near = v
                        .iter()
                        .filter(|q| {
                            **q <= lo + AT_LIMIT_MARGIN * width
                                || **q >= hi - AT_LIMIT_MARGIN * width
                        })
                        .count();
                    JointUse {
                        name,
                        span: (quantile(v, 0.95) - quantile(v, 0.05)) / width,
                        at_limit: near as f64 / v.len().max(1) as f64,
                    }
                }
                _ => JointUse {
                    name,
                    span: f64::NAN,
                    at_limit: 0.0,
                },
            }
        })
        .collect();
    Ok(RolloutStats {
        steps: speeds.len(),
        speed_mean,
        speed_quantiles: [
            quantile(&speeds, 0.1),
            quantile(&speeds, 0.5),
            quantile(&speeds, 0.9),
        ],
        upside_down: upside as f64 / n,
        rolling: rolling as f64 / n,
        height_mean: height / n,
        joints,
    })
}

/// Whether `b` departs from `a` by more than 10 % of `a` (the parity goal) and by more than
/// `floor` (below which a difference is noise of the 4 000 samples, whatever its share).
pub fn departs(a: f64, b: f64, floor: f64) -> bool {
    let d = (b - a).abs();
    d > 0.1 * a.abs() && d > floor
}

/// The markdown section comparing two engines' statistics, with the rows that depart by more
/// than 10 % (the parity goal) marked.
pub fn markdown(m: &RolloutStats, r: &RolloutStats) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "\n### Random actions: statistics\n\n{ROLLOUT_EPISODES} episodes of {ROLLOUT_STEPS} control \
         steps of uniform random actions (seeds {ROLLOUT_SEED}-{}) from the same start, the \
         same actions on both engines ({} steps each). Marked: more than 10 % apart and by more \
         than 0.05 m/s, 0.01 m or 0.01 of the steps.\n\n| statistic | MuJoCo | Rapier | |\n|---|---|---|---|\n",
        ROLLOUT_SEED + ROLLOUT_EPISODES as u64 - 1,
        m.steps
    );
    let row = |s: &mut String, name: &str, a: f64, b: f64| {
        let floor = if name.contains("m/s") { 0.05 } else { 0.01 };
        let _ = writeln!(
            s,
            "| {name} | {a:.3} | {b:.3} | {} |",
            if departs(a, b, floor) {
                "**differs**"
            } else {
                ""
            }
        );
    };
    row(
        &mut s,
        "forward speed, mean (m/s)",
        m.speed_mean,
        r.speed_mean,
    );
    for (k, q) in [10, 50, 90].iter().enumerate() {
        row(
            &mut s,
            &format!("forward speed, {q}th percentile (m/s)"),
            m.speed_quantiles[k],
            r.speed_quantiles[k],
        );
    }
    row(
        &mut s,
        "torso height, mean (m)",
        m.height_mean,
        r.height_mean,
    );
    row(
        &mut s,
        "share of steps upside down",
        m.upside_down,
        r.upside_down,
    );
    row(&mut s, "share of steps rolling", m.rolling, r.rolling);
    for (a, b) in m.joints.iter().zip(&r.joints) {
        row(
            &mut s,
            &format!("{}: 5-95 % span / range", a.name),
            a.span,
            b.span,
        );
        row(
            &mut s,
            &format!("{}: share of steps at a limit", a.name),
            a.at_limit,
            b.at_limit,
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn departures_need_a_share_and_a_floor() {
        assert!(!departs(2.0, 2.1, 0.01));
        assert!(departs(2.0, 2.3, 0.01));
        assert!(!departs(0.016, 0.018, 0.01));
        assert!(departs(0.0, 0.5, 0.01));
    }

    #[test]
    fn far_rows_are_marked() {
        let a = RolloutStats {
            steps: 10,
            speed_mean: 1.0,
            speed_quantiles: [0.0, 1.0, 2.0],
            upside_down: 0.5,
            ..RolloutStats::default()
        };
        let mut b = a.clone();
        b.upside_down = 0.2;
        let md = markdown(&a, &b);
        assert!(
            md.contains("| share of steps upside down | 0.500 | 0.200 | **differs** |"),
            "{md}"
        );
        assert!(md.contains("| forward speed, mean (m/s) | 1.000 | 1.000 |  |"));
    }
}
