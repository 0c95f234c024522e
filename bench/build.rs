//! Build script of mac-bench.
//!
//! - The program and its tests run the MuJoCo backend, which links the MuJoCo library
//!   dynamically: embed its folder (`MUJOCO_DYNAMIC_LINK_DIR`, set by `.cargo/config.toml`) as an
//!   rpath so they run without `LD_LIBRARY_PATH`.
//! - Stage keys include a fingerprint of the code each stage runs (`src/source_hash.rs`): hash
//!   the workspace sources per stage into `MAC_BENCH_CODE_<STAGE>`, so a code change recomputes.

include!("src/source_hash.rs");

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
        && !dir.is_empty()
        && target_os != "windows"
    {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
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
