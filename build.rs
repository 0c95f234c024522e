//! Build script of mac-rl. The core links no physics engine, but its tests, examples and benches
//! may run the MuJoCo backend (a dev-dependency): embed the MuJoCo library folder
//! (`MUJOCO_DYNAMIC_LINK_DIR`, set by `.cargo/config.toml`) as their rpath, so they run without
//! `LD_LIBRARY_PATH`. The library itself is untouched, so `cargo build` needs no MuJoCo.

include!("build/rpath.rs");

fn main() {
    if let Some(dir) = mujoco_dir() {
        embed_rpath(&dir);
    }
}
