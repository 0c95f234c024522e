//! Planners on the engine's own dynamics (`mac-bench oracle`): random shooting, CEM, MPPI and
//! iCEM scoring the same number of model rows per control step, with the true dynamics
//! ([`mac_rl::model::PhysicsOracle`]) as their model. What a planner earns here bounds what it
//! can earn under a learned model, so the comparison separates planner faults from model faults.

use serde::{Deserialize, Serialize};

use crate::config::{FamilyConfig, MpcCem, MpcConfig, MpcIcem, MpcMppi};
use crate::metatest::{EpisodeSpec, run_episode};
use crate::stats::{Interval, PairedDifference, bootstrap_sum, paired_difference};
use crate::{EnvFactory, Method, RunnerError, RunnerResult, Split};

/// The planners `mac-bench oracle` compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum OraclePlanner {
    /// Random shooting with all the rows in one population.
    Shooting,
    /// CEM: the preset's `[fmpc.cem]` when it has one, else 5 iterations.
    Cem,
    /// MPPI with its defaults, as many iterations as CEM.
    Mppi,
    /// iCEM with its defaults, as many iterations as CEM, the first population as large as
    /// the rows allow.
    Icem,
}

impl OraclePlanner {
    /// Its name in tables.
    pub fn label(self) -> &'static str {
        match self {
            OraclePlanner::Shooting => "random shooting",
            OraclePlanner::Cem => "CEM",
            OraclePlanner::Mppi => "MPPI",
            OraclePlanner::Icem => "iCEM",
        }
    }
}

/// Settings of the compared planners that differ from their defaults.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OracleSettings {
    /// iCEM's settings (its `iterations` and `elites` are still CEM's).
    pub icem: MpcIcem,
    /// MPPI's settings (its `iterations` are still CEM's).
    pub mppi: MpcMppi,
}

/// The planner settings `planner` gets at the scale of `fmpc`: the same horizon and discount
/// and at most `fmpc.rows_per_step()` model rows per control step; iCEM and MPPI take
/// `settings` beyond their iterations and elites.
pub fn oracle_planner_config(
    fmpc: &MpcConfig,
    planner: OraclePlanner,
    settings: &OracleSettings,
) -> MpcConfig {
    let rows = fmpc.rows_per_step();
    let cem = fmpc.cem.clone().unwrap_or(MpcCem {
        elites: None,
        ..MpcCem::default()
    });
    let iterations = cem.iterations.max(1);
    let base = MpcConfig {
        cem: None,
        mppi: None,
        icem: None,
        ..fmpc.clone()
    };
    match planner {
        OraclePlanner::Shooting => MpcConfig {
            population: rows,
            ..base
        },
        OraclePlanner::Cem => {
            let population = if fmpc.cem.is_some() {
                fmpc.population
            } else {
                (rows / iterations).max(1)
            };
            MpcConfig {
                population,
                cem: Some(cem),
                ..base
            }
        }
        OraclePlanner::Mppi => MpcConfig {
            population: (rows / iterations).max(1),
            mppi: Some(MpcMppi {
                iterations,
                ..settings.mppi.clone()
            }),
            ..base
        },
        OraclePlanner::Icem => {
            let cem_elites = cem
                .elites
                .unwrap_or(((rows / iterations) / 10).max(1))
                .max(1);
            let with = |population: usize| MpcConfig {
                population,
                icem: Some(MpcIcem {
                    iterations,
                    elites: Some(cem_elites.min(population)),
                    ..settings.icem.clone()
                }),
                ..base.clone()
            };
            // The largest first population whose rows fit.
            let mut population = 1;
            while with(population + 1).rows_per_step() <= rows && population < rows {
                population += 1;
            }
            with(population)
        }
    }
}

/// One planner's line of the comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OracleRow {
    /// The planner.
    pub planner: OraclePlanner,
    /// Model rows per control step (iCEM: at most).
    pub rows_per_step: usize,
    /// Total reward per environment seed, summed over the tasks.
    pub per_seed: Vec<f64>,
    /// Total reward over every task and seed.
    pub total: f64,
    /// 95 % bootstrap interval of the total over seeds (`None` below 5 seeds).
    pub interval: Option<Interval>,
    /// The paired difference against the first planner compared, over the same seeds.
    pub against_first: Option<PairedDifference>,
    /// Steps with the torso upside down or rolling, of all steps (`None` without a probe).
    pub flipped_share: Option<f64>,
    /// Falls (terminations) over all episodes.
    pub falls: usize,
    /// Wall time per control step, ms.
    pub ms_per_step: f64,
}

/// What to compare, and on which episodes.
pub struct OracleRequest<'a> {
    /// The family.
    pub family: &'a str,
    /// Its resolved configuration (the meta-test protocol and `[fmpc]`'s scale).
    pub config: &'a FamilyConfig,
    /// The planners, in table order.
    pub planners: &'a [OraclePlanner],
    /// Control steps per episode (default the preset's `test.steps_per_task`).
    pub steps: usize,
    /// Engine copies the oracle spreads its rows over.
    pub copies: usize,
    /// iCEM's and MPPI's settings.
    pub settings: OracleSettings,
}

/// The planners' lines and the episodes behind them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OracleComparison {
    /// Names of the tasks run.
    pub tasks: Vec<String>,
    /// Environment seeds run on every task.
    pub seeds: Vec<u64>,
    /// One line per planner, in the order asked.
    pub rows: Vec<OracleRow>,
}

/// Runs every planner on every task and seed of the configuration's split with the true
/// dynamics, calling `progress(planner, episode, episodes)` before each episode.
pub fn compare_on_oracle(
    factory: &dyn EnvFactory,
    req: &OracleRequest<'_>,
    mut progress: impl FnMut(OraclePlanner, usize, usize),
) -> RunnerResult<OracleComparison> {
    let cfg = req.config;
    let mut spec = factory.family(req.family)?;
    if cfg.test.split == Split::Validation {
        spec.family.test.append(&mut spec.validation);
    }
    let tasks: Vec<usize> = if cfg.test.tasks.is_empty() {
        (0..spec.family.test.len()).collect()
    } else {
        cfg.test.tasks.clone()
    };
    let seeds = cfg.test.env_seeds();
    let episodes = tasks.len() * seeds.len();
    let mut out = Vec::new();
    for &planner in req.planners {
        let mpc = oracle_planner_config(&cfg.fmpc, planner, &req.settings);
        let mut per_seed = vec![0.0; seeds.len()];
        let (mut flipped, mut probed, mut falls, mut seconds, mut steps) = (0, 0, 0, 0.0, 0);
        for (e, (&t, (k, &seed))) in tasks
            .iter()
            .flat_map(|t| std::iter::repeat(t).zip(seeds.iter().enumerate()))
            .enumerate()
        {
            progress(planner, e, episodes);
            let mt =
                spec.family.test.get(t).ok_or_else(|| {
                    RunnerError::Config(format!("{}: no test task {t}", req.family))
                })?;
            let oracle = factory
                .oracle(req.family, &mt.params, req.copies)
                .ok_or_else(|| {
                    RunnerError::Config(format!(
                        "backend {} offers no oracle (true dynamics) for {}",
                        factory.backend(),
                        req.family
                    ))
                })??;
            let planner_seed = mpc.seed.wrapping_add(seed);
            let mut p = mpc.build(planner_seed, spec.task.clone())?;
            let ep = run_episode(
                &EpisodeSpec {
                    family: req.family,
                    method: Method::Fmpc,
                    task: (t, &mt.name),
                    seed,
                    planner_seed,
                    steps: req.steps,
                    window: 1,
                },
                factory.make(req.family, &mt.params)?,
                factory,
                oracle.as_ref(),
                spec.task.as_ref(),
                p.as_mut(),
                |_, _| {},
            )?;
            per_seed[k] += ep.rewards.iter().sum::<f64>();
            if let Some(c) = ep.posture_counts(&cfg.posture) {
                flipped += c.either;
                probed += ep.rewards.len();
            }
            falls += ep.terminations;
            seconds += ep.seconds;
            steps += ep.rewards.len();
        }
        out.push(OracleRow {
            planner,
            rows_per_step: mpc.rows_per_step(),
            total: per_seed.iter().sum(),
            interval: bootstrap_sum(&per_seed, cfg.plot.bootstrap_seed),
            against_first: out.first().and_then(|first: &OracleRow| {
                paired_difference(&per_seed, &first.per_seed, cfg.plot.bootstrap_seed)
            }),
            per_seed,
            flipped_share: (probed > 0).then(|| flipped as f64 / probed as f64),
            falls,
            ms_per_step: 1e3 * seconds / steps.max(1) as f64,
        });
    }
    let tasks = tasks
        .iter()
        .filter_map(|&t| spec.family.test.get(t).map(|m| m.name.clone()))
        .collect();
    Ok(OracleComparison {
        tasks,
        seeds,
        rows: out,
    })
}

/// The comparison as a Markdown table (without the wall times: they are the engine's, and only
/// mean something on a machine doing nothing else).
pub fn oracle_markdown(rows: &[OracleRow]) -> String {
    let first = rows.first().map_or("", |r| r.planner.label());
    let mut s = format!(
        "| planner | model rows per step | total reward | per seed | − {first} (paired) | upside down or rolling | falls |\n|---|---|---|---|---|---|---|\n",
    );
    let interval = |i: Option<Interval>| {
        i.map(|i| format!(" [{:.0}, {:.0}]", i.lo, i.hi))
            .unwrap_or_default()
    };
    for r in rows {
        let paired = r.against_first.as_ref().map_or("–".into(), |d| {
            format!(
                "{:.0}{} ({})",
                d.total,
                interval(d.interval),
                d.verdict.word()
            )
        });
        let total_interval = interval(r.interval);
        let seeds: Vec<String> = r.per_seed.iter().map(|v| format!("{v:.0}")).collect();
        let flipped = r
            .flipped_share
            .map_or("–".into(), |f| format!("{:.1} %", 100.0 * f));
        s.push_str(&format!(
            "| {} | {} | {:.0}{total_interval} | {} | {paired} | {flipped} | {} |\n",
            r.planner.label(),
            r.rows_per_step,
            r.total,
            seeds.join(", "),
            r.falls,
        ));
    }
    s
}

/// The block `oracle` of `docs/analysis/planners.md`: every saved comparison of `dir`
/// (`results/oracle/NAME.md`, written by `mac-bench oracle --save NAME`), in name order, with
/// its header lines (commit, CPU, command, episodes) and its table as the command printed them.
pub fn page_block(dir: &std::path::Path) -> RunnerResult<String> {
    let files = crate::results::saved_files(dir, "md")?;
    if files.is_empty() {
        return Ok("No comparison is saved yet (`mac-bench oracle … --save NAME`).\n".into());
    }
    let mut out = String::new();
    for (path, text) in files {
        let field = |key: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(key))
                .map(|v| v.trim().to_string())
                .ok_or_else(|| RunnerError::File {
                    path: path.clone(),
                    message: format!("no `{key}` line"),
                })
        };
        let table = without_column(
            &text
                .lines()
                .filter(|l| l.starts_with('|'))
                .collect::<Vec<_>>(),
            "ms per step",
        );
        if table.len() < 3 {
            return Err(RunnerError::File {
                path: path.clone(),
                message: "no table".into(),
            });
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let command = field("command:")?;
        let command = command
            .split_once(" oracle ")
            .map_or(command.clone(), |(_, rest)| {
                format!("mac-bench oracle {rest}")
            });
        let commit = field("commit:")?;
        let (hash, dirty) = commit.split_at(commit.find('-').unwrap_or(commit.len()));
        out.push_str(&format!(
            "### `{name}`\n\nCommit `{}{dirty}`; {}; `{command}`.\n{}.\n\n{}\n\n",
            &hash[..hash.len().min(7)],
            field("cpu:")?,
            field("family:")?,
            table.join("\n")
        ));
    }
    Ok(out)
}

/// The Markdown table `rows` without the column titled `title` (when it has one): wall times of
/// runs that shared the machine are not figures.
fn without_column(rows: &[&str], title: &str) -> Vec<String> {
    let cells = |l: &str| -> Vec<String> {
        l.trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect()
    };
    let Some(drop) = rows
        .first()
        .and_then(|h| cells(h).iter().position(|c| c == title))
    else {
        return rows.iter().map(|r| r.to_string()).collect();
    };
    rows.iter()
        .map(|r| {
            let mut c = cells(r);
            if drop < c.len() {
                c.remove(drop);
            }
            format!("| {} |", c.join(" | "))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::config::ConfigLoader;
    use crate::{BuiltEnv, FamilySpec};
    use mac_rl::model::{DynamicsModel, PhysicsOracle};
    use mac_rl::physics::{Physics, TaskParams};
    use mac_rl::testing::{ToyPhysics, ToyReach, toy_env, toy_family};

    /// The toy family on the reach task, which observes the whole state, so it has an oracle.
    struct Reach;

    impl EnvFactory for Reach {
        fn backend(&self) -> &str {
            "toy reach"
        }
        fn families(&self) -> Vec<String> {
            vec!["toy".into()]
        }
        fn family(&self, _name: &str) -> RunnerResult<FamilySpec> {
            Ok(FamilySpec {
                task: Arc::new(ToyReach::default()),
                family: toy_family(),
                validation: Vec::new(),
            })
        }
        fn make(&self, _family: &str, params: &TaskParams) -> RunnerResult<BuiltEnv> {
            let env = toy_env(Arc::new(ToyReach::default()), params).unwrap();
            let model_hash = env.physics().model_hash();
            Ok(BuiltEnv {
                env: Box::new(env),
                model_hash,
            })
        }
        fn oracle(
            &self,
            _family: &str,
            params: &TaskParams,
            copies: usize,
        ) -> Option<RunnerResult<Box<dyn DynamicsModel>>> {
            let task = Arc::new(ToyReach::default());
            let o = PhysicsOracle::new(ToyPhysics::default, task, params, copies).unwrap();
            Some(Ok(Box::new(o)))
        }
    }

    #[test]
    fn every_planner_fits_the_rows_of_fmpc() {
        let mut l = ConfigLoader::new();
        l.set("fmpc.population=200").unwrap();
        l.set("fmpc.cem.iterations=5").unwrap();
        let f = l.build().unwrap().resolve("toy").unwrap().fmpc;
        for p in [
            OraclePlanner::Shooting,
            OraclePlanner::Cem,
            OraclePlanner::Mppi,
            OraclePlanner::Icem,
        ] {
            let c = oracle_planner_config(&f, p, &OracleSettings::default());
            assert!(c.rows_per_step() <= 1000, "{p:?}: {}", c.rows_per_step());
            assert!(c.rows_per_step() >= 950, "{p:?}: {}", c.rows_per_step());
            assert_eq!(c.horizon, f.horizon);
        }
    }

    #[test]
    fn the_toy_oracle_compares_planners() {
        let mut l = ConfigLoader::new();
        l.set("fmpc.population=40").unwrap();
        l.set("fmpc.horizon=4").unwrap();
        l.set("fmpc.cem.iterations=3").unwrap();
        l.set("test.seeds=5").unwrap();
        let cfg = l.build().unwrap().resolve("toy").unwrap();
        let planners = [OraclePlanner::Shooting, OraclePlanner::Icem];
        let mut calls = 0;
        let cmp = compare_on_oracle(
            &Reach,
            &OracleRequest {
                family: "toy",
                config: &cfg,
                planners: &planners,
                steps: 10,
                copies: 1,
                settings: OracleSettings::default(),
            },
            |_, _, _| calls += 1,
        )
        .unwrap();
        let rows = &cmp.rows;
        let episodes = toy_family_tests() * 5;
        assert_eq!((cmp.tasks.len(), cmp.seeds.len()), (toy_family_tests(), 5));
        assert_eq!(calls, 2 * episodes);
        assert_eq!(rows.len(), 2);
        for r in rows {
            assert_eq!(r.per_seed.len(), 5);
            assert!(r.total.is_finite() && r.interval.is_some());
        }
        assert!(rows[0].against_first.is_none());
        assert_eq!(rows[1].against_first.as_ref().unwrap().seeds, 5);
        let md = oracle_markdown(rows);
        assert!(md.contains("| iCEM |") && md.contains("| random shooting |"));
        let rows: Vec<&str> =
            ["| a | ms per step | b |", "|---|---|---|", "| 1 | 2 | 3 |"].to_vec();
        assert_eq!(
            without_column(&rows, "ms per step"),
            ["| a | b |", "| --- | --- |", "| 1 | 3 |"]
        );
    }

    fn toy_family_tests() -> usize {
        toy_family().test.len()
    }

    #[test]
    fn a_backend_without_an_oracle_is_a_clear_error() {
        let cfg = ConfigLoader::new().build().unwrap().resolve("toy").unwrap();
        let req = OracleRequest {
            family: "toy",
            config: &cfg,
            planners: &[OraclePlanner::Cem],
            steps: 2,
            copies: 1,
            settings: OracleSettings::default(),
        };
        let err = compare_on_oracle(&crate::ToyFactory, &req, |_, _, _| {}).unwrap_err();
        assert!(err.to_string().contains("offers no oracle"), "{err}");
    }
}
