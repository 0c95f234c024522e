//! The toy preset through a real Slurm: the test starts munged, slurmctld and slurmd on
//! 127.0.0.1 with a temporary configuration, submits the run with `mac-bench slurm --submit`,
//! checks that the merged tables are byte for byte those of a single-process run, loses one
//! episode and checks that resubmitting reruns only it, then stops the daemons it started.
//!
//! Slurm comes from `scripts/setup-slurm.sh` (run by `make test`). Without it the test is
//! skipped, except under `CI=true`, where a missing Slurm is a failure.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::net::TcpListener;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{assert_same_results, stage_dir};

const EXE: &str = env!("CARGO_BIN_EXE_mac-bench");

/// A program from the Slurm or munge packages (daemons live in sbin).
fn program(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin".into(), "/usr/local/sbin".into(), "/sbin".into()])
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The name the daemons know this machine by (`gethostname` up to the first dot).
fn short_hostname() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    name.trim().split('.').next().unwrap().to_string()
}

/// A single-node cluster on loopback, stopped (by the PIDs it started) when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    /// slurmd, slurmctld, munged: stopped in this order.
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        std::fs::remove_dir_all(dir).ok();
        for sub in ["munge", "state", "spool", "log"] {
            let d = dir.join(sub);
            std::fs::create_dir_all(&d).unwrap();
            // munged insists that its socket folder is not writable by others.
            std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        let m = dir.join("munge");
        let key = m.join("munge.key");
        let status = Command::new(program("mungekey").unwrap())
            .arg("--create")
            .arg(format!("--keyfile={}", key.display()))
            .status()
            .unwrap();
        assert!(status.success(), "mungekey failed");
        let socket = m.join("munge.socket.2");
        let log = |name: &str| std::fs::File::create(dir.join("log").join(name)).unwrap();
        let munged = Command::new(program("munged").unwrap())
            .arg("--foreground")
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--key-file={}", key.display()))
            .arg(format!(
                "--log-file={}",
                dir.join("log/munged.log").display()
            ))
            .arg(format!("--pid-file={}", m.join("munged.pid").display()))
            .arg(format!("--seed-file={}", m.join("munged.seed").display()))
            .stdout(log("munged.out"))
            .stderr(log("munged.err"))
            .spawn()
            .unwrap();
        let mut cluster = Cluster {
            dir: dir.to_path_buf(),
            conf: dir.join("slurm.conf"),
            daemons: vec![("munged", munged)],
        };
        wait_for(Duration::from_secs(10), "the munge socket", || {
            socket.exists()
        });

        let host = short_hostname();
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let d = |s: &str| dir.join(s).display().to_string();
        let conf = format!(
            "ClusterName=macbench\n\
             SlurmctldHost={host}(127.0.0.1)\n\
             SlurmctldPort={ctld_port}\n\
             SlurmdPort={slurmd_port}\n\
             CommunicationParameters=NoCtldInAddrAny,NoInAddrAny\n\
             SlurmUser=root\n\
             SlurmdUser=root\n\
             AuthType=auth/munge\n\
             CredType=cred/munge\n\
             AuthInfo=socket={socket}\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             JobCompType=jobcomp/none\n\
             MpiDefault=none\n\
             SchedulerType=sched/backfill\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_Core\n\
             ReturnToService=2\n\
             StateSaveLocation={state}\n\
             SlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={ctld_pid}\n\
             SlurmdPidFile={slurmd_pid}\n\
             SlurmctldLogFile={ctld_log}\n\
             SlurmdLogFile={slurmd_log}\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=2000 State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            ctld_port = free_port(),
            slurmd_port = free_port(),
            socket = socket.display(),
            state = d("state"),
            spool = d("spool"),
            ctld_pid = d("slurmctld.pid"),
            slurmd_pid = d("slurmd.pid"),
            ctld_log = d("log/slurmctld.log"),
            slurmd_log = d("log/slurmd.log"),
        );
        std::fs::write(&cluster.conf, conf).unwrap();
        let ctld = Command::new(program("slurmctld").unwrap())
            .arg("-D")
            .arg("-f")
            .arg(&cluster.conf)
            .stdout(log("slurmctld.out"))
            .stderr(log("slurmctld.err"))
            .spawn()
            .unwrap();
        cluster.daemons.insert(0, ("slurmctld", ctld));
        let slurmd = Command::new(program("slurmd").unwrap())
            .arg("-D")
            .arg("-N")
            .arg(&host)
            .arg("-f")
            .arg(&cluster.conf)
            .stdout(log("slurmd.out"))
            .stderr(log("slurmd.err"))
            .spawn()
            .unwrap();
        cluster.daemons.insert(0, ("slurmd", slurmd));
        wait_for(Duration::from_secs(30), "an idle node", || {
            let out = cluster.command("sinfo").args(["-h", "-o", "%t"]).output();
            out.is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        });
        cluster
    }

    /// A command that talks to this cluster.
    fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// `mac-bench slurm … --submit`: the submitted jobs' names and ids.
    fn submit(&self, out: &Path) -> Vec<(String, String)> {
        let o = self
            .command(EXE)
            .args(["slurm", "--preset", "toy", "--out"])
            .arg(out)
            .arg("--submit")
            .output()
            .unwrap();
        assert_ok(&o, "mac-bench slurm --submit");
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter_map(|l| l.split_once(' '))
            .map(|(n, id)| (n.to_string(), id.to_string()))
            .collect()
    }

    /// Waits until the jobs have left the queue, then checks that every task completed.
    fn wait_jobs(&self, jobs: &[(String, String)]) {
        let ids: Vec<&str> = jobs.iter().map(|(_, id)| id.as_str()).collect();
        let ids = ids.join(",");
        wait_for(Duration::from_secs(300), "the jobs to finish", || {
            let o = self
                .command("squeue")
                .args(["-h", "-o", "%i", "-j", &ids])
                .output()
                .unwrap();
            o.status.success() && o.stdout.iter().all(u8::is_ascii_whitespace)
        });
        for (name, id) in jobs {
            let o = self
                .command("scontrol")
                .args(["show", "job", id])
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&o.stdout);
            let states: Vec<&str> = text
                .split_whitespace()
                .filter_map(|w| w.strip_prefix("JobState="))
                .collect();
            assert!(
                !states.is_empty() && states.iter().all(|s| *s == "COMPLETED"),
                "job {name} ({id}): {states:?}; logs in {}",
                self.dir.display()
            );
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // After a failed assertion jobs may still run: cancel everything on this private
        // partition so that no step outlives the test.
        self.command("scancel")
            .args(["--quiet", "--partition=test"])
            .status()
            .ok();
        // Job-step helpers (slurmstepd) can outlive slurmd for a moment: wait for their
        // sockets in the spool folder to vanish first.
        let spool = self.dir.join("spool");
        let steps_gone = || {
            std::fs::read_dir(&spool).map_or(true, |rd| {
                rd.flatten()
                    .all(|e| !e.file_type().is_ok_and(|t| t.is_socket()))
            })
        };
        let t0 = Instant::now();
        while !steps_gone() && t0.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(100));
        }
        for (name, child) in &mut self.daemons {
            let term = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            let t0 = Instant::now();
            let stopped = term.is_ok_and(|s| s.success())
                && loop {
                    match child.try_wait() {
                        Ok(Some(_)) => break true,
                        _ if t0.elapsed() > Duration::from_secs(10) => break false,
                        _ => std::thread::sleep(Duration::from_millis(50)),
                    }
                };
            if !stopped {
                eprintln!("{name} did not stop on SIGTERM; killing it");
                child.kill().ok();
                child.wait().ok();
            }
        }
    }
}

fn wait_for(limit: Duration, what: &str, mut ready: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        assert!(t0.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn assert_ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {}\n{}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn slurm_installed() -> bool {
    ["munged", "mungekey", "slurmctld", "slurmd"]
        .iter()
        .all(|p| program(p).is_some())
        && ["sbatch", "squeue", "sinfo", "scontrol"]
            .iter()
            .all(|p| program(p).is_some())
}

#[test]
fn the_toy_preset_runs_as_slurm_job_arrays() {
    if !slurm_installed() {
        let ci = std::env::var("CI").is_ok_and(|v| v == "true");
        assert!(
            !ci,
            "Slurm and munge are missing: run `bash scripts/setup-slurm.sh` (make test does)"
        );
        eprintln!("skipped: Slurm is not installed (bash scripts/setup-slurm.sh installs it)");
        return;
    }
    let base = std::env::temp_dir().join(format!("mac-bench-slurm-{}", std::process::id()));
    let cluster = Cluster::start(&base.join("cluster"));
    let out = base.join("run");
    let t0 = Instant::now();
    let jobs = cluster.submit(&out);
    let names: Vec<&str> = jobs.iter().map(|(n, _)| n.as_str()).collect();
    // The toy's built-in reference needs no job.
    assert_eq!(names, ["data", "mlp", "enn", "metatest", "report"]);
    cluster.wait_jobs(&jobs);
    let through_slurm = t0.elapsed();
    let tasks = std::fs::read_to_string(out.join("slurm/metatest.tasks")).unwrap();
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets/toy.toml");
    let toy = mac_bench::RunConfig::from_toml(&std::fs::read_to_string(preset).unwrap(), "toy")
        .unwrap()
        .resolve("toy")
        .unwrap();
    let episodes = toy.test.methods.len() * 2 * toy.test.seeds;
    assert_eq!(tasks.lines().count(), episodes, "methods × tasks × seeds");

    let single = base.join("single");
    let t0 = Instant::now();
    let o = Command::new(EXE)
        .args(["--preset", "toy", "--quiet", "--out"])
        .arg(&single)
        .stderr(Stdio::null())
        .output()
        .unwrap();
    assert_ok(&o, "mac-bench --preset toy");
    let in_process = t0.elapsed();
    eprintln!(
        "toy preset: {:.1} s through Slurm (submission to last job), {:.1} s in one process",
        through_slurm.as_secs_f64(),
        in_process.as_secs_f64()
    );
    assert_same_results(&single, &out, "between Slurm and the single process");

    // A lost episode: resubmitting runs only it, then the report.
    let dir = stage_dir(&out, "toy", "metatest-mac");
    std::fs::remove_file(dir.join("task1-seed2.json")).unwrap();
    let jobs = cluster.submit(&out);
    let names: Vec<&str> = jobs.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["metatest", "report"]);
    let tasks = std::fs::read_to_string(out.join("slurm/metatest.tasks")).unwrap();
    assert_eq!(
        tasks.trim(),
        "--stage metatest --family toy --method mac --task 1 --seed 2"
    );
    cluster.wait_jobs(&jobs);
    assert_same_results(&single, &out, "after the resubmission");
    drop(cluster);
    std::fs::remove_dir_all(&base).ok();
}
