//! Slurm: the stages of a run as job arrays on a cluster whose nodes share the run folder.
//!
//! [`write_jobs`] turns what a run folder still lacks ([`crate::missing_work`]) into one sbatch
//! script per stage kind — a job array with one task per family (data, models, reference) or per
//! meta-test episode — plus a report job, and a `submit.sh` that chains them with
//! `--dependency=afterok`; [`submit`] does the same with `sbatch` and returns the job ids. Every
//! array task runs `mac-bench run --stage …` on the run's own `config.toml`, so resubmitting
//! after a failure or a cancellation runs only what is still missing and reuses the rest.
//!
//! Resources come from the `[slurm.<kind>]` tables of the configuration ([`SlurmConfig`]); an
//! array takes the largest request of the families it covers. Logs go to `<out>/slurm/`.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use crate::store::{ensure_dir, write_text};
use crate::{RunConfig, RunnerError, RunnerResult, Shard, StageKind};

/// What one job (or every task of a job array) asks Slurm for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlurmResources {
    /// `--cpus-per-task`; the program's thread pool uses as many threads.
    pub cpus: usize,
    /// `--time`, in a Slurm format: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`.
    pub time: String,
    /// `--mem` (memory per node), a number with an optional unit `K`, `M` (default), `G`, `T`.
    pub mem: String,
}

impl Default for SlurmResources {
    fn default() -> Self {
        Self::new(1, "01:00:00", "2G")
    }
}

impl SlurmResources {
    fn new(cpus: usize, time: &str, mem: &str) -> Self {
        Self {
            cpus,
            time: time.to_string(),
            mem: mem.to_string(),
        }
    }

    fn validate(&self, field: &str) -> Result<(), String> {
        if self.cpus == 0 {
            return Err(format!("{field}.cpus: must be at least 1"));
        }
        parse_time(&self.time).map_err(|e| format!("{field}.time: {e}"))?;
        parse_mem(&self.mem).map_err(|e| format!("{field}.mem: {e}"))?;
        Ok(())
    }

    /// The larger request of each resource.
    fn max(&self, other: &Self) -> Self {
        let t = |r: &Self| parse_time(&r.time).unwrap_or(0);
        let m = |r: &Self| parse_mem(&r.mem).unwrap_or(0);
        Self {
            cpus: self.cpus.max(other.cpus),
            time: if t(other) > t(self) {
                other.time.clone()
            } else {
                self.time.clone()
            },
            mem: if m(other) > m(self) {
                other.mem.clone()
            } else {
                self.mem.clone()
            },
        }
    }
}

/// Per-stage Slurm resources (the `[slurm]` table of a preset; per family through
/// `[overrides.<family>.slurm.<kind>]`). Not part of any stage key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlurmConfig {
    /// The data stage. Default 1 CPU, 1 h, 2 GB.
    pub data: SlurmResources,
    /// Each REPTILE model (MLP and ENN). Default 1 CPU, 12 h, 4 GB.
    pub model: SlurmResources,
    /// The reference policy (SAC). Default 1 CPU, 24 h, 4 GB.
    pub reference: SlurmResources,
    /// One meta-test episode. Default 2 CPUs, 4 h, 4 GB.
    pub metatest: SlurmResources,
    /// The report job. Default 1 CPU, 30 min, 2 GB.
    pub report: SlurmResources,
}

impl Default for SlurmConfig {
    fn default() -> Self {
        Self {
            data: SlurmResources::new(1, "01:00:00", "2G"),
            model: SlurmResources::new(1, "12:00:00", "4G"),
            reference: SlurmResources::new(1, "24:00:00", "4G"),
            metatest: SlurmResources::new(2, "04:00:00", "4G"),
            report: SlurmResources::new(1, "00:30:00", "2G"),
        }
    }
}

impl SlurmConfig {
    /// Checks every table; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, r) in self.tables() {
            r.validate(&format!("slurm.{name}"))?;
        }
        Ok(())
    }

    fn tables(&self) -> [(&'static str, &SlurmResources); 5] {
        [
            ("data", &self.data),
            ("model", &self.model),
            ("reference", &self.reference),
            ("metatest", &self.metatest),
            ("report", &self.report),
        ]
    }

    /// The resources of stage `kind`.
    pub fn of(&self, kind: StageKind) -> &SlurmResources {
        match kind {
            StageKind::Data => &self.data,
            StageKind::Mlp | StageKind::Enn | StageKind::Ensemble => &self.model,
            StageKind::Reference => &self.reference,
            StageKind::Metatest => &self.metatest,
        }
    }

    /// The table name of stage `kind` (`mlp`, `enn` and `ensemble` share `model`).
    pub fn table_of(kind: StageKind) -> &'static str {
        match kind {
            StageKind::Mlp | StageKind::Enn | StageKind::Ensemble => "model",
            other => other.as_str(),
        }
    }
}

/// Seconds of a Slurm time limit.
pub fn parse_time(s: &str) -> Result<u64, String> {
    let bad = || format!("`{s}` is not a Slurm time (MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM:SS)");
    let num = |x: &str| x.parse::<u64>().map_err(|_| bad());
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(num(d)?), r),
        None => (None, s),
    };
    let parts = rest.split(':').map(num).collect::<Result<Vec<_>, _>>()?;
    let secs = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + s,
        (None, [h, m, s]) => h * 3600 + m * 60 + s,
        (Some(d), [h]) => d * 86400 + h * 3600,
        (Some(d), [h, m]) => d * 86400 + h * 3600 + m * 60,
        (Some(d), [h, m, s]) => d * 86400 + h * 3600 + m * 60 + s,
        _ => return Err(bad()),
    };
    if secs == 0 {
        return Err(format!("`{s}` is no time at all"));
    }
    Ok(secs)
}

/// Kibibytes of a Slurm memory size (unit `K`, `M` — the default —, `G` or `T`).
pub fn parse_mem(s: &str) -> Result<u64, String> {
    let bad = || format!("`{s}` is not a memory size such as 500M or 4G");
    let (digits, unit) = match s.find(|c: char| !c.is_ascii_digit()) {
        Some(i) => s.split_at(i),
        None => (s, "M"),
    };
    let n: u64 = digits.parse().map_err(|_| bad())?;
    let scale = match unit.to_ascii_uppercase().as_str() {
        "K" | "KB" => 1,
        "M" | "MB" => 1 << 10,
        "G" | "GB" => 1 << 20,
        "T" | "TB" => 1 << 30,
        _ => return Err(bad()),
    };
    if n == 0 {
        return Err(format!("`{s}` is no memory at all"));
    }
    Ok(n * scale)
}

/// Options passed through to every job.
#[derive(Debug, Clone, Default)]
pub struct SbatchOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--gres`.
    pub gres: Option<String>,
}

/// What the jobs run and where.
#[derive(Debug, Clone)]
pub struct SlurmPlan<'a> {
    /// The run's configuration (written to `<out>/config.toml` beforehand by the caller).
    pub config: &'a RunConfig,
    /// The run folder, on a filesystem every node sees; absolute.
    pub out_dir: PathBuf,
    /// The stage cache, if not `<out>/cache`; absolute.
    pub cache_dir: Option<PathBuf>,
    /// The `mac-bench` program the jobs run; absolute.
    pub exe: PathBuf,
    /// Passed-through sbatch options.
    pub sbatch: SbatchOptions,
}

/// One job (array) written by [`write_jobs`].
#[derive(Debug, Clone, PartialEq)]
pub struct JobArray {
    /// `data`, `mlp`, `enn`, `reference`, `metatest` or `report`.
    pub name: String,
    /// The sbatch script.
    pub script: PathBuf,
    /// Array tasks (0 for the report, which is a single job).
    pub tasks: usize,
    /// Names of the jobs written before it that it waits for (`afterok`).
    pub after: Vec<String>,
}

/// Quotes `s` for a POSIX shell.
fn sh(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn path_str(p: &Path) -> RunnerResult<String> {
    p.to_str().map(str::to_string).ok_or_else(|| {
        RunnerError::Config(format!(
            "{}: the Slurm scripts need paths that are valid UTF-8",
            p.display()
        ))
    })
}

impl SlurmPlan<'_> {
    fn slurm_dir(&self) -> PathBuf {
        self.out_dir.join("slurm")
    }

    /// The common `#SBATCH` lines of job `name`.
    fn header(&self, name: &str, res: &SlurmResources, log: &str) -> RunnerResult<String> {
        let mut s = String::from("#!/bin/bash\n");
        let mut line = |k: &str, v: &str| s.push_str(&format!("#SBATCH --{k}={v}\n"));
        line("job-name", &format!("mac-bench-{name}"));
        line("cpus-per-task", &res.cpus.to_string());
        line("time", &res.time);
        line("mem", &res.mem);
        line("output", &path_str(&self.slurm_dir().join(log))?);
        let o = &self.sbatch;
        for (k, v) in [
            ("partition", &o.partition),
            ("account", &o.account),
            ("gres", &o.gres),
        ] {
            if let Some(v) = v {
                line(k, v);
            }
        }
        Ok(s)
    }

    /// The `mac-bench` invocation shared by every job, ending before the subcommand's own
    /// arguments.
    fn command(&self, sub: &str) -> RunnerResult<String> {
        let mut c = format!("{} {sub}", sh(&path_str(&self.exe)?));
        if sub == "run" {
            c.push_str(&format!(
                " --preset {} --out {} --quiet",
                sh(&path_str(&self.out_dir.join("config.toml"))?),
                sh(&path_str(&self.out_dir)?)
            ));
        } else {
            c.push_str(&format!(" {}", sh(&path_str(&self.out_dir)?)));
        }
        if let Some(cache) = &self.cache_dir {
            c.push_str(&format!(" --cache {}", sh(&path_str(cache)?)));
        }
        Ok(c)
    }
}

/// Job names in submission order with the jobs each waits for (if they are submitted).
const ORDER: [(&str, &[&str]); 6] = [
    ("data", &[]),
    ("mlp", &["data"]),
    ("enn", &["data"]),
    ("reference", &[]),
    ("metatest", &["data", "mlp", "enn", "reference"]),
    ("report", &["data", "mlp", "enn", "reference", "metatest"]),
];

/// Writes `<out>/slurm/<kind>.sbatch` and `<kind>.tasks` for every stage kind with missing work,
/// the report job, and `submit.sh`; returns the jobs in submission order.
pub fn write_jobs(plan: &SlurmPlan<'_>, missing: &[Shard]) -> RunnerResult<Vec<JobArray>> {
    let dir = plan.slurm_dir();
    ensure_dir(&dir)?;
    let mut jobs: Vec<JobArray> = Vec::new();
    let mut all_res: Option<SlurmResources> = None;
    for f in &plan.config.families {
        let r = plan.config.resolve(f)?.slurm.report;
        all_res = Some(all_res.map_or_else(|| r.clone(), |a| a.max(&r)));
    }
    for (name, after) in ORDER {
        let script = dir.join(format!("{name}.sbatch"));
        let (body, tasks) = if name == "report" {
            let res = all_res.clone().unwrap_or_default();
            let mut s = plan.header(name, &res, "report-%j.out")?;
            s.push_str(
                "# Tables, plots and manifest from what the run folder holds.\nset -euo pipefail\n",
            );
            s.push_str(&format!("exec {}\n", plan.command("report")?));
            (s, 0)
        } else {
            let kind: StageKind = name.parse()?;
            let shards: Vec<&Shard> = missing.iter().filter(|s| s.stage == kind).collect();
            let tasks_file = dir.join(format!("{name}.tasks"));
            if shards.is_empty() {
                // Scripts of an earlier submission must not be mistaken for pending work.
                std::fs::remove_file(&script).ok();
                std::fs::remove_file(&tasks_file).ok();
                continue;
            }
            let mut res: Option<SlurmResources> = None;
            for s in &shards {
                let r = plan.config.resolve(&s.family)?.slurm.of(kind).clone();
                res = Some(res.map_or_else(|| r.clone(), |a| a.max(&r)));
            }
            let lines: Vec<String> = shards.iter().map(|s| s.args().join(" ")).collect();
            write_text(&tasks_file, &(lines.join("\n") + "\n"))?;
            let mut s =
                plan.header(name, &res.unwrap_or_default(), &format!("{name}-%A_%a.out"))?;
            s.push_str(&format!("#SBATCH --array=0-{}\n", shards.len() - 1));
            s.push_str(&format!(
                "# Task i computes the shard on line i + 1 of {name}.tasks.\nset -euo pipefail\n"
            ));
            s.push_str(&format!(
                "shard=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {})\n",
                sh(&path_str(&tasks_file)?)
            ));
            s.push_str("export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n");
            s.push_str(&format!("exec {} $shard\n", plan.command("run")?));
            (s, shards.len())
        };
        write_text(&script, &body)?;
        let after = after
            .iter()
            .filter(|a| jobs.iter().any(|j| j.name == **a))
            .map(|a| a.to_string())
            .collect();
        jobs.push(JobArray {
            name: name.to_string(),
            script,
            tasks,
            after,
        });
    }
    write_text(&dir.join("submit.sh"), &submit_script(&jobs)?)?;
    Ok(jobs)
}

/// `submit.sh`: the jobs submitted in order, each waiting for the ones it reads.
fn submit_script(jobs: &[JobArray]) -> RunnerResult<String> {
    let mut s = String::from(
        "#!/bin/bash\n# Submits the mac-bench jobs in order; each waits for those it reads. Written by\n\
         # `mac-bench slurm`: run that again after a failure to resubmit only what is missing.\n\
         set -euo pipefail\n",
    );
    for j in jobs {
        let dep = if j.after.is_empty() {
            String::new()
        } else {
            let ids: Vec<String> = j.after.iter().map(|a| format!("${{{a}}}")).collect();
            format!(
                " --dependency=afterok:{} --kill-on-invalid-dep=yes",
                ids.join(":")
            )
        };
        s.push_str(&format!(
            "{name}=$(sbatch --parsable{dep} {script} | cut -d';' -f1)\necho \"{name} ${{{name}}}\"\n",
            name = j.name,
            script = sh(&path_str(&j.script)?)
        ));
    }
    Ok(s)
}

/// Submits the jobs with `sbatch` in order, chained with `--dependency=afterok`; returns
/// `(name, job id)` of each.
pub fn submit(jobs: &[JobArray]) -> RunnerResult<Vec<(String, String)>> {
    let mut ids: Vec<(String, String)> = Vec::new();
    for j in jobs {
        let mut cmd = Command::new("sbatch");
        cmd.arg("--parsable");
        let deps: Vec<&str> = j
            .after
            .iter()
            .filter_map(|a| ids.iter().find(|(n, _)| n == a).map(|(_, id)| id.as_str()))
            .collect();
        if !deps.is_empty() {
            cmd.arg(format!("--dependency=afterok:{}", deps.join(":")));
            cmd.arg("--kill-on-invalid-dep=yes");
        }
        cmd.arg(&j.script);
        let fail = |message: String| RunnerError::File {
            path: j.script.clone(),
            message,
        };
        let out = cmd
            .output()
            .map_err(|e| fail(format!("running sbatch: {e} (is Slurm installed?)")))?;
        if !out.status.success() {
            return Err(fail(format!(
                "sbatch failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let id = text
            .trim()
            .split(';')
            .next()
            .filter(|id| !id.is_empty() && id.chars().all(|c| c.is_ascii_digit()))
            .ok_or_else(|| fail(format!("sbatch printed no job id: `{}`", text.trim())))?;
        ids.push((j.name.clone(), id.to_string()));
    }
    Ok(ids)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_times_and_sizes_parse() {
        assert_eq!(parse_time("30"), Ok(1800));
        assert_eq!(parse_time("01:30"), Ok(90));
        assert_eq!(parse_time("02:00:00"), Ok(7200));
        assert_eq!(parse_time("1-12"), Ok(129_600));
        assert_eq!(parse_time("2-00:00:01"), Ok(172_801));
        assert!(parse_time("1:2:3:4").is_err());
        assert!(parse_time("soon").is_err());
        assert!(parse_time("0").is_err());
        assert_eq!(parse_mem("500"), Ok(500 << 10));
        assert_eq!(parse_mem("4G"), Ok(4 << 20));
        assert_eq!(parse_mem("100k"), Ok(100));
        assert!(parse_mem("4X").is_err());
        assert!(parse_mem("G").is_err());
        let a = SlurmResources::new(1, "02:00:00", "8G");
        let b = SlurmResources::new(4, "1-00", "500M");
        assert_eq!(a.max(&b), SlurmResources::new(4, "1-00", "8G"));
        assert!(SlurmConfig::default().validate().is_ok());
    }

    #[test]
    fn shell_quoting() {
        assert_eq!(sh("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(sh("it's here"), r"'it'\''s here'");
    }
}
