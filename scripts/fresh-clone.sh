#!/usr/bin/env bash
# What a new user gets from this repository: clones HEAD into a temporary folder, runs README's
# two commands there (`make test`, then `make run`), and records how long each took, how many
# tests passed and whether the main job's Table I row is the published one
# (results/quick/test/half_cheetah_disabled), to the bit. A working tree can hide a missing
# install step; a clone cannot.
#
#   bash scripts/fresh-clone.sh            # record in results/fresh-clone/<vendor>-<isa>.md
#   bash scripts/fresh-clone.sh --no-save  # only print the record
#   bash scripts/fresh-clone.sh --keep     # keep the clone (and its target folder) afterwards
#
# It takes the time of a cold build plus both commands (about half an hour on 2 cores): run it
# alone, since its timings are part of the record. The clone and its target folder are deleted
# when it ends, unless --keep: a full disk once broke the linker here. Exit status 1 when a
# command failed or the table differs from the published one.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$(pwd)"
# shellcheck source=scripts/result-header.sh
source scripts/result-header.sh

save=1
keep=0
for arg in "$@"; do
    case "${arg}" in
        --no-save) save=0 ;;
        --keep) keep=1 ;;
        -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "fresh-clone.sh: unknown argument ${arg} (see --help)" >&2; exit 2 ;;
    esac
done

command -v python3 >/dev/null 2>&1 || { echo "fresh-clone.sh: python3 is needed" >&2; exit 2; }
if [[ -n "$(git status --porcelain --untracked-files=no)" ]]; then
    echo "fresh-clone.sh: note: the clone holds HEAD, not the uncommitted changes of this tree" >&2
fi

work="$(mktemp -d "${TMPDIR:-/tmp}/mac-rl-fresh.XXXXXX")"
cleanup() {
    if [[ "${keep}" = 1 ]]; then
        echo "fresh-clone.sh: clone kept in ${work}/mac-rl" >&2
    else
        rm -rf "${work}"
    fi
}
trap cleanup EXIT

# The clone holds HEAD whatever this tree holds, so its commit is never `-dirty`.
header="$(result_header | sed 's/^\(commit: .*\)-dirty$/\1/')"
git clone --quiet "${repo}" "${work}/mac-rl"
clone="${work}/mac-rl"

# One command in the clone: its wall seconds on stdout, its exit status in ${work}/NAME.rc.
timed() {
    local name="$1" start rc=0
    shift
    echo "fresh-clone.sh: ${name} in ${clone} (log ${work}/${name}.log)" >&2
    start="$(date +%s)"
    (cd "${clone}" && "$@") >"${work}/${name}.log" 2>&1 || rc=$?
    echo "${rc}" >"${work}/${name}.rc"
    echo $(($(date +%s) - start))
}

test_s="$(timed test make test)"
test_rc="$(cat "${work}/test.rc")"
run_s="$(timed run make run)"
run_rc="$(cat "${work}/run.rc")"

kind="$(python3 - <<'EOF'
flags = open("/proc/cpuinfo").read()
vendor = "intel" if "GenuineIntel" in flags else "amd" if "AuthenticAMD" in flags else "other"
print(vendor + "-" + ("avx512f" if " avx512f" in flags else "avx2+fma" if " avx2" in flags else "baseline"))
EOF
)"

record="$(python3 - "${work}" "${clone}/runs/quick/table.json" \
    results/quick/test/half_cheetah_disabled/table.json \
    "${test_s}" "${test_rc}" "${run_s}" "${run_rc}" "${kind}" <<'EOF'
import json, re, sys, datetime
work, fresh_path, published_path, test_s, test_rc, run_s, run_rc, kind = sys.argv[1:]
log = open(f"{work}/test.log", errors="replace").read()
passed = failed = ignored = 0
for m in re.finditer(r"test result: \w+\. (\d+) passed; (\d+) failed; (\d+) ignored", log):
    passed += int(m.group(1)); failed += int(m.group(2)); ignored += int(m.group(3))
print(f"date: {datetime.date.today().isoformat()}")
print(f"kind: {kind}")
print(f"make test: {test_s} s, exit {test_rc}, {passed} passed, {failed} failed, {ignored} ignored")
print(f"make run: {run_s} s, exit {run_rc}")
try:
    fresh = json.load(open(fresh_path))
    published = json.load(open(published_path))
except (OSError, ValueError) as e:
    print(f"table: not compared ({e})")
    sys.exit(0)
want = published["rows"][0]
got = [r for r in fresh["rows"] if r["family"] == want["family"] and r["split"] == want["split"]]
if not got:
    print("table: differs (no row of the published family and split)")
    sys.exit(0)
methods = {m["method"]: m for m in got[0]["methods"]}
diffs = []
for m in want["methods"]:
    f = methods.get(m["method"])
    if f is None:
        diffs.append(f"{m['method']} missing")
    elif f["per_seed"] != m["per_seed"]:
        diffs.append(f"{m['method']} {f['total']:.0f} against {m['total']:.0f}")
if diffs:
    print("table: differs (" + "; ".join(diffs) + ")")
else:
    print("table: identical (every method's per-seed totals equal to the bit)")
print()
print("| method | total | 95 % interval |")
print("|---|---|---|")
for m in got[0]["methods"]:
    i = m["interval"]
    print(f"| {m['method']} | {m['total']:.0f} | [{i['lo']:.0f}, {i['hi']:.0f}] |")
EOF
)"

text="${header}
${record}"
printf '%s\n' "${text}"
if [[ "${save}" = 1 ]]; then
    mkdir -p results/fresh-clone
    printf '%s\n' "${text}" >"results/fresh-clone/${kind}.md"
    echo "fresh-clone.sh: saved results/fresh-clone/${kind}.md (render with: mac-bench docs)" >&2
fi
if [[ "${test_rc}" != 0 || "${run_rc}" != 0 ]] || grep -q '^table: differs' <<<"${record}"; then
    out="${TMPDIR:-/tmp}"
    cp "${work}/test.log" "${out}/fresh-clone-test.log" 2>/dev/null || true
    cp "${work}/run.log" "${out}/fresh-clone-run.log" 2>/dev/null || true
    echo "fresh-clone.sh: a command failed or the table differs; logs in ${out}/fresh-clone-{test,run}.log" >&2
    exit 1
fi
