#!/usr/bin/env bash
# Installs what the Slurm test of mac-bench needs: Debian's `slurm-wlm` (slurmctld, slurmd and the
# client commands) and `munge` (its authentication daemon), without recommended packages.
#
# The test (bench/tests/slurm.rs) starts its own single-node cluster on 127.0.0.1 with a
# temporary configuration and stops it again; nothing here configures or starts a service.
#
# Idempotent: when the programs are present, nothing is installed. Without root or apt-get the
# script says what to install; it then fails under CI=true (where the Slurm test must run) and
# otherwise lets the test suite go on, which skips the Slurm test.
# Usage: bash scripts/setup-slurm.sh
set -euo pipefail

say() { printf 'setup-slurm: %s\n' "$*" >&2; }

NEEDED=(munged mungekey slurmctld slurmd sbatch squeue scontrol sinfo)

missing() {
    local p
    for p in "${NEEDED[@]}"; do
        # mungekey and the daemons live in sbin, which a non-login PATH may lack.
        command -v "$p" >/dev/null 2>&1 || [[ -x "/usr/sbin/$p" ]] || { echo "$p"; return 0; }
    done
    return 1
}

if ! what="$(missing)"; then
    say "Slurm and munge are installed"
    exit 0
fi
say "\`${what}\` is missing: installing slurm-wlm and munge"

if [[ "$(id -u)" != 0 ]] || ! command -v apt-get >/dev/null 2>&1; then
    say "cannot install here (needs root and apt-get); install Slurm (slurmctld, slurmd, client commands) and munge, e.g. \`apt-get install --no-install-recommends slurm-wlm munge\` on Debian/Ubuntu"
    if [[ "${CI:-}" == true ]]; then
        exit 1
    fi
    say "going on without Slurm: its test will be skipped"
    exit 0
fi

export DEBIAN_FRONTEND=noninteractive
# One refresh of the package lists (they may be missing or stale on a fresh machine), then the
# two packages and their libraries, about 14 MB.
apt-get update -q >/dev/null
apt-get install -y -q --no-install-recommends slurm-wlm munge >/dev/null

if what="$(missing)"; then
    say "error: \`${what}\` is still missing after installing slurm-wlm and munge"
    exit 1
fi
say "Slurm and munge installed"
