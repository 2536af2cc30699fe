# Sourced by ab.sh, mca.sh, peers/pinocchio.sh and ratio.sh: `loop_calls` of a revision, built in
# a fresh git worktree. Its files are newer than any build in a shared target
# dir, so cargo rebuilds them (it keys a workspace's crates by their paths
# inside the workspace and would take an older build of another checkout for
# fresh). And the side-by-side runs of two `loop_calls` that ab.sh and
# ratio.sh time.

# build_loop_calls DIR TARGET: builds DIR's `loop_calls` into TARGET.
build_loop_calls() {
    (cd "$1" && CARGO_TARGET_DIR=$2 cargo build --release -q -p quadtail-benches --bin loop_calls)
}

# worktree_loop_calls ROOT REV DIR TARGET: a worktree of ROOT's REV at DIR,
# with ROOT's loop_calls.rs copied in (for revisions older than it), built.
worktree_loop_calls() {
    git -C "$1" worktree add --detach -q "$3" "$2"
    cp "$1/benches/src/bin/loop_calls.rs" "$3/benches/src/bin/loop_calls.rs"
    build_loop_calls "$3" "$4"
}

# remove_worktree ROOT DIR (for the EXIT trap: quiet if DIR is not one)
remove_worktree() {
    git -C "$1" worktree remove --force "$2" 2> /dev/null || true
}

# side_by_side FILE ROUND TAIL BIN_A FN_A CALLS_A BIN_B FN_B CALLS_B: runs
# `BIN_A TAIL FN_A CALLS_A` and `BIN_B TAIL FN_B CALLS_B` at the same time,
# one per core (which core alternates with ROUND), and appends "B/A A B"
# (B's ns per call over A's, then each) to FILE.
side_by_side() {
    local file=$1 round=$2 tail=$3 out pa pb
    out=$(mktemp -d)
    taskset -c $((round % 2)) "$4" "$tail" "$5" "$6" > "$out/a" &
    pa=$!
    taskset -c $(((round + 1) % 2)) "$7" "$tail" "$8" "$9" > "$out/b" &
    pb=$!
    wait $pa $pb
    paste -d' ' <(grep -o '[0-9.]* ns/call' "$out/a" | cut -d' ' -f1) \
        <(grep -o '[0-9.]* ns/call' "$out/b" | cut -d' ' -f1) \
        | awk '{ printf "%.6f %s %s\n", $2 / $1, $1, $2 }' >> "$file"
    rm -rf "$out"
}

# median_round FILE: of side_by_side's lines, the median ratio, its
# quartiles, the count, and A's and B's ns in the median round.
median_round() {
    sort -g "$1" | awk '{ r[NR] = $1; a[NR] = $2; b[NR] = $3 }
        END { m = int((NR + 1) / 2); print r[m], r[int(NR / 4) + 1], r[int(3 * NR / 4)], NR, a[m], b[m] }'
}
