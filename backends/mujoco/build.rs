//! Embeds the MuJoCo library folder as an rpath of this crate's tests, examples and benches, so
//! they run without `LD_LIBRARY_PATH`. `.cargo/config.toml` sets `MUJOCO_DYNAMIC_LINK_DIR` (the
//! folder `scripts/setup-mujoco.sh` fills); mujoco-rs links against the same folder.

use std::path::Path;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") else {
        return;
    };
    if target_os == "linux" && !Path::new(&dir).join("libmujoco.so").is_file() {
        panic!(
            "MuJoCo 3.17.0 is missing from {dir}: run `bash scripts/setup-mujoco.sh` in the \
             repository (it downloads the pinned PyPI wheel), then build again"
        );
    }
    if target_os != "windows" {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
