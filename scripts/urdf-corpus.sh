#!/usr/bin/env bash
# Runs every URDF of a public robot corpus through the Rapier backend's loader and a short
# random-torque rollout, one line per robot (see backends/rapier/README.md for the last table).
#
# The corpus is PyPI's `example-robot-data==6.0.0` (about 131 MB: some 69 robots with their
# meshes, from arms and hands to quadrupeds and humanoids). The wheel is downloaded with pip and
# unpacked into <repo>/robots/corpus/ (git-ignored) when that folder is missing, and reused when
# present. The robots are under its `cmeel.prefix/share/`, which is also the package path
# `package://` URIs are resolved against.
#
# Not part of `make test`: it downloads, and its run takes minutes.
# Usage: bash scripts/urdf-corpus.sh [--save NAME] [extra arguments for the urdf_corpus example,
#        e.g. --seconds 5]
#        bash scripts/urdf-corpus.sh --fetch-only   (download or reuse the corpus, nothing else)
set -euo pipefail

VERSION=6.0.0
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEST="${ROOT}/robots/corpus"
SHARE="${DEST}/cmeel.prefix/share"

say() { printf 'urdf-corpus: %s\n' "$*" >&2; }
die() {
    say "error: $*"
    exit 1
}

if [[ ! -d "${SHARE}" ]]; then
    command -v pip >/dev/null 2>&1 || die "pip is needed to download example-robot-data==${VERSION}"
    command -v unzip >/dev/null 2>&1 || die "unzip is needed to unpack the wheel"
    tmp="$(mktemp -d)"
    trap 'rm -rf "${tmp}"' EXIT
    say "downloading example-robot-data==${VERSION} from PyPI (about 131 MB)"
    pip download --no-deps "example-robot-data==${VERSION}" -d "${tmp}" >&2 ||
        die "pip download failed"
    wheel="$(find "${tmp}" -maxdepth 1 -name 'example_robot_data-*.whl' | head -n 1)"
    [[ -n "${wheel}" ]] || die "pip left no example_robot_data wheel in ${tmp}"
    mkdir -p "${tmp}/unpacked"
    unzip -q "${wheel}" -d "${tmp}/unpacked"
    [[ -d "${tmp}/unpacked/cmeel.prefix/share" ]] || die "the wheel has no cmeel.prefix/share/"
    mkdir -p "${DEST}"
    mv "${tmp}/unpacked/cmeel.prefix" "${DEST}/"
    say "corpus unpacked in ${DEST}"
else
    say "reusing the corpus in ${DEST}"
fi

# `--fetch-only`: stop once the corpus is there (scripts/urdf-speed.sh uses it).
if [[ "${1:-}" == "--fetch-only" ]]; then
    exit 0
fi

cd "${ROOT}"
# `--save NAME` (first): the table also goes to results/urdf-corpus/NAME.md, headed by the
# commit, the CPU and the arguments, where `mac-bench docs` renders it into
# backends/rapier/README.md (`default` is the main table; every other file a row of the options
# table). Run it on a quiet machine when steps per second matter.
save=""
if [[ "${1:-}" == "--save" ]]; then
    [[ -n "${2:-}" ]] || die "--save needs a name"
    save="$2"
    shift 2
fi
if [[ -z "${save}" ]]; then
    exec "${CARGO:-cargo}" run --release -p mac-rapier --example urdf_corpus -- "${SHARE}" "$@"
fi
# shellcheck source=scripts/result-header.sh
source "${ROOT}/scripts/result-header.sh"
header="$(result_header)"
mkdir -p results/urdf-corpus
out="results/urdf-corpus/${save}.md"
tmp="$(mktemp)"
"${CARGO:-cargo}" run --release -p mac-rapier --example urdf_corpus -- "${SHARE}" "$@" >"${tmp}"
{
    printf '%s\n' "${header}"
    printf 'arguments: %s\n\n' "${*:-(none)}"
    cat "${tmp}"
} >"${out}"
rm -f "${tmp}"
say "table in ${out}"
