#!/usr/bin/env bash
# quadtail against Pinocchio (C++), measured at the same time on this
# machine; a peer benchmark, not part of CI. It builds the working tree's
# `loop_calls` and benches/peers/pinocchio/bench.cpp (Pinocchio 4.1 from
# PyPI in a pinned venv under target/, every algorithm compiled into the
# binary with -O3 -march=native), then runs one of each pair side by side,
# one per core, swapping cores every round, and prints per pair the median
# of Pinocchio ÷ quadtail per round:
#   id:rnea           the generated ID against RNEA;
#   m:crba            M against CRBA (upper triangle only, as Pinocchio ≥ 3
#                     fills it);
#   fd:aba            the fixed-size forward dynamics (M, bias, Cholesky)
#                     against ABA;
#   id_derivatives:rnea_derivatives  ∂τ/∂(q, q̇) against
#                     computeRNEADerivatives (which also gives ∂τ/∂a = M);
#   fd_derivatives:aba_derivatives   q̈ and ∂q̈/∂(q, q̇, u) against
#                     computeABADerivatives (which also gives ∂q̈/∂τ = M⁻¹).
# quadtail's ∂τ is the generated fixed-size function, its ∂q̈ the generated
# engine's `forward_dynamics_derivatives` (see loop_calls.rs).
#
# Pinocchio solves the open-tree equivalent: a free-flyer torso, 4 legs × 3
# revolute joints and the tail chain, feet free (nv = 20 for the PT, 30 for
# the USRT). That is a simpler problem than quadtail's closed chain with the
# feet pinned (n = 8 and 18, the legs' constraint solved inside).
#
# usage: benches/peers/pinocchio.sh [pendulum|usrt] [ROUNDS]
#   CALLS (default 200000) Pinocchio calls per run; quadtail makes CALLS
#   times a factor near the speed ratio, so that both runs take about as
#   long. PAIRS (default all five, as above, by quadtail's name: "id m fd
#   id_derivatives fd_derivatives") picks the pairs.
set -euo pipefail
usage="usage: benches/peers/pinocchio.sh [pendulum|usrt] [ROUNDS]"
tail=${1:-usrt} rounds=${2:-40} calls=${CALLS:-200000}
case "$tail" in pendulum | usrt) ;; *) echo "unknown tail \`$tail\`; $usage" >&2; exit 2 ;; esac
case "$rounds" in '' | *[!0-9]* | 0) echo "ROUNDS must be a positive count; $usage" >&2; exit 2 ;; esac
case "$calls" in '' | *[!0-9]* | 0) echo "CALLS must be a positive count; $usage" >&2; exit 2 ;; esac
# the pairs, by quadtail's name (checked before anything is built)
all="id:rnea m:crba fd:aba id_derivatives:rnea_derivatives fd_derivatives:aba_derivatives"
pairs=
for want in ${PAIRS:-id m fd id_derivatives fd_derivatives}; do
    found=
    for p in $all; do [ "${p%%:*}" = "$want" ] && pairs="$pairs $p" found=1; done
    [ -n "$found" ] || { echo "unknown pair \`$want\` in PAIRS (expected some of: id m fd id_derivatives fd_derivatives)" >&2; exit 2; }
done
command -v taskset > /dev/null || { echo "pinocchio.sh needs taskset (util-linux)" >&2; exit 2; }
command -v g++ > /dev/null || { echo "pinocchio.sh needs g++" >&2; exit 2; }
command -v python3 > /dev/null || { echo "pinocchio.sh needs python3 (with venv)" >&2; exit 2; }
[ "$(nproc)" -ge 2 ] || { echo "pinocchio.sh needs two cores" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
. "$(dirname "$0")/../worktree.sh"

# Pinocchio's headers (with Eigen's and Boost's) from its PyPI wheels, pinned;
# the stamp names the pins, so changing them rebuilds the venv.
pins="pin==4.1.0 libpinocchio==4.1.0 cmeel-eigen==3.4.1 cmeel-boost==1.90.0"
venv=$root/target/pinocchio-venv
if [ "$(cat "$venv/pins" 2> /dev/null)" != "$pins" ]; then
    echo "pinocchio.sh: installing $pins into $venv" >&2
    rm -rf "$venv"
    python3 -m venv "$venv"
    # shellcheck disable=SC2086 # one word per pin
    "$venv/bin/pip" install -q --disable-pip-version-check $pins
    echo "$pins" > "$venv/pins"
fi
prefix=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/cmeel.prefix

# Header-only, as CMake's pinocchio::pinocchio_headers target: its Boost.MPL
# limits (the joint variant has 25 types), and no
# PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION, which would declare the
# algorithms `extern template` and take them precompiled from
# libpinocchio_default (bench.cpp refuses to build with it).
src=$root/benches/peers/pinocchio/bench.cpp
bin=$root/target/pinocchio/pin_bench
cxx=(g++ -O3 -march=native -DNDEBUG -std=c++17
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
    -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12
    -isystem "$prefix/include" -isystem "$prefix/include/eigen3")
if [ ! -x "$bin" ] || [ "$src" -nt "$bin" ] || [ "$venv/pins" -nt "$bin" ]; then
    mkdir -p "$(dirname "$bin")"
    echo "pinocchio.sh: compiling (a few minutes): ${cxx[*]} $src -o $bin" >&2
    "${cxx[@]}" "$src" -o "$bin.tmp"
    mv "$bin.tmp" "$bin"
fi

build_loop_calls "$root" "$root/target"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$root/target/release/loop_calls" "$work/quadtail"
cp "$bin" "$work/pinocchio"

# quadtail's calls per run = CALLS × its factor (num/den), near the speed
# ratio
if [ "$tail" = usrt ]; then
    mult="id:10/1 m:5/1 fd:2/1 id_derivatives:1/1 fd_derivatives:1/3"
else
    mult="id:20/1 m:10/1 fd:8/1 id_derivatives:2/1 fd_derivatives:1/1"
fi
our_calls() {
    for x in $mult; do
        f=${x#*:}
        [ "${x%%:*}" = "$1" ] && echo $(((calls * ${f%/*} + ${f#*/} - 1) / ${f#*/}))
    done
}
for p in $pairs; do : > "$work/$p"; done
for i in $(seq "$rounds"); do
    for p in $pairs; do
        side_by_side "$work/$p" "$i" "$tail" "$work/quadtail" "${p%%:*}" "$(our_calls "${p%%:*}")" \
            "$work/pinocchio" "${p#*:}" "$calls"
    done
done
for p in $pairs; do
    case ${p%%:*} in
        id) ours=ID ;;
        m) ours=M ;;
        fd) ours="forward dynamics (fixed-size)" ;;
        id_derivatives) ours="∂τ/∂(q, q̇)" ;;
        *) ours="∂q̈/∂(q, q̇, u)" ;;
    esac
    read -r med lo hi n qt pin < <(median_round "$work/$p")
    printf '%s %s / %s, Pinocchio ÷ quadtail: median %.3f× (quartiles %.3f–%.3f, %d rounds); in the median round %.0f ns against %.0f ns\n' \
        "$tail" "$ours" "${p#*:}" "$med" "$lo" "$hi" "$n" "$qt" "$pin"
done
