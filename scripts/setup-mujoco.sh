#!/usr/bin/env bash
# Puts the MuJoCo 3.17.0 shared library where the build expects it: <repo>/.mujoco/lib/.
#
# mujoco-rs 7.0.0 links MuJoCo 3.17.0 dynamically. We take the library from the pinned PyPI wheel
# `mujoco==3.17.0` (the file `mujoco/libmujoco.so.3.17.0` inside it has no Python dependency),
# check the wheel's and the library's sha256 against the values recorded below, and add the
# `libmujoco.so` link the linker looks for. `.cargo/config.toml` points MUJOCO_DYNAMIC_LINK_DIR
# at this folder and sets an rpath, so nothing else needs configuring.
#
# Idempotent: when the library is present with the right checksum, nothing is downloaded.
# Usage: bash scripts/setup-mujoco.sh
set -euo pipefail

VERSION=3.17.0
LIB="libmujoco.so.${VERSION}"
# sha256 of mujoco/libmujoco.so.3.17.0 (identical in the cp311 and cp312 wheels).
LIB_SHA256=23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad
# sha256 of mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl.
WHEEL_SHA256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEST="${ROOT}/.mujoco/lib"

say() { printf 'setup-mujoco: %s\n' "$*" >&2; }
die() {
    say "error: $*"
    exit 1
}

sha256_of() {
    if command -v sha256sum >/dev/null 2>&1; then
        sha256sum "$1" | cut -d' ' -f1
    else
        python3 -c 'import hashlib,sys;print(hashlib.sha256(open(sys.argv[1],"rb").read()).hexdigest())' "$1"
    fi
}

link_and_report() {
    ln -sfn "${LIB}" "${DEST}/libmujoco.so"
    say "MuJoCo ${VERSION} ready in ${DEST}"
}

case "$(uname -s)-$(uname -m)" in
Linux-x86_64) ;;
*) die "only Linux x86_64 is scripted (this is $(uname -s)-$(uname -m)); install MuJoCo ${VERSION} yourself and set MUJOCO_DYNAMIC_LINK_DIR to its lib/ folder" ;;
esac

if [[ -f "${DEST}/${LIB}" ]]; then
    if [[ "$(sha256_of "${DEST}/${LIB}")" == "${LIB_SHA256}" ]]; then
        link_and_report
        exit 0
    fi
    say "${DEST}/${LIB} has the wrong checksum: fetching it again"
    rm -f "${DEST}/${LIB}"
fi

command -v python3 >/dev/null 2>&1 ||
    die "python3 is needed to download the MuJoCo wheel from PyPI; install python3 and pip (Debian/Ubuntu: apt-get install python3 python3-pip) and run this script again"
python3 -m pip --version >/dev/null 2>&1 ||
    die "pip is needed to download the MuJoCo wheel from PyPI; install it (Debian/Ubuntu: apt-get install python3-pip, or python3 -m ensurepip --user) and run this script again"

WORK="$(mktemp -d)"
trap 'rm -rf "${WORK}"' EXIT

# --require-hashes makes pip itself refuse a wheel whose sha256 differs from the recorded one.
printf 'mujoco==%s --hash=sha256:%s\n' "${VERSION}" "${WHEEL_SHA256}" >"${WORK}/requirements.txt"
say "downloading the mujoco==${VERSION} wheel from PyPI"
if ! python3 -m pip download --quiet --disable-pip-version-check --no-deps --only-binary=:all: \
    --python-version 3.11 --platform manylinux_2_28_x86_64 \
    --require-hashes -r "${WORK}/requirements.txt" -d "${WORK}/wheel"; then
    die "downloading mujoco==${VERSION} from PyPI failed (see pip's message above); check the network or proxy (pip honours HTTPS_PROXY and PIP_INDEX_URL) and run this script again"
fi

WHEEL="$(find "${WORK}/wheel" -name "mujoco-${VERSION}-*.whl" | head -n 1)"
[[ -n "${WHEEL}" ]] || die "pip reported success but no mujoco-${VERSION} wheel was saved"
[[ "$(sha256_of "${WHEEL}")" == "${WHEEL_SHA256}" ]] || die "${WHEEL} has an unexpected sha256; refusing to use it"

python3 - "${WHEEL}" "mujoco/${LIB}" "${WORK}/${LIB}" <<'PY' || die "could not extract mujoco/${LIB} from the wheel"
import shutil, sys, zipfile
wheel, member, out = sys.argv[1:]
with zipfile.ZipFile(wheel) as z, z.open(member) as src, open(out, "wb") as dst:
    shutil.copyfileobj(src, dst)
PY
[[ "$(sha256_of "${WORK}/${LIB}")" == "${LIB_SHA256}" ]] || die "the extracted ${LIB} has an unexpected sha256; refusing to use it"

mkdir -p "${DEST}"
chmod 0755 "${WORK}/${LIB}"
mv -f "${WORK}/${LIB}" "${DEST}/${LIB}"
link_and_report
