//! `mac-bench slurm` without a cluster: one job array per stage kind with missing work, sized by
//! the preset and the command line, chained by `afterok`, options passed through, and nothing
//! for finished work.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::{Path, PathBuf};
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_mac-bench");

fn folder(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mac-bench-sbatch-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

fn slurm(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(EXE)
        .args(["slurm", "--preset", "toy", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn scripts_follow_the_missing_work_and_the_resources() {
    let out = folder("scripts");
    let o = slurm(
        &out,
        &[
            "--env",
            "toy",
            "--cpus-per-task",
            "metatest=2",
            "--time",
            "enn=01:30:00",
            "--mem",
            "data=3G",
            "--partition",
            "cpu",
            "--account",
            "lab",
            "--gres",
            "tmpdisk:10",
            "--set",
            "test.seeds=2",
            "--set",
            r#"test.methods=["rmpc", "fmpc", "mac"]"#,
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = out.join("slurm");
    let data = read(s.join("data.sbatch"));
    for line in [
        "#SBATCH --array=0-0",
        "#SBATCH --mem=3G",
        "#SBATCH --cpus-per-task=1",
        "#SBATCH --partition=cpu",
        "#SBATCH --account=lab",
        "#SBATCH --gres=tmpdisk:10",
    ] {
        assert!(data.contains(line), "`{line}` not in\n{data}");
    }
    let log = format!("#SBATCH --output={}/slurm/data-%A_%a.out", out.display());
    assert!(data.contains(&log), "{data}");
    // `model` is both REPTILE stages.
    assert!(read(s.join("mlp.sbatch")).contains("#SBATCH --time=01:30:00"));
    let meta = read(s.join("metatest.sbatch"));
    assert!(meta.contains("#SBATCH --array=0-11"), "{meta}");
    assert!(meta.contains("#SBATCH --cpus-per-task=2"), "{meta}");
    assert!(meta.contains("RAYON_NUM_THREADS"), "{meta}");
    assert!(meta.contains(&format!("--preset {}/config.toml", out.display())));
    let tasks = read(s.join("metatest.tasks"));
    assert_eq!(tasks.lines().count(), 3 * 2 * 2);
    assert_eq!(
        tasks.lines().next(),
        Some("--stage metatest --family toy --method rmpc --task 0 --seed 0")
    );
    // The built-in reference needs no job; the others wait for what they read.
    assert!(!s.join("reference.sbatch").exists());
    let submit = read(s.join("submit.sh"));
    assert!(submit.contains("enn=$(sbatch --parsable --dependency=afterok:${data}"));
    assert!(
        submit.contains("--dependency=afterok:${data}:${mlp}:${enn} --kill-on-invalid-dep=yes")
    );
    assert!(read(out.join("config.toml")).contains("seeds = 2"));

    // A different configuration in the same folder is refused; Slurm resources may change.
    let o = slurm(&out, &["--set", "test.seeds=3"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("another configuration"));
    let again = [
        "--set",
        "test.seeds=2",
        "--set",
        r#"test.methods=["rmpc", "fmpc", "mac"]"#,
        "--time",
        "metatest=10",
    ];
    assert!(slurm(&out, &again).status.success());
    assert!(read(s.join("metatest.sbatch")).contains("#SBATCH --time=10\n"));

    // Once the data exists, it gets no job and the models no longer wait for it.
    let o = Command::new(EXE)
        .args([
            "run", "--quiet", "--stage", "data", "--family", "toy", "--preset",
        ])
        .arg(out.join("config.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(slurm(&out, &again).status.success());
    assert!(!s.join("data.sbatch").exists() && !s.join("data.tasks").exists());
    let submit = read(s.join("submit.sh"));
    assert!(submit.contains("mlp=$(sbatch --parsable "), "{submit}");
    assert!(!submit.contains("${data}"), "{submit}");

    let bad = slurm(&out, &["--cpus-per-task", "gpu=2"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown stage `gpu`"));
    let bad = slurm(&out, &["--time", "metatest=soon"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("slurm.metatest.time"));
    std::fs::remove_dir_all(&out).ok();
}
