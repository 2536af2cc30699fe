"""Runs from Python: simulate, experiment, reproduce, sweep and the
designs/evaluate pair give what the CLI's commands of the same names give,
and bad input raises the CLI's message."""

import csv
import math
import pathlib
import pickle
import subprocess

import numpy as np
import pytest

import quadtail
from test_dynamics import ROOT, cli

SCENARIO = ROOT / "scenarios" / "pendulum-yaw.toml"


def need_cli():
    exe = cli()
    if exe is None:
        pytest.skip("no quadtail binary (set QUADTAIL_CLI)")
    return exe


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_simulate_equals_the_cli_s_trajectory(tmp_path):
    exe = need_cli()
    subprocess.run([exe, "simulate", str(SCENARIO), "--out", str(tmp_path)],
                   check=True, capture_output=True)
    rows = read_csv(tmp_path / "trajectory.csv")
    r = quadtail.simulate(SCENARIO)
    assert r["coordinates"] == list(rows[0].keys())[1:]
    # the CSV prints each number's shortest round-trip digits: exact
    assert np.array_equal(r["t"], [float(x["t"]) for x in rows])
    want = np.array([[float(x[c]) for c in r["coordinates"]] for x in rows])
    assert np.array_equal(r["q"], want)
    n, c, T = len(r["coordinates"]), len(r["inputs"]), len(r["t"])
    assert r["qd"].shape == (T, n) and r["u"].shape == (T, c)
    assert r["engine"] == "generated" and r["steps"] > 0
    # constant inputs: the static legs' torques plus the yaw torque
    assert np.all(r["u"] == r["u"][0]) and r["u"][0, -1] != 0.0


def scenario_dict():
    return {
        "tail": "pendulum",
        "base": "exact",
        "duration": 0.3,
        "sample": 0.005,
        "rtol": 1e-6,
        "atol": 1e-8,
        "tail_initial_deg": [0.0, 0.0],
        "inputs": {"legs": "static", "tail": "static", "tail_add": [0.0, 0.2]},
    }


def test_a_scenario_dict_runs_as_its_file():
    a = quadtail.simulate(scenario_dict())
    b = quadtail.simulate(str(SCENARIO))
    assert np.array_equal(a["q"], b["q"]) and np.array_equal(a["u"], b["u"])
    ref = quadtail.simulate(scenario_dict(), engine="reference")
    assert ref["engine"] == "reference"
    assert np.max(np.abs(ref["q"] - a["q"])) < 1e-9


def test_bad_scenarios_raise():
    d = scenario_dict()
    d["duration"] = -1.0
    with pytest.raises(ValueError, match="duration"):
        quadtail.simulate(d)
    d = scenario_dict()
    d["speed"] = 3.0
    with pytest.raises(ValueError, match="speed"):
        quadtail.simulate(d)
    d = scenario_dict()
    d["duration"] = math.nan
    with pytest.raises(ValueError):
        quadtail.simulate(d)
    with pytest.raises(OSError, match="no-such-file"):
        quadtail.simulate("no-such-file.toml")
    with pytest.raises(ValueError, match="engine"):
        quadtail.simulate(SCENARIO, engine="fast")


def test_experiment_equals_the_cli_s_runs(tmp_path):
    exe = need_cli()
    subprocess.run([exe, "experiment", "e2", "--angle", "40", "--tail", "r3",
                    "--out", str(tmp_path / "cli")], check=True, capture_output=True)
    r = quadtail.experiment("e2", angle=40, tail="r3", out=tmp_path / "py")
    # the R3 tail's runs: the study's R3 and its damped variant
    assert sorted(r["runs"]) == ["e2_r3_40_exact", "e2_r3d_40_exact"]
    for id, run in r["runs"].items():
        assert run["completed"] and run["failure"] is None
        rows = read_csv(tmp_path / "cli" / "runs" / f"{id}.csv")
        assert np.array_equal(run["t"], [float(x["t"]) for x in rows])
        want = np.array([[float(x[c]) for c in run["coordinates"]] for x in rows])
        assert np.array_equal(run["q"], want)
    run = r["runs"]["e2_r3_40_exact"]
    n = len(run["coordinates"])
    assert run["tail"] == "r3" and run["q"].shape == (len(run["t"]), n)
    assert run["target"].shape == (len(run["t"]), n - 6)
    # the folder as the CLI writes it, the summary the same text
    assert (tmp_path / "py" / "runs" / "e2_r3_40_exact.csv").read_text() == \
        (tmp_path / "cli" / "runs" / "e2_r3_40_exact.csv").read_text()
    assert r["summary"] == (tmp_path / "py" / "summary.md").read_text()
    # without out: the same runs, nothing written
    again = quadtail.experiment("e2", angle=40, tail="r3")
    assert np.array_equal(again["runs"]["e2_r3_40_exact"]["q"], run["q"])


def test_experiment_filters_and_errors():
    with pytest.raises(ValueError, match="--angle 40: e3 has no angles"):
        quadtail.experiment("e3", angle=40)
    with pytest.raises(ValueError, match="no run of e2 matches"):
        quadtail.experiment("e2", angle=45)
    with pytest.raises(ValueError, match="experiment"):
        quadtail.experiment("e9")
    with pytest.raises(ValueError, match="cable"):
        quadtail.experiment("e4", cable="slack")
    with pytest.raises(ValueError, match="twice"):
        quadtail.experiment("e1", angle=10, modes=("exact", "exact"))


def test_reproduce_refuses_a_file_as_its_folder(tmp_path):
    f = tmp_path / "not-a-folder"
    f.write_text("mine")
    with pytest.raises(ValueError, match="is a file"):
        quadtail.reproduce(f)
    assert f.read_text() == "mine"
    with pytest.raises(ValueError, match="modes"):
        quadtail.reproduce(tmp_path / "out", modes=("sideways",))


SPACE = """
model = "{model}"

[[parameter]]
path = "tail.length"
values = [0.4, 0.55]

[[parameter]]
path = "tail.mass"
values = [0.8, 1.2]

[experiment]
kind = "e2"
angle_deg = 40.0
duration = 0.3
mode = "exact"
"""


def space_file(tmp_path):
    p = tmp_path / "space.toml"
    p.write_text(SPACE.format(model=(ROOT / "models" / "pendulum.toml").as_posix()))
    return p


def same_row(row, csv_row):
    """A row of evaluate against one of results.csv: text equal, numbers
    equal to the last bit (the CSV has their round-trip digits)."""
    assert list(row) == list(csv_row)
    for k, v in row.items():
        if isinstance(v, float):
            assert v == float(csv_row[k]), k
        elif v is None:
            assert csv_row[k] == "", k
        else:
            assert v == csv_row[k], k


def test_sweep_and_evaluate_equal_the_cli_s_rows(tmp_path):
    exe = need_cli()
    space = space_file(tmp_path)
    subprocess.run([exe, "sweep", str(space), "--out", str(tmp_path / "cli")],
                   check=True, capture_output=True)
    want = {r["id"]: r for r in read_csv(tmp_path / "cli" / "results.csv")}
    assert len(want) == 4 and all(r["status"] == "ok" for r in want.values())

    s = quadtail.sweep(space, tmp_path / "py", shard=(1, 2))
    assert (s["points"], s["in_shard"], s["computed"]) == (4, 2, 2)
    s = quadtail.sweep(space, tmp_path / "py", shard=(2, 2))
    assert s["in_shard"] == 2
    merged = subprocess.run([exe, "sweep-merge", str(tmp_path / "py"), "--out",
                             str(tmp_path / "merged")], capture_output=True, text=True)
    assert merged.returncode == 0, merged.stderr

    designs = quadtail.designs(space)
    assert [d["index"] for d in designs] == [0, 1, 2, 3]
    for d in designs:
        # a design travels as a pickle and comes back the same
        d = pickle.loads(pickle.dumps(d))
        same_row(quadtail.evaluate(d), want[d["id"]])


def test_sweep_and_evaluate_errors(tmp_path):
    space = space_file(tmp_path)
    with pytest.raises(ValueError, match="K/N"):
        quadtail.sweep(space, tmp_path / "out", shard=(3, 2))
    with pytest.raises(ValueError, match="jobs"):
        quadtail.sweep(space, tmp_path / "out", jobs=0)
    with pytest.raises(ValueError):
        quadtail.designs(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="not a design"):
        quadtail.evaluate({"id": "x"})
    # a design whose model text is broken is an infeasible row, not a crash
    d = quadtail.designs(space)[0]
    d["model"] = d["model"].replace("[tail]", "[tial]")
    row = quadtail.evaluate(d)
    assert row["status"] == "infeasible" and row["reason"]


def test_the_dask_example_gives_the_cli_s_rows(tmp_path):
    """examples/dask_sweep.py on a local cluster of two worker processes."""
    exe = need_cli()
    distributed = pytest.importorskip("dask.distributed")
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "dask_sweep", ROOT / "examples" / "dask_sweep.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    space = space_file(tmp_path)
    subprocess.run([exe, "sweep", str(space), "--out", str(tmp_path / "cli")],
                   check=True, capture_output=True)
    want = read_csv(tmp_path / "cli" / "results.csv")
    by_id = {r["id"]: r for r in want}
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                       dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        rows = example.run(space, client)
    assert len(rows) == len(by_id) == 4
    # in the order of the designs
    assert [r["id"] for r in rows] == [d["id"] for d in quadtail.designs(space)]
    for row in rows:
        same_row(row, by_id[row["id"]])
    # and its CSV has the CLI's rows, in the CLI's order (numbers as
    # Python writes them: the same values)
    example.write(rows, tmp_path / "dask.csv")
    got = read_csv(tmp_path / "dask.csv")
    assert [r["id"] for r in got] == [r["id"] for r in want]
    for g, w in zip(got, want):
        assert list(g) == list(w)
        for k in g:
            assert g[k] == w[k] or float(g[k]) == float(w[k]), k


def test_a_tampered_design_is_an_infeasible_row(tmp_path):
    d = quadtail.designs(space_file(tmp_path))[0]
    for experiments in [
        [],
        [[None, {"Run": "e2 pt angle_deg=40 duration=-1 mode=exact"}]],
        [[None, {"Run": "e2 pt angle_deg=nan duration=0.3 mode=exact"}]],
        [[None, {"Run": "e7 pt angle_deg=40 duration=0.3 mode=exact"}]],
    ]:
        row = quadtail.evaluate(dict(d, experiments=experiments))
        assert row["status"] == "infeasible" and row["reason"], experiments
