//! The Ant task (walk in +x) and its meta-task families: Ant-disabled (one leg halved) and
//! Ant-gravity (z gravity per task).
//!
//! The task reads only `qpos`/`qvel`, so it runs on any backend whose robot follows the layout of
//! `robots/README.md`: a free joint (`x, y, z, qw, qx, qy, qz` / `vx, vy, vz, wx, wy, wz`) followed
//! by `hip_1, ankle_1, …, hip_4, ankle_4`.

use rand::{Rng, RngCore};
use rand_distr::{Distribution, StandardNormal};

use super::{MetaTask, Task, TaskFamily};
use crate::physics::{Perturbation, Physics, PhysicsError, PhysicsResult, TaskParams};

/// Control period: 5 physics steps of 0.01 s.
pub const CONTROL_DT: f64 = 0.05;
/// Weight of the squared-action cost.
pub const CTRL_COST: f64 = 0.005;
/// Reward for every step alive.
pub const SURVIVE_REWARD: f64 = 0.05;
/// The episode ends when the torso height leaves this range (m).
pub const HEALTHY_Z: (f64, f64) = (0.2, 1.0);
/// Hip bodies of legs 0–3 (`aux_1` … `aux_4`): the moving part of each leg that
/// Ant-disabled halves.
pub const LEG_HIPS: [&str; 4] = ["aux_1", "aux_2", "aux_3", "aux_4"];
/// `qpos` length (free joint 7 + 8 hinges).
const NQ: usize = 15;
/// `qvel` length (free joint 6 + 8 hinges).
const NV: usize = 14;
/// Number of actuators.
const NU: usize = 8;
/// Half-width of the uniform noise added to `qpos0` on reset, and std of the velocity noise.
const RESET_NOISE: f64 = 0.1;

/// Ant: observation `qpos(15) ++ qvel(14)`, action the 8 joint torques in [−1, 1], reward
/// `Δx/dt + 0.05 − 0.005‖a‖²` (x = the torso's, the first observation component); terminated when
/// the torso height (component 2) is not finite or leaves [0.2, 1.0]; truncates after
/// [`Ant::max_steps`] steps (1000 by default).
#[derive(Debug, Clone, PartialEq)]
pub struct Ant {
    /// Episode length limit (`None`: no limit).
    pub max_steps: Option<usize>,
}

impl Default for Ant {
    fn default() -> Self {
        Self {
            max_steps: Some(1000),
        }
    }
}

impl Ant {
    /// The Ant task with the default 1000-step limit.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the episode length limit (builder style).
    pub fn with_max_steps(mut self, max_steps: Option<usize>) -> Self {
        self.max_steps = max_steps;
        self
    }

    #[inline]
    fn reward_of(x0: f64, x1: f64, action_sq: f64) -> f64 {
        (x1 - x0) / CONTROL_DT + SURVIVE_REWARD - CTRL_COST * action_sq
    }

    #[inline]
    fn unhealthy(z: f64) -> bool {
        !(z.is_finite() && (HEALTHY_Z.0..=HEALTHY_Z.1).contains(&z))
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> PhysicsResult<()> {
    if expected == got {
        Ok(())
    } else {
        Err(PhysicsError::Length {
            what,
            expected,
            got,
        })
    }
}

impl Task for Ant {
    fn name(&self) -> &str {
        "ant"
    }
    fn observation_dim(&self) -> usize {
        NQ + NV
    }
    fn action_dim(&self) -> usize {
        NU
    }
    fn control_dt(&self) -> f64 {
        CONTROL_DT
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.max_steps
    }
    /// `qpos0 + U(−0.1, 0.1)` on every coordinate (the torso quaternion is then renormalised) and
    /// `qvel ~ N(0, 0.1²)`, as gymnasium does.
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        let mut qpos = physics.qpos0();
        check_len("qpos of the ant model", NQ, qpos.len())?;
        check_len("qvel of the ant model", NV, physics.qvel().len())?;
        for q in &mut qpos {
            *q += rng.random_range(-RESET_NOISE..RESET_NOISE);
        }
        let norm = qpos[3..7].iter().map(|v| v * v).sum::<f64>().sqrt();
        for q in &mut qpos[3..7] {
            *q /= norm;
        }
        let qvel: Vec<f64> = (0..NV)
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut *rng);
                RESET_NOISE * z
            })
            .collect();
        physics.set_state(&qpos, &qvel)
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        let mut obs = physics.qpos();
        check_len("qpos of the ant model", NQ, obs.len())?;
        let qvel = physics.qvel();
        check_len("qvel of the ant model", NV, qvel.len())?;
        obs.extend_from_slice(&qvel);
        Ok(obs)
    }
    fn reward(&self, obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        let sq: f64 = action.iter().map(|a| a * a).sum();
        Self::reward_of(obs[0], next_obs[0], sq)
    }
    fn terminated(&self, next_obs: &[f64]) -> bool {
        Self::unhealthy(next_obs[2])
    }
    fn reward_batch(&self, states: &[f32], actions: &[f32], next_states: &[f32], out: &mut [f32]) {
        super::forward_reward_batch(
            (NQ + NV, NU),
            states,
            actions,
            next_states,
            out,
            Self::reward_of,
        );
    }
    fn terminated_batch(&self, next_states: &[f32], out: &mut [bool]) {
        let sd = NQ + NV;
        for (i, t) in out.iter_mut().enumerate() {
            *t = Self::unhealthy(f64::from(next_states[i * sd + 2]));
        }
    }
}

/// The perturbation that halves leg `leg` (0–3): radius and length of its thigh and ankle
/// capsules (the subtree of hip body [`LEG_HIPS`]`[leg]`), the leg staying attached.
///
/// # Panics
/// If `leg > 3`.
pub fn halved_leg(leg: usize) -> Perturbation {
    Perturbation::LimbScale {
        body: LEG_HIPS[leg].to_string(),
        size: 0.5,
        length: 0.5,
    }
}

/// Ant-disabled (robot `ant`): one leg halved. Train: nominal and legs 0, 1, 2; test: leg 3 (the
/// right back leg); reference: the nominal ant.
pub fn disabled_family() -> TaskFamily {
    let halved = |leg: usize| {
        MetaTask::new(
            format!("leg {leg} halved"),
            TaskParams::nominal().with(halved_leg(leg)),
        )
    };
    let mut train = vec![MetaTask::new("nominal", TaskParams::nominal())];
    train.extend((0..3).map(halved));
    TaskFamily {
        name: "ant_disabled".into(),
        reference: train[0].clone(),
        train,
        test: vec![halved(3)],
    }
}

/// Training z-gravities of Ant-gravity (m/s²); the first is the reference task.
pub const GRAVITY_TRAIN: [f64; 17] = [
    -9.81, -6.0, -6.5, -7.0, -7.5, -8.0, -8.5, -9.0, -10.5, -11.0, -13.0, -14.0, -14.5, -15.0,
    -16.0, -16.5, -17.0,
];
/// Test z-gravities of Ant-gravity (m/s²).
pub const GRAVITY_TEST: [f64; 8] = [-3.0, -4.0, -5.0, -10.0, -12.0, -18.0, -25.0, -30.0];

/// Validation gravities of Ant-gravity: in neither [`GRAVITY_TRAIN`] nor [`GRAVITY_TEST`], spread
/// over the test set's range, for choosing settings without looking at the test tasks.
pub const GRAVITY_VALIDATION: [f64; 3] = [-3.5, -11.5, -20.0];

/// Ant-gravity's validation tasks ([`GRAVITY_VALIDATION`]), named as its other tasks.
pub fn gravity_validation_tasks() -> Vec<MetaTask> {
    GRAVITY_VALIDATION
        .iter()
        .map(|g| MetaTask::new(format!("g = {g}"), gravity(*g)))
        .collect()
}

/// A task with world gravity `(0, 0, gz)`.
pub fn gravity(gz: f64) -> TaskParams {
    TaskParams::nominal().with(Perturbation::Gravity {
        value: [0.0, 0.0, gz],
    })
}

/// Ant-gravity (robot `ant`): z gravity per task. Train: [`GRAVITY_TRAIN`]; test:
/// [`GRAVITY_TEST`]; reference: −9.81 (`train[0]`).
pub fn gravity_family() -> TaskFamily {
    let task = |g: &f64| MetaTask::new(format!("g = {g}"), gravity(*g));
    let train: Vec<MetaTask> = GRAVITY_TRAIN.iter().map(task).collect();
    TaskFamily {
        name: "ant_gravity".into(),
        reference: train[0].clone(),
        train,
        test: GRAVITY_TEST.iter().map(task).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_gravities_are_neither_training_nor_test_tasks() {
        for g in GRAVITY_VALIDATION {
            assert!(
                !GRAVITY_TRAIN.contains(&g) && !GRAVITY_TEST.contains(&g),
                "{g}"
            );
        }
        assert_eq!(gravity_validation_tasks().len(), GRAVITY_VALIDATION.len());
    }

    #[test]
    fn reward_and_termination_follow_the_published_formulas() {
        let t = Ant::new();
        let mut s0 = vec![0.0; 29];
        let mut s1 = vec![0.0; 29];
        s0[2] = 0.55;
        s1[0] = 0.05;
        s1[2] = 0.55;
        let a = [1.0; 8];
        let r = t.reward(&s0, &a, &s1);
        assert!((r - (1.0 + 0.05 - 0.005 * 8.0)).abs() < 1e-12);
        assert!(!t.terminated(&s1));
        for z in [0.19, 1.01, f64::NAN] {
            s1[2] = z;
            assert!(t.terminated(&s1), "z = {z} must end the episode");
        }
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<_>>();
        let mut tb = [false];
        t.terminated_batch(&f(&s1), &mut tb);
        assert!(tb[0]);
    }

    #[test]
    fn families_have_the_published_splits() {
        let d = disabled_family();
        assert_eq!((d.train.len(), d.test.len()), (4, 1));
        assert_eq!(d.test[0].params.perturbations, vec![halved_leg(3)]);
        let g = gravity_family();
        assert_eq!((g.train.len(), g.test.len()), (17, 8));
        assert_eq!(g.reference_index(), Some(0));
        assert_eq!(g.reference.params.gravity(), Some([0.0, 0.0, -9.81]));
    }
}
