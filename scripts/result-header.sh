# Sourced by the scripts that save a result file (urdf-corpus.sh, urdf-speed.sh): prints the
# `commit:` and `cpu:` lines that head it. The commit gets `-dirty` when tracked files outside
# results/ differ from it, since the figures then come from code no commit holds.
result_header() {
    local commit cpu
    commit="$(git rev-parse --short=12 HEAD 2>/dev/null || echo unknown)"
    if [[ -n "$(git status --porcelain --untracked-files=no -- . ':!results' 2>/dev/null)" ]]; then
        commit="${commit}-dirty"
    fi
    cpu="$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo 2>/dev/null | head -n 1)"
    printf 'commit: %s\n' "${commit}"
    printf 'cpu: %s\n' "${cpu:-unknown}"
}
