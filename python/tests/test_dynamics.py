"""The dynamics from Python: the values are Rust's (the CLI's JSON and the
reference engine), a batch equals its rows one by one, and bad input raises
the CLI's message instead of crashing or returning NaN."""

import json
import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import quadtail

TAILS = ["pendulum", "r3", "usrt"]
ROOT = pathlib.Path(__file__).resolve().parents[2]


def cli():
    """The quadtail binary: $QUADTAIL_CLI, else the workspace's build."""
    path = os.environ.get("QUADTAIL_CLI")
    if path:
        return path
    for p in [ROOT / "target/debug/quadtail", ROOT / "target/release/quadtail"]:
        if p.exists():
            return str(p)
    return shutil.which("quadtail")


def states(m, count, seed):
    """`count` random states near the initial pose (reachable by the legs)."""
    rng = np.random.default_rng(seed)
    n = len(m.coordinates)
    q = m.initial_q() + rng.uniform(-0.05, 0.05, (count, n))
    return q, rng.uniform(-1, 1, (count, n)), rng.uniform(-2, 2, (count, n))


def cli_json(command, tail, **vectors):
    """`quadtail COMMAND --tail TAIL --name v1,v2,… --json`, parsed (the
    numbers printed with their round-trip digits)."""
    exe = cli()
    if exe is None:
        pytest.skip("no quadtail binary (set QUADTAIL_CLI)")
    args = [exe, command, "--tail", tail, "--json"]
    for k, v in vectors.items():
        args += [f"--{k}", ",".join(repr(float(x)) for x in v)]
    return json.loads(subprocess.run(args, check=True, capture_output=True,
                                     text=True).stdout)


@pytest.mark.parametrize("tail", TAILS)
def test_values_equal_the_cli_s(tail):
    m = quadtail.Model(tail)
    q, qd, qdd = (x[0] for x in states(m, 1, 1))
    doc = cli_json("dynamics", tail, q=q, qd=qd, qdd=qdd)
    assert doc["coordinates"] == m.coordinates and doc["inputs"] == m.inputs
    # the CLI parses the printed digits back: the same state to the last bit
    assert np.array_equal(doc["q"], q)
    for got, want in [
        (m.inverse_dynamics(q, qd, qdd), doc["inverse_dynamics"]),
        (m.mass_matrix(q), doc["mass_matrix"]),
        (m.actuation(q), doc["actuation"]),
    ]:
        want = np.array(want)
        assert got.shape == want.shape and got.dtype == np.float64
        scale = max(1.0, np.abs(want).max())
        assert np.abs(got - want).max() <= 1e-12 * scale


@pytest.mark.parametrize("tail", TAILS)
def test_generated_equals_reference(tail):
    g, r = quadtail.Model(tail), quadtail.Model(tail, engine="reference")
    assert (g.engine, r.engine) == ("generated", "reference")
    q, qd, qdd = states(g, 20, 2)
    for f, args in [
        ("inverse_dynamics", (q, qd, qdd)),
        ("mass_matrix", (q,)),
        ("bias", (q, qd)),
        ("actuation", (q,)),
    ]:
        a, b = getattr(g, f)(*args), getattr(r, f)(*args)
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), f


@pytest.mark.parametrize("tail", TAILS)
def test_a_batch_equals_its_rows(tail):
    m = quadtail.Model(tail)
    q, qd, qdd = states(m, 64, 3)
    u = np.random.default_rng(4).uniform(-1, 1, (64, len(m.inputs)))
    for f, args in [
        ("inverse_dynamics", (q, qd, qdd)),
        ("mass_matrix", (q,)),
        ("bias", (q, qd)),
        ("actuation", (q,)),
        ("forward_dynamics", (q, qd, u)),
        ("statics", (q,)),
    ]:
        batch = getattr(m, f)(*args)
        rows = np.stack([getattr(m, f)(*(a[i] for a in args)) for i in range(64)])
        assert batch.shape == rows.shape and batch.shape[0] == 64, f
        assert np.array_equal(batch, rows), f
    empty = m.inverse_dynamics(q[:0], qd[:0], qdd[:0])
    assert empty.shape == (0, len(m.coordinates))


@pytest.mark.parametrize("tail", TAILS)
def test_forward_dynamics_solves_eq_79(tail):
    m = quadtail.Model(tail)
    q, qd, _ = states(m, 10, 5)
    u = np.random.default_rng(6).uniform(-1, 1, (10, len(m.inputs)))
    qdd = m.forward_dynamics(q, qd, u)
    lhs = np.einsum("bij,bj->bi", m.mass_matrix(q), qdd) + m.bias(q, qd)
    rhs = np.einsum("bij,bj->bi", m.actuation(q), u)
    assert np.abs(lhs - rhs).max() <= 1e-9 * max(1.0, np.abs(rhs).max())


def test_model_metadata():
    m = quadtail.Model("usrt")
    assert m.name == "usrt" and m.base == "exact"
    assert m.coordinates[:6] == ["px", "py", "pz", "phi_x", "phi_y", "phi_z"]
    assert len(m.coordinates) == 18 and len(m.inputs) == 18
    names = [p for p, _ in m.parameters]
    assert "gravity" in names and len(names) == len(set(names))
    assert quadtail.Model("pendulum", base="paper").base == "paper"
    assert "usrt" in repr(m)


def test_from_file_reads_a_model_file(tmp_path):
    text = (ROOT / "models/pendulum.toml").read_text()
    path = tmp_path / "heavy.toml"
    path.write_text(text.replace("gravity = 9.8", "gravity = 19.6"))
    a, b = quadtail.Model("pendulum"), quadtail.Model.from_file(str(path))
    assert dict(b.parameters)["gravity"] == 19.6
    q = a.initial_q()
    z = np.zeros_like(q)
    assert np.allclose(b.bias(q, z), 2 * a.bias(q, z), rtol=1e-12, atol=1e-12)


def test_bad_model_arguments_raise():
    with pytest.raises(ValueError, match="unknown tail `cat`"):
        quadtail.Model("cat")
    with pytest.raises(ValueError, match="base"):
        quadtail.Model("usrt", base="bent")
    with pytest.raises(ValueError, match="engine"):
        quadtail.Model("usrt", engine="fast")
    with pytest.raises(OSError, match="nowhere.toml: cannot read"):
        quadtail.Model.from_file("/nowhere.toml")


def test_a_bad_model_file_names_the_field(tmp_path):
    text = (ROOT / "models/pendulum.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("torso_mass = ", "torso_mass = -", 1))
    with pytest.raises(ValueError, match="bad.toml.*torso_mass"):
        quadtail.Model.from_file(str(path))


def test_bad_arrays_raise_and_nothing_crashes():
    m = quadtail.Model("usrt")
    q = m.initial_q()
    z = np.zeros(18)
    bad = [
        ((q[:3], z, z), "q has 3 numbers per state, the model has 18"),
        ((q, z, np.zeros(17)), "qdd has 17"),
        ((np.ones((2, 2, 18)), z, z), r"shape \[2, 2, 18\]"),
        ((np.tile(q, (4, 1)), z, z), "qd is one state, the arguments before it a batch of 4"),
        ((np.where(np.arange(18) == 4, np.nan, q), z, z), "not finite"),
        ((q, np.full(18, np.inf), z), "not finite"),
        (("abc", z, z), "could not convert"),
    ]
    for args, msg in bad:
        with pytest.raises((ValueError, TypeError), match=msg):
            m.inverse_dynamics(*args)
    # a batch names the state that failed
    qs = np.tile(q, (3, 1))
    qs[2, 0] = np.nan
    with pytest.raises(ValueError, match="state 2 of the batch"):
        m.mass_matrix(qs)
    # a pose the legs cannot reach
    far = q.copy()
    far[2] = 5.0
    with pytest.raises(ValueError, match="cannot reach"):
        m.forward_dynamics(far, z, np.zeros(18))


def test_other_dtypes_and_layouts_give_the_same_numbers():
    m = quadtail.Model("pendulum")
    q = m.initial_q()
    z = np.zeros_like(q)
    want = m.inverse_dynamics(q, z, z)
    wide = np.zeros(2 * len(q))
    wide[::2] = q
    for q2 in [list(q), wide[::2], np.asfortranarray(q)]:
        assert np.array_equal(m.inverse_dynamics(q2, z, z), want)
    # float32 is widened, not refused
    got = m.inverse_dynamics(q.astype(np.float32), z, z)
    assert got.dtype == np.float64 and np.all(np.isfinite(got))
    # a non-contiguous batch (every other row, Fortran order)
    qs = np.asfortranarray(np.tile(q, (6, 1)))[::2]
    assert np.array_equal(m.mass_matrix(qs), np.stack([m.mass_matrix(q)] * 3))


def test_the_readme_example_runs():
    readme = (ROOT / "README.md").read_text()
    code = readme.split("```python\n")[1].split("```")[0]
    scope = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["tau"].shape == (18,) and scope["M"].shape == (10_000, 18, 18)
    assert np.all(np.isfinite(scope["qdd"])) and scope["u"].shape == (18,)


@pytest.mark.parametrize("tail", TAILS)
def test_derivatives_equal_the_cli_s(tail):
    m = quadtail.Model(tail)
    q, qd, qdd = (x[0] for x in states(m, 1, 7))
    u = m.statics(q) + 0.1
    doc = cli_json("derivatives", tail, q=q, qd=qd, qdd=qdd, u=u)
    dq, dqd = m.inverse_dynamics_derivatives(q, qd, qdd)
    qddf, fq, fqd, fu = m.forward_dynamics_derivatives(q, qd, u)
    for got, want in [(dq, doc["dtau_dq"]), (dqd, doc["dtau_dqd"]),
                      (qddf, doc["qdd_forward"]), (fq, doc["dqdd_dq"]),
                      (fqd, doc["dqdd_dqd"]), (fu, doc["dqdd_du"])]:
        want = np.asarray(want)
        assert got.shape == want.shape
        assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, np.max(np.abs(want)))
    # ∂q̈/∂u is M⁻¹ A, and q̈ the forward dynamics itself
    assert np.allclose(m.mass_matrix(q) @ fu, m.actuation(q), atol=1e-9)
    assert np.array_equal(qddf, m.forward_dynamics(q, qd, u))


def test_derivatives_batch_equals_rows():
    m = quadtail.Model("usrt")
    q, qd, qdd = states(m, 5, 8)
    u = np.tile(m.statics(), (5, 1))
    dq, dqd = m.inverse_dynamics_derivatives(q, qd, qdd)
    parts = m.forward_dynamics_derivatives(q, qd, u)
    n = len(m.coordinates)
    assert dq.shape == (5, n, n) and parts[3].shape == (5, n, len(m.inputs))
    for i in range(5):
        one = m.inverse_dynamics_derivatives(q[i], qd[i], qdd[i])
        assert np.array_equal(one[0], dq[i]) and np.array_equal(one[1], dqd[i])
        for a, b in zip(m.forward_dynamics_derivatives(q[i], qd[i], u[i]), parts):
            assert np.array_equal(a, b[i])


@pytest.mark.parametrize("tail", TAILS)
def test_task_space_jacobians_are_the_points_derivatives(tail):
    m = quadtail.Model(tail)
    q, qd, _ = (x[0] for x in states(m, 1, 9))
    pts = m.task_space(q, qd)
    assert list(pts) == ["torso", "torso_rotation", "foot_1", "foot_2", "foot_3",
                         "foot_4", "tail_tip", "tail_com", "com"]
    n, h = len(q), 1e-6
    for name, (x, J, jdqd) in pts.items():
        assert x.shape == (3,) and J.shape == (3, n) and jdqd.shape == (3,)
        if name == "torso_rotation":  # x the angles φ, but J q̇ is ω, not φ̇
            assert np.array_equal(x, q[3:6])
            continue
        # central differences of x along q̇: J q̇ (to the differences' error)
        fwd = m.task_space(q + h * qd)[name][0]
        back = m.task_space(q - h * qd)[name][0]
        assert np.allclose((fwd - back) / (2 * h), J @ qd, atol=1e-6), name
        # and of J q̇ along q̇: J̇ q̇
        jf = m.task_space(q + h * qd)[name][1]
        jb = m.task_space(q - h * qd)[name][1]
        assert np.allclose((jf - jb) / (2 * h) @ qd, jdqd, atol=1e-5), name
    # a batch: every point with a leading axis, each row as alone
    qs, qds, _ = states(m, 3, 10)
    batch = m.task_space(qs, qds)
    for i in range(3):
        one = m.task_space(qs[i], qds[i])
        for name in one:
            for a, b in zip(one[name], batch[name]):
                assert np.array_equal(a, b[i])
    # the torso point is P itself
    assert np.array_equal(pts["torso"][0], q[:3])


def test_derivatives_and_task_space_reject_bad_states():
    m = quadtail.Model("pendulum")
    q = m.initial_q()
    z = np.zeros_like(q)
    bad = q.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="not finite|NaN|finite"):
        m.inverse_dynamics_derivatives(bad, z, z)
    far = q.copy()
    far[2] = 5.0
    with pytest.raises(ValueError, match="reach"):
        m.task_space(far)
    with pytest.raises(ValueError, match="numbers per state"):
        m.forward_dynamics_derivatives(q, z, np.zeros(3))
