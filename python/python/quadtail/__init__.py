"""quadtail: the whole-body dynamics of a quadruped with a robotic tail.

``Model("usrt")`` (or ``Model.from_file(path)``) evaluates the dynamics in
q-space, the base in the exact or the paper's kinematics, by the generated
code (default) or the reference model. Every function takes numpy float64
arrays of one state, shape (n,), or of a batch, shape (B, n), which runs in
parallel over the cores with the interpreter released.

``simulate``, ``experiment``, ``reproduce`` and ``sweep`` run as the CLI's
commands of the same names. ``designs(space)`` and ``evaluate(design)`` split
a sweep into pure, picklable units of work for a distributed engine (Ray,
Dask): ``evaluate`` returns the design's row of ``quadtail sweep``'s
results.csv.
"""

import json as _json
import os as _os

from . import _quadtail
from ._quadtail import Model, __version__

__all__ = [
    "Model",
    "simulate",
    "experiment",
    "reproduce",
    "sweep",
    "designs",
    "evaluate",
    "__version__",
]


def simulate(scenario, engine="generated"):
    """Runs a scenario from rest, as ``quadtail simulate``.

    ``scenario`` is a scenario file's path or a dict with the file's keys
    (``{"tail": "pendulum", "duration": 0.5, "sample": 0.01, ...}``; a
    relative ``model`` path is then from the working directory). Returns a
    dict: ``t`` (T,), ``q`` and ``qd`` (T, n), ``u`` (T, inputs), the names
    ``coordinates`` and ``inputs``, and the model, base, engine and step
    counts. A run that stops early raises ValueError saying where and why.
    """
    if isinstance(scenario, dict):
        text = _json.dumps(scenario, allow_nan=False)
        return _quadtail.simulate(json=text, engine=engine)
    return _quadtail.simulate(path=_os.fspath(scenario), engine=engine)


def experiment(
    name,
    angle=None,
    tail=None,
    cable=None,
    modes=("exact",),
    engine="generated",
    integrator="dopri5",
    out=None,
):
    """One experiment of the study (``"e1"`` … ``"e4"``), as ``quadtail
    experiment``: only at ``angle`` (E1, E2; degrees), only with ``tail``
    (``"pendulum"``, ``"r3"``, ``"usrt"``), only E4's USRT runs under
    ``cable`` (``"loose"``, ``"tracking"``, ``"bang-bang"``).

    Returns ``{"runs": {id: run}, "summary": markdown}``; each run is a dict
    of numpy arrays (``t``, ``q``, ``qd``, ``target``, ``tail_com``, ``u``)
    with what it was and whether it completed. With ``out`` the folder is
    written as the CLI writes it (runs/, figures/, summary.md).
    """
    return _quadtail.experiment(
        name,
        angle=angle,
        tail=tail,
        cable=cable,
        modes=list(modes),
        engine=engine,
        integrator=integrator,
        out=None if out is None else _os.fspath(out),
    )


def reproduce(out, modes=("exact", "paper"), engine="generated", integrator="dopri5"):
    """E1–E4 in each base mode, written to the folder ``out`` as ``quadtail
    reproduce`` writes it; returns what ``experiment`` returns."""
    return _quadtail.reproduce(
        _os.fspath(out), modes=list(modes), engine=engine, integrator=integrator
    )


def sweep(space, out, shard=(1, 1), jobs=None):
    """Runs a design-space file's experiment on its designs, as ``quadtail
    sweep``: the share ``shard = (k, n)`` of them (the points whose index is
    k − 1 mod n) on ``jobs`` cores (default all), into the folder ``out``.
    Returns counts (points, computed, skipped, ok, infeasible, failed) and
    the path of results.csv."""
    k, n = shard
    return _quadtail.sweep(_os.fspath(space), _os.fspath(out), shard=(k, n), jobs=jobs)


def designs(space):
    """Every design of a design-space file, in the sweep's order: plain
    dicts (index, id, parameters, the design's model-file text and its
    experiments) that pickle and travel to other machines. A scenario
    experiment's own ``model = "…"`` file is read again where the design
    runs, so it must be there."""
    return [_json.loads(d) for d in _quadtail.designs(_os.fspath(space))]


def evaluate(design):
    """Runs one design of ``designs``: its row of ``quadtail sweep``'s
    results.csv as ``{column: value}``, numbers as floats (None where the
    CSV is empty). Pure: the same design gives the same row anywhere."""
    return _quadtail.evaluate(_json.dumps(design, allow_nan=False))
