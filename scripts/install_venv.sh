#!/usr/bin/env bash
# Install the pinned wheels into the venv at $1 (created by the Makefile).
# Where requirements.lock was made for this interpreter (its first line), install every
# pinned distribution with --no-deps and its hash, from the URL the lock names where that is
# reachable (no index look-up: that was most of pip's time) and by name elsewhere, in two pip
# processes at once (two cores), without byte-compiling (what is imported compiles on first
# import), then `pip check`; elsewhere resolve requirements.txt as usual.
set -euo pipefail
venv=$1
cd "$(dirname "$0")/.."
py="$venv/bin/python"
here="# python $("$py" -c 'import platform, sys; print("%d.%d" % sys.version_info[:2], platform.machine())')"

# one lock line `name==version --hash=sha256:H  # URL` -> a pip requirement
direct() {
    local pin=${1%%  # *} url=${1##*  # }
    local path=${url#file://}
    if [[ $url == https://* ]] || { [[ $url == file://* ]] && [ -f "$path" ]; }; then
        echo "${pin%%==*} @ $url ${pin#* }"
    else
        echo "$pin"
    fi
}

if [ "$(head -n 1 requirements.lock)" = "$here" ]; then
    pins=$(mktemp -d)
    trap 'rm -rf "$pins"' EXIT
    n=0
    while IFS= read -r line; do
        direct "$line" >> "$pins/$((n++ % 2)).txt"
    done < <(grep -v '^#' requirements.lock)
    install() { "$py" -m pip install -q --no-deps --no-compile --require-hashes -r "$1"; }
    install "$pins/0.txt" & first=$!
    install "$pins/1.txt" & second=$!
    failed=0
    wait "$first" || failed=1
    wait "$second" || failed=1
    [ "$failed" = 0 ]
    "$py" -m pip check
else
    echo "install_venv: requirements.lock is for '$(head -n 1 requirements.lock | cut -c3-)'," \
         "this is '${here:2}': resolving requirements.txt"
    "$py" -m pip install -q -r requirements.txt
fi
