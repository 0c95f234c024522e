//! The performance table of `docs/performance.md`, rendered from the benchmark summaries that
//! `make bench-publish` commits under `results/performance/<isa>/` (`planning.json`,
//! `training.json`, as `benches/common/mod.rs` writes them, and `pytorch.json`, the PyTorch
//! script's file of the same sitting). One table per vector instruction
//! set, since the project's machine comes in two kinds (AVX2 and AVX-512) whose speeds differ.
//!
//! Each row carries our time, its GFLOP/s, its share of the f32 GEMM roofline measured right
//! after it, and PyTorch's time for the same step from the same sitting (when the bench found
//! PyTorch's figures of that hour on that CPU), with the speed-up against PyTorch's fastest
//! thread setting.

use std::fmt::Write as _;
use std::path::Path;

use serde::Deserialize;

use super::{RunnerError, RunnerResult};

/// One PyTorch figure of a summary row.
#[derive(Debug, Clone, Deserialize)]
pub struct TorchFigure {
    /// The key in PyTorch's JSON (`reptile_inner_1t`).
    pub key: String,
    /// Milliseconds per call.
    pub ms: f64,
    /// Threads PyTorch used.
    pub threads: u64,
}

/// One row of a bench summary.
#[derive(Debug, Clone, Deserialize)]
pub struct Row {
    /// What was timed.
    pub label: String,
    /// Milliseconds per call.
    pub ms: f64,
    /// Achieved GFLOP/s.
    pub gflops: f64,
    /// The roofline measured right after this row, GFLOP/s.
    pub roofline: f64,
    /// PyTorch's figures for the same step, same sitting; empty when it had none.
    #[serde(default)]
    pub pytorch: Vec<TorchFigure>,
}

/// One bench's summary file.
#[derive(Debug, Clone, Deserialize)]
pub struct BenchSummary {
    /// `planning` or `training`.
    pub bench: String,
    /// Short commit of the build (`-dirty` when the work tree differed).
    pub commit: Option<String>,
    /// Unix time the summary was written.
    pub timestamp: u64,
    /// CPU model.
    pub cpu: Option<String>,
    /// Vector instruction set the kernels used.
    pub isa: String,
    /// Threads available.
    pub threads: u64,
    /// The 4096³ roofline at the start, GFLOP/s.
    pub roofline: f64,
    /// PyTorch's 4096³ GEMM on all threads in the same sitting, GFLOP/s.
    pub pytorch_gemm: Option<f64>,
    /// PyTorch's version, when its figures were used.
    pub pytorch_version: Option<String>,
    /// Where PyTorch's figures came from, or why there are none.
    #[serde(default)]
    pub pytorch_status: String,
    /// The figures.
    pub rows: Vec<Row>,
}

/// Reads every `results/performance/<isa>/<bench>.json` under `root` (the `results/` folder),
/// sorted by instruction set, then bench name. A missing folder gives an empty list.
pub fn load(root: &Path) -> RunnerResult<Vec<BenchSummary>> {
    let dir = root.join("performance");
    let mut files = Vec::new();
    let Ok(isas) = std::fs::read_dir(&dir) else {
        return Ok(Vec::new());
    };
    for isa in isas.flatten() {
        let Ok(entries) = std::fs::read_dir(isa.path()) else {
            continue;
        };
        for e in entries.flatten() {
            // pytorch.json is PyTorch's own file of the sitting, kept beside as provenance.
            if e.path().extension().is_some_and(|x| x == "json") && e.file_name() != "pytorch.json"
            {
                files.push(e.path());
            }
        }
    }
    files.sort();
    files
        .iter()
        .map(|path| {
            let err = |message: String| RunnerError::File {
                path: path.clone(),
                message,
            };
            let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
            serde_json::from_str(&text).map_err(|e| err(e.to_string()))
        })
        .collect()
}

/// The generated block of `docs/performance.md`: per instruction set, where the figures come
/// from (commit, date, CPU, roofline, PyTorch's version) and one table of both benches' rows.
pub fn page_block(all: &[BenchSummary]) -> String {
    if all.is_empty() {
        return "No benchmark summary is committed yet: run `make bench-publish`.\n".to_string();
    }
    let mut s = String::new();
    let mut isas: Vec<&str> = all.iter().map(|b| b.isa.as_str()).collect();
    isas.dedup();
    for isa in isas {
        let benches: Vec<&BenchSummary> = all.iter().filter(|b| b.isa == isa).collect();
        let _ = writeln!(s, "### {isa}\n");
        for b in &benches {
            let torch = match (&b.pytorch_version, b.pytorch_gemm) {
                (Some(v), Some(g)) => {
                    format!("PyTorch {v} in the same sitting (GEMM {g:.1} GFLOP/s)")
                }
                (Some(v), None) => format!("PyTorch {v} in the same sitting"),
                _ => "no PyTorch figures in this sitting".to_string(),
            };
            let _ = writeln!(
                s,
                "- `{}`: commit `{}`, {}, {} ({} threads); roofline {:.1} GFLOP/s at start; {torch}.",
                b.bench,
                b.commit.as_deref().unwrap_or("unknown"),
                super::results::date_of(b.timestamp),
                b.cpu.as_deref().unwrap_or("unknown CPU"),
                b.threads,
                b.roofline,
            );
        }
        s.push('\n');
        s.push_str(
            "| step | ours | GFLOP/s | share of roofline | PyTorch, same sitting | speed-up |\n",
        );
        s.push_str("|---|---|---|---|---|---|\n");
        for b in &benches {
            for r in &b.rows {
                let torch = if r.pytorch.is_empty() {
                    "—".to_string()
                } else {
                    r.pytorch
                        .iter()
                        .map(|t| format!("{} ms ({} thr.)", fmt_ms(t.ms), t.threads))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let speedup = r
                    .pytorch
                    .iter()
                    .map(|t| t.ms)
                    .min_by(f64::total_cmp)
                    .map_or("—".to_string(), |best| format!("{:.2}×", best / r.ms));
                let _ = writeln!(
                    s,
                    "| {} | {} ms | {:.1} | {:.0} % of {:.1} | {torch} | {speedup} |",
                    r.label.split_whitespace().collect::<Vec<_>>().join(" "),
                    fmt_ms(r.ms),
                    r.gflops,
                    100.0 * r.gflops / r.roofline,
                    r.roofline,
                );
            }
        }
        s.push('\n');
    }
    s.push_str(
        "The speed-up is PyTorch's fastest thread setting's time over ours; above 1 means ours is \
         faster.\n",
    );
    s
}

/// Milliseconds with three significant figures or more.
fn fmt_ms(ms: f64) -> String {
    if ms >= 100.0 {
        format!("{ms:.0}")
    } else if ms >= 10.0 {
        format!("{ms:.1}")
    } else {
        format!("{ms:.2}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_render_share_and_speed_up() {
        let b = BenchSummary {
            bench: "training".into(),
            commit: Some("abc1234".into()),
            timestamp: 0,
            cpu: Some("Test CPU".into()),
            isa: "avx2+fma".into(),
            threads: 2,
            roofline: 80.0,
            pytorch_gemm: Some(70.0),
            pytorch_version: Some("2.0".into()),
            pytorch_status: String::new(),
            rows: vec![Row {
                label: "step".into(),
                ms: 2.0,
                gflops: 40.0,
                roofline: 80.0,
                pytorch: vec![
                    TorchFigure {
                        key: "a".into(),
                        ms: 5.0,
                        threads: 2,
                    },
                    TorchFigure {
                        key: "b".into(),
                        ms: 3.0,
                        threads: 1,
                    },
                ],
            }],
        };
        let text = page_block(&[b]);
        assert!(text.contains("| step | 2.00 ms | 40.0 | 50 % of 80.0 | 5.00 ms (2 thr.), 3.00 ms (1 thr.) | 1.50× |"), "{text}");
        assert!(text.contains("commit `abc1234`, 1970-01-01, Test CPU (2 threads)"));
        assert!(page_block(&[]).contains("make bench-publish"));
    }
}
