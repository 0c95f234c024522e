// Hashes of the source files a stage's results depend on. Shared by the build script (which
// computes them for the build, `include!`) and the library (which tests them), so both hash the
// same way. Only std: the build script has no dependencies.

/// 64-bit FNV-1a over the relative path and the bytes of every file under `paths` (files or
/// folders, relative to `root`), in sorted order; a missing path hashes as its name alone, so a
/// checkout without it (a packaged crate) still builds.
pub fn hash_sources(root: &std::path::Path, paths: &[&str]) -> u64 {
    let mut files = Vec::new();
    for p in paths {
        collect_files(&root.join(p), &mut files);
    }
    files.sort();
    files.dedup();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for p in paths {
        eat(p.as_bytes());
    }
    for f in &files {
        let rel = f.strip_prefix(root).unwrap_or(f);
        eat(rel.to_string_lossy().as_bytes());
        eat(&std::fs::read(f).unwrap_or_default());
    }
    h
}

fn collect_files(path: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    if path.is_file() {
        out.push(path.to_path_buf());
    } else if let Ok(entries) = std::fs::read_dir(path) {
        for e in entries.flatten() {
            collect_files(&e.path(), out);
        }
    }
}

/// The source paths (relative to the workspace root) of each stage's own code, as
/// `(stage, paths)`. A stage's key also holds the keys of the stages it reads, so each group
/// lists only the code the stage itself runs. `Cargo.lock` is in every group: a dependency
/// update can change the numbers.
pub const SOURCE_GROUPS: [(&str, &[&str]); 4] = [
    (
        "data",
        &[
            "Cargo.lock",
            "src/physics.rs",
            "src/env",
            "src/task",
            "src/data.rs",
            "src/testing.rs",
            "src/testing",
            "backends/mujoco/src",
            "backends/rapier/src",
            "robots",
            "bench/src/backends.rs",
            "bench/src/toy.rs",
            "bench/src/pipeline",
        ],
    ),
    (
        "model",
        &[
            "Cargo.lock",
            "src/nn.rs",
            "src/nn",
            "src/model",
            "src/meta",
            "bench/src/pipeline",
        ],
    ),
    (
        "reference",
        &[
            "Cargo.lock",
            "src/nn.rs",
            "src/nn",
            "src/policy",
            "src/testing.rs",
            "src/testing",
            "src/env",
            "src/task",
            "src/physics.rs",
            "backends/mujoco/src",
            "backends/rapier/src",
            "bench/src/backends.rs",
            "bench/src/toy.rs",
            "bench/src/pipeline",
        ],
    ),
    (
        "metatest",
        &[
            "Cargo.lock",
            "src",
            "backends/mujoco/src",
            "backends/rapier/src",
            "bench/src/backends.rs",
            "bench/src/toy.rs",
            "bench/src/lib.rs",
            "bench/src/metatest.rs",
            "bench/src/pipeline",
        ],
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_source_change_changes_its_groups_hash_only() {
        let root = std::env::temp_dir().join(format!("mac-bench-hash-{}", std::process::id()));
        std::fs::remove_dir_all(&root).ok();
        std::fs::create_dir_all(root.join("src/planner")).unwrap();
        std::fs::write(root.join("src/planner/mac.rs"), "fn plan() {}").unwrap();
        std::fs::write(root.join("src/data.rs"), "fn collect() {}").unwrap();
        let planner = |r: &std::path::Path| hash_sources(r, &["src/planner"]);
        let data = |r: &std::path::Path| hash_sources(r, &["src/data.rs"]);
        let (p0, d0) = (planner(&root), data(&root));
        assert_eq!(p0, planner(&root), "stable");
        std::fs::write(root.join("src/planner/mac.rs"), "fn plan() { 1; }").unwrap();
        assert_ne!(planner(&root), p0, "an edit changes the hash");
        assert_eq!(data(&root), d0, "other groups keep theirs");
        std::fs::write(root.join("src/planner/cem.rs"), "").unwrap();
        let p1 = planner(&root);
        std::fs::rename(
            root.join("src/planner/cem.rs"),
            root.join("src/planner/rs.rs"),
        )
        .unwrap();
        assert_ne!(planner(&root), p1, "a renamed file changes the hash");
        std::fs::remove_dir_all(&root).ok();
    }
}
