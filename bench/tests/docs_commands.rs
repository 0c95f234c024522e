//! Every command the README and docs show in a fenced block still works: each `mac-bench`
//! invocation is run with `--check` (the whole configuration loaded and validated, every family
//! resolved on its backend, nothing computed), and each `cargo run --example` / `--bin` names a
//! program that exists.

use std::path::{Path, PathBuf};
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_mac-bench");

fn repo() -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .canonicalize()
        .expect("repository root")
}

/// The Markdown pages a user reads.
fn pages(root: &Path) -> Vec<PathBuf> {
    let mut out = vec![root.join("README.md"), root.join("CHANGELOG.md")];
    let mut stack = vec![root.join("docs")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    for rel in [
        "backends/rapier/README.md",
        "references/README.md",
        "robots/README.md",
        "tools/README.md",
    ] {
        out.push(root.join(rel));
    }
    out.retain(|p| p.is_file());
    out
}

/// The shell lines of a page's fenced blocks, continuations joined, comments dropped.
fn fenced_lines(text: &str) -> Vec<String> {
    let mut lines = Vec::new();
    let mut inside = false;
    let mut pending = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            inside = !inside;
            continue;
        }
        if !inside {
            continue;
        }
        let line = strip_comment(line);
        if let Some(head) = line.trim_end().strip_suffix('\\') {
            pending.push_str(head);
            pending.push(' ');
            continue;
        }
        pending.push_str(&line);
        lines.push(std::mem::take(&mut pending));
    }
    lines
}

/// The line without a trailing `# comment` outside quotes.
fn strip_comment(line: &str) -> String {
    let mut quote = None;
    let mut prev = ' ';
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '\'' | '"') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '#') if prev.is_whitespace() => return line[..i].to_string(),
            _ => {}
        }
        prev = c;
    }
    line.to_string()
}

/// Shell words, with single and double quotes.
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quote = None;
    let mut any = false;
    for c in line.chars() {
        match (quote, c) {
            (None, '\'' | '"') => {
                quote = Some(c);
                any = true;
            }
            (Some(q), c) if c == q => quote = None,
            (None, c) if c.is_whitespace() => {
                if any {
                    out.push(std::mem::take(&mut cur));
                    any = false;
                }
            }
            (_, c) => {
                cur.push(c);
                any = true;
            }
        }
    }
    if any {
        out.push(cur);
    }
    out
}

/// What a shown line asks of the repository.
#[derive(Debug, PartialEq)]
enum Shown {
    /// The arguments of a `mac-bench` invocation.
    Bench(Vec<String>),
    /// A program of `cargo run` that must exist (its source file).
    Program(PathBuf),
    /// Anything else.
    Other,
}

fn classify(line: &str) -> Shown {
    let w = words(line);
    let Some(first) = w.first() else {
        return Shown::Other;
    };
    if first == "mac-bench" || first == "$B" {
        return Shown::Bench(w[1..].to_vec());
    }
    if first != "cargo" || w.get(1).map(String::as_str) != Some("run") {
        return Shown::Other;
    }
    let after = |flag: &str| w.iter().position(|x| x == flag).and_then(|i| w.get(i + 1));
    let sep = w.iter().position(|x| x == "--").unwrap_or(w.len());
    if let Some(bin) = after("--bin") {
        let manifest = after("--manifest-path").map_or("Cargo.toml", String::as_str);
        let dir = Path::new(manifest).parent().unwrap_or(Path::new(""));
        return Shown::Program(dir.join("src/bin").join(format!("{bin}.rs")));
    }
    if let Some(example) = after("--example") {
        let dir = match after("-p").map(String::as_str) {
            Some("mac-rapier") => "backends/rapier/examples",
            Some("mac-mujoco") => "backends/mujoco/examples",
            Some("mac-bench") => "bench/examples",
            _ => "examples",
        };
        return Shown::Program(Path::new(dir).join(format!("{example}.rs")));
    }
    if after("-p").map(String::as_str) == Some("mac-bench") {
        return Shown::Bench(w.get(sep + 1..).unwrap_or_default().to_vec());
    }
    Shown::Other
}

/// Runs a shown `mac-bench` invocation in its checking mode; `None` when it has nothing to
/// check (a subcommand that reads a run folder), else the failure message if it failed.
fn check_bench(root: &Path, args: &[String], scratch: &Path) -> Option<Result<(), String>> {
    let args: Vec<String> = args
        .iter()
        .map(|a| {
            a.replace("$OUT", &scratch.display().to_string())
                .replace("$USER", "user")
                .replace("$PWD", &root.display().to_string())
        })
        .collect();
    let sub = args.first().map(String::as_str).unwrap_or_default();
    if matches!(sub, "report" | "publish" | "docs") {
        return None;
    }
    let mut cmd = Command::new(EXE);
    cmd.current_dir(root).args(&args);
    let informative = args
        .iter()
        .any(|a| matches!(a.as_str(), "--help" | "-h" | "--list" | "--print-config"));
    if !informative && sub != "deviations" {
        cmd.arg("--check");
    }
    let out = cmd.output().expect("mac-bench starts");
    Some(if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr)
            .lines()
            .take(3)
            .collect::<Vec<_>>()
            .join(" / "))
    })
}

#[test]
fn every_shown_command_loads_its_configuration() {
    let root = repo();
    let scratch = tempfile::tempdir().expect("scratch dir");
    let mut failures = Vec::new();
    let mut checked = 0;
    for page in pages(&root) {
        let text = std::fs::read_to_string(&page).expect("readable page");
        let rel = page
            .strip_prefix(&root)
            .unwrap_or(&page)
            .display()
            .to_string();
        for line in fenced_lines(&text) {
            match classify(&line) {
                Shown::Bench(args) => {
                    if let Some(r) = check_bench(&root, &args, scratch.path()) {
                        checked += 1;
                        if let Err(e) = r {
                            failures.push(format!("{rel}: `{}`: {e}", line.trim()));
                        }
                    }
                }
                Shown::Program(src) => {
                    checked += 1;
                    if !root.join(&src).is_file() {
                        failures.push(format!("{rel}: `{}`: no {}", line.trim(), src.display()));
                    }
                }
                Shown::Other => {}
            }
        }
    }
    assert!(
        checked >= 10,
        "only {checked} commands found: is the parser right?"
    );
    assert!(
        failures.is_empty(),
        "commands that fail:\n{}",
        failures.join("\n")
    );
}

#[test]
fn the_parser_reads_shell_lines_as_a_user_types_them() {
    assert_eq!(
        words(r#"a 'b c' "d" --set 'x=["y"]'"#),
        vec!["a", "b c", "d", "--set", r#"x=["y"]"#]
    );
    assert_eq!(strip_comment("run --x 1   # note"), "run --x 1   ");
    assert_eq!(strip_comment("--set 'a=#b'"), "--set 'a=#b'");
    assert_eq!(
        classify("cargo run --release -p mac-bench -- --preset toy"),
        Shown::Bench(vec!["--preset".into(), "toy".into()])
    );
    assert_eq!(
        classify("cargo run --release --manifest-path tools/Cargo.toml --bin flip_probe -- -"),
        Shown::Program(PathBuf::from("tools/src/bin/flip_probe.rs"))
    );
    assert_eq!(
        classify("cargo run --release --example toy_meta"),
        Shown::Program(PathBuf::from("examples/toy_meta.rs"))
    );
    let block = "```sh\nmac-bench --preset quick \\\n  --set a=1  # why\nls\n```\n";
    let lines = fenced_lines(block);
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert_eq!(
        words(&lines[0]),
        ["mac-bench", "--preset", "quick", "--set", "a=1"]
    );
    assert_eq!(lines[1], "ls");
}
