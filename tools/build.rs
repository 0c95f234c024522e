//! Build script of mac-tools: the programs run MuJoCo, which links dynamically; embed its folder
//! (`MUJOCO_DYNAMIC_LINK_DIR`, set by the repository's `.cargo/config.toml`) as an rpath so they
//! run without `LD_LIBRARY_PATH`, with the repository's one rpath block.

include!("../build/rpath.rs");

fn main() {
    if let Some(dir) = mujoco_dir() {
        embed_rpath(&dir);
    }
}
