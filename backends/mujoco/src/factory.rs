//! [`MujocoFactory`]: the paper's benchmarks on MuJoCo, for mac-rl's runner.

use mac_rl::physics::{Physics, TaskParams};
use mac_rl::runner::{BuiltEnv, EnvFactory, FamilySpec, Posture, RunnerError, RunnerResult};
use mac_rl::task::paper::{BENCHMARKS, Benchmark, benchmark};

use crate::{MUJOCO_VERSION, robots};

/// Builds the environments of the paper's benchmarks (see [`mac_rl::task::paper`]) on the
/// project's MJCF robots, for [`mac_rl::runner`].
#[derive(Debug, Clone, Copy, Default)]
pub struct MujocoFactory;

impl MujocoFactory {
    fn bench(&self, name: &str) -> RunnerResult<Benchmark> {
        benchmark(name).ok_or_else(|| RunnerError::UnknownFamily {
            name: name.to_string(),
            backend: "mujoco".into(),
            available: BENCHMARKS.join(", "),
        })
    }
}

impl EnvFactory for MujocoFactory {
    fn backend(&self) -> &str {
        "mujoco"
    }

    fn families(&self) -> Vec<String> {
        BENCHMARKS.iter().map(|s| s.to_string()).collect()
    }

    fn family(&self, name: &str) -> RunnerResult<FamilySpec> {
        let b = self.bench(name)?;
        Ok(FamilySpec {
            task: b.task,
            family: b.family,
        })
    }

    fn make(&self, family: &str, params: &TaskParams) -> RunnerResult<BuiltEnv> {
        let b = self.bench(family)?;
        let env = robots::benchmark_env(&b, params).map_err(|source| RunnerError::Env {
            family: family.to_string(),
            task: b
                .family
                .train
                .iter()
                .chain(&b.family.test)
                .find(|t| &t.params == params)
                .map_or_else(|| format!("{params:?}"), |t| t.name.clone()),
            source: Box::new(source),
        })?;
        let model_hash = env.physics().model_hash();
        Ok(BuiltEnv {
            env: Box::new(env),
            model_hash,
        })
    }

    /// The paper benchmarks' probe ([`mac_rl::runner::paper::benchmark_posture`]): the Ant's
    /// free torso and the cheetah's pitch.
    fn posture(&self, family: &str, obs: &[f64]) -> Option<Posture> {
        mac_rl::runner::paper::benchmark_posture(family, obs)
    }

    fn versions(&self) -> Vec<(String, String)> {
        vec![
            (
                "mujoco library".into(),
                mujoco_rs::mujoco_version().to_string(),
            ),
            ("mujoco bindings".into(), MUJOCO_VERSION.into()),
        ]
    }
}
