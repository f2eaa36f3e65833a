"""The geometry kernel: Qhull's adapter, the array kernels, the shared locator, the public faces."""

import ast
import pathlib
from types import SimpleNamespace

import numpy as np
import pytest

from empc import DimensionError, InfeasibleError, InvalidValueError, Polytope, SolverError, geometry, validation
from empc import _hrep as hrep
from empc import _qhull as qhull
from empc.lookup import RegionStack, StackedHalfspaces

ROOT = pathlib.Path(__file__).resolve().parents[1]
BOX = Polytope.from_box([-1.0, -1.0], [1.0, 1.0])


# ---------------------------------------------------------------------------- finding 2: extreme rows
@pytest.mark.parametrize("scale", [1e-200, 1e-100, 1e10, 1e160, 1e200, 1e300])
def test_a_scaled_box_is_the_same_box(scale):
    # rows above ~1e154 overflowed np.linalg.norm: every row became 0·x ≤ 0, so contains was True
    # everywhere and volume() raised HiGHS's untyped ValueError; rows of 1e-100 read as no
    # constraint to the LPs (unbounded), and rows of 1e10 gave a bounding box of [1, 1]
    P = Polytope(BOX.A * scale, BOX.b * scale)
    assert P.contains([[5.0, 5.0], [0.5, -0.5], [1.0 + 1e-6, 0.0]]).tolist() == [False, True, False]
    assert P.volume() == pytest.approx(4.0, rel=1e-12)
    lb, ub = P.bounding_box()
    np.testing.assert_allclose(lb, [-1.0, -1.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ub, [1.0, 1.0], rtol=0, atol=1e-12)
    center, radius = P.chebyshev_ball()
    assert radius == pytest.approx(1.0, rel=1e-9) and np.abs(center).max() < 1e-9
    assert P.minimal().n_constraints == 4
    np.testing.assert_allclose(np.sort(np.abs(P.vertices()), axis=0), np.ones((4, 2)), atol=1e-12)


def test_one_huge_row_among_plain_ones():
    P = Polytope(np.vstack([BOX.A, [1e200, 1e200]]), np.r_[BOX.b, 1e200])  # x + y ≤ 1 cuts a corner
    assert P.contains([[0.9, 0.9], [0.4, 0.4]]).tolist() == [False, True]
    assert P.volume() == pytest.approx(3.5, rel=1e-12)


def test_unit_rows_neither_overflow_nor_underflow():
    A = np.array([[3e200, 4e200], [3e-200, 4e-200], [3.0, 4.0], [0.0, 0.0]])
    b = np.array([5e200, 5e-200, 10.0, 1.0])
    with np.errstate(all="raise"):
        An, bn, nonzero = hrep.unit_rows(A, b)
    np.testing.assert_allclose(An, [[0.6, 0.8], [0.6, 0.8], [0.6, 0.8], [0.0, 0.0]], rtol=1e-15)
    np.testing.assert_allclose(bn, [1.0, 1.0, 2.0, 1.0], rtol=1e-15)
    assert nonzero.tolist() == [True, True, True, False]
    plain = np.random.default_rng(0).standard_normal((50, 4))
    norms = np.linalg.norm(plain, axis=1)
    np.testing.assert_array_equal(hrep.unit_rows(plain, np.ones(50))[0], plain / norms[:, None])  # bit for bit


def test_balanced_rows_are_the_same_set():
    A = np.array([[1e30, -3e29], [0.5, 2.0], [1e-30, 1e-31], [1e-200, 0.0], [-1e-200, 0.0]])
    b = np.array([7e29, 1.0, 2e-30, 1e200, 1e200])
    Ab, bb = hrep.balanced(A, b)
    big = np.abs(Ab[[0, 2]]).max(axis=1)
    assert np.all((0.5 <= big) & (big < 1.0))
    ratio = A[:3, 0] / Ab[:3, 0]
    np.testing.assert_array_equal(np.log2(ratio), np.round(np.log2(ratio)))  # powers of two
    assert ratio[1] == 1.0  # a row within [2⁻²⁰, 2²⁰] is left alone
    np.testing.assert_array_equal(Ab[:3] * ratio[:, None], A[:3])
    np.testing.assert_array_equal(bb[:3] * ratio, b[:3])
    # 1e-200 x ≤ 1e200 holds for every float x, and so does its mirror: 0·x ≤ 1 both
    np.testing.assert_array_equal(Ab[3:], 0.0)
    np.testing.assert_array_equal(bb[3:], 1.0)
    plain = BOX.A, BOX.b
    assert all(x is y for x, y in zip(hrep.balanced(*plain), plain))


# ---------------------------------------------------------------------------- Qhull's adapter
def test_scipy_spatial_is_imported_by_the_adapter_only():
    importers = []
    for path in sorted((ROOT / "empc").glob("*.py")) + sorted((ROOT / "learn").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(n == "scipy.spatial" or n.startswith("scipy.spatial.") for n in names):
                importers.append(path.relative_to(ROOT).as_posix())
    assert importers == ["empc/_qhull.py"]


def test_a_qhull_failure_in_volume_arrives_as_solver_error(monkeypatch):
    from scipy.spatial import QhullError

    def failing(points):
        raise QhullError("QH6271 qhull topology error (injected)")

    monkeypatch.setattr(qhull, "ConvexHull", failing)
    with pytest.raises(SolverError, match="Qhull failed"):
        BOX.volume()


def test_qhull_errors_are_typed():
    with pytest.raises(SolverError) as info:  # the point is not inside
        qhull.halfspace_intersection(BOX.A, BOX.b, np.array([3.0, 0.0]))
    assert isinstance(info.value, RuntimeError)
    flat = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    with pytest.raises(InvalidValueError, match="W spans a lower-dimensional set"):
        qhull.convex_hull(flat, "W")
    with pytest.raises(InvalidValueError, match="V spans"):
        Polytope.from_vertices(flat)


def test_halfspace_rows_are_decoded():
    hs = qhull.halfspace_intersection(BOX.A, BOX.b, np.array([0.2, -0.1]))
    V = hs.vertices
    np.testing.assert_allclose(np.sort(np.abs(V), axis=0), np.ones((4, 2)), atol=1e-12)
    # every dual point lies in the dual hull ``dual_A p ≤ dual_b``, each facet row's on its boundary
    slack = hs.dual_points @ hs.dual_A.T - hs.dual_b
    assert slack.max() <= 1e-12 and np.all(hs.dual_b > 0)
    for v, rows in zip(V, hs.dual_facets):
        np.testing.assert_allclose(BOX.A[rows] @ v, BOX.b[rows], atol=1e-12)
    hull = qhull.convex_hull(V)
    assert hull.volume == pytest.approx(4.0)
    assert np.all(V @ hull.A.T - hull.b <= 1e-12)


# ---------------------------------------------------------------------------- quantized_unique
def test_quantized_unique_is_numpy_unique_of_the_rounded_rows():
    rng = np.random.default_rng(3)
    rows = np.round(rng.uniform(-1, 1, (200, 3)), 2)
    rows = np.vstack([rows, rows[:50] + 1e-13])  # near-duplicates within a bin of 1e-9
    first, inverse = hrep.quantized_unique(rows, 1e-9)
    keys = np.round(rows / 1e-9).astype(np.int64)
    _, want_first, want_inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(first, want_first)
    np.testing.assert_array_equal(inverse, want_inverse.ravel())
    np.testing.assert_array_equal(rows[first][inverse], rows[first][want_inverse.ravel()])


def test_quantized_unique_joins_signed_zeros_and_keeps_huge_keys_apart():
    # keys beyond 2⁶³ stay floats: cast to int64 they would all read -2⁶³, one key
    rows = np.array([[-1e-20], [1e-20], [1e290], [2e290], [-1e290]])
    first, inverse = hrep.quantized_unique(rows, 1e-11)
    assert first.tolist() == [4, 0, 2, 3]
    assert inverse.tolist() == [1, 1, 2, 3, 0]


# ---------------------------------------------------------------------------- the facet piece's ball
def test_facet_ball_as_the_walk_calls_it():
    # unit normal, an origin near the piece, the square's other rows and a cut y ≤ 0.5
    A = np.vstack([BOX.A[1:], [0.0, 1.0]])
    b = np.r_[BOX.b[1:], 0.5]
    center, radius = hrep.facet_ball(A, b, np.array([1.0, 0.0]), 1.0, origin=np.array([1.2, 0.9]))
    np.testing.assert_allclose(center, [1.0, -0.25], atol=1e-12)
    assert radius == pytest.approx(0.75)


def test_facet_ball_as_the_net_traversal_calls_it():
    # a normal of any length, no origin, rows of any length and one parallel to the facet
    A = np.array([[0.0, 3.0], [0.0, -5.0], [4.0, 0.0]])
    b = np.array([1.5, 5.0, 8.0])
    center, radius = geometry.facet_ball(A, b, [2.0, 0.0], 2.0)
    np.testing.assert_allclose(center, [1.0, -0.25], atol=1e-12)
    assert radius == pytest.approx(0.75)
    with pytest.raises(InfeasibleError):  # the facet x = 3 lies beyond the parallel row 4x ≤ 8
        geometry.facet_ball(A, b, [2.0, 0.0], 6.0)


def test_facet_ball_in_three_and_one_dimensions():
    cube = Polytope.from_box(-np.ones(3), np.ones(3))
    center, radius = geometry.facet_ball(cube.A[1:], cube.b[1:], cube.A[0], cube.b[0])
    np.testing.assert_allclose(center, [1.0, 0.0, 0.0], atol=1e-12)
    assert radius == pytest.approx(1.0)
    open_top = np.array([[-1.0, 0.0], [0.0, -1.0]])  # within x = 0: y ≥ 0 only
    assert hrep.facet_ball(open_top, np.zeros(2), np.array([1.0, 0.0]), 0.0)[1] == np.inf
    line = np.array([[1.0], [-1.0]])
    assert hrep.facet_ball(line, np.array([2.0, 0.0]), np.array([1.0]), 2.0)[1] == np.inf
    assert hrep.facet_ball(line, np.array([2.0 - 1e-12, 0.0]), np.array([1.0]), 2.0)[0] is None
    assert hrep.facet_ball(line, np.array([2.0 - 1e-12, 0.0]), np.array([1.0]), 2.0, tol=1e-9)[0] is not None


def test_facet_ball_agrees_with_the_equality_row_lp_on_random_pieces():
    # the traversal's former LP, with the hyperplane as an equality row, on pieces of random
    # polygons in 3-D: both must find the same radius
    from empc.solvers import solve_lp

    rng = np.random.default_rng(7)
    for _ in range(20):
        H = rng.standard_normal((8, 3))
        h = rng.uniform(0.5, 1.5, 8)
        a, beta, A, b = H[0], h[0], H[1:], h[1:]
        unit = a / np.linalg.norm(a)
        proj = np.linalg.norm(A - np.outer(A @ unit, unit), axis=1)
        res = solve_lp(np.r_[0, 0, 0, -1.0], np.vstack([np.column_stack([A, proj]), [0, 0, 0, 1.0]]),
                       np.r_[b, 1e9], np.r_[a, 0.0][None, :], np.array([beta]))
        try:
            center, radius = geometry.facet_ball(A, b, a, beta)
        except InfeasibleError:
            assert not res.optimal or -res.fun < 1e-9
            continue
        if radius == np.inf:  # unbounded within the hyperplane: the LP stops at its cap
            assert -res.fun >= 1e9 * (1 - 1e-9)
            continue
        assert radius == pytest.approx(-res.fun, abs=1e-9)
        assert abs(a @ center - beta) < 1e-12 and np.all(A @ center - b <= 1e-9)


# ---------------------------------------------------------------------------- one stacked locator
def brute_most_inside(polytopes, X, tol):
    worst = np.array([[np.max((P.A @ x - P.b) / np.linalg.norm(P.A, axis=1)) for P in polytopes] for x in X])
    best = np.argmin(worst, axis=1)
    return np.where(worst[np.arange(len(X)), best] <= tol, best, -1)


def random_polytopes(rng, count):
    out = []
    for _ in range(count):
        c = rng.uniform(-2, 2, 2)
        m = int(rng.integers(3, 7))
        A = rng.standard_normal((m, 2)) * rng.uniform(0.5, 3.0, (m, 1))
        out.append(Polytope(A, A @ c + rng.uniform(0.2, 1.0, m) * np.linalg.norm(A, axis=1)))
    return out


def test_region_stack_and_scan_agree_with_brute_force_on_overlapping_polytopes():
    rng = np.random.default_rng(11)
    polys = [P for P in random_polytopes(rng, 30) if P.is_bounded]
    X = rng.uniform(-3, 3, (400, 2))
    want = brute_most_inside(polys, X, 1e-9)
    stack = RegionStack(2)
    for P in polys:
        norms = np.linalg.norm(P.A, axis=1)
        stack.append(P.A / norms[:, None], P.b / norms)
    np.testing.assert_array_equal(stack.locate(X, 1e-9), want)
    boxes = (np.array([P.vertices().min(axis=0) for P in polys]), np.array([P.vertices().max(axis=0) for P in polys]))
    for scan in (StackedHalfspaces.from_polytopes(polys), StackedHalfspaces.from_polytopes(polys, boxes)):
        np.testing.assert_array_equal(scan.locate(X, 1e-9), want)
    assert RegionStack(2).locate(X[:3], 1e-9).tolist() == [-1, -1, -1]


def test_a_region_with_fewer_rows_is_not_capped_at_one_unit_inside():
    # pad rows were 0·x ≤ 1, so a point more than 1 deep in a padded region (a triangle among
    # boxes) scored -1 and lost to a shallower region
    big_box = Polytope.from_box([-3.0, -3.0], [3.0, 3.0])
    triangle = Polytope(np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]]) * [[1.0], [1.0], [2**-0.5]],
                        np.array([10.0, 10.0, 10.0 * 2**-0.5]))
    regions = [SimpleNamespace(polytope=big_box), SimpleNamespace(polytope=triangle)]
    V = [big_box.vertices(), triangle.vertices()]
    x = np.array([[-1.0, -1.0]])  # 2 inside the box, 9 inside the triangle
    assert StackedHalfspaces.build(regions, V).locate(x, 1e-9).tolist() == [1]


def test_net_regions_locate_takes_one_point_and_picks_the_most_inside_region():
    torch = pytest.importorskip("torch")
    from learn import mlp
    from learn.regions import linear_regions

    net = mlp(2, 1, (3,))
    with torch.no_grad():
        net[0].weight.copy_(torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
        net[0].bias.copy_(torch.tensor([0.0, 0.0, -0.5]))
    regs = linear_regions(net, BOX, engine="traversal")
    P = np.array([r.point for r in regs.regions])
    assert regs.locate(P).tolist() == list(range(len(regs)))
    # one point of shape (nx,) is a batch of one (it was read as nx points)
    assert regs.locate(P[2]).tolist() == [2]
    X = np.random.default_rng(0).uniform(-1.2, 1.2, (500, 2))
    np.testing.assert_array_equal(regs.locate(X), brute_most_inside([r.polytope for r in regs.regions], X, 1e-9))
    with pytest.raises(DimensionError):
        regs.locate(np.zeros((4, 3)))


# ---------------------------------------------------------------------------- the public faces
def test_learn_imports_no_private_empc_module_and_no_name_outside_all():
    import importlib

    for path in sorted((ROOT / "learn").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("empc"):
                assert not any(part.startswith("_") for part in node.module.split(".")), (path.name, node.module)
                module = importlib.import_module(node.module)
                missing = [a.name for a in node.names if a.name not in module.__all__]
                assert not missing, (path.name, node.module, missing)


@pytest.mark.parametrize("module", [geometry, validation], ids=lambda m: m.__name__)
def test_public_geometry_and_validation_document_every_parameter(module):
    import inspect

    for name in module.__all__:
        obj = getattr(module, name)
        if not inspect.isfunction(obj):
            continue
        doc = inspect.getdoc(obj)
        assert "Parameters\n----------" in doc and "Returns\n-------" in doc, name
        section = doc.split("Parameters\n----------")[1].split("Returns\n-------")[0]
        for p in inspect.signature(obj).parameters:
            assert p in section, (name, p)


def test_public_geometry_checks_its_arguments():
    with pytest.raises(DimensionError, match="b must have length 4"):
        geometry.chebyshev_ball(BOX.A, BOX.b[:3])
    with pytest.raises(InvalidValueError, match="A contains NaN"):
        geometry.minimal_rows(np.full((2, 2), np.nan), np.ones(2))
    with pytest.raises(InvalidValueError, match="a must be a nonzero normal"):
        geometry.facet_ball(BOX.A, BOX.b, [0.0, 0.0], 1.0)
    with pytest.raises(InfeasibleError):
        geometry.chebyshev_ball(np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    assert geometry.minimal_rows(np.vstack([BOX.A, [[1.0, 1.0]]]), np.r_[BOX.b, 5.0]).tolist() == [0, 1, 2, 3]
    assert geometry.as_polytope(BOX, "X", 2) is BOX
    with pytest.raises(DimensionError, match="X has dimension 2, expected 3"):
        geometry.as_polytope(BOX, "X", 3)
