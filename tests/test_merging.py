"""Fewer regions, same law (issue 15, item 4): Partition.merged() and Partition.clipped().

Known answer: MPT3's double integrator, 31 regions merged into 23.  Cross-checks: the reduced
partitions evaluate as the original at 10⁵ states (inside and outside the feasible set), and
the clipped one as the online QP in the regions it dropped.  Invariants: every merged region is
the union of the original regions it holds (its volume is their sum), of one law.
"""

import pickle

import numpy as np
import pytest

import empc
from _helpers import rewrite_npz, set_entry
from empc import merging
from empc.merging import _convex_union, _Piece

SAMPLES = 100_000


def _mpt3_double_integrator():
    """MPT3's double integrator (as ``tests/test_mpc.py``), LQR terminal penalty and set."""
    A, B = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[1.0], [0.5]])
    return empc.LinearMPC(A, B, np.eye(2), np.eye(1), 8, empc.Polytope.from_box([-5, -5], [5, 5]),
                          empc.Polytope.from_box([-1], [1]), QN="lqr", terminal_set="lqr")


PROBLEMS = {
    "mpt3 double integrator": _mpt3_double_integrator,
    "paper double integrator": lambda: empc.examples.double_integrator(),
    "triple integrator N=5": lambda: empc.examples.triple_integrator(N=5),
    "random 2-D, 2 inputs": lambda: empc.examples.random_mpc(7, nx=2),
    "random 3-D, 2 inputs": lambda: empc.examples.random_mpc(0, nx=3),
    "coupled masses N=5": lambda: empc.examples.coupled_masses(N=5),
}
REDUCTIONS = {
    "merged": lambda p: p.merged(),
    "clipped": lambda p: p.clipped(),
    "merged, then clipped": lambda p: p.merged().clipped(),
}


@pytest.fixture(scope="module")
def solved():
    cache = {}

    def get(name):
        if name not in cache:
            mpc = PROBLEMS[name]()
            part = empc.solve_explicit(mpc.to_mpqp())
            cache[name] = mpc, part, {k: f(part) for k, f in REDUCTIONS.items()}
        return cache[name]

    return get


def _around(part, n, rng, margin=0.1):
    """``n`` uniform states in the domain's bounding box widened by ``margin`` of each side."""
    lb, ub = part.domain.bounding_box()
    return rng.uniform(lb - margin * (ub - lb), ub + margin * (ub - lb), size=(n, part.nx))


def _members(part, reduced):
    """For each reduced region, the original regions whose Chebyshev centre lies in it."""
    idx = reduced.locate(np.array([r.interior_point for r in part.regions]), method="scan")
    assert np.all(idx >= 0)
    return [np.flatnonzero(idx == j) for j in range(len(reduced.regions))]


# ----------------------------------------------------------------------------- known answer
def test_mpt3_double_integrator_merges_31_regions_into_23(solved):
    _, part, reduced = solved("mpt3 double integrator")
    assert len(part.regions) == 31 and part.n_laws == 15
    merged = reduced["merged"]
    assert len(merged.regions) == 23  # MPT3's simplify: 31 -> 23
    assert merged.n_laws == 15 and merged.kind is empc.PartitionKind.INPUT_LAW
    assert merged.status is part.status and merged.feasible_set is part.feasible_set


# ----------------------------------------------------------------------------- same law
@pytest.mark.parametrize("reduction", REDUCTIONS)
@pytest.mark.parametrize("problem", PROBLEMS)
def test_a_reduced_partition_evaluates_as_the_original(solved, problem, reduction):
    _, part, reduced = solved(problem)
    red = reduced[reduction]
    assert len(red.regions) <= len(part.regions)
    X = _around(part, SAMPLES, np.random.default_rng(0))
    u, K = part.evaluate_and_jacobian(X)
    for method in ("auto", "scan"):
        u_red, K_red = red.evaluate_and_jacobian(X, method=method)
        np.testing.assert_array_equal(np.isnan(u_red[:, 0]), np.isnan(u[:, 0]))  # the same states outside
        np.testing.assert_allclose(u_red, u, rtol=0, atol=1e-9)
        np.testing.assert_allclose(K_red, K, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(red.locate(X) < 0, part.locate(X) < 0)


def test_the_reductions_make_fewer_regions(solved):
    counts = {name: (len(solved(name)[1].regions), {k: len(v.regions) for k, v in solved(name)[2].items()})
              for name in ("paper double integrator", "triple integrator N=5", "random 3-D, 2 inputs")}
    assert counts["paper double integrator"] == (9, {"merged": 7, "clipped": 5, "merged, then clipped": 5})
    for before, after in counts.values():
        assert after["clipped"] <= after["merged"] < before


@pytest.mark.parametrize("reduction", REDUCTIONS)
@pytest.mark.parametrize("problem", ["mpt3 double integrator", "triple integrator N=5", "random 3-D, 2 inputs"])
def test_every_reduced_region_is_the_union_of_its_members(solved, problem, reduction):
    _, part, reduced = solved(problem)
    red = reduced[reduction]
    members = _members(part, red)
    assert sum(len(m) for m in members) == len(part.regions)
    for region, own in zip(red.regions, members):
        volume = region.polytope.volume()
        assert volume == pytest.approx(sum(part.regions[i].polytope.volume() for i in own), rel=1e-9)
        if reduction == "merged":
            assert len(np.unique(part.law_ids[own])) == 1


def test_a_union_is_merged_only_when_convex():
    def square(lo, hi, members):
        box = empc.Polytope.from_box(lo, hi)
        return _Piece(box.A, box.b, [((empc.FacetKind.DOMAIN, i),) for i in range(4)], box.vertices(), members, 0)

    left = square([0, 0], [1, 1], [0])
    union = _convex_union(left, square([1, 0], [2, 1], [1]), 0, 1e-9)
    assert union is not None and sorted(union.members) == [0, 1]
    assert empc.Polytope(union.A, union.b).equals(empc.Polytope.from_box([0, 0], [2, 1]))
    assert _convex_union(left, square([1, 0], [2, 2], [1]), 0, 1e-9) is None  # an L: not convex
    assert _convex_union(left, square([1, 0], [2, 1 + 1e-6], [1]), 0, 1e-9) is None  # a step of 1e-6


# ----------------------------------------------------------------------------- clipping
@pytest.mark.parametrize("problem", ["paper double integrator", "random 2-D, 2 inputs", "random 3-D, 2 inputs"])
def test_clipping_is_exact_in_the_regions_it_dropped(solved, problem):
    mpc, part, reduced = solved(problem)
    clipped = reduced["clipped"]
    lb, ub = clipped.input_bounds
    np.testing.assert_array_equal(lb, -mpc.U.b[mpc.nu:])  # U is the box |u_i| <= b_i
    np.testing.assert_array_equal(ub, mpc.U.b[:mpc.nu])
    # an original region is dropped when the region now holding it has another law (clipped)
    holder = clipped.locate(np.array([r.interior_point for r in part.regions]), method="scan")
    dropped = [i for i, j in enumerate(holder)
               if not np.allclose(np.c_[part.regions[i].K, part.regions[i].k], np.c_[clipped.regions[j].K,
                                                                                   clipped.regions[j].k])]
    assert dropped
    rng = np.random.default_rng(1)
    for i in dropped:
        region = part.regions[i]
        V = region.polytope.vertices()
        X = rng.uniform(V.min(axis=0), V.max(axis=0), size=(4000, part.nx))
        X = X[region.polytope.contains(X, tol=0.0)]
        u = clipped.evaluate(X)
        np.testing.assert_allclose(u, X @ region.K.T + region.k, rtol=0, atol=1e-9)
        saturated = np.all(np.abs(region.K) <= 1e-12, axis=1)
        assert saturated.any()  # only saturated regions are dropped
        assert np.all(np.abs(clipped.jacobian(X)[:, saturated]) <= 1e-12)
        for x in X[:5]:  # and against the online QP
            np.testing.assert_allclose(clipped.evaluate(x)[0], mpc.mpqp.solve_at(x).u, atol=1e-7)


def test_clipping_takes_the_whole_feasible_set_of_a_long_horizon_into_one_region():
    # double integrator N=10: 5 regions, the two saturated ones recovered by the unsaturated law
    part = empc.solve_explicit(empc.examples.double_integrator(N=10).to_mpqp())
    assert (len(part.regions), part.n_laws) == (5, 3)
    clipped = part.clipped()
    assert len(clipped.regions) == 1 and clipped.regions[0].polytope.equals(part.domain)


def test_clipping_needs_a_box_of_inputs():
    q = empc.examples.double_integrator().to_mpqp()
    direct = empc.MPQP(q.H, q.F, q.G, q.w, q.S, domain=q.domain, nu=q.nu)  # its rows are labelled ROW
    with pytest.raises(empc.InvalidValueError, match="no rows labelled"):
        merging.input_bounds(direct)
    A, B = np.eye(2), np.eye(2)
    U = empc.Polytope(np.array([[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]), np.array([1.0, 1.0, 1.0]))  # a triangle
    coupled = empc.LinearMPC(A, B, np.eye(2), np.eye(2), 2, empc.Polytope.from_box([-3, -3], [3, 3]), U)
    with pytest.raises(empc.InvalidValueError, match="box U"):
        empc.solve_explicit(coupled.to_mpqp()).clipped()


# ----------------------------------------------------------------------------- what is kept
def test_a_reduced_partition_holds_the_input_law_only(solved):
    _, part, reduced = solved("mpt3 double integrator")
    for red in reduced.values():
        for r in red.regions:
            assert r.active_set == () and r.L.shape == (0, part.nx) and r.l.shape == (0,)
            assert np.isnan(r.P).all() and np.isnan(r.q).all() and np.isnan(r.r)
            assert np.isnan(r.Z[part.nu:]).all() and np.isfinite(r.K).all() and not r.degenerate
            assert np.all(r.polytope.b - r.polytope.A @ r.interior_point >= 0.99 * r.radius)
        with pytest.raises(empc.InvalidValueError, match="input law only"):
            red.value(np.zeros((1, 2)))
        report = red.verify(n=300)
        assert report.ok and np.isnan(report.max_error_lambda) and report.max_error_u < 1e-9
    assert reduced["merged"].input_bounds is None
    with pytest.raises(empc.ArgumentError, match="input_bounds"):
        empc.Partition(part.regions, part.mpqp, kind=empc.PartitionKind.CLIPPED)


@pytest.mark.parametrize("reduction", REDUCTIONS)
@pytest.mark.parametrize("problem", ["mpt3 double integrator", "random 3-D, 2 inputs"])
def test_a_reduced_partition_round_trips_through_a_file(solved, tmp_path, problem, reduction):
    _, part, reduced = solved(problem)
    red = reduced[reduction]
    red.save(tmp_path / "reduced.npz")
    loaded = empc.Partition.load(tmp_path / "reduced.npz")
    assert loaded.kind is red.kind and loaded.status is red.status and len(loaded.regions) == len(red.regions)
    if red.input_bounds is None:
        assert loaded.input_bounds is None
    else:
        for a, b in zip(loaded.input_bounds, red.input_bounds):
            np.testing.assert_array_equal(a, b)
    for a, b in zip(loaded.regions, red.regions):
        for name in ("Z", "z0", "L", "l", "P", "q", "interior_point"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(a.polytope.A, b.polytope.A)
        assert a.facet_sources == b.facet_sources and a.radius == b.radius
    X = _around(part, 10_000, np.random.default_rng(2))
    np.testing.assert_array_equal(loaded.evaluate(X), red.evaluate(X))


def test_a_clipped_partition_pickles_with_its_bounds_read_only(solved):
    _, _, reduced = solved("mpt3 double integrator")
    copy = pickle.loads(pickle.dumps(reduced["clipped"]))
    assert copy.kind is empc.PartitionKind.CLIPPED
    assert all(not b.flags.writeable for b in copy.input_bounds)
    np.testing.assert_array_equal(copy.evaluate(np.array([[4.0, 1.0]])), reduced["clipped"].evaluate([[4.0, 1.0]]))


@pytest.mark.parametrize("reduction,edit,message", [
    ("merged", dict(z0=set_entry((0, 0), 0.5)), "input law is not the problem's solution"),  # a law moved
    ("clipped", dict(input_ub=np.array([0.5])), "input law is not the problem's solution"),  # the clip moved
    ("clipped", dict(P=set_entry((0, 0, 0), 1.0)), "P must be NaN"),
    ("clipped", dict(Z=set_entry((0, 1, 0), 1.0)), "Z must be finite in its first nu rows and NaN"),
    ("clipped", dict(kind=np.array("optimizer"), input_lb=np.zeros(0), input_ub=np.zeros(0)), "NaN"),
    ("clipped", dict(kind=np.array("input_law")), "holds input bounds for 0 inputs"),
    ("merged", dict(kind=np.array("clipped")), "holds input bounds for 1 inputs, this file for 0"),
    ("clipped", dict(kind=np.array("simplified")), "not a PartitionKind"),
    ("clipped", dict(input_lb=np.array([np.nan])), "lb <= ub"),
    ("clipped", dict(input_lb=np.array([2.0])), "lb <= ub"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_an_edited_reduced_file_is_refused(solved, tmp_path, reduction, edit, message):
    _, _, reduced = solved("mpt3 double integrator")
    reduced[reduction].save(tmp_path / "reduced.npz")
    out = rewrite_npz(tmp_path / "reduced.npz", tmp_path / "edited.npz", **edit)
    with pytest.raises(empc.FileFormatError, match=message):
        empc.Partition.load(out)


def test_a_version_2_file_is_read_as_an_optimizer_partition(solved, tmp_path):
    _, part, _ = solved("paper double integrator")
    part.save(tmp_path / "v3.npz")
    out = rewrite_npz(tmp_path / "v3.npz", tmp_path / "v2.npz", version=np.array(2), kind=None, input_lb=None,
                   input_ub=None)
    loaded = empc.Partition.load(out)
    assert loaded.kind is empc.PartitionKind.OPTIMIZER and len(loaded.regions) == len(part.regions)
    with pytest.raises(empc.FileFormatError, match="unknown entries"):  # version 2 had no kind
        empc.Partition.load(rewrite_npz(tmp_path / "v3.npz", tmp_path / "bad.npz", version=np.array(2)))


# ----------------------------------------------------------------------------- hostile input
def test_an_incomplete_partition_is_reduced_where_it_is_defined():
    # A partition stopped by its region limit covers part of the feasible set: the reductions
    # are local (each region the union of its members), so they keep exactly that part and the
    # status says the partition is incomplete.
    mpc = _mpt3_double_integrator()
    part = empc.solve_explicit(mpc.to_mpqp(), max_regions=12)
    assert part.status is empc.EnumerationStatus.REGION_LIMIT and len(part.regions) == 12
    X = _around(part, SAMPLES, np.random.default_rng(3))
    u = part.evaluate(X)
    assert np.isnan(u[:, 0]).any() and not np.isnan(u[:, 0]).all()
    for red in (part.merged(), part.clipped()):
        assert red.status is empc.EnumerationStatus.REGION_LIMIT and len(red.regions) < len(part.regions)
        u_red = red.evaluate(X)
        np.testing.assert_array_equal(np.isnan(u_red[:, 0]), np.isnan(u[:, 0]))
        np.testing.assert_allclose(u_red, u, rtol=0, atol=1e-9)


def test_an_empty_partition_reduces_to_an_empty_one():
    part = empc.Partition((), empc.examples.double_integrator().to_mpqp(),
                          status=empc.EnumerationStatus.REGION_LIMIT)
    for red in (part.merged(), part.clipped()):
        assert red.regions == () and np.isnan(red.evaluate(np.zeros((2, 2)))).all()


def test_bad_options_are_refused(solved):
    _, part, _ = solved("paper double integrator")
    for bad in (-1.0, 0.0, np.nan):
        with pytest.raises(empc.InvalidValueError, match="tol"):
            part.merged(tol=bad)
        with pytest.raises(empc.InvalidValueError, match="tol"):
            part.clipped(tol=bad)
    with pytest.raises(empc.ArgumentError, match="tol"):
        part.merged(tol="1e-9")
    with pytest.raises(empc.ArgumentError, match="part must be a Partition"):
        merging.merged(part.regions)
