"""C code generation: the compiled law against Partition.evaluate, the compiled net against torch.

Every compiled test builds with the system compiler under ``-std=c99 -Wall -Wextra -Werror
-pedantic`` (:data:`empc.cbuild.STRICT_FLAGS`; any diagnostic fails the build) and compares at
10⁵ states drawn uniformly from the feasible set's bounding box enlarged by 20 % (so a fifth to
a half of them lie inside).  Tolerances:

* double: ``|u_C - u| ≤ 1e-12 max(1, |u|)`` and the same -1 / NaN pattern at every state;
* float: the reference is evaluated at the states rounded to float (their rounding is the
  input's, not the code's), and ``|u_C - u| ≤ 1e-5 (1 + Σⱼ |Kᵢⱼ xⱼ|)``: relative to the terms
  of ``K x``, because a steep law's terms cancel (coupled masses has ``|K|`` up to 460 for
  ``|u| ≤ 1``; rounding ``x`` to float alone moves its ``u`` by 4e-5).  The -1 pattern is the
  same at every state farther than 1e-4 from the feasible set's boundary (float rounding
  decides the others, a few in 10⁵).
"""

import re
from pathlib import Path

import numpy as np
import pytest
import torch

import empc
import empc.merging
import learn
from empc.cbuild import compile_c, find_compiler
from learn.models import init_parameters, mlp, set_parameters

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler ($CC, cc, gcc or clang) on this machine")

PROBLEMS = {"double_integrator": 3, "triple_integrator": 5, "coupled_masses": 5}
N_STATES = 100_000


@pytest.fixture(scope="module")
def partitions():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = empc.solve_explicit(getattr(empc.examples, name)(N=PROBLEMS[name]).to_mpqp())
        return cache[name]

    return get


def states(polytope, n=N_STATES, seed=0):
    """Uniform states of the polytope's bounding box enlarged by 20 % about its centre."""
    lb, ub = polytope.bounding_box()
    c, w = (lb + ub) / 2, (ub - lb) / 2
    return np.random.default_rng(seed).uniform(c - 1.2 * w, c + 1.2 * w, size=(n, polytope.dim))


def boundary_distance(polytope, X):
    """Largest unit-row value ``aᵀx - b`` (the distance outside, negative inside), shape (N,)."""
    A, b = empc.codegen.unit_rows(polytope)
    return (X @ A.T - b).max(axis=1)


def check_float(u_c, u_ref, K, X):
    scale = 1 + np.einsum("nij,nj->ni", np.abs(K), np.abs(X))
    assert np.all(np.abs(u_c - u_ref) <= 1e-5 * scale)


@needs_cc
@pytest.mark.parametrize("problem", list(PROBLEMS))
def test_double_matches_evaluate(partitions, problem, tmp_path):
    part = partitions(problem)
    report = part.to_c(tmp_path)
    law = compile_c(report)
    X = states(part.domain)
    u_c, idx = law(X)
    u = part.evaluate(X)
    outside = np.isnan(u[:, 0])
    assert 0.1 < outside.mean() < 0.9
    np.testing.assert_array_equal(idx < 0, outside)
    assert np.all(np.isnan(u_c[outside]))  # u untouched where -1
    assert np.all(np.abs(u_c[~outside] - u[~outside]) <= 1e-12 * np.maximum(1, np.abs(u[~outside])))
    # away from boundaries (random states) the index is the law of the region located
    np.testing.assert_array_equal(idx[~outside], np.asarray(part.law_ids)[part.locate(X[~outside])])
    assert law.table_bytes == report.table_bytes


@needs_cc
@pytest.mark.parametrize("problem", list(PROBLEMS))
def test_float_matches_evaluate(partitions, problem, tmp_path):
    part = partitions(problem)
    report = part.to_c(tmp_path, dtype="float")
    law = compile_c(report)
    X = states(part.domain).astype(np.float32).astype(float)
    u_c, idx = law(X)
    assert u_c.dtype == np.float32
    u, K = part.evaluate_and_jacobian(X)
    outside = np.isnan(u[:, 0])
    clear = np.abs(boundary_distance(part.domain, X)) > 1e-4
    assert clear.mean() > 0.999
    np.testing.assert_array_equal((idx < 0)[clear], outside[clear])
    both = ~outside & (idx >= 0)
    check_float(u_c[both], u[both], K[both], X[both])
    assert law.table_bytes == report.table_bytes


@needs_cc
@pytest.mark.parametrize("problem", ["double_integrator", "triple_integrator"])
def test_boundary_states(partitions, problem, tmp_path):
    """Region vertices (on several regions and on the feasible set's boundary) and midpoints of
    vertex pairs (on facets and inside): u agrees to rounding, the index is one of the laws of
    the regions the state touches (a tie between laws is broken by the tree's side of its
    hyperplanes, not by Partition.locate's most-inside rule)."""
    part = partitions(problem)
    V = [r.polytope.vertices() for r in part.regions]
    X = np.vstack(V + [(v + np.roll(v, 1, axis=0)) / 2 for v in V])
    u_c, idx = compile_c(part.to_c(tmp_path))(X)
    u = part.evaluate(X)
    assert not np.isnan(u).any()
    assert np.all(idx >= 0)
    np.testing.assert_allclose(u_c, u, rtol=0, atol=1e-9)
    touching = np.stack([r.polytope.contains(X, tol=1e-7) for r in part.regions], axis=1)
    laws = np.asarray(part.law_ids)
    assert all(idx[n] in set(laws[touching[n]]) for n in range(len(X)))


@needs_cc
def test_incomplete_partition_tests_regions(tmp_path):
    """A search stopped by its region limit has no feasible set: every leaf tests its regions,
    and states in no found region give -1, as NaN from Partition.evaluate."""
    part = empc.solve_explicit(empc.examples.triple_integrator(N=5).to_mpqp(), max_regions=40)
    assert part.status is empc.EnumerationStatus.REGION_LIMIT and part.feasible_set is None
    report = part.to_c(tmp_path)
    assert "_region(" in report.source.read_text()
    for dtype in ("double", "float"):
        X = states(empc.examples.triple_integrator().X, seed=1)
        u_c, idx = compile_c(part.to_c(tmp_path / dtype, dtype=dtype))(X)
        u = part.evaluate(X)
        outside = np.isnan(u[:, 0])
        assert 0.5 < outside.mean() < 0.99
        if dtype == "double":
            np.testing.assert_array_equal(idx < 0, outside)
            np.testing.assert_allclose(u_c[~outside], u[~outside], rtol=0, atol=1e-12)
        else:
            assert np.mean((idx < 0) != outside) < 1e-3  # float rounding decides states on a boundary
            both = ~outside & (idx >= 0)
            X32 = X.astype(np.float32).astype(float)
            check_float(u_c[both], part.evaluate(X32[both]), part.jacobian(X32[both]), X32[both])


@needs_cc
def test_non_finite_states_give_minus_one(partitions, tmp_path):
    part = partitions("double_integrator")
    law = compile_c(part.to_c(tmp_path))
    X = np.array([[np.nan, 0.0], [0.0, np.inf], [-np.inf, 0.0], [0.0, 0.0]])
    u_c, idx = law(X)
    np.testing.assert_array_equal(idx[:3], -1)
    assert np.isnan(u_c[:3]).all() and idx[3] >= 0


@needs_cc
@pytest.mark.parametrize("dtype", ["double", "float"])
def test_clip_keeps_u_in_the_input_bounds(partitions, dtype, tmp_path):
    """clip=True clamps to U (|u| ≤ 1); without it, the saturated laws of the triple integrator
    (gains of 1e-16, not 0) leave u up to 2e-15 above 1 in double."""
    part = partitions("triple_integrator")
    X = states(part.domain)
    clipped, _ = compile_c(part.to_c(tmp_path / "c", dtype=dtype))(X)
    raw, _ = compile_c(part.to_c(tmp_path / "r", dtype=dtype, clip=False))(X)
    assert np.nanmax(np.abs(clipped)) <= 1.0
    if dtype == "double":
        assert np.nanmax(np.abs(raw)) > 1.0
    np.testing.assert_allclose(clipped, raw, rtol=0, atol=1e-12 if dtype == "double" else 1e-6)


def test_report_counts(partitions, tmp_path):
    part = partitions("double_integrator")
    report = part.to_c(tmp_path)
    m = part.domain.n_constraints
    # every leaf decides a law: the worst case is the feasible set, the deepest path, the law
    assert report.multiply_adds == (m + report.depth + part.nu) * part.nx
    assert 0 < report.depth <= part.locator("tree").depth
    assert report.n_laws == part.n_laws and report.n_hyperplanes <= report.n_nodes
    source = report.source.read_text()
    assert re.findall(r"#include [<\"](.*)[>\"]", source) == ["empc_law.h"]
    assert re.findall(r"#include [<\"](.*)[>\"]", report.header.read_text()) == ["stddef.h"]
    assert "malloc" not in source and "static const" in source
    assert report.header == Path(tmp_path) / "empc_law.h"


def one_region_partition():
    """u* = -x₁ on [-1, 1]²: one region, the tree a single leaf; rows labelled ROW."""
    mpqp = empc.MPQP(np.eye(1), [[1.0, 0.0]], [[1.0], [-1.0]], [10.0, 10.0], np.zeros((2, 2)),
                     domain=empc.Polytope.from_box([-1, -1], [1, 1]))
    return empc.solve_explicit(mpqp)


@needs_cc
def test_one_region_without_tree(tmp_path):
    part = one_region_partition()
    assert len(part.regions) == 1
    report = part.to_c(tmp_path, clip=False)
    assert report.n_nodes == 0 and report.depth == 0
    X = states(part.domain, n=1000)
    u_c, idx = compile_c(report)(X)
    np.testing.assert_array_equal(idx < 0, np.isnan(part.evaluate(X)[:, 0]))
    np.testing.assert_allclose(u_c[idx >= 0, 0], -X[idx >= 0, 0], rtol=0, atol=1e-15)


def test_clip_needs_input_bounds(tmp_path):
    with pytest.raises(empc.CodegenError, match="INPUT"):
        one_region_partition().to_c(tmp_path)


def test_input_bounds_of_a_box_and_refusal_of_a_polytope(tmp_path):
    lo, hi = empc.merging.input_bounds(empc.examples.double_integrator().mpqp)
    np.testing.assert_array_equal(lo, [-2.0])
    np.testing.assert_array_equal(hi, [2.0])
    U = empc.Polytope(np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1]], dtype=float), np.array([1, 1, 1, 1, 1.5]))
    mpc = empc.LinearMPC(np.eye(2), np.eye(2), np.eye(2), np.eye(2), N=1,
                         X=empc.Polytope.from_box([-5, -5], [5, 5]), U=U)
    with pytest.raises(empc.CodegenError, match="row 4 does not bound one input"):
        empc.solve_explicit(mpc.mpqp).to_c(tmp_path)


@pytest.mark.parametrize("kwargs, error", [
    (dict(name="1law"), empc.InvalidValueError), (dict(name="int"), empc.InvalidValueError),
    (dict(name=3), empc.ArgumentError), (dict(dtype="single"), empc.InvalidValueError),
    (dict(clip="yes"), empc.ArgumentError), (dict(tol=-1.0), empc.InvalidValueError),
])
def test_argument_errors(partitions, tmp_path, kwargs, error):
    with pytest.raises(error):
        partitions("double_integrator").to_c(tmp_path, **kwargs)


def test_empty_partition_is_refused(partitions, tmp_path):
    part = partitions("double_integrator")
    empty = empc.Partition((), part.mpqp, status=empc.EnumerationStatus.REGION_LIMIT)
    with pytest.raises(empc.CodegenError, match="no region"):
        empty.to_c(tmp_path)


# --- the net ---------------------------------------------------------------------------------

def random_net(nx, nu, hidden, seed):
    net = mlp(nx, nu, hidden)
    return set_parameters(net, init_parameters(nx, nu, hidden, np.random.default_rng(seed)))


def torch_eval(net, X):
    with torch.no_grad():
        return net(torch.tensor(X)).numpy()


@needs_cc
@pytest.mark.parametrize("dtype", ["double", "float"])
def test_net_matches_torch(di_partition, dtype, tmp_path):
    """2-16-16-1 on the feasible set of the paper's problem, clipped to its output's deciles."""
    _, part = di_partition
    net = random_net(2, 1, (16, 16), seed=0)
    X = states(part.domain)
    if dtype == "float":
        X = X.astype(np.float32).astype(float)
    y = torch_eval(net, X)
    bounds = (np.quantile(y, 0.1, axis=0), np.quantile(y, 0.9, axis=0))
    report = learn.to_c(net, tmp_path, dtype=dtype, domain=part.domain, bounds=bounds)
    assert report.depth == 3 and report.multiply_adds == 2 * 16 + 16 * 16 + 16 + part.domain.n_constraints * 2
    law = compile_c(report)
    u_c, idx = law(X)
    ref = np.clip(y, *bounds)
    inside = part.domain.contains(X, tol=1e-9)
    clear = np.abs(boundary_distance(part.domain, X)) > 1e-4
    np.testing.assert_array_equal((idx == 0)[clear], inside[clear])
    assert set(np.unique(idx)) == {-1, 0}
    ok = idx == 0
    assert 0.1 < np.mean(ref[ok] != y[ok]) < 0.5  # the clamps are active
    tol = 1e-12 if dtype == "double" else 1e-5
    assert np.all(np.abs(u_c[ok] - ref[ok]) <= tol * np.maximum(1, np.abs(ref[ok])))
    assert np.isnan(u_c[~ok]).all() and law.table_bytes == report.table_bytes


@needs_cc
def test_net_without_domain(tmp_path):
    net = random_net(4, 2, (8, 8), seed=1)
    X = np.random.default_rng(2).normal(size=(N_STATES, 4)) * 3
    X[:5] = np.nan
    u_c, idx = compile_c(learn.to_c(net, tmp_path, name="net4"))(X)
    np.testing.assert_array_equal(idx[:5], -1)
    assert np.all(idx[5:] == 0)
    y = torch_eval(net, X[5:])
    assert np.all(np.abs(u_c[5:] - y) <= 1e-12 * np.maximum(1, np.abs(y)))


def test_net_argument_errors(tmp_path):
    net = random_net(2, 1, (4,), seed=0)
    with pytest.raises(empc.InvalidValueError, match="bounds"):
        learn.to_c(net, tmp_path, bounds=([1.0], [0.0]))
    with pytest.raises(empc.DimensionError, match="domain"):
        learn.to_c(net, tmp_path, domain=empc.Polytope.from_box([-1, -1, -1], [1, 1, 1]))
    with pytest.raises(empc.ArgumentError, match="Linear"):
        learn.to_c(torch.nn.Sequential(torch.nn.Linear(2, 3), torch.nn.ReLU()), tmp_path)


@needs_cc
def test_readme_section_runs(tmp_path, monkeypatch):
    text = (Path(__file__).parent.parent / "README.md").read_text()
    code = re.search(r"## Deploying to C\n\n```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(code, "README C section", "exec"), scope)
    assert (scope["report"].table_bytes, scope["report"].depth, scope["report"].multiply_adds) == (404, 4, 30)
    np.testing.assert_array_equal(scope["law"], [4, -1])
    assert (tmp_path / "build" / "di_net.c").exists()


@needs_cc
def test_a_clipped_partition_is_exported_clipped(partitions, tmp_path):
    # its laws are exact only clipped: C code without the clip would be wrong in the regions
    # that clipped() absorbed
    part = partitions("double_integrator").clipped()
    with pytest.raises(empc.CodegenError, match="exact only clipped"):
        part.to_c(tmp_path, clip=False)
    law = compile_c(part.to_c(tmp_path, name="clipped_law"))
    X = states(part.domain)
    u_c, idx = law(X)
    u = part.evaluate(X)
    inside = ~np.isnan(u[:, 0])
    np.testing.assert_array_equal(idx >= 0, inside)
    assert np.all(np.abs(u_c[inside] - u[inside]) <= 1e-12)
