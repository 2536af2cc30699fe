"""Times the Python package's inverse dynamics, for benches/python.sh:
`python_calls.py TAIL id CALLS` one state per call (cycling through 64),
printing the mean ns per call as loop_calls does; `python_calls.py TAIL
batch B` the batch of B states in one call (best of 7), printing states/s."""

import sys
import time

import numpy as np

import quadtail


def states(m, count, seed=1):
    rng = np.random.default_rng(seed)
    n = len(m.coordinates)
    q = m.initial_q() + rng.uniform(-0.05, 0.05, (count, n))
    return q, rng.uniform(-1, 1, (count, n)), rng.uniform(-2, 2, (count, n))


def main():
    tail, fn, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
    m = quadtail.Model(tail)
    if fn == "id":
        xs = list(zip(*states(m, 64)))
        f = m.inverse_dynamics
        for q, qd, qdd in xs:  # warm
            f(q, qd, qdd)
        start = time.perf_counter_ns()
        for i in range(count):
            q, qd, qdd = xs[i % 64]
            f(q, qd, qdd)
        ns = (time.perf_counter_ns() - start) / count
        print(f"{tail} python id: {ns:.1f} ns/call")
    elif fn == "batch":
        q, qd, qdd = states(m, count)
        m.inverse_dynamics(q, qd, qdd)
        best = min(timed(lambda: m.inverse_dynamics(q, qd, qdd)) for _ in range(7))
        print(f"{tail} python batch of {count}: {count / best / 1e6:.2f} M states/s "
              f"({best * 1e9 / count:.1f} ns/state)")
    else:
        sys.exit(f"unknown function `{fn}`: id or batch")


def timed(f):
    start = time.perf_counter()
    f()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
