//! What the manifest records of the build, the checkout and the machine.

use std::path::Path;

use mac_bench::Provenance;

use crate::root;

/// The compiler that built this program, from the `.comment` section rustc writes into ELF
/// binaries (`rustc version 1.95.0 (…)`).
fn rustc_version() -> Option<String> {
    let exe = std::fs::read(std::env::current_exe().ok()?).ok()?;
    let needle = b"rustc version ";
    let at = exe.windows(needle.len()).position(|w| w == needle)?;
    let rest = &exe[at..];
    let end = rest.iter().position(|&b| b == 0 || b == b'\n')?;
    String::from_utf8(rest[..end].to_vec()).ok()
}

fn git(args: &[&str]) -> Option<String> {
    let out = std::process::Command::new("git")
        .arg("-C")
        .arg(root())
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Versions of the crates that matter, as resolved in `Cargo.lock`.
fn crate_versions() -> Vec<(String, String)> {
    const WANTED: [&str; 9] = [
        "mac-rl",
        "mac-bench",
        "mac-mujoco",
        "mac-rapier",
        "mujoco-rs",
        "rapier3d",
        "rapier3d-urdf",
        "gemm",
        "plotters",
    ];
    let Ok(text) = std::fs::read_to_string(root().join("Cargo.lock")) else {
        return Vec::new();
    };
    let Ok(lock) = text.parse::<toml::Table>() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for p in lock
        .get("package")
        .and_then(|p| p.as_array())
        .into_iter()
        .flatten()
    {
        let (Some(name), Some(version)) = (
            p.get("name").and_then(|v| v.as_str()),
            p.get("version").and_then(|v| v.as_str()),
        ) else {
            continue;
        };
        if WANTED.contains(&name) {
            out.push((name.to_string(), version.to_string()));
        }
    }
    out.sort();
    out
}

/// The provenance of this program's run; `preset`: the preset file read, for its hash.
pub fn provenance(preset: Option<&Path>) -> Provenance {
    let preset_hash = preset
        .and_then(|p| Some((p.parent()?, p.file_name()?.to_str()?)))
        .map(|(dir, name)| {
            format!(
                "{:016x}",
                mac_bench::source_hash::hash_sources(dir, &[name])
            )
        });
    Provenance {
        preset_hash,
        // The commit the program was built from; git at run time only for a build without one.
        git_commit: option_env!("MAC_BENCH_BUILD_COMMIT")
            .map(str::to_string)
            .or_else(|| git(&["rev-parse", "HEAD"])),
        git_dirty: match option_env!("MAC_BENCH_BUILD_DIRTY") {
            Some(d) => Some(d == "true"),
            None => git(&["status", "--porcelain"]).map(|s| !s.is_empty()),
        },
        rustc: rustc_version(),
        crates: crate_versions(),
        command: std::env::args().collect(),
        code: mac_bench::CodeFingerprints::built(),
        ..Provenance::default()
    }
    .with_machine()
}
