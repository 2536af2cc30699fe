# Sourced by ab.sh and mca.sh: `loop_calls` of a revision, built in a fresh
# git worktree. Its files are newer than any build in a shared target dir, so
# cargo rebuilds them (it keys a workspace's crates by their paths inside the
# workspace and would take an older build of another checkout for fresh).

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
