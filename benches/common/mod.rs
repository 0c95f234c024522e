//! What both benchmarks share: the machine's own GEMM roofline they report shares of, the
//! random datasets they train and normalise on, PyTorch's figures for the same steps from this
//! sitting ([`Torch`]), and the summary file each bench writes ([`Summary`]). Each bench
//! includes it as `mod common;`.

use std::path::PathBuf;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use mac_rl::data::Dataset;
use mac_rl::nn::Threads;
use mac_rl::nn::gemm::matmul;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// `n` random transitions of a task with `s` states and `a` actions, seeded by `seed`: states
/// and actions uniform in [-1, 1), next states within 0.1 of the states.
pub fn random_dataset(s: usize, a: usize, n: usize, seed: u64) -> Dataset {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut d = Dataset::new(s, a);
    for _ in 0..n {
        let st: Vec<f64> = (0..s).map(|_| rng.random_range(-1.0..1.0)).collect();
        let ac: Vec<f64> = (0..a).map(|_| rng.random_range(-1.0..1.0)).collect();
        let s2: Vec<f64> = st.iter().map(|v| v + rng.random_range(-0.1..0.1)).collect();
        d.push(&st, &ac, &s2);
    }
    d
}

/// Measures [`mac_rl::nn::gemm::matmul`] on an `m×k · k×n` product (overwriting, as the trainer's gradient
/// products do): GFLOP/s (2 per multiply-add), the best of three rounds of at least `min_secs`
/// each after a warm-up. This is the roofline that benchmarks report their shares of.
pub fn measure(m: usize, n: usize, k: usize, threads: Threads, min_secs: f64) -> f64 {
    let a: Vec<f32> = (0..m * k)
        .map(|i| ((i % 97) as f32 - 48.0) / 97.0)
        .collect();
    let b: Vec<f32> = (0..k * n)
        .map(|i| ((i % 89) as f32 - 44.0) / 89.0)
        .collect();
    let mut c = vec![0.0f32; m * n];
    matmul(m, n, k, &mut c, 0.0, &a, false, &b, false, threads);
    let flops = 2.0 * (m * n * k) as f64;
    let mut best = 0.0f64;
    for _ in 0..3 {
        let t = Instant::now();
        let mut reps = 0u32;
        while reps == 0 || t.elapsed().as_secs_f64() < min_secs {
            matmul(m, n, k, &mut c, 0.0, &a, false, &b, false, threads);
            reps += 1;
        }
        best = best.max(flops * f64::from(reps) / t.elapsed().as_secs_f64() / 1e9);
    }
    std::hint::black_box(&c);
    best
}

/// The roofline now: a 4096³ product on all threads, best of three (a few seconds). Benchmarks
/// take it right after each figure, since a shared machine's speed drifts between minutes.
pub fn roofline_now() -> f64 {
    measure(4096, 4096, 4096, Threads::Auto, 0.0)
}

/// Measures and prints the roofline benchmarks report against: a 4096³ product on all threads
/// (returned, GFLOP/s) beside PyTorch's on all threads and on one, then each of `shapes`
/// `(m, n, k, threads)` for comparison.
pub fn print_roofline(shapes: &[(usize, usize, usize, Threads)], torch: &Torch) -> f64 {
    println!("== roofline: f32 GEMM through mac_rl::nn::gemm (best of 3) ==");
    println!("{}", torch.status());
    let roof = measure(4096, 4096, 4096, Threads::Auto, 0.5);
    println!(
        "4096×4096×4096, all threads       {roof:>7.1} GFLOP/s  (the roofline below)  PyTorch: {}",
        torch.gflops(&["gemm_4096", "gemm_4096_1t"])
    );
    for &(m, n, k, t) in shapes {
        println!(
            "{m:>5}×{n:>4}×{k:>4}, {:<13}       {:>7.1} GFLOP/s",
            format!("{t:?}"),
            measure(m, n, k, t, 0.2)
        );
    }
    roof
}

/// The command that writes PyTorch's figures, as the benches name it.
pub const TORCH_COMMAND: &str = "scripts/pytorch-bench.sh";

/// How old PyTorch's figures may be to count as this sitting's, in seconds.
const TORCH_MAX_AGE: u64 = 3600;

/// PyTorch's figures for the benches' steps, from the JSON that `scripts/pytorch-bench.sh`
/// writes (`target/pytorch-bench.json`). They are used only when that file was written less
/// than an hour ago on a CPU of this model: figures from another machine or another hour are
/// not comparable with ours (a shared machine's speed drifts by tens of percent).
pub struct Torch {
    figures: Option<serde_json::Map<String, serde_json::Value>>,
    status: String,
    version: Option<String>,
}

impl Torch {
    /// Reads `target/pytorch-bench.json` under the repository, keeping its figures only when
    /// they are from this sitting; the reason when they are not is kept for [`Torch::status`].
    pub fn load() -> Self {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/pytorch-bench.json");
        match Self::read(&path) {
            Ok((figures, status, version)) => Self {
                figures: Some(figures),
                status,
                version: Some(version),
            },
            Err(why) => Self {
                figures: None,
                version: None,
                status: format!(
                    "PyTorch: no figures ({why}); run `bash {TORCH_COMMAND}` in the same sitting"
                ),
            },
        }
    }

    fn read(
        path: &std::path::Path,
    ) -> Result<(serde_json::Map<String, serde_json::Value>, String, String), String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let doc: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let field = |k: &str| {
            doc.get(k)
                .ok_or_else(|| format!("{} has no `{k}`", path.display()))
        };
        let stamp = field("timestamp")?
            .as_u64()
            .ok_or("its timestamp is not a whole number")?;
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        // A minute of slack for a timestamp ahead of this clock; older than an hour is stale.
        if stamp > now + 60 || now.saturating_sub(stamp) >= TORCH_MAX_AGE {
            let age = now.saturating_sub(stamp);
            return Err(format!(
                "{} was written {} min ago, not within the hour",
                path.display(),
                age / 60
            ));
        }
        let theirs = field("cpu")?.as_str().unwrap_or_default();
        let ours = cpu_model().ok_or("this CPU's model is unknown (no /proc/cpuinfo)")?;
        if theirs != ours {
            return Err(format!(
                "{} is from another CPU ({theirs:?}, this is {ours:?})",
                path.display()
            ));
        }
        let figures = field("figures")?
            .as_object()
            .cloned()
            .ok_or("its `figures` is not an object")?;
        let version = field("torch")?.as_str().unwrap_or("?");
        let quick = doc.get("quick").and_then(|q| q.as_bool()).unwrap_or(false);
        let status = format!(
            "PyTorch {version} figures from {} ({} min ago, this CPU{}), median of {} repetitions",
            path.display(),
            now.saturating_sub(stamp) / 60,
            if quick { ", a --quick smoke run" } else { "" },
            doc.get("reps").and_then(|r| r.as_u64()).unwrap_or(0)
        );
        Ok((figures, status, version.to_string()))
    }

    /// One line saying where the PyTorch figures come from, or why there are none.
    pub fn status(&self) -> &str {
        &self.status
    }

    /// PyTorch's figures `keys` in milliseconds with their thread counts, joined by commas; `—`
    /// when the script measures no such step, or the command to run when there is no file of
    /// this sitting.
    pub fn ms(&self, keys: &[&str]) -> String {
        self.cells(keys, |f| {
            f.get("ms")
                .and_then(|v| v.as_f64())
                .map(|ms| format!("{ms:.2} ms"))
        })
    }

    /// As [`Torch::ms`], in GFLOP/s.
    pub fn gflops(&self, keys: &[&str]) -> String {
        self.cells(keys, |f| {
            f.get("gflops")
                .and_then(|v| v.as_f64())
                .map(|g| format!("{g:.1} GFLOP/s"))
        })
    }

    /// PyTorch's figures `keys` as `(key, milliseconds, threads)`, those it measured.
    pub fn figures(&self, keys: &[&str]) -> Vec<(String, f64, u64)> {
        let Some(figures) = &self.figures else {
            return Vec::new();
        };
        keys.iter()
            .filter_map(|k| {
                let f = figures.get(*k)?;
                let ms = f.get("ms")?.as_f64()?;
                let threads = f.get("threads").and_then(|t| t.as_u64()).unwrap_or(0);
                Some(((*k).to_string(), ms, threads))
            })
            .collect()
    }

    fn cells(&self, keys: &[&str], value: impl Fn(&serde_json::Value) -> Option<String>) -> String {
        let Some(figures) = &self.figures else {
            return format!("run {TORCH_COMMAND} in the same sitting");
        };
        let cells: Vec<String> = keys
            .iter()
            .filter_map(|k| figures.get(*k))
            .filter_map(|f| {
                let threads = f.get("threads").and_then(|t| t.as_u64()).unwrap_or(0);
                let unit = if threads == 1 { "thread" } else { "threads" };
                value(f).map(|v| format!("{v} ({threads} {unit})"))
            })
            .collect();
        if cells.is_empty() {
            "—".into()
        } else {
            cells.join(", ")
        }
    }
}

/// This CPU's model as `scripts/pytorch_bench.py` records it: the first `model name` of
/// `/proc/cpuinfo`.
fn cpu_model() -> Option<String> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    info.lines()
        .filter(|l| l.starts_with("model name"))
        .find_map(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// One bench's summary figures, written as JSON to `target/bench-summary/<bench>.json` when the
/// summary is done: `make bench-publish` copies them into `results/performance/<isa>/`, from
/// which `mac-bench docs` renders the table of docs/performance.md. Each row keeps the
/// roofline measured right after it and PyTorch's figures of the same sitting, if any.
pub struct Summary {
    bench: &'static str,
    roofline: f64,
    torch_status: String,
    torch_version: Option<String>,
    pytorch_gemm: Option<f64>,
    rows: Vec<serde_json::Value>,
}

impl Summary {
    /// An empty summary of `bench`, whose roofline at start was `roofline` GFLOP/s.
    pub fn new(bench: &'static str, roofline: f64, torch: &Torch) -> Self {
        Self {
            bench,
            roofline,
            torch_status: torch.status().to_string(),
            torch_version: torch.version.clone(),
            pytorch_gemm: torch
                .figures
                .as_ref()
                .and_then(|f| f.get("gemm_4096")?.get("gflops")?.as_f64()),
            rows: Vec::new(),
        }
    }

    /// Records one figure: `ms` per call, `gflops`, the roofline measured right after it, and
    /// PyTorch's figures for `torch_keys` from `torch`.
    pub fn push(
        &mut self,
        label: &str,
        ms: f64,
        gflops: f64,
        roofline: f64,
        torch: &Torch,
        torch_keys: &[&str],
    ) {
        let pytorch: Vec<serde_json::Value> = torch
            .figures(torch_keys)
            .into_iter()
            .map(|(key, ms, threads)| serde_json::json!({"key": key, "ms": ms, "threads": threads}))
            .collect();
        self.rows.push(serde_json::json!({
            "label": label,
            "ms": ms,
            "gflops": gflops,
            "roofline": roofline,
            "share": gflops / roofline,
            "pytorch": pytorch,
        }));
    }

    /// Writes the summary with this machine's CPU model, vector instruction set, thread count,
    /// the commit (with `-dirty` for a changed work tree) and a Unix timestamp; a failure to
    /// write is printed, not fatal (the figures are on screen).
    pub fn write(self) {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let dir = root.join("target/bench-summary");
        let path = dir.join(format!("{}.json", self.bench));
        let doc = serde_json::json!({
            "bench": self.bench,
            "commit": commit(&root),
            "timestamp": SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()),
            "cpu": cpu_model(),
            "isa": mac_rl::nn::vector_isa(),
            "threads": std::thread::available_parallelism().map_or(1, |n| n.get()),
            "roofline": self.roofline,
            "pytorch_gemm": self.pytorch_gemm,
            "pytorch_version": self.torch_version,
            "pytorch_status": self.torch_status,
            "rows": self.rows,
        });
        let text = serde_json::to_string_pretty(&doc).expect("a JSON value serialises") + "\n";
        match std::fs::create_dir_all(&dir).and_then(|()| std::fs::write(&path, text)) {
            Ok(()) => println!("summary written to {}", path.display()),
            Err(e) => println!("summary not written to {}: {e}", path.display()),
        }
    }
}

/// `git rev-parse --short HEAD` of `root`, with `-dirty` when tracked files differ from it;
/// `None` outside a git checkout.
fn commit(root: &std::path::Path) -> Option<String> {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(root)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let head = git(&["rev-parse", "--short", "HEAD"])?;
    let dirty =
        git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    Some(if dirty { format!("{head}-dirty") } else { head })
}
