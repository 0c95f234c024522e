#!/usr/bin/env bash
# Installs what `mac-bench video` needs from Debian's packages, when missing:
#   - headless OpenGL for MuJoCo's renderer: libegl1 (the EGL loader), libegl-mesa0 (Mesa's EGL
#     driver) and libgl1-mesa-dri (its software rasteriser, so no GPU is needed);
#   - ffmpeg, which encodes the frames into an MP4.
# EGL rather than OSMesa: the renderer of mujoco-rs opens its context through EGL itself.
#
# The video test (bench/tests/video.rs) must run under CI=true, so without root or apt-get the
# script fails there; elsewhere it says what to install and lets the test suite go on, which then
# skips the test.
#
# Idempotent: what is present is not installed again.
# Usage: bash scripts/setup-video.sh
set -euo pipefail

say() { printf 'setup-video: %s\n' "$*" >&2; }

missing=()
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done
command -v ffmpeg >/dev/null 2>&1 || missing+=(ffmpeg)

if [[ ${#missing[@]} -eq 0 ]]; then
    say "EGL (Mesa) and ffmpeg are installed"
    exit 0
fi

if [[ "$(id -u)" -ne 0 ]] || ! command -v apt-get >/dev/null 2>&1; then
    say "install Debian's ${missing[*]} (apt-get install --no-install-recommends ${missing[*]})"
    if [[ "${CI:-}" == "true" ]]; then exit 1; fi
    say "the video test is skipped without them"
    exit 0
fi

say "installing ${missing[*]} from Debian's packages"
export DEBIAN_FRONTEND=noninteractive
if ! apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null; then
    apt-get update >/dev/null
    apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null
fi
command -v ffmpeg >/dev/null 2>&1 || { say "ffmpeg did not install"; exit 1; }
say "EGL (Mesa) and ffmpeg ready"
