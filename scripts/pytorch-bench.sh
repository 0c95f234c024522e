#!/usr/bin/env bash
# Runs scripts/pytorch_bench.py (PyTorch's side of `benches/planning.rs` and
# `benches/training.rs`) in the git-ignored virtual environment <repo>/.venv-bench/.
#
# The environment is created, and torch installed into it from PyPI (`pip install torch`, the
# default wheel: its CPU path is what is measured; numpy beside it) only when missing; afterwards it is
# reused as it is. Arguments are passed to the script (`--quick`, `--out PATH`, `--reps N`).
# The JSON it writes (target/pytorch-bench.json by default) is what the Rust benches print
# beside their own figures when it is less than an hour old and from this CPU model.
#
# Usage: bash scripts/pytorch-bench.sh [--quick] [--out PATH] [--reps N]
#        bash scripts/pytorch-bench.sh --install-only
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${ROOT}/.venv-bench"
PY="${VENV}/bin/python"

say() { printf 'pytorch-bench: %s\n' "$*" >&2; }
die() {
    say "error: $*"
    exit 1
}

if ! [[ -x "${PY}" ]] || ! "${PY}" -c 'import torch, numpy' >/dev/null 2>&1; then
    command -v python3 >/dev/null 2>&1 ||
        die "python3 is needed for the PyTorch side; install python3 (Debian/Ubuntu: apt-get install python3 python3-venv) and run this script again"
    if ! [[ -x "${PY}" ]]; then
        say "creating ${VENV}"
        python3 -m venv "${VENV}" ||
            die "python3 -m venv failed (Debian/Ubuntu: apt-get install python3-venv); remove ${VENV} and run this script again"
    fi
    say "installing torch (and numpy, which it warns without) from PyPI into ${VENV} (once; large download)"
    "${PY}" -m pip install --quiet --disable-pip-version-check torch numpy ||
        die "pip install torch numpy failed (see pip's message above); check the network or proxy (pip honours HTTPS_PROXY and PIP_INDEX_URL) and run this script again"
fi

if [[ "${1:-}" == "--install-only" ]]; then
    say "torch $("${PY}" -c 'import torch; print(torch.__version__)') ready in ${VENV}"
    exit 0
fi

cd "${ROOT}"
exec "${PY}" "${ROOT}/scripts/pytorch_bench.py" "$@"
