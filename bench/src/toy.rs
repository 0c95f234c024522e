//! [`ToyFactory`]: the runner's backend for the physics-free toy family of [`mac_rl::testing`].

use std::sync::Arc;

use super::{BuiltEnv, EnvFactory, FamilySpec, RunnerError, RunnerResult};
use mac_rl::physics::{Physics, TaskParams};
use mac_rl::policy::Policy;
use mac_rl::testing::{ToyRun, toy_env, toy_family, toy_reference_policy};

/// The toy backend: one family, `toy` ([`toy_family`] on [`ToyRun`]), with the diagonal-running
/// [`toy_reference_policy`] as its built-in reference controller. The whole pipeline runs on it
/// in seconds, which is what the runner's tests and `--preset toy` use.
#[derive(Debug, Clone, Copy, Default)]
pub struct ToyFactory;

/// Name of the toy family.
pub const TOY_FAMILY: &str = "toy";

impl ToyFactory {
    fn check(&self, name: &str) -> RunnerResult<()> {
        if name == TOY_FAMILY {
            Ok(())
        } else {
            Err(RunnerError::UnknownFamily {
                name: name.to_string(),
                backend: "toy".into(),
                available: TOY_FAMILY.into(),
            })
        }
    }
}

impl EnvFactory for ToyFactory {
    fn backend(&self) -> &str {
        "toy"
    }

    fn families(&self) -> Vec<String> {
        vec![TOY_FAMILY.into()]
    }

    fn family(&self, name: &str) -> RunnerResult<FamilySpec> {
        self.check(name)?;
        Ok(FamilySpec {
            validation: Vec::new(),
            task: Arc::new(ToyRun),
            family: toy_family(),
        })
    }

    fn make(&self, family: &str, params: &TaskParams) -> RunnerResult<BuiltEnv> {
        self.check(family)?;
        let env = toy_env(Arc::new(ToyRun), params).map_err(|source| RunnerError::Env {
            family: family.to_string(),
            task: format!("{params:?}"),
            source: Box::new(source),
        })?;
        let model_hash = env.physics().model_hash();
        Ok(BuiltEnv {
            env: Box::new(env),
            model_hash,
        })
    }

    fn builtin_reference(&self, family: &str) -> Option<Arc<dyn Policy>> {
        (family == TOY_FAMILY).then(|| Arc::new(toy_reference_policy()) as Arc<dyn Policy>)
    }

    fn versions(&self) -> Vec<(String, String)> {
        vec![("toy physics".into(), env!("CARGO_PKG_VERSION").into())]
    }
}
