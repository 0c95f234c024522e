//! The documentation points only at things that exist: every relative Markdown link and every
//! repository path named in backticks in `README.md`, `CHANGELOG.md`, `docs/**/*.md` and every
//! other `README.md` of the repository resolves to a file or folder.
//!
//! A link resolves against the folder of the page that holds it. A path in backticks resolves
//! against the repository root or, for a README inside a folder (`robots/README.md` naming
//! `urdf/generate.py`), against that folder. Fenced code blocks are skipped (they hold commands,
//! not references). std only, so the check costs a few milliseconds.

use std::path::{Path, PathBuf};

/// Path prefixes that name what a run, the build or the set-up creates, so a fresh checkout
/// does not hold them.
const CREATED_BY_RUNS: [&str; 10] = [
    "runs/",          // mac-bench's default output folders (`runs/quick/`, `runs/cpu/`)
    "robots/corpus/", // scripts/urdf-corpus.sh downloads the URDF corpus there (git-ignored)
    ".venv-bench/",   // scripts/pytorch-bench.sh installs PyTorch there (git-ignored)
    "target/",        // cargo's build output
    ".mujoco/",       // the MuJoCo library that `make setup` downloads
    // A run folder's own subfolders, named relative to the run folder.
    "cache/",
    "rewards/",
    "plots/",
    "slurm/",
    "results/", // committed run summaries, added beside the generated tables
];

/// File names a run writes into its folder, named without the folder.
const RUN_OUTPUT_FILES: [&str; 8] = [
    "table.md",
    "table.csv",
    "table.json",
    "manifest.json",
    "config.toml",
    "missing.txt",
    "sac.json",
    "model.safetensors",
];

/// Pages written on another branch and linked before it is merged; each entry goes once the
/// page is in the tree.
const PENDING_PAGES: [&str; 0] = [];

/// File name endings that make a backticked word a path even without a `/`.
const PATH_EXTENSIONS: [&str; 17] = [
    ".rs",
    ".toml",
    ".md",
    ".sh",
    ".py",
    ".xml",
    ".urdf",
    ".json",
    ".lock",
    ".csv",
    ".svg",
    ".txt",
    ".safetensors",
    ".stl",
    ".obj",
    ".sbatch",
    ".yml",
];

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("bench/ has a parent folder")
        .to_path_buf()
}

/// The pages to check, relative to the root: `README.md`, `CHANGELOG.md`, `docs/**/*.md` and
/// every other `README.md` (build output, run folders and hidden folders left out).
fn pages(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(root.join(&rel)) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = rel.join(&name);
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() {
                let skip = name.starts_with('.')
                    || (rel.as_os_str().is_empty() && name == "target")
                    || (rel.as_os_str().is_empty() && name == "runs");
                if !skip {
                    stack.push(path);
                }
            } else if kind.is_file() {
                let in_docs = path.starts_with("docs") && name.ends_with(".md");
                let top = rel.as_os_str().is_empty() && name == "CHANGELOG.md";
                if name == "README.md" || in_docs || top {
                    out.push(path);
                }
            }
        }
    }
    out.sort();
    out
}

/// `text` with the lines of fenced code blocks (and their fences) blanked, so offsets and line
/// numbers stay those of the page.
fn without_fences(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut fence: Option<&str> = None;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        let marker = ["```", "~~~"].into_iter().find(|m| t.starts_with(m));
        let blank = match (fence, marker) {
            (None, Some(m)) => {
                fence = Some(m);
                true
            }
            (Some(f), Some(m)) if f == m => {
                fence = None;
                true
            }
            (Some(_), _) => true,
            (None, None) => false,
        };
        if blank {
            out.extend(line.chars().map(|c| if c == '\n' { '\n' } else { ' ' }));
        } else {
            out.push_str(line);
        }
    }
    out
}

/// One reference found on a page: its 1-based line, what kind it is, and its target.
#[derive(Debug, PartialEq)]
struct Reference {
    line: usize,
    kind: &'static str,
    target: String,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset].matches('\n').count() + 1
}

/// Inline code spans (one or more backticks, closed by the same run), with their offsets.
fn code_spans(text: &str) -> Vec<(usize, String)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] != b'`' {
            i += 1;
            continue;
        }
        let run = bytes[i..].iter().take_while(|&&b| b == b'`').count();
        let open = i + run;
        let closer = "`".repeat(run);
        let mut j = open;
        let close = loop {
            match text[j..].find(&closer) {
                None => break None,
                Some(k) => {
                    let at = j + k;
                    let len = bytes[at..].iter().take_while(|&&b| b == b'`').count();
                    if len == run {
                        break Some(at);
                    }
                    j = at + len;
                }
            }
        };
        match close {
            Some(c) => {
                spans.push((i, text[open..c].trim().to_string()));
                i = c + run;
            }
            None => i = open,
        }
    }
    spans
}

/// Targets of inline links and images `[text](target)` and of reference definitions
/// `[label]: target`, with their offsets.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = text[from..].find("](") {
        let start = from + k + 2;
        let mut depth = 0usize;
        let mut end = None;
        for (n, c) in text[start..].char_indices() {
            match c {
                '(' => depth += 1,
                ')' if depth == 0 => {
                    end = Some(start + n);
                    break;
                }
                ')' => depth -= 1,
                '\n' => break,
                _ => {}
            }
        }
        if let Some(e) = end {
            let raw = text[start..e].trim();
            // `[a](path "title")`: the target is the first word.
            let target = raw.split_whitespace().next().unwrap_or("");
            out.push((start, target.trim_matches(['<', '>']).to_string()));
            from = e;
        } else {
            from = start;
        }
    }
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        if t.starts_with('[')
            && let Some(close) = t.find("]:")
            && !t[..close].contains('(')
        {
            let target = t[close + 2..].split_whitespace().next().unwrap_or("");
            out.push((offset, target.to_string()));
        }
        offset += line.len();
    }
    out
}

fn has_scheme(s: &str) -> bool {
    s.contains("://") || s.starts_with("mailto:")
}

/// Whether a backticked word names a repository path: one word of path characters with a `/`
/// or a known extension, and a letter; not a URL, placeholder, variable or option.
fn looks_like_path(s: &str) -> bool {
    // Absolute paths are the user's machine's, and `.json` alone is a file kind.
    let bare_extension = s.starts_with('.') && !s.contains('/');
    if s.is_empty() || has_scheme(s) || s.starts_with(['<', '$', '-', '~', '/']) || bare_extension {
        return false;
    }
    let path_chars = |c: char| c.is_ascii_alphanumeric() || "_-./+@<>*".contains(c);
    if !s.chars().all(path_chars) || !s.chars().any(|c| c.is_ascii_alphabetic()) {
        return false;
    }
    s.contains('/') || PATH_EXTENSIONS.iter().any(|e| s.ends_with(e))
}

/// The part of a path that must exist: up to the folder before a placeholder or a wildcard
/// (`robots/mujoco/<robot>.xml` checks `robots/mujoco/`); `None` when nothing literal is left.
fn literal_part(s: &str) -> Option<&str> {
    match s.find(['<', '*']) {
        None => Some(s),
        Some(k) => s[..k].rfind('/').map(|slash| &s[..=slash]),
    }
}

/// Whether `path` (relative to the root, possibly with `..`) is one of [`PENDING_PAGES`].
fn is_pending(path: &Path) -> bool {
    let mut parts: Vec<&std::ffi::OsStr> = Vec::new();
    for c in path.components() {
        match c {
            std::path::Component::ParentDir => {
                parts.pop();
            }
            std::path::Component::Normal(p) => parts.push(p),
            _ => {}
        }
    }
    let joined: PathBuf = parts.iter().collect();
    PENDING_PAGES.iter().any(|p| joined == Path::new(p))
}

fn is_run_output(s: &str) -> bool {
    CREATED_BY_RUNS
        .iter()
        .any(|p| s.starts_with(p) || s == p.trim_end_matches('/'))
        || RUN_OUTPUT_FILES.contains(&s)
}

/// Every reference of `text` (the page `page`, relative to `root`) that does not resolve.
fn broken(root: &Path, page: &Path, text: &str) -> Vec<Reference> {
    let text = without_fences(text);
    let dir = page.parent().unwrap_or(Path::new(""));
    let exists = |base: &Path, target: &str| root.join(base).join(target).exists();
    let mut out = Vec::new();
    for (at, target) in link_targets(&text) {
        let path = target.split('#').next().unwrap_or("");
        if path.is_empty() || has_scheme(&target) {
            continue;
        }
        let ok = match path.strip_prefix('/') {
            Some(from_root) => exists(Path::new(""), from_root),
            None => exists(dir, path) || is_pending(&dir.join(path)),
        };
        if !ok {
            out.push(Reference {
                line: line_of(&text, at),
                kind: "link",
                target,
            });
        }
    }
    for (at, span) in code_spans(&text) {
        if !looks_like_path(&span) || is_run_output(&span) {
            continue;
        }
        let Some(literal) = literal_part(&span) else {
            continue;
        };
        if !(exists(Path::new(""), literal) || exists(dir, literal)) {
            out.push(Reference {
                line: line_of(&text, at),
                kind: "path",
                target: span,
            });
        }
    }
    out
}

#[test]
fn every_link_and_backticked_path_in_the_docs_exists() {
    let root = repo_root();
    let pages = pages(&root);
    assert!(
        pages.iter().any(|p| p == Path::new("README.md")),
        "README.md not found under {}",
        root.display()
    );
    let mut offenders = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(root.join(page))
            .unwrap_or_else(|e| panic!("reading {}: {e}", page.display()));
        for r in broken(&root, page, &text) {
            offenders.push(format!(
                "{}:{}: {} `{}` does not exist",
                page.display(),
                r.line,
                r.kind,
                r.target
            ));
        }
    }
    assert!(
        offenders.is_empty(),
        "{} broken reference(s) in the docs:\n{}",
        offenders.len(),
        offenders.join("\n")
    );
}

#[test]
fn the_check_flags_missing_targets_and_ignores_commands_and_outputs() {
    let root = repo_root();
    let page = Path::new("docs/example.md");
    let text = "\
See [the presets](../presets/quick.toml), [gone](../no/such/file.md) and
[a site](https://example.org/x.md), [here](#top).
Paths: `presets/toy.toml`, `src/no_such_file.rs`, `robots/mujoco/<robot>.xml`,
`robots/nowhere/<robot>.xml`, `runs/quick/table.md`, `table.csv`, `<out>/slurm/`,
`$OUT/x.rs`, `--set a/b`, `mac_rl::nn::gemm`, `Δx/dt`, `1/8`, `cargo run -p mac-bench`,
`/shared`, `.json`, `plots/<family>.svg`.
```sh
cat not/a/checked/path.rs
```
";
    let found: Vec<(usize, &str, String)> = broken(&root, page, text)
        .into_iter()
        .map(|r| (r.line, r.kind, r.target))
        .collect();
    assert_eq!(
        found,
        vec![
            (1, "link", "../no/such/file.md".to_string()),
            (3, "path", "src/no_such_file.rs".to_string()),
            (4, "path", "robots/nowhere/<robot>.xml".to_string()),
        ]
    );
}
