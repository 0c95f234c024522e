//! Build script of mac-rl. The core links no physics engine, but its tests, examples and benches
//! may run the MuJoCo backend (a dev-dependency): embed the MuJoCo library folder
//! (`MUJOCO_DYNAMIC_LINK_DIR`, set by `.cargo/config.toml`) as their rpath, so they run without
//! `LD_LIBRARY_PATH`. The library itself is untouched, so `cargo build` needs no MuJoCo.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
        && !dir.is_empty()
        && target_os != "windows"
    {
        // Applies to the linked targets only (tests, examples, benches), not to the rlib.
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
