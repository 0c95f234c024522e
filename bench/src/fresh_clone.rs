//! What README's two commands cost from a fresh clone, rendered into `README.md` from the
//! records of `scripts/fresh-clone.sh` (`results/fresh-clone/<vendor>-<isa>.md`, one per CPU
//! kind, the newest run of that kind): the seconds of `make test` and `make run`, the tests
//! that passed, and whether the main job's row came out as the published one.

use std::fmt::Write as _;
use std::path::Path;

use super::RunnerResult;
use super::corpus::{bad, header_field, md_files, run_name};

/// Seconds as minutes with one decimal.
fn minutes(path: &Path, line: &str) -> RunnerResult<String> {
    let secs: f64 = line
        .split_whitespace()
        .next()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| bad(path, format!("no seconds in `{line}`")))?;
    Ok(format!("{:.1} min", secs / 60.0))
}

/// One line per record of `dir`: machine, commit, date, both commands' times and outcomes.
pub fn page_block(dir: &Path) -> RunnerResult<String> {
    // A checkout that has never been through the script says so instead of failing the pages.
    let files = if dir.is_dir() {
        md_files(dir)?
    } else {
        Vec::new()
    };
    if files.is_empty() {
        return Ok("No record yet: `bash scripts/fresh-clone.sh` makes one.\n".to_string());
    }
    let mut s = String::new();
    for path in &files {
        let text = std::fs::read_to_string(path).map_err(|e| bad(path, e.to_string()))?;
        let field = |key: &str| header_field(&text, key, path);
        let test = field("make test:")?;
        let run = field("make run:")?;
        // "N s, exit R, P passed, F failed, I ignored": the parts after the time.
        let test_parts: Vec<&str> = test.split(", ").collect();
        let run_parts: Vec<&str> = run.split(", ").collect();
        if test_parts.len() != 5 || run_parts.len() != 2 {
            return Err(bad(
                path,
                "`make test:` or `make run:` line of an unknown form",
            ));
        }
        let outcome = |exit: &str| {
            if exit == "exit 0" {
                "passed".to_string()
            } else {
                format!("failed ({exit})")
            }
        };
        let table = field("table:")?;
        let table = match table.split_once(' ') {
            Some(("identical", _)) => {
                "the main job's row identical to the published one, every per-seed total to the bit"
                    .to_string()
            }
            _ => format!("the main job's row: {table}"),
        };
        let _ = writeln!(
            s,
            "- {} (`{}`), commit `{}`, {}: `make test` {} in {}, {} tests passed, {} failed, {} \
             ignored; `make run` {} in {}; {} (`results/fresh-clone/{}.md`).",
            field("cpu:")?,
            field("kind:")?,
            field("commit:")?,
            field("date:")?,
            outcome(test_parts[1]),
            minutes(path, test_parts[0])?,
            test_parts[2].trim_end_matches(" passed"),
            test_parts[3].trim_end_matches(" failed"),
            test_parts[4].trim_end_matches(" ignored"),
            outcome(run_parts[1]),
            minutes(path, run_parts[0])?,
            table,
            run_name(path),
        );
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_renders_as_one_line_with_its_figures() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        std::fs::write(
            dir.join("amd-avx2+fma.md"),
            "commit: 0123456789ab\ncpu: AMD EPYC\ndate: 2026-12-25\nkind: amd-avx2+fma\n\
             make test: 843 s, exit 0, 230 passed, 0 failed, 2 ignored\n\
             make run: 366 s, exit 0\n\
             table: identical (every method's per-seed totals equal to the bit)\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("intel-avx512f.md"),
            "commit: ba9876543210\ncpu: Intel Xeon\ndate: 2026-12-26\nkind: intel-avx512f\n\
             make test: 900 s, exit 101, 229 passed, 1 failed, 2 ignored\n\
             make run: 30 s, exit 2\n\
             table: differs (mac 11000 against 11734)\n",
        )
        .unwrap();
        let block = page_block(dir).unwrap();
        let lines: Vec<&str> = block.lines().collect();
        assert_eq!(lines.len(), 2, "{block}");
        assert!(lines[0].contains("`make test` passed in 14.1 min, 230 tests passed, 0 failed"));
        assert!(lines[0].contains("`make run` passed in 6.1 min; the main job's row identical"));
        assert!(lines[1].contains("`make test` failed (exit 101) in 15.0 min"));
        assert!(lines[1].contains("the main job's row: differs (mac 11000 against 11734)"));
        std::fs::write(dir.join("broken.md"), "commit: x\n").unwrap();
        assert!(
            page_block(&dir.join("none"))
                .unwrap()
                .starts_with("No record yet")
        );
        assert!(page_block(dir).is_err());
    }
}
