#!/usr/bin/env bash
# A static cycle estimate of the generated kernels: builds `loop_calls` (of
# the working tree, or of REV in a git worktree as ab.sh does), disassembles
# each `<fn>_avx2_kernel` of one tail and runs LLVM's machine-code analyzer
# on it with the Sapphire Rapids model (these machines' cores). It prints,
# per function, the instructions and stack operands, the cycles of one call
# and per call of ten in a row, the ports-only bound, and the ports under
# the most pressure. Deterministic where timings are not, but a model: it
# knows ports and latencies, not the memory system (BENCHMARKS.md's history in git,
# has how often it agreed with `ab.sh`).
#
# usage: benches/mca.sh [REV] [pendulum|r3|usrt]
#   needs llvm-mca of LLVM 17 or later (Debian: apt-get install llvm-19) and
#   objdump; MCA (default: llvm-mca-19, then llvm-mca) picks the binary;
#   AB_TARGET a target dir to reuse for REV's builds.
set -euo pipefail
usage="usage: benches/mca.sh [REV] [pendulum|r3|usrt]"
rev=${1:-} tail=${2:-usrt}
case "$tail" in pendulum | r3 | usrt) ;; *) echo "unknown tail \`$tail\`; $usage" >&2; exit 2 ;; esac
mca=${MCA:-$(command -v llvm-mca-19 || command -v /usr/lib/llvm-19/bin/llvm-mca || command -v llvm-mca || true)}
[ -n "$mca" ] || { echo "mca.sh needs llvm-mca (apt-get install llvm-19)" >&2; exit 2; }
command -v "$mca" > /dev/null || { echo "llvm-mca \`$mca\` not found" >&2; exit 2; }
echo nop | "$mca" -mcpu=sapphirerapids -iterations=1 2>&1 | grep -q '^Total Cycles' \
    || { echo "$mca does not know sapphirerapids (LLVM 17 or later has its model)" >&2; exit 2; }
command -v objdump > /dev/null || { echo "mca.sh needs objdump (binutils)" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
. "$(dirname "$0")/worktree.sh"
work=$(mktemp -d)
cleanup() {
    remove_worktree "$root" "$work/src"
    rm -rf "$work"
}
trap cleanup EXIT
if [ -n "$rev" ]; then
    target=${AB_TARGET:-$work/src/target}
    worktree_loop_calls "$root" "$rev" "$work/src" "$target"
else
    # the working tree in its own target dir (a shared one may hold another
    # checkout's newer build, worktree.sh)
    target=$root/target
    build_loop_calls "$root" "$target"
fi
bin=$target/release/loop_calls
for f in inverse_dynamics mass_matrix bias; do
    # the kernel's instructions, without the padding and the unreachable tail
    objdump -d --no-show-raw-insn "$bin" \
        | awk -v s="quadtail_generated.*${tail}.*${f}_avx2_kernel" '
            $0 ~ "^[0-9a-f]+ <.*" s { p = 1; next } /^[0-9a-f]+ <.*>:/ { p = 0 } p' \
        | cut -f2- | sed 's/#.*//' | grep -v -E '^\s*$|^(int3|ret|jmp|ud2)' > "$work/$f.s" || true
    n=$(wc -l < "$work/$f.s")
    [ "$n" -gt 0 ] || { echo "$tail $f: no ${f}_avx2_kernel in $bin" >&2; exit 1; }
    one=$("$mca" -mcpu=sapphirerapids -iterations=1 -bottleneck-analysis "$work/$f.s" 2>&1)
    ten=$("$mca" -mcpu=sapphirerapids -iterations=10 "$work/$f.s" 2>&1)
    c1=$(awk '/^Total Cycles/ { print $3 }' <<< "$one")
    c10=$(awk '/^Total Cycles/ { printf "%.0f", $3 / 10 }' <<< "$ten")
    bound=$(awk '/^Block RThroughput/ { print $3 }' <<< "$one")
    ports=$(grep -E '^\s+- SPRPort[0-9]+\s+\[' <<< "$one" | sort -t'[' -k2 -rn | head -3 \
        | awk '{ gsub(/SPRPort/, "p"); printf "%s%s %s", (NR > 1 ? ", " : ""), $2, $4 }')
    printf '%s %s: %d instructions, %d stack operands; %s cycles (one call), %s per call of ten, ports alone %s; stalled most on %s\n' \
        "$tail" "$f" "$n" "$(grep -c '(%rsp)' "$work/$f.s")" "$c1" "$c10" "$bound" "$ports"
done
