//! Tasks that any robot on any backend can run, for users who bring their own robot: the
//! posture task [`JointReach`] and a gravity meta-task family ([`gravity_family`]). The
//! paper's HalfCheetah and Ant tasks are in [`super::cheetah`] and [`super::ant`].

use rand::{Rng, RngCore};

use super::{MetaTask, Task, TaskFamily};
use crate::physics::{Perturbation, Physics, PhysicsResult, TaskParams};

/// Hold the joints at target positions: observation `[joint q…, joint q̇…]` (the root pose of a
/// floating base is left out), reward `−‖q − target‖ − velocity_cost‖q̇‖² − action_cost‖a‖²`.
/// With ball joints, `q` holds their quaternions and `q̇` their three angular velocities.
#[derive(Debug, Clone)]
pub struct JointReach {
    /// Task name.
    pub name: String,
    /// Target joint positions (one per joint `qpos` entry after the root).
    pub target: Vec<f64>,
    /// Joint `qvel` entries observed after the positions (the length of `target` unless the
    /// robot has ball joints).
    pub velocity_dim: usize,
    /// Number of actuators.
    pub n_actuators: usize,
    /// Leading `qpos` entries to skip (7 for a floating base).
    pub qpos_offset: usize,
    /// Leading `qvel` entries to skip (6 for a floating base).
    pub qvel_offset: usize,
    /// Control period in seconds. Default 0.05.
    pub control_dt: f64,
    /// Episode length in control steps. Default 100.
    pub episode_steps: usize,
    /// Half-width of the uniform noise on the start joint positions and velocities. Default 0.1.
    pub init_noise: f64,
    /// Weight of the squared joint speed. Default 0.01.
    pub velocity_cost: f64,
    /// Weight of the squared action. Default 0.01.
    pub action_cost: f64,
}

impl JointReach {
    /// The task for `physics` with `target` joint positions (`None`: half a radian or metre
    /// from `qpos0` on every joint). It takes a robot whose `qpos` has one more entry than
    /// `qvel` to have a floating base: for robots with ball joints use
    /// the backend's own constructor (`mac_rapier::tasks::joint_reach`).
    pub fn for_physics(physics: &dyn Physics, target: Option<Vec<f64>>) -> Self {
        let (nq, nv) = (physics.qpos0().len(), physics.qvel().len());
        // A floating base adds 7 position and 6 velocity coordinates.
        let floating = nq == nv + 1 && nv >= 6;
        let (qo, vo) = if floating { (7, 6) } else { (0, 0) };
        let q0 = &physics.qpos0()[qo..];
        let target = target.unwrap_or_else(|| q0.iter().map(|q| q + 0.5).collect());
        Self {
            qpos_offset: qo,
            qvel_offset: vo,
            velocity_dim: nv - vo,
            ..Self::with_target(physics.n_actuators(), target)
        }
    }

    /// The task for a fixed-base robot with `n_actuators` actuators whose joints all have one
    /// coordinate, holding them at `target`, with the defaults of every field.
    pub fn with_target(n_actuators: usize, target: Vec<f64>) -> Self {
        Self {
            name: "joint_reach".into(),
            velocity_dim: target.len(),
            target,
            n_actuators,
            qpos_offset: 0,
            qvel_offset: 0,
            control_dt: 0.05,
            episode_steps: 100,
            init_noise: 0.1,
            velocity_cost: 0.01,
            action_cost: 0.01,
        }
    }

    fn n_joints(&self) -> usize {
        self.target.len()
    }
}

impl Task for JointReach {
    fn name(&self) -> &str {
        &self.name
    }
    fn observation_dim(&self) -> usize {
        self.n_joints() + self.velocity_dim
    }
    fn action_dim(&self) -> usize {
        self.n_actuators
    }
    fn control_dt(&self) -> f64 {
        self.control_dt
    }
    fn max_episode_steps(&self) -> Option<usize> {
        Some(self.episode_steps)
    }
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        let mut q = physics.qpos0();
        let mut v = vec![0.0; physics.qvel().len()];
        let n = self.init_noise;
        for x in q[self.qpos_offset..].iter_mut() {
            *x += rng.random_range(-n..=n);
        }
        for x in v[self.qvel_offset..].iter_mut() {
            *x += rng.random_range(-n..=n);
        }
        physics.set_state(&q, &v)
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        let mut o = physics.qpos()[self.qpos_offset..].to_vec();
        o.extend_from_slice(&physics.qvel()[self.qvel_offset..]);
        Ok(o)
    }
    fn reward(&self, _obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        let n = self.n_joints();
        let dist = next_obs[..n]
            .iter()
            .zip(&self.target)
            .map(|(q, t)| (q - t) * (q - t))
            .sum::<f64>()
            .sqrt();
        let speed = next_obs[n..].iter().map(|v| v * v).sum::<f64>();
        let effort = action.iter().map(|a| a * a).sum::<f64>();
        -dist - self.velocity_cost * speed - self.action_cost * effort
    }
}

/// A family of meta-tasks that differ in the magnitude of the (downward) gravity, in m/s².
/// The reference task is the training task closest to 9.81.
pub fn gravity_family(name: &str, train: &[f64], test: &[f64]) -> TaskFamily {
    let task = |g: f64| {
        MetaTask::new(
            format!("g = {g}"),
            TaskParams::nominal().with(Perturbation::Gravity {
                value: [0.0, 0.0, -g],
            }),
        )
    };
    let train: Vec<MetaTask> = train.iter().map(|g| task(*g)).collect();
    let test: Vec<MetaTask> = test.iter().map(|g| task(*g)).collect();
    let reference = train
        .iter()
        .zip(train_gs(&train))
        .min_by(|(_, a), (_, b)| (a - 9.81).abs().total_cmp(&(b - 9.81).abs()))
        .map(|(t, _)| t.clone())
        .unwrap_or_else(|| task(9.81));
    TaskFamily {
        name: name.to_string(),
        train,
        test,
        reference,
    }
}

fn train_gs(train: &[MetaTask]) -> Vec<f64> {
    train
        .iter()
        .map(|t| t.params.gravity().map(|g| -g[2]).unwrap_or(9.81))
        .collect()
}
