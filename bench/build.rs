//! Build script of mac-bench.
//!
//! - The program and its tests run the MuJoCo backend, which links the MuJoCo library
//!   dynamically: embed its folder (`MUJOCO_DYNAMIC_LINK_DIR`, set by `.cargo/config.toml`) as an
//!   rpath so they run without `LD_LIBRARY_PATH` (`build/rpath.rs` at the workspace root).
//! - The commit the program is built from (and whether the tree differed from it) goes into
//!   `MAC_BENCH_BUILD_COMMIT` / `MAC_BENCH_BUILD_DIRTY`, for the manifests: a run started later,
//!   after more commits, still names the code it ran, not the checkout's HEAD of the day.
//! - Stage keys include a fingerprint of the code each stage runs (`src/source_hash.rs`): hash
//!   the workspace sources per stage into `MAC_BENCH_CODE_<STAGE>`, so a code change recomputes.

include!("../build/rpath.rs");
include!("src/source_hash.rs");

fn main() {
    if let Some(dir) = mujoco_dir() {
        embed_rpath(&dir);
    }
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let root = std::path::Path::new(&manifest).join("..");
    build_commit(&root);
    for (stage, paths) in SOURCE_GROUPS {
        // Only existing paths: cargo reruns the script on every build for a missing one. New
        // files inside `src` are still seen, as the metatest group watches all of it.
        for p in paths.iter().map(|p| root.join(p)).filter(|p| p.exists()) {
            println!("cargo::rerun-if-changed={}", p.display());
        }
        println!(
            "cargo::rustc-env=MAC_BENCH_CODE_{}={:016x}",
            stage.to_uppercase(),
            hash_sources(&root, paths)
        );
    }
}

/// `git rev-parse HEAD` and `git status --porcelain` of the checkout at build time, as
/// `rustc-env` variables; nothing when git or the repository is missing (the program then asks
/// git at run time). Reruns when HEAD, the branch it points to or the index change.
fn build_commit(root: &std::path::Path) {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(root)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) else {
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    println!("cargo::rerun-if-changed={}", dir.join("HEAD").display());
    println!("cargo::rerun-if-changed={}", dir.join("index").display());
    if let Ok(head) = std::fs::read_to_string(dir.join("HEAD"))
        && let Some(r) = head.trim().strip_prefix("ref: ")
    {
        println!("cargo::rerun-if-changed={}", dir.join(r).display());
        println!(
            "cargo::rerun-if-changed={}",
            dir.join("packed-refs").display()
        );
    }
    if let Some(commit) = git(&["rev-parse", "HEAD"]) {
        println!("cargo::rustc-env=MAC_BENCH_BUILD_COMMIT={commit}");
        // Tracked files only: run folders and downloads are git-ignored or untracked.
        let dirty =
            git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
        println!("cargo::rustc-env=MAC_BENCH_BUILD_DIRTY={dirty}");
    }
}
