#!/usr/bin/env bash
# Installs the headless browser the report-page test of mac-bench uses: Debian's
# `chromium-headless-shell` (about 100 MB, without recommended packages).
#
# The test (bench/tests/report_page_browser.rs) opens a run's index.html in it, takes a
# screenshot and checks that the table and the plots were drawn. Under CI=true the test must run,
# so without root or apt-get the script fails there; elsewhere it says what to install and lets
# the test suite go on, which then skips the test.
#
# Idempotent: when a browser is present, nothing is installed.
# Usage: bash scripts/setup-chromium.sh
set -euo pipefail

say() { printf 'setup-chromium: %s\n' "$*" >&2; }

for b in chromium-headless-shell chromium; do
    if command -v "$b" >/dev/null 2>&1; then
        say "$b is installed"
        exit 0
    fi
done

if [[ "$(id -u)" -ne 0 ]] || ! command -v apt-get >/dev/null 2>&1; then
    say "install Debian's chromium-headless-shell (apt-get install --no-install-recommends chromium-headless-shell)"
    if [[ "${CI:-}" == "true" ]]; then exit 1; fi
    say "the report-page test is skipped without it"
    exit 0
fi

say "installing chromium-headless-shell from Debian's packages"
export DEBIAN_FRONTEND=noninteractive
if ! apt-get install -y --no-install-recommends chromium-headless-shell >/dev/null; then
    apt-get update >/dev/null
    apt-get install -y --no-install-recommends chromium-headless-shell >/dev/null
fi
command -v chromium-headless-shell >/dev/null 2>&1 || { say "chromium-headless-shell did not install"; exit 1; }
say "chromium-headless-shell ready"
