//! The URDF corpus tables of `backends/rapier/README.md`, rendered from the committed runs of
//! `scripts/urdf-corpus.sh --save NAME` (`results/urdf-corpus/NAME.md`): `default.md` is the
//! main table, every file a row of the table of option changes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{RunnerError, RunnerResult};

/// One saved corpus run.
struct CorpusRun {
    name: String,
    commit: String,
    cpu: String,
    arguments: String,
    /// The table as the example printed it (header and rows).
    table: Vec<String>,
    summary: String,
}

/// What the rows of a run count.
#[derive(Default)]
struct Counts {
    files: usize,
    loaded: usize,
    /// Ran the full time without tripping the watchdog (stable, or a shape through the floor).
    ran: usize,
    stable: usize,
    floating: usize,
    floating_stable: usize,
    fixed: usize,
    fixed_stable: usize,
    diverged_early: usize,
}

pub(crate) fn bad(path: &Path, message: impl Into<String>) -> RunnerError {
    RunnerError::File {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The saved runs of a results folder: its `*.md` files, sorted.
pub(crate) fn md_files(dir: &Path) -> RunnerResult<Vec<PathBuf>> {
    let mut files = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|e| bad(dir, e.to_string()))?;
    for e in entries {
        let p = e.map_err(|e| bad(dir, e.to_string()))?.path();
        if p.extension().is_some_and(|x| x == "md") {
            files.push(p);
        }
    }
    files.sort();
    Ok(files)
}

/// The value of the `key` line (`commit:`, `cpu:`, ...) heading a saved run.
pub(crate) fn header_field(text: &str, key: &str, path: &Path) -> RunnerResult<String> {
    text.lines()
        .find_map(|l| l.strip_prefix(key))
        .map(|v| v.trim().to_string())
        .ok_or_else(|| bad(path, format!("no `{key}` line")))
}

/// A saved run's name: its file's stem.
pub(crate) fn run_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn read_run(path: &Path) -> RunnerResult<CorpusRun> {
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e.to_string()))?;
    let field = |key: &str| header_field(&text, key, path);
    let summary = text
        .lines()
        .find(|l| l.contains(" URDF files: "))
        .ok_or_else(|| bad(path, "no summary line (`… URDF files: …`)"))?
        .to_string();
    Ok(CorpusRun {
        name: run_name(path),
        commit: field("commit:")?,
        cpu: field("cpu:")?,
        arguments: field("arguments:")?,
        table: text
            .lines()
            .filter(|l| l.starts_with('|'))
            .map(str::to_string)
            .collect(),
        summary,
    })
}

fn counts(run: &CorpusRun) -> Counts {
    let mut c = Counts::default();
    for row in run.table.iter().skip(2) {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        // | robot | base | dofs | result | simulated | steps/s | note |
        let (base, result, simulated) = (cells[2], cells[4], cells[5]);
        c.files += 1;
        if result == "not loaded" {
            continue;
        }
        c.loaded += 1;
        let stable = result == "stable";
        c.stable += usize::from(stable);
        c.ran += usize::from(stable || result == "through the floor");
        if base == "floating" {
            c.floating += 1;
            c.floating_stable += usize::from(stable);
        } else if result != "loaded, no actuator" {
            c.fixed += 1;
            c.fixed_stable += usize::from(stable);
        }
        let early = simulated
            .trim_end_matches(" s")
            .parse::<f64>()
            .is_ok_and(|t| t <= 0.02);
        c.diverged_early += usize::from(result == "diverged" && early);
    }
    c
}

/// The block: where and how the main table was measured, the table of option changes (one row
/// per saved run), then the main table.
pub fn page_block(dir: &Path) -> RunnerResult<String> {
    let mut runs = md_files(dir)?
        .iter()
        .map(|p| read_run(p))
        .collect::<RunnerResult<Vec<_>>>()?;
    runs.sort_by(|a, b| (a.name != "default", &a.name).cmp(&(b.name != "default", &b.name)));
    let main = runs
        .first()
        .filter(|r| r.name == "default")
        .ok_or_else(|| {
            bad(
                dir,
                "no default.md (bash scripts/urdf-corpus.sh --save default)",
            )
        })?;
    let mut s = format!(
        "Measured with `bash scripts/urdf-corpus.sh --save NAME` at commit {} on {} (files in \
         `results/urdf-corpus/`; steps per second are of that sitting and show orders of \
         magnitude, not a benchmark).\n\n**{}.**\n\n",
        main.commit, main.cpu, main.summary
    );
    s.push_str(
        "| run | arguments | commit | loaded | ran 10 s | stable 10 s | floating stable | fixed stable | diverged in ≤ 0.02 s |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &runs {
        let c = counts(r);
        let _ = writeln!(
            s,
            "| {} | `{}` | {} | {} of {} | {} | {} | {} of {} | {} of {} | {} |",
            r.name,
            r.arguments,
            r.commit,
            c.loaded,
            c.files,
            c.ran,
            c.stable,
            c.floating_stable,
            c.floating,
            c.fixed_stable,
            c.fixed,
            c.diverged_early
        );
    }
    s.push_str(
        "\n*Ran 10 s*: the watchdog held for the full time; *stable*: and no collision shape went \
         more than 5 cm into the floor (checked since `5d1eff7`; in older runs both count the \
         watchdog alone).\n\n",
    );
    for line in &main.table {
        s.push_str(line);
        s.push('\n');
    }
    Ok(s)
}

/// The block of the engines' speed comparison: every committed run of
/// `scripts/urdf-speed.sh --save NAME` (`results/urdf-speed/NAME.md`), where and how it was
/// measured, then its table.
pub fn speed_block(dir: &Path) -> RunnerResult<String> {
    let files = md_files(dir)?;
    if files.is_empty() {
        return Err(bad(dir, "no run (bash scripts/urdf-speed.sh --save NAME)"));
    }
    let mut s = String::new();
    for path in &files {
        let text = std::fs::read_to_string(path).map_err(|e| bad(path, e.to_string()))?;
        let field = |key: &str| header_field(&text, key, path);
        let table: Vec<&str> = text.lines().filter(|l| l.starts_with('|')).collect();
        if table.len() < 3 {
            return Err(bad(path, "no table rows"));
        }
        let name = run_name(path);
        let _ = writeln!(
            s,
            "Run `{name}`, measured with `bash scripts/urdf-speed.sh --save {name}` at commit {} \
             on {}: each setting {} times for {} s of simulated time, alternated (file \
             `results/urdf-speed/{name}.md`).\n",
            field("commit:")?,
            field("cpu:")?,
            field("repeats:")?,
            field("seconds:")?,
        );
        for line in table {
            s.push_str(line);
            s.push('\n');
        }
        s.push('\n');
    }
    Ok(s.trim_end().to_string() + "\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_counted_by_base_and_outcome() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("default.md"),
            "commit: abc\ncpu: Some CPU\narguments: (none)\n\n\
             | robot | base | dofs | result | simulated | steps/s | note |\n|---|---|---|---|---|---|---|\n\
             | a.urdf | floating | 18 | stable | 10.0 s | 900 |  |\n\
             | b.urdf | fixed | 2 | diverged | 0.01 s | 0 | velocity |\n\
             | c.urdf | - |  | not loaded | | | why |\n\
             | d.urdf | fixed | 0 | loaded, no actuator | | |  |\n\
             | e.urdf | fixed | 7 | through the floor | 10.0 s | 500 | down to 0.3 m |\n\n\
             5 URDF files: 4 loaded, 2 ran 10 s, 1 of them stable\n",
        )
        .unwrap();
        let block = page_block(dir.path()).unwrap();
        assert!(
            block.contains("**5 URDF files: 4 loaded, 2 ran 10 s, 1 of them stable"),
            "{block}"
        );
        assert!(
            block.contains("| default | `(none)` | abc | 4 of 5 | 2 | 1 | 1 of 1 | 0 of 2 | 1 |"),
            "{block}"
        );
        assert!(block.contains("| c.urdf | - |"), "{block}");
    }

    #[test]
    fn a_speed_run_is_rendered_with_where_it_was_measured() {
        let dir = tempfile::tempdir().unwrap();
        assert!(
            speed_block(dir.path()).is_err(),
            "an empty folder is an error"
        );
        std::fs::write(
            dir.path().join("sitting.md"),
            "commit: abc\ncpu: Some CPU\nrepeats: 3\nseconds: 10\n\n\
             | robot | engine and settings | step | outcome | s/s | vs |\n|---|---|---|---|---|---|\n\
             | a1.urdf | Rapier | 0.01 s | stable | 90.0 (80.0-95.0) | 1.10× |\n",
        )
        .unwrap();
        let block = speed_block(dir.path()).unwrap();
        assert!(
            block.starts_with("Run `sitting`, measured with `bash scripts/urdf-speed.sh --save sitting` at commit abc on Some CPU: each setting 3 times for 10 s"),
            "{block}"
        );
        assert!(
            block.contains("| a1.urdf | Rapier | 0.01 s | stable | 90.0 (80.0-95.0) | 1.10× |\n"),
            "{block}"
        );
        std::fs::write(dir.path().join("broken.md"), "commit: x\n").unwrap();
        assert!(
            speed_block(dir.path()).is_err(),
            "a file without its fields is an error"
        );
    }
}
