#!/usr/bin/env bash
# The Python package's cost over Rust, measured at the same time: builds the
# package (release) into a venv and the working tree's `loop_calls`, then
# runs `Model(TAIL).inverse_dynamics` on one state per call from Python side
# by side with the Rust call under it (`loop_calls TAIL engine_id`, the
# generated engine's `Engine::inverse_dynamics`), one per core, swapping
# cores every round, and prints the median difference per call; then the
# throughput of one batch of B states on both cores.
#
# usage: benches/python.sh [pendulum|r3|usrt] [ROUNDS]
#   CALLS (default 300000) calls per run; B (default 100000) the batch;
#   VENV (default target/bench-venv) the venv, made if missing.
set -euo pipefail
usage="usage: benches/python.sh [pendulum|r3|usrt] [ROUNDS]"
tail=${1:-usrt} rounds=${2:-10} calls=${CALLS:-300000} batch=${B:-100000}
case "$tail" in pendulum | r3 | usrt) ;; *) echo "unknown tail \`$tail\`; $usage" >&2; exit 2 ;; esac
case "$rounds" in '' | *[!0-9]* | 0) echo "ROUNDS must be a positive count; $usage" >&2; exit 2 ;; esac
command -v taskset > /dev/null || { echo "python.sh needs taskset (util-linux)" >&2; exit 2; }
[ "$(nproc)" -ge 2 ] || { echo "python.sh needs two cores" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
. "$(dirname "$0")/worktree.sh"
venv=${VENV:-$root/target/bench-venv}
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q "$root/python" numpy
build_loop_calls "$root" "$root/target"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$root/target/release/loop_calls" "$work/bin"
# side_by_side runs `BIN TAIL FN CALLS`
printf '#!/bin/sh\nexec "%s" "%s" "$@"\n' "$venv/bin/python" "$root/benches/python_calls.py" > "$work/py"
chmod +x "$work/py"
: > "$work/id"
for i in $(seq "$rounds"); do
    side_by_side "$work/id" "$i" "$tail" "$work/bin" engine_id "$calls" "$work/py" id "$calls"
done
read -r med lo hi n rust py < <(median_round "$work/id")
awk -v t="$tail" -v m="$med" -v lo="$lo" -v hi="$hi" -v n="$n" -v r="$rust" -v p="$py" 'BEGIN {
    printf "%s ID from Python: %.0f ns against Rust %.0f ns, %.0f ns more per call (median round of %d; Python ÷ Rust %.2f×, quartiles %.2f–%.2f)\n", t, p, r, p - r, n, m, lo, hi }'
"$work/py" "$tail" batch "$batch"
