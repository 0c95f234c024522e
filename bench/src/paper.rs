//! The paper's benchmarks for the runner: [`PaperFactory`] builds the environments of
//! [`mac_rl::task::paper`] on any backend that loads robots by name, and [`TABLE_I`] holds the
//! paper's Table I ("Meta-testing in different environments": total reward during meta-testing)
//! to print beside our numbers.

use super::{BuiltEnv, EnvFactory, FamilySpec, Method, Posture, RunnerError, RunnerResult};
use mac_rl::env::{ControlEnv, EnvError};
use mac_rl::physics::{Physics, PhysicsResult, TaskParams};
use mac_rl::task::paper::{self as benchmarks, Benchmark};

/// The paper's benchmarks ([`mac_rl::task::paper::BENCHMARKS`]) on one backend: a family is
/// offered when the backend ships its robot. `load` opens a robot by file stem (for example
/// `mac_mujoco::robots::load`), so the core needs no backend to describe it.
pub struct PaperFactory<P> {
    backend: &'static str,
    robots: &'static [&'static str],
    load: fn(&str) -> PhysicsResult<P>,
    versions: Vec<(String, String)>,
}

impl<P> PaperFactory<P> {
    /// The factory of backend `backend`, which ships `robots` and opens them with `load`.
    pub fn new(
        backend: &'static str,
        robots: &'static [&'static str],
        load: fn(&str) -> PhysicsResult<P>,
    ) -> Self {
        Self {
            backend,
            robots,
            load,
            versions: Vec::new(),
        }
    }

    /// Records a version for the manifest (builder style), e.g. `("mujoco library", "3.17.0")`.
    pub fn with_version(mut self, what: &str, version: &str) -> Self {
        self.versions.push((what.to_string(), version.to_string()));
        self
    }

    fn benchmark(&self, name: &str) -> RunnerResult<Benchmark> {
        benchmarks::benchmark(name)
            .filter(|b| self.robots.contains(&b.robot))
            .ok_or_else(|| RunnerError::UnknownFamily {
                name: name.to_string(),
                backend: self.backend.to_string(),
                available: self.family_names().join(", "),
            })
    }

    /// The environment of `family` under `params`, with its engine in reach: what
    /// [`EnvFactory::make`] boxes, and what a replay that renders needs.
    pub fn make_env(&self, family: &str, params: &TaskParams) -> RunnerResult<ControlEnv<P>>
    where
        P: Physics,
    {
        let b = self.benchmark(family)?;
        let env_err = |e: EnvError| RunnerError::Env {
            family: family.to_string(),
            task: format!("{params:?}"),
            source: Box::new(e),
        };
        let physics = (self.load)(b.robot).map_err(|e| env_err(EnvError::Physics(e)))?;
        ControlEnv::with_params(physics, b.task.clone(), params.clone()).map_err(env_err)
    }

    fn family_names(&self) -> Vec<String> {
        benchmarks::BENCHMARKS
            .iter()
            .filter(|n| benchmarks::benchmark(n).is_some_and(|b| self.robots.contains(&b.robot)))
            .map(|s| s.to_string())
            .collect()
    }
}

/// Posture of a free-joint torso observed as `qpos ++ qvel` with `nq` position coordinates: the
/// quaternion at `3..7`, the body-frame angular velocity at `nq + 3..nq + 6` (the Ant).
pub fn free_joint_posture(obs: &[f64], nq: usize) -> Option<Posture> {
    let q = obs.get(3..7)?;
    let w = obs.get(nq + 3..nq + 6)?;
    Some(Posture::from_free_joint(
        [q[0], q[1], q[2], q[3]],
        [w[0], w[1], w[2]],
    ))
}

/// Posture of the planar HalfCheetah observed as `qpos ++ qvel` (9 + 9): its pitch `rooty` is
/// `obs[2]`, the pitch rate `obs[11]`; upside down when `cos(pitch) < 0`. Its tilt rate is the
/// pitch rate, which a galloping cheetah also reaches, so for it the upside-down count is the
/// telling one.
pub fn planar_posture(obs: &[f64]) -> Option<Posture> {
    const NQ: usize = 9;
    let (pitch, rate) = (*obs.get(2)?, *obs.get(NQ + 2)?);
    Some(Posture {
        up_z: pitch.cos(),
        tilt_rate: rate.abs(),
    })
}

/// The posture probe of the paper's benchmarks, by family name: the Ant's free torso and the
/// cheetah's pitch; `None` for other families.
pub fn benchmark_posture(family: &str, obs: &[f64]) -> Option<Posture> {
    match benchmarks::benchmark(family)?.robot {
        "ant" => free_joint_posture(obs, ANT_NQ),
        "half_cheetah" | "half_cheetah_pier" => planar_posture(obs),
        _ => None,
    }
}

/// `qpos` length of the Ant (free joint 7 + 8 hinges); its observation is `qpos ++ qvel`.
const ANT_NQ: usize = 15;

impl<P: Physics + 'static> EnvFactory for PaperFactory<P> {
    fn backend(&self) -> &str {
        self.backend
    }

    fn families(&self) -> Vec<String> {
        self.family_names()
    }

    fn family(&self, name: &str) -> RunnerResult<FamilySpec> {
        let b = self.benchmark(name)?;
        let validation = match name {
            "half_cheetah_pier" => mac_rl::task::cheetah::pier_validation_tasks(),
            "ant_gravity" => mac_rl::task::ant::gravity_validation_tasks(),
            _ => Vec::new(),
        };
        Ok(FamilySpec {
            task: b.task,
            family: b.family,
            validation,
        })
    }

    fn make(&self, family: &str, params: &TaskParams) -> RunnerResult<BuiltEnv> {
        let env = self.make_env(family, params)?;
        let model_hash = env.physics().model_hash();
        Ok(BuiltEnv {
            env: Box::new(env),
            model_hash,
        })
    }

    fn posture(&self, family: &str, obs: &[f64]) -> Option<Posture> {
        benchmark_posture(family, obs)
    }

    fn versions(&self) -> Vec<(String, String)> {
        self.versions.clone()
    }

    fn oracle(
        &self,
        family: &str,
        params: &TaskParams,
        copies: usize,
    ) -> Option<RunnerResult<Box<dyn mac_rl::model::DynamicsModel>>> {
        let build = || -> RunnerResult<Box<dyn mac_rl::model::DynamicsModel>> {
            let b = self.benchmark(family)?;
            let engines = (0..copies.max(1))
                .map(|_| (self.load)(b.robot))
                .collect::<PhysicsResult<Vec<P>>>()
                .map_err(|e| RunnerError::Config(format!("oracle of {family}: {e}")))?;
            let oracle =
                mac_rl::model::PhysicsOracle::from_engines(engines, b.task.clone(), params)
                    .map_err(|e| RunnerError::Config(format!("oracle of {family}: {e}")))?;
            Ok(Box::new(oracle))
        };
        Some(build())
    }
}

/// One row of the paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Our family name.
    pub family: &'static str,
    /// The paper's environment name.
    pub title: &'static str,
    /// Number of test tasks `j`.
    pub tasks: usize,
    /// Environment steps: tasks × 500 steps × 5 seeds.
    pub env_steps: usize,
    /// Total reward of RMPC, FMPC and MAC.
    pub totals: [f64; 3],
    /// The paper's footnote, if any.
    pub note: Option<&'static str>,
}

impl PaperRow {
    /// The paper's total for `method` (its MAC for both MAC columns; `None` for the reference
    /// alone and the methods beyond the paper, which it does not report).
    pub fn total(&self, method: Method) -> Option<f64> {
        match method {
            Method::Rmpc => Some(self.totals[0]),
            Method::Fmpc => Some(self.totals[1]),
            Method::Mac | Method::MacPaper => Some(self.totals[2]),
            Method::Reference | Method::FmpcEnsemble | Method::MacEnsemble => None,
        }
    }
}

/// Table I of the paper, in its row order.
pub const TABLE_I: [PaperRow; 4] = [
    PaperRow {
        family: "ant_gravity",
        title: "Ant-gravity",
        tasks: 8,
        env_steps: 20_000,
        totals: [18_840.0, 5_981.0, 10_838.0],
        note: Some("RMPC: the robot jumps and rolls, which earns high reward"),
    },
    PaperRow {
        family: "ant_disabled",
        title: "Ant-disabled",
        tasks: 1,
        env_steps: 2_500,
        totals: [2_001.0, 1_856.0, 2_397.0],
        note: None,
    },
    PaperRow {
        family: "half_cheetah_disabled",
        title: "HalfCheetah-disabled",
        tasks: 2,
        env_steps: 5_000,
        totals: [2_109.0, 9_762.0, 10_513.0],
        note: None,
    },
    PaperRow {
        family: "half_cheetah_pier",
        title: "HalfCheetah-pier",
        tasks: 2,
        env_steps: 5_000,
        totals: [2_570.0, 4_342.0, 4_393.0],
        note: None,
    },
];

/// The paper's row for `family`, if the paper has one.
pub fn paper_row(family: &str) -> Option<&'static PaperRow> {
    TABLE_I.iter().find(|r| r.family == family)
}

/// Display name of a family: the paper's name, or our own name.
pub fn title(family: &str) -> String {
    match paper_row(family) {
        Some(r) => r.title.to_string(),
        None => match family {
            "half_cheetah_pier_blocks" => "HalfCheetah-pier (blocks)".into(),
            other => other.to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cheetah_posture_follows_its_pitch() {
        let mut obs = vec![0.0; 18];
        obs[11] = -5.0;
        let upright = benchmark_posture("half_cheetah_disabled", &obs).unwrap();
        assert!((upright.up_z - 1.0).abs() < 1e-12 && (upright.tilt_rate - 5.0).abs() < 1e-12);
        obs[2] = 3.0;
        assert!(benchmark_posture("half_cheetah_pier", &obs).unwrap().up_z < -0.9);
        assert!(benchmark_posture("toy", &obs).is_none());
    }

    #[test]
    fn env_steps_are_tasks_times_500_times_5() {
        for r in TABLE_I {
            assert_eq!(r.env_steps, r.tasks * 500 * 5, "{}", r.title);
        }
        assert_eq!(paper_row("half_cheetah_pier").map(|r| r.tasks), Some(2));
        assert_eq!(title("toy"), "toy");
    }

    #[test]
    fn families_follow_the_robots_a_backend_ships() {
        fn no_robot(_: &str) -> PhysicsResult<mac_rl::testing::ToyPhysics> {
            Err(mac_rl::physics::PhysicsError::Unsupported {
                backend: "test",
                what: "robots".into(),
            })
        }
        let f = PaperFactory::new("test", &["ant"], no_robot);
        assert_eq!(f.families(), vec!["ant_disabled", "ant_gravity"]);
        let err = f
            .family("half_cheetah_disabled")
            .err()
            .map(|e| e.to_string());
        assert!(err.is_some_and(|e| e.contains("ant_disabled, ant_gravity")));
        assert!(f.make("ant_gravity", &TaskParams::nominal()).is_err());
        let mut obs = vec![0.0; 29];
        obs[3] = 1.0;
        let p = f.posture("ant_gravity", &obs).map(|p| p.up_z);
        assert_eq!(p, Some(1.0));
        let cheetah = f.posture("half_cheetah_disabled", &[0.0; 18]);
        assert!(cheetah.is_some_and(|p| p.up_z == 1.0));
    }
}
