// The MuJoCo rpath of the build scripts of mac-rl, mac-mujoco, mac-bench and tools/ (each `include!`s
// this file): their tests, examples and benches run the MuJoCo backend, which links the MuJoCo
// library dynamically, and with its folder embedded as an rpath they run without
// `LD_LIBRARY_PATH`. `.cargo/config.toml` sets `MUJOCO_DYNAMIC_LINK_DIR` (the folder
// `scripts/setup-mujoco.sh` fills); mujoco-rs links against the same folder. Only std: build
// scripts here have no dependencies.

/// The MuJoCo library folder (`MUJOCO_DYNAMIC_LINK_DIR`), if set; cargo reruns the build
/// script when it changes.
fn mujoco_dir() -> Option<String> {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    std::env::var("MUJOCO_DYNAMIC_LINK_DIR").ok()
}

/// The target operating system (`CARGO_CFG_TARGET_OS`), empty when cargo does not say.
fn target_os() -> String {
    std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default()
}

/// Embeds `dir` as an rpath of the linked targets (tests, examples, benches, binaries; not the
/// rlib), except on Windows, which has no rpath, or when `dir` is empty.
fn embed_rpath(dir: &str) {
    if !dir.is_empty() && target_os() != "windows" {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
