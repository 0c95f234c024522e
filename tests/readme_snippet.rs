//! The README's "Using the library" snippet is, line for line, the marked core of
//! `examples/quickstart.rs`, which `cargo test` compiles and runs: the README cannot show code
//! that no longer builds.

use std::path::Path;

/// The lines of the first ```` ```rust ```` block (any info string starting with `rust`) after
/// the heading `## Using the library`.
fn readme_snippet(readme: &str) -> Option<Vec<String>> {
    let mut lines = readme
        .lines()
        .skip_while(|l| l.trim_end() != "## Using the library")
        .skip(1)
        .take_while(|l| !l.starts_with("## "))
        .skip_while(|l| !l.starts_with("```rust"));
    lines.next()?;
    let block: Vec<String> = lines
        .by_ref()
        .take_while(|l| !l.starts_with("```"))
        .map(str::to_owned)
        .collect();
    Some(block)
}

/// The lines strictly between `// README:begin` and `// README:end`, without the indentation
/// they share.
fn marked_region(source: &str) -> Option<Vec<String>> {
    let lines: Vec<&str> = source.lines().collect();
    let begin = lines.iter().position(|l| l.trim() == "// README:begin")?;
    let end = lines.iter().position(|l| l.trim() == "// README:end")?;
    let region = lines.get(begin + 1..end)?;
    let indent = region
        .iter()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.len() - l.trim_start().len())
        .min()
        .unwrap_or(0);
    Some(
        region
            .iter()
            .map(|l| l.get(indent..).unwrap_or("").trim_end().to_owned())
            .collect(),
    )
}

fn read(path: &str) -> String {
    let full = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("reading {}: {e}", full.display()))
}

#[test]
fn readme_snippet_is_the_quickstart_example() {
    let snippet = readme_snippet(&read("README.md"))
        .expect("README.md has a ```rust block under \"## Using the library\"");
    let region = marked_region(&read("examples/quickstart.rs"))
        .expect("examples/quickstart.rs has a `// README:begin` ... `// README:end` region");
    assert!(!region.is_empty(), "the marked region is empty");
    for (i, (s, r)) in snippet.iter().zip(&region).enumerate() {
        assert_eq!(
            s.trim_end(),
            r,
            "README snippet line {} differs from the example",
            i + 1
        );
    }
    assert_eq!(
        snippet.len(),
        region.len(),
        "README snippet has {} lines, the example's marked region {}",
        snippet.len(),
        region.len()
    );
}
