#!/usr/bin/env bash
# Rapier against MuJoCo on the same URDF robots of the public corpus (PyPI's
# `example-robot-data==6.0.0`, fetched by scripts/urdf-corpus.sh into robots/corpus/ when
# missing): each robot stepped for a few seconds of uniformly random full-effort controls by
#   - Rapier with `RapierOptions::default()` (0.01 s, 4 solver substeps),
#   - Rapier with `RapierOptions::fast()` (0.01 s, 1 substep with 4 Gauss-Seidel passes),
#   - the same with `fuse_fixed_links` (links on fixed joints merged into their parents),
#   - MuJoCo at its own default step and integrator (0.002 s, Euler), every link a body,
#   - the same with MuJoCo's `fusestatic` (its URDF import's default: fixed links merged), and
#   - MuJoCo at Rapier's step (0.01 s, implicitfast),
# the settings alternated `--repeats` times so that a slow minute of the machine hits all of
# them; round r passes `--seed r-1` to both examples, so the outcome column covers that many
# random-torque rollouts of each setting. The figure compared is simulated seconds per wall
# second (the engines step at different steps).
# Both engines get the same armature (the URDF effort / 1000 rad/s², Rapier's default) and one
# motor per joint with gear = its effort limit. Run it alone on the machine: the figures are
# wall-clock times.
#
# Usage: bash scripts/urdf-speed.sh [--save NAME] [--repeats 3] [--seconds 10] [ROBOT ...]
#   ROBOT: a file name of the corpus (default: a1.urdf laikago.urdf, the quadrupeds whose
#   meshes MuJoCo's compiler reads). With --save the table goes to results/urdf-speed/NAME.md,
#   which `mac-bench docs` renders into backends/rapier/README.md.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SHARE="${ROOT}/robots/corpus/cmeel.prefix/share"
say() { printf 'urdf-speed: %s\n' "$*" >&2; }
die() {
    say "error: $*"
    exit 1
}

save="" repeats=3 seconds=10
robots=()
while [[ $# -gt 0 ]]; do
    case "$1" in
    --save) save="${2:?--save needs a name}"; shift 2 ;;
    --repeats) repeats="${2:?--repeats needs a count}"; shift 2 ;;
    --seconds) seconds="${2:?--seconds needs a value}"; shift 2 ;;
    -h | --help) sed -n '2,20p' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) die "unknown option $1" ;;
    *) robots+=("$1"); shift ;;
    esac
done
[[ "${repeats}" =~ ^[1-9][0-9]*$ ]] || die "--repeats takes a positive count, not ${repeats}"
[[ ${#robots[@]} -gt 0 ]] || robots=(a1.urdf laikago.urdf)

bash "${ROOT}/scripts/urdf-corpus.sh" --fetch-only
cd "${ROOT}"
"${CARGO:-cargo}" build --release -q -p mac-rapier --example urdf_corpus -p mac-mujoco \
    --example urdf_speed
bin="${CARGO_TARGET_DIR:-${ROOT}/target}/release/examples"

# One line per setting: key, label, engine, step, arguments.
settings=(
    "rapier-default|Rapier, defaults (4 substeps)|rapier|0.01|"
    "rapier-fast|Rapier, fast() (1 substep, 4 passes)|rapier|0.01|--fast"
    "rapier-fast-fused|Rapier, fast() and fuse_fixed_links|rapier|0.01|--fast --fuse"
    "mujoco-default|MuJoCo, its default (Euler)|mujoco|0.002|--timestep 0.002 --integrator Euler"
    "mujoco-default-fused|MuJoCo, its default, fused|mujoco|0.002|--timestep 0.002 --integrator Euler --fuse"
    "mujoco-equal|MuJoCo, Rapier's step (implicitfast)|mujoco|0.01|--timestep 0.01 --integrator implicitfast"
)

raw="$(mktemp)"
trap 'rm -f "${raw}"' EXIT
# Lines of `robot <tab> key <tab> outcome <tab> simulated s per wall s`.
run_one() {
    local robot="$1" key="$2" engine="$3" step="$4" args="$5" seed="$6" file base row line
    file="$(find "${SHARE}" -name "${robot}" | sort | head -n 1)"
    [[ -n "${file}" ]] || die "no ${robot} in ${SHARE}"
    if [[ "${engine}" == rapier ]]; then
        # shellcheck disable=SC2086 # the arguments are words
        row="$("${bin}/urdf_corpus" "${SHARE}" --only "${robot}" --seconds "${seconds}" \
            --seed "${seed}" ${args} |
            grep -F "/${robot} |" | head -n 1)" || die "urdf_corpus printed no row for ${robot}"
        # | robot | base | dofs | result | simulated | steps/s | note |
        awk -F'|' -v r="${robot}" -v k="${key}" -v dt="${step}" '{
            gsub(/^ +| +$/, "", $5); gsub(/^ +| +$/, "", $7);
            printf "%s\t%s\t%s\t%.1f\n", r, k, $5, $7 * dt }' <<<"${row}"
    else
        base="$("${bin}/urdf_corpus" "${SHARE}" --only "${robot}" --seconds 0.05 |
            grep -F "/${robot} |" | awk -F'|' '{ gsub(/ /, "", $3); print $3 }')"
        local floating=""
        [[ "${base}" == floating ]] && floating="--floating"
        # shellcheck disable=SC2086
        line="$("${bin}/urdf_speed" "${file}" ${floating} --package-path "${SHARE}" --seconds "${seconds}" \
            --seed "${seed}" ${args})" ||
            die "urdf_speed failed on ${robot}"
        # `…, step 0.002 s: stable, 10.0 s simulated, 38802 steps/s, 77.6 simulated s per wall s`
        sed -E "s|.*, step [0-9.e-]+ s: (.*), [0-9.]+ s simulated, [0-9]+ steps/s, ([0-9.]+) simulated s per wall s$|${robot}\t${key}\t\1\t\2|" <<<"${line}"
    fi
}

for ((r = 1; r <= repeats; r++)); do
    for robot in "${robots[@]}"; do
        for s in "${settings[@]}"; do
            IFS='|' read -r key label engine step args <<<"${s}"
            say "round ${r}/${repeats}: ${robot}, ${label}"
            run_one "${robot}" "${key}" "${engine}" "${step}" "${args}" "$((r - 1))" >>"${raw}"
        done
    done
done

# Per setting: how its rollouts ended, and the median and range of simulated seconds per wall
# second over those that ran the whole time (a diverged run's speed says nothing).
summary() {
    awk -F'\t' -v r="$1" -v k="$2" '$1 == r && $2 == k' "${raw}" | sort -t$'\t' -k4,4n |
        awk -F'\t' -v label="$3" -v step="$4" -v ref="${5:-}" -v want="$6" '
            {
                if ($3 ~ /^diverged|^non-finite/) {
                    diverged++
                    split($3, w, " "); t = w[3] + 0
                    if (diverged == 1 || t > latest) latest = t
                } else {
                    if ($3 == "stable") stable++; else through++
                    v[++n] = $4
                }
            }
            END {
                total = stable + through + diverged
                outcome = sprintf("stable %d of %d", stable, total)
                if (through) outcome = outcome sprintf(", through the floor %d", through)
                if (diverged) outcome = outcome sprintf(", diverged %d (by %.2f s)", diverged, latest)
                if (n == 0) { if (want == "median") print ""; else printf "| %s | %s s | %s | - | - |\n", label, step, outcome; exit }
                m = v[int((n + 1) / 2)]
                if (want == "median") { print m; exit }
                ratio = (ref > 0) ? sprintf("%.2f×", m / ref) : "-"
                printf "| %s | %s s | %s | %.1f (%.1f-%.1f) | %s |\n", label, step, outcome, m, v[1], v[n], ratio
            }'
}

table="$(
    printf '| robot | engine and settings | step | rollouts | simulated s per wall s (median, range) | vs MuJoCo at its default |\n'
    printf '|---|---|---|---|---|---|\n'
    for robot in "${robots[@]}"; do
        ref="$(summary "${robot}" mujoco-default - - "" median)"
        for s in "${settings[@]}"; do
            IFS='|' read -r key label engine step args <<<"${s}"
            printf '| %s ' "${robot}"
            summary "${robot}" "${key}" "${label}" "${step}" "${ref}" row
        done
    done
)"
printf '%s\n' "${table}"

if [[ -n "${save}" ]]; then
    # shellcheck source=scripts/result-header.sh
    source "${ROOT}/scripts/result-header.sh"
    mkdir -p results/urdf-speed
    out="results/urdf-speed/${save}.md"
    {
        result_header
        printf 'repeats: %s\n' "${repeats}"
        printf 'robots: %s\n' "${robots[*]}"
        printf 'seconds: %s\n\n' "${seconds}"
        printf '%s\n' "${table}"
    } >"${out}"
    say "table in ${out}"
fi
