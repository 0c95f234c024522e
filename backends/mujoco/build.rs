//! Embeds the MuJoCo library folder as an rpath of this crate's tests, examples and benches, so
//! they run without `LD_LIBRARY_PATH` (`build/rpath.rs` at the workspace root), after checking
//! that the library is there: mujoco-rs links against the same folder.

use std::path::Path;

include!("../../build/rpath.rs");

fn main() {
    let Some(dir) = mujoco_dir() else {
        return;
    };
    if target_os() == "linux" && !Path::new(&dir).join("libmujoco.so").is_file() {
        panic!(
            "MuJoCo 3.17.0 is missing from {dir}: run `bash scripts/setup-mujoco.sh` in the \
             repository (it downloads the pinned PyPI wheel), then build again"
        );
    }
    embed_rpath(&dir);
}
