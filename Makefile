# mac-rl: the two commands a fresh clone needs.
#   make run   — set up, then run the main job (the paper benchmark, quick preset; release build)
#   make test  — set up, then build and run the whole test suite
#   make bench — PyTorch's side of the benches (scripts/pytorch-bench.sh), then every bench
# Set-up (idempotent, reused when present): the MuJoCo 3.17.0 library from the pinned PyPI wheel
# into .mujoco/lib (scripts/setup-mujoco.sh); for `make test` also Debian's slurm-wlm and munge,
# which the Slurm test runs on loopback (scripts/setup-slurm.sh), Chromium for the report page's
# test and headless EGL with ffmpeg for the video test (scripts/setup-{chromium,video}.sh).

CARGO ?= cargo

.PHONY: run test setup setup-slurm setup-chromium setup-video video bench bench-publish lint

setup:
	@bash scripts/setup-mujoco.sh

setup-slurm:
	@bash scripts/setup-slurm.sh

# The headless browser of the report-page test (scripts/setup-chromium.sh).
setup-chromium:
	@bash scripts/setup-chromium.sh

# Headless EGL (Mesa) and ffmpeg for `mac-bench video` and its test (scripts/setup-video.sh).
setup-video:
	@bash scripts/setup-video.sh

# Videos of the main job's episodes: one MP4 and one contact sheet per method of
# HalfCheetah-disabled in runs/quick/videos/ (after `make run`).
video: setup setup-video
	$(CARGO) run --release -p mac-bench -- video runs/quick

# The main job: the paper benchmark (Table I) with the CPU-sized quick preset on
# HalfCheetah-disabled; results in runs/quick/. Rerunning reuses finished stages.
# FAMILIES=all runs the four environments.
FAMILIES ?= half_cheetah_disabled
run: setup
	$(CARGO) run --release -p mac-bench -- --preset quick --env $(FAMILIES) --out runs/quick

test: setup setup-slurm setup-chromium setup-video
	$(CARGO) test --workspace

# PyTorch's side first (scripts/pytorch-bench.sh: torch into .venv-bench/ from PyPI when missing,
# then the same steps on this CPU into target/pytorch-bench.json), then every bench of the
# workspace, whose summaries print those figures beside ours: both sides from one sitting. When
# the PyTorch side cannot run (no python3, no network for the first install), the benches still
# run and their lines say so. PYTORCH=0 skips it.
PYTORCH ?= 1
bench: setup
	@if [ "$(PYTORCH)" = 1 ]; then bash scripts/pytorch-bench.sh || \
		echo "make bench: the PyTorch side failed (see above); the Rust benches run without it" >&2; fi
	$(CARGO) bench --workspace

# The performance table of docs/performance.md: PyTorch's side, then the summaries of the
# planning and training benches alone (no criterion group matches `zzz_nomatch`), copied into
# results/performance/<isa>/ and rendered by `mac-bench docs`. Run it on a quiet machine.
bench-publish: setup
	bash scripts/pytorch-bench.sh
	$(CARGO) bench --bench planning -- zzz_nomatch
	$(CARGO) bench --bench training -- zzz_nomatch
	@isa=$$(sed -n 's/.*"isa": "\(.*\)".*/\1/p' target/bench-summary/training.json); \
		test -n "$$isa" || { echo "bench-publish: no isa in target/bench-summary/training.json" >&2; exit 1; }; \
		mkdir -p results/performance/$$isa && \
		cp target/bench-summary/planning.json target/bench-summary/training.json results/performance/$$isa/ && \
		cp target/pytorch-bench.json results/performance/$$isa/pytorch.json && \
		echo "bench-publish: summaries in results/performance/$$isa/"
	$(CARGO) run --release -p mac-bench -- docs

# Formatting, clippy and rustdoc, each with warnings as errors (broken intra-doc links
# included); tools/ is a workspace of its own (kept out of `make test`): linted here so it
# keeps building.
lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps
	$(CARGO) fmt --manifest-path tools/Cargo.toml -- --check
	$(CARGO) clippy --manifest-path tools/Cargo.toml --all-targets -- -D warnings
