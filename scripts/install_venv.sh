#!/usr/bin/env bash
# Install the pinned wheels into the venv at $1 (created by the Makefile).
# Where requirements.lock was made for this interpreter (its first line), install every
# pinned distribution with --no-deps, in two pip processes at once (half the time on two
# cores; no resolution), then `pip check`; elsewhere resolve requirements.txt as usual.
set -euo pipefail
venv=$1
cd "$(dirname "$0")/.."
py="$venv/bin/python"
here="# python $("$py" -c 'import platform, sys; print("%d.%d" % sys.version_info[:2], platform.machine())')"
if [ "$(head -n 1 requirements.lock)" = "$here" ]; then
    pins=$(mktemp -d)
    trap 'rm -rf "$pins"' EXIT
    grep -v '^#' requirements.lock | awk 'NR % 2 == 1' > "$pins/a.txt"
    grep -v '^#' requirements.lock | awk 'NR % 2 == 0' > "$pins/b.txt"
    "$py" -m pip install -q --no-deps -r "$pins/a.txt" & first=$!
    "$py" -m pip install -q --no-deps -r "$pins/b.txt" & second=$!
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
