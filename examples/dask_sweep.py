"""A design sweep on Dask: each design of a space file is one task of
quadtail.evaluate, run wherever the cluster has a worker; the rows are those
of `quadtail sweep`'s results.csv, written as it writes them (sorted by id).

    python examples/dask_sweep.py examples/spaces/pt_tradeoff.toml results.csv
    python examples/dask_sweep.py SPACE OUT.csv --scheduler tcp://host:8786

Without --scheduler it starts a local cluster of one process per core. With
it, it uses a running cluster (`dask scheduler` on one machine, `dask worker
tcp://host:8786` on each of the others, each with `pip install ./python`);
docs/python.md has the steps.
"""

import argparse
import csv
import sys

import quadtail


def run(space, client):
    """The rows of every design of `space`, in the sweep's order, evaluated
    on the cluster of `client`."""
    designs = quadtail.designs(space)
    # one task per design; pure=True: a design's row depends on it alone
    futures = client.map(quadtail.evaluate, designs, pure=True)
    return client.gather(futures)


def write(rows, path):
    """results.csv's form: the columns in order, empty for None, the rows
    sorted by id (numbers as Python writes them: the same values)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(rows[0].keys())
        for r in sorted(rows, key=lambda r: r["id"]):
            w.writerow("" if v is None else repr(v) if isinstance(v, float) else v
                       for v in r.values())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("space", help="the design-space file (TOML) of `quadtail sweep`")
    p.add_argument("out", help="the CSV to write (not overwritten if it exists)")
    p.add_argument("--scheduler", help="a running cluster's scheduler address")
    a = p.parse_args(argv)
    from dask.distributed import Client, LocalCluster

    try:
        open(a.out, "x").close()
    except FileExistsError:
        sys.exit(f"{a.out}: exists; give another file")
    if a.scheduler:
        client = Client(a.scheduler)
    else:
        client = Client(LocalCluster(threads_per_worker=1))
    with client:
        rows = run(a.space, client)
    write(rows, a.out)
    ok = sum(r["status"] == "ok" for r in rows)
    print(f"{len(rows)} designs ({ok} ok) -> {a.out}")


if __name__ == "__main__":
    main()
