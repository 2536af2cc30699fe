#!/usr/bin/env bash
# The inverse dynamics' speed-up over the reference, measured at the same
# time: builds the working tree's `loop_calls`, then runs the generated ID
# (twist coordinates, fixed-size arrays) side by side with the reference's,
# one per core, swapping cores every round, and prints the median of
# reference ÷ generated per round, for two references in turn: the reference
# engine (exact base mode, criterion's `reference_exact`) and the model's
# twist-space function on `f64` (the generated one's own function, without
# the base map); then the parametric flavour's ID (the model file's
# parameters a runtime input) ÷ the folded one. Criterion runs its rows minutes apart, and the machine's
# phases move them differently (BENCHMARKS.md, "Method").
#
# usage: benches/ratio.sh [pendulum|r3|usrt] [ROUNDS]
#   CALLS (default 2000000) generated calls per run, a tenth for the reference.
set -euo pipefail
usage="usage: benches/ratio.sh [pendulum|r3|usrt] [ROUNDS]"
tail=${1:-usrt} rounds=${2:-40} calls=${CALLS:-2000000}
case "$tail" in pendulum | r3 | usrt) ;; *) echo "unknown tail \`$tail\`; $usage" >&2; exit 2 ;; esac
case "$rounds" in '' | *[!0-9]* | 0) echo "ROUNDS must be a positive count; $usage" >&2; exit 2 ;; esac
command -v taskset > /dev/null || { echo "ratio.sh needs taskset (util-linux)" >&2; exit 2; }
[ "$(nproc)" -ge 2 ] || { echo "ratio.sh needs two cores" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
. "$(dirname "$0")/worktree.sh"
build_loop_calls "$root" "$root/target"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$root/target/release/loop_calls" "$work/bin"
refs="ref_id ref_twist param_id"
for r in $refs; do : > "$work/$r"; done
for i in $(seq "$rounds"); do
    for r in $refs; do
        n=$([ "$r" = param_id ] && echo "$calls" || echo $((calls / 10)))
        side_by_side "$work/$r" "$i" "$tail" "$work/bin" id "$calls" "$work/bin" "$r" "$n"
    done
done
for r in $refs; do
    case "$r" in
        ref_id) what="the reference engine" ;;
        ref_twist) what="the twist-space reference" ;;
        *) what="the parametric flavour" ;;
    esac
    read -r med lo hi n gen ref < <(median_round "$work/$r")
    printf '%s ID, %s ÷ generated: median %.2f× (quartiles %.2f–%.2f, %d rounds); in the median round %.0f ns against %.0f ns\n' \
        "$tail" "$what" "$med" "$lo" "$hi" "$n" "$gen" "$ref"
done
