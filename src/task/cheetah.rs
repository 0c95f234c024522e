//! The HalfCheetah task (run forward in +x) and its meta-task families: HalfCheetah-disabled and
//! HalfCheetah-pier (joint dampings while running over floating blocks, and Nagabandi et al.'s
//! block-damping variant).
//!
//! The task reads only `qpos`/`qvel`, so it runs on any backend whose robot follows the layout of
//! `robots/README.md`: `rootx, rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot`, preceded on
//! the pier by the 8 block coordinates.

use rand::{Rng, RngCore, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use super::{MetaTask, Task, TaskFamily};
use crate::physics::{Perturbation, Physics, PhysicsError, PhysicsResult, TaskParams};

/// Control period: 5 physics steps of 0.01 s.
pub const CONTROL_DT: f64 = 0.05;
/// Weight of the squared-action cost.
pub const CTRL_COST: f64 = 0.05;
/// The six actuated joints, in actuator order.
pub const JOINTS: [&str; 6] = ["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"];
/// The model's own damping of [`JOINTS`] (the pier family's reference task).
pub const NOMINAL_DAMPING: [f64; 6] = [6.0, 4.5, 3.0, 4.5, 3.0, 1.5];
/// Number of floating blocks of the pier model (coordinates before the cheetah's).
pub const PIER_BLOCKS: usize = 8;
/// The cheetah's own generalised coordinates.
const NQ: usize = 9;
/// Half-width of the uniform noise added to `qpos0` on reset, and std of the velocity noise.
const RESET_NOISE: f64 = 0.1;

/// HalfCheetah: observation `qpos(9) ++ qvel(9)` of the cheetah, action the 6 joint torques in
/// [−1, 1], reward `Δx/dt − 0.05‖a‖²` (x = `rootx`, the first observation component). Never
/// terminates; truncates after [`HalfCheetah::max_episode_steps`] steps (1000 by default, as in
/// gymnasium).
///
/// On the pier model the block coordinates come first in `qpos`/`qvel`; [`HalfCheetah::pier`]
/// skips them, so the observation and reward are the same 18 cheetah numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct HalfCheetah {
    /// Coordinates before the cheetah's in `qpos`/`qvel` (0, or [`PIER_BLOCKS`]).
    pub offset: usize,
    /// Episode length limit (`None`: no limit).
    pub max_steps: Option<usize>,
}

impl Default for HalfCheetah {
    fn default() -> Self {
        Self::new()
    }
}

impl HalfCheetah {
    /// The cheetah on flat ground (`half_cheetah` robot).
    pub fn new() -> Self {
        Self {
            offset: 0,
            max_steps: Some(1000),
        }
    }

    /// The cheetah on floating blocks (`half_cheetah_pier` robot).
    pub fn pier() -> Self {
        Self {
            offset: PIER_BLOCKS,
            ..Self::new()
        }
    }

    /// Sets the episode length limit (builder style).
    pub fn with_max_steps(mut self, max_steps: Option<usize>) -> Self {
        self.max_steps = max_steps;
        self
    }

    fn check_layout(&self, qpos: usize, qvel: usize) -> PhysicsResult<()> {
        let want = self.offset + NQ;
        if qpos != want {
            return Err(PhysicsError::Length {
                what: "qpos of the cheetah model",
                expected: want,
                got: qpos,
            });
        }
        if qvel != want {
            return Err(PhysicsError::Length {
                what: "qvel of the cheetah model",
                expected: want,
                got: qvel,
            });
        }
        Ok(())
    }

    #[inline]
    fn reward_of(s0_x: f64, s1_x: f64, action_sq: f64) -> f64 {
        (s1_x - s0_x) / CONTROL_DT - CTRL_COST * action_sq
    }
}

impl Task for HalfCheetah {
    fn name(&self) -> &str {
        if self.offset == 0 {
            "half_cheetah"
        } else {
            "half_cheetah_pier"
        }
    }
    fn observation_dim(&self) -> usize {
        2 * NQ
    }
    fn action_dim(&self) -> usize {
        JOINTS.len()
    }
    fn control_dt(&self) -> f64 {
        CONTROL_DT
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.max_steps
    }
    /// `qpos0 + U(−0.1, 0.1)` and `qvel ~ N(0, 0.1²)` on every coordinate (blocks included on the
    /// pier), as gymnasium and the released code do.
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        let mut qpos = physics.qpos0();
        let nv = physics.qvel().len();
        self.check_layout(qpos.len(), nv)?;
        for q in &mut qpos {
            *q += rng.random_range(-RESET_NOISE..RESET_NOISE);
        }
        let qvel: Vec<f64> = (0..nv)
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut *rng);
                RESET_NOISE * z
            })
            .collect();
        physics.set_state(&qpos, &qvel)
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        let qpos = physics.qpos();
        let qvel = physics.qvel();
        self.check_layout(qpos.len(), qvel.len())?;
        let mut obs = Vec::with_capacity(2 * NQ);
        obs.extend_from_slice(&qpos[self.offset..]);
        obs.extend_from_slice(&qvel[self.offset..]);
        Ok(obs)
    }
    fn reward(&self, obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        let sq: f64 = action.iter().map(|a| a * a).sum();
        Self::reward_of(obs[0], next_obs[0], sq)
    }
    fn reward_batch(&self, states: &[f32], actions: &[f32], next_states: &[f32], out: &mut [f32]) {
        super::forward_reward_batch(
            (2 * NQ, JOINTS.len()),
            states,
            actions,
            next_states,
            out,
            Self::reward_of,
        );
    }
    fn terminated_batch(&self, _next_states: &[f32], out: &mut [bool]) {
        out.fill(false);
    }
}

fn block(index: usize) -> Perturbation {
    Perturbation::ActuatorGain { index, gain: 0.0 }
}

/// Sets the damping of the cheetah's six joints.
pub fn joint_dampings(damping: [f64; 6]) -> TaskParams {
    JOINTS
        .iter()
        .zip(damping)
        .fold(TaskParams::nominal(), |p, (joint, damping)| {
            p.with(Perturbation::JointDamping {
                joint: (*joint).to_string(),
                damping,
            })
        })
}

/// Sets the damping of the eight pier blocks' slide joints (`blockz_0` … `blockz_7`).
pub fn block_dampings(damping: [f64; PIER_BLOCKS]) -> TaskParams {
    damping
        .iter()
        .enumerate()
        .fold(TaskParams::nominal(), |p, (k, &damping)| {
            p.with(Perturbation::JointDamping {
                joint: format!("blockz_{k}"),
                damping,
            })
        })
}

/// HalfCheetah-disabled (robot `half_cheetah`): one joint's action multiplied by 0.
/// Train: nominal and joints 0–3 blocked; test: joints 4 and 5 (`fshin`, `ffoot`); reference:
/// the nominal cheetah.
pub fn disabled_family() -> TaskFamily {
    let blocked = |j: usize| {
        MetaTask::new(
            format!("joint {j} ({}) blocked", JOINTS[j]),
            TaskParams::nominal().with(block(j)),
        )
    };
    let mut train = vec![MetaTask::new("nominal", TaskParams::nominal())];
    train.extend((0..4).map(blocked));
    TaskFamily {
        name: "half_cheetah_disabled".into(),
        reference: train[0].clone(),
        train,
        test: vec![blocked(4), blocked(5)],
    }
}

/// The released code's 9 training damping vectors of HalfCheetah-pier (the first is the
/// model's own, the reference task).
pub const PIER_TRAIN_DAMPINGS: [[f64; 6]; 9] = [
    NOMINAL_DAMPING,
    [6.9, 6.2, 4.2, 8.5, 7.6, 5.1],
    [4.3, 9.4, 2.5, 8.1, 3.1, 5.6],
    [4.2, 9.5, 8.0, 4.8, 2.5, 4.4],
    [2.4, 2.5, 4.6, 6.0, 8.3, 7.4],
    [5.2, 2.7, 2.9, 3.0, 7.4, 6.0],
    [3.1, 8.7, 2.7, 3.0, 6.2, 6.2],
    [3.9, 8.4, 7.8, 7.9, 8.1, 7.9],
    [3.3, 5.1, 6.3, 8.4, 2.0, 5.6],
];

/// The released code's 2 test damping vectors of HalfCheetah-pier.
pub const PIER_TEST_DAMPINGS: [[f64; 6]; 2] = [
    [2.7, 3.0, 6.6, 4.5, 7.5, 5.3],
    [7.2, 6.2, 9.9, 6.0, 9.2, 3.9],
];

/// Validation damping vectors of HalfCheetah-pier: in neither the training nor the test set,
/// within the range of the released code's vectors (about 1.5-10), for choosing settings
/// without looking at the test tasks.
pub const PIER_VALIDATION_DAMPINGS: [[f64; 6]; 2] = [
    [4.1, 8.2, 2.6, 7.3, 5.9, 2.4],
    [9.0, 3.6, 5.2, 2.2, 6.8, 7.7],
];

/// HalfCheetah-pier's validation tasks ([`PIER_VALIDATION_DAMPINGS`]).
pub fn pier_validation_tasks() -> Vec<MetaTask> {
    PIER_VALIDATION_DAMPINGS
        .iter()
        .map(|d| damping_task(*d))
        .collect()
}

fn damping_task(d: [f64; 6]) -> MetaTask {
    MetaTask::new(format!("joint damping {d:?}"), joint_dampings(d))
}

/// HalfCheetah-pier as in the released code (robot `half_cheetah_pier`): each task sets the
/// damping of the cheetah's six joints ("limb flexibility while running on moving ground").
/// Train: [`PIER_TRAIN_DAMPINGS`]; test: [`PIER_TEST_DAMPINGS`]; reference: the model's own
/// dampings (`train[0]`).
pub fn pier_family() -> TaskFamily {
    let train: Vec<MetaTask> = PIER_TRAIN_DAMPINGS
        .iter()
        .map(|d| damping_task(*d))
        .collect();
    TaskFamily {
        name: "half_cheetah_pier".into(),
        reference: train[0].clone(),
        train,
        test: PIER_TEST_DAMPINGS
            .iter()
            .map(|d| damping_task(*d))
            .collect(),
    }
}

/// HalfCheetah-pier as in Nagabandi et al. 2018 ("HalfCheetahBlocks", robot
/// `half_cheetah_pier`): each task draws the eight blocks' dampings from U(0, 10) (rounded to
/// 0.01). `train[0]` is the nominal model (block damping 0.01) and the reference; then
/// `n_train − 1` drawn training tasks and `n_test` drawn test tasks, all from a generator seeded
/// with `seed`.
pub fn pier_blocks_family_with(n_train: usize, n_test: usize, seed: u64) -> TaskFamily {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut draw = |_| {
        let mut d = [0.0; PIER_BLOCKS];
        for v in &mut d {
            *v = (rng.random_range(0.0..10.0_f64) * 100.0).round() / 100.0;
        }
        MetaTask::new(format!("block damping {d:?}"), block_dampings(d))
    };
    let mut train = vec![MetaTask::new("nominal blocks", TaskParams::nominal())];
    train.extend((1..n_train.max(1)).map(&mut draw));
    let test = (0..n_test).map(&mut draw).collect();
    TaskFamily {
        name: "half_cheetah_pier_blocks".into(),
        reference: train[0].clone(),
        train,
        test,
    }
}

/// [`pier_blocks_family_with`] with 9 training tasks (as many as the released pier family),
/// 2 test tasks and seed 0.
pub fn pier_blocks_family() -> TaskFamily {
    pier_blocks_family_with(9, 2, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pier_validation_dampings_are_neither_training_nor_test_tasks() {
        for d in PIER_VALIDATION_DAMPINGS {
            assert!(!PIER_TRAIN_DAMPINGS.contains(&d) && !PIER_TEST_DAMPINGS.contains(&d));
            assert!(d.iter().all(|x| (1.0..=10.0).contains(x)), "{d:?}");
        }
        assert_eq!(pier_validation_tasks().len(), 2);
    }

    #[test]
    fn reward_is_forward_speed_minus_action_cost() {
        let t = HalfCheetah::new();
        let mut s0 = vec![0.0; 18];
        let mut s1 = vec![0.0; 18];
        s0[0] = 1.0;
        s1[0] = 1.1;
        let a = [1.0, 0.0, 0.0, 0.0, 0.0, -1.0];
        let r = t.reward(&s0, &a, &s1);
        assert!((r - (0.1 / 0.05 - 0.05 * 2.0)).abs() < 1e-12);
        let mut out = [0.0f32];
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<_>>();
        t.reward_batch(&f(&s0), &f(&a), &f(&s1), &mut out);
        assert!((f64::from(out[0]) - r).abs() < 1e-5);
    }

    #[test]
    fn families_have_the_published_splits() {
        let d = disabled_family();
        assert_eq!((d.train.len(), d.test.len()), (5, 2));
        assert_eq!(d.reference_index(), Some(0));
        assert_eq!(d.test[1].params.actuator_gains(6).expect("gains")[5], 0.0);
        let p = pier_family();
        assert_eq!((p.train.len(), p.test.len()), (9, 2));
        assert_eq!(p.reference_index(), Some(0));
        assert_eq!(p.train[0].params.perturbations.len(), 6);
        let b = pier_blocks_family();
        assert_eq!((b.train.len(), b.test.len()), (9, 2));
        assert_eq!(b, pier_blocks_family_with(9, 2, 0), "seeded draws repeat");
        assert_ne!(b, pier_blocks_family_with(9, 2, 1));
        for t in b.train.iter().skip(1).chain(&b.test) {
            assert_eq!(t.params.perturbations.len(), PIER_BLOCKS);
            for p in &t.params.perturbations {
                let Perturbation::JointDamping { damping, .. } = p else {
                    panic!("block tasks set dampings only")
                };
                assert!((0.0..=10.0).contains(damping));
            }
        }
    }
}
