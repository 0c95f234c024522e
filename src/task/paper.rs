//! The paper's benchmarks by name: each joins a [`Task`], its meta-task [`TaskFamily`] and the
//! robot it runs on, so a program picks one with a string and any backend builds it.
//!
//! | name | robot | task | train / test tasks |
//! |---|---|---|---|
//! | `half_cheetah_disabled` | `half_cheetah` | [`HalfCheetah`] | 5 / 2 |
//! | `half_cheetah_pier` | `half_cheetah_pier` | [`HalfCheetah::pier`] | 9 / 2 |
//! | `half_cheetah_pier_blocks` | `half_cheetah_pier` | [`HalfCheetah::pier`] | 9 / 2 |
//! | `ant_disabled` | `ant` | [`Ant`] | 4 / 1 |
//! | `ant_gravity` | `ant` | [`Ant`] | 17 / 8 |
//!
//! Robot names are file stems: `robots/mujoco/<robot>.xml` and `robots/urdf/<robot>.urdf`.

use std::sync::Arc;

use super::ant::{self, Ant};
use super::cheetah::{self, HalfCheetah};
use super::{Task, TaskFamily};

/// Names accepted by [`benchmark`].
pub const BENCHMARKS: [&str; 5] = [
    "half_cheetah_disabled",
    "half_cheetah_pier",
    "half_cheetah_pier_blocks",
    "ant_disabled",
    "ant_gravity",
];

/// A benchmark: the task, its meta-task family and the robot (file stem) it runs on.
#[derive(Clone)]
pub struct Benchmark {
    /// Benchmark name (one of [`BENCHMARKS`]), equal to `family.name`.
    pub name: &'static str,
    /// Robot file stem ("half_cheetah", "half_cheetah_pier", "ant").
    pub robot: &'static str,
    /// The task (observation, reward, termination).
    pub task: Arc<dyn Task>,
    /// Train/test split and reference task.
    pub family: TaskFamily,
}

impl std::fmt::Debug for Benchmark {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Benchmark")
            .field("name", &self.name)
            .field("robot", &self.robot)
            .field("task", &self.task.name())
            .field("family", &self.family.name)
            .finish()
    }
}

/// The benchmark called `name`, or `None` for a name not in [`BENCHMARKS`].
pub fn benchmark(name: &str) -> Option<Benchmark> {
    let (name, robot, task, family): (&'static str, _, Arc<dyn Task>, _) = match name {
        "half_cheetah_disabled" => (
            BENCHMARKS[0],
            "half_cheetah",
            Arc::new(HalfCheetah::new()),
            cheetah::disabled_family(),
        ),
        "half_cheetah_pier" => (
            BENCHMARKS[1],
            "half_cheetah_pier",
            Arc::new(HalfCheetah::pier()),
            cheetah::pier_family(),
        ),
        "half_cheetah_pier_blocks" => (
            BENCHMARKS[2],
            "half_cheetah_pier",
            Arc::new(HalfCheetah::pier()),
            cheetah::pier_blocks_family(),
        ),
        "ant_disabled" => (
            BENCHMARKS[3],
            "ant",
            Arc::new(Ant::new()),
            ant::disabled_family(),
        ),
        "ant_gravity" => (
            BENCHMARKS[4],
            "ant",
            Arc::new(Ant::new()),
            ant::gravity_family(),
        ),
        _ => return None,
    };
    Some(Benchmark {
        name,
        robot,
        task,
        family,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_resolves_to_its_family() {
        for name in BENCHMARKS {
            let b = benchmark(name).expect("listed names resolve");
            assert_eq!(b.family.name, name);
            assert_eq!(b.family.reference_index(), Some(0));
        }
        assert!(benchmark("walker").is_none());
    }
}
