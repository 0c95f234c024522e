//! Build script of mac-tools: the programs run MuJoCo, which links dynamically; embed its folder
//! (`MUJOCO_DYNAMIC_LINK_DIR`, set by the repository's `.cargo/config.toml`) as an rpath so they
//! run without `LD_LIBRARY_PATH`.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
        && !dir.is_empty()
        && target_os != "windows"
    {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
