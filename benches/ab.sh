#!/usr/bin/env bash
# A/B of the generated code between two revisions: builds `loop_calls`
# (benches/src/bin/loop_calls.rs, copied in if a revision predates it) in a
# git worktree of each, then runs the two at the same time, one per core,
# swapping cores every round, and prints the median ratio B/A. Two builds run
# in turns on one core gave 1.047 against themselves on these machines (the
# machine's phases outlast a pair); side by side they give 1.003.
#
# usage: benches/ab.sh REV_A REV_B [id|m|bias|fs] [pendulum|r3|usrt] [ROUNDS]
#   CALLS (default 200000) calls per run; AB_TARGET a target dir to reuse.
set -euo pipefail
usage="usage: benches/ab.sh REV_A REV_B [id|m|bias|fs] [pendulum|r3|usrt] [ROUNDS]"
[ $# -ge 2 ] || { echo "$usage" >&2; exit 2; }
rev_a=$1 rev_b=$2 fn=${3:-id} tail=${4:-usrt} rounds=${5:-40} calls=${CALLS:-200000}
command -v taskset > /dev/null || { echo "ab.sh needs taskset (util-linux)" >&2; exit 2; }
[ "$(nproc)" -ge 2 ] || { echo "ab.sh needs two cores" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
. "$(dirname "$0")/worktree.sh"
work=$(mktemp -d)
target=${AB_TARGET:-$work/target}
cleanup() {
    for x in a b; do remove_worktree "$root" "$work/$x"; done
    rm -rf "$work"
}
trap cleanup EXIT
for x in a b; do
    rev=$([ "$x" = a ] && echo "$rev_a" || echo "$rev_b")
    worktree_loop_calls "$root" "$rev" "$work/$x" "$target"
    cp "$target/release/loop_calls" "$work/bin_$x"
done
: > "$work/ratios"
for i in $(seq "$rounds"); do
    side_by_side "$work/ratios" "$i" "$tail" "$work/bin_a" "$fn" "$calls" "$work/bin_b" "$fn" "$calls"
done
read -r med lo hi n _ < <(median_round "$work/ratios")
printf '%s %s %s/%s: median ratio %.3f (quartiles %.3f–%.3f, %d rounds)\n' "$tail" "$fn" "$rev_b" "$rev_a" "$med" "$lo" "$hi" "$n"
