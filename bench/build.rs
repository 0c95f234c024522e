//! Build script of mac-bench.
//!
//! - The program and its tests run the MuJoCo backend, which links the MuJoCo library
//!   dynamically: embed its folder (`MUJOCO_DYNAMIC_LINK_DIR`, set by `.cargo/config.toml`) as an
//!   rpath so they run without `LD_LIBRARY_PATH` (`build/rpath.rs` at the workspace root).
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
