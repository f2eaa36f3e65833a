"""The compiled vertex walk (empc._vertices) against Qhull, on partitions and degenerate polytopes."""

import itertools
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import empc
from empc import _facets, _vertices
from empc._hrep import vertices as qhull_vertices
from empc.lookup import _walked_vertices, region_vertices

#: The first region of degenerate fuzz problems small_feasible_set_mpqp(2) (6-D, 28 rows, 521
#: vertices) and (0) (8-D, 22 rows, 824 vertices), on which the first lookup never ended (issue 15).
ISSUE_15 = Path(__file__).parent / "data" / "walk_issue15_regions.npz"
#: Regions of coupled_masses(N=10) (4-D, 50 rows) and random_mpc(0, nx=6, N=3) (6-D, 54 rows),
#: shifted to their Chebyshev centres, whose first walk over the facets found by the axis rays
#: met an ill-conditioned basis: their minimal rows came from Qhull until the ray towards that
#: basis' point found the facet that cuts it off (session 14).
ILL_CONDITIONED_FIRST_WALK = Path(__file__).parent / "data" / "walk_ill_conditioned_regions.npz"

# one xdist worker runs the modules that share conftest's solved problems (pyproject.toml)
pytestmark = pytest.mark.xdist_group("solved_problems")


def walk(A, b, c, max_bases=20_000):
    """The walk on one polytope ``{A x ≤ b}`` from ``c``: ``(V (nv, nx), status)``."""
    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    V = np.empty((max_bases, A.shape[1]))
    ptr = np.zeros(2, dtype=np.int64)
    status = np.zeros(1, dtype=np.int64)
    done = _vertices.region_vertices(A, b, np.array([0, len(b)]), np.asarray(c, dtype=float)[None], 1e-9,
                                     max_bases, 0, V, ptr, status)
    assert done == 1
    return V[ptr[0]:ptr[1]], int(status[0])


def region(A, b, c):
    """A stand-in for a partition's region: what :func:`region_vertices` reads of one."""
    return SimpleNamespace(polytope=empc.Polytope(np.asarray(A, dtype=float), np.asarray(b, dtype=float)),
                           interior_point=np.asarray(c, dtype=float))


def assert_same_points(V, W, tol=1e-9):
    """``V`` and ``W`` are the same set of points to ``tol`` (relative to their size), each
    point of ``V`` listed once."""
    scale = max(1.0, np.abs(W).max())
    D = np.abs(V[:, None, :] - W[None, :, :]).max(axis=2)
    assert D.min(axis=1).max() <= tol * scale, "a point of V is not in W"
    assert D.min(axis=0).max() <= tol * scale, "a point of W is not in V"
    own = np.abs(V[:, None, :] - V[None, :, :]).max(axis=2)
    np.fill_diagonal(own, np.inf)
    assert own.min() > tol * scale, "a point listed twice"


def assert_walk_matches_qhull(part, min_walked):
    walked = _walked_vertices(part.regions, 20_000)
    assert np.mean([V is not None for V in walked]) >= min_walked
    for r, V in zip(part.regions, walked):
        if V is not None:
            assert_same_points(V, qhull_vertices(r.polytope.A, r.polytope.b, r.interior_point))


@pytest.mark.parametrize("name", ["double_integrator_N3", "triple_integrator_N5", "coupled_masses_N3"])
def test_the_walk_finds_qhulls_vertices_on_the_examples(name, example):
    # the triple integrator has 2 regions of 121 with a weakly redundant row, which go to Qhull
    assert_walk_matches_qhull(example(name)[1], min_walked=0.98)


@pytest.mark.parametrize("seed, nx, N", [(0, 5, 2), (8, 6, 2)])
def test_the_walk_finds_qhulls_vertices_in_five_and_six_dimensions(random_problem, seed, nx, N):
    assert empc.lookup.MAX_WALK_DIM >= nx  # region_vertices uses the walk there
    _, part = random_problem(seed, nx=nx, N=N)
    assert part.nx == nx and len(part) > 200
    assert_walk_matches_qhull(part, min_walked=0.95)


def test_region_vertices_agree_with_qhull_everywhere(example):
    # the walk where it answers, Qhull where it does not: every region as Qhull has it
    part = example("triple_integrator_N5")[1]
    for r, V in zip(part.regions, region_vertices(part.regions)):
        assert_same_points(V, qhull_vertices(r.polytope.A, r.polytope.b, r.interior_point))


def test_a_degenerate_apex_is_listed_once():
    # a square pyramid: its 4 side facets meet at the apex, so 4 of its C(4, 3) bases are there
    A = [[0, 0, -1], [1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]]
    b = [0, 1, 1, 1, 1]
    V, status = walk(A, b, [0, 0, 0.3])
    assert status == _vertices.OK
    assert_same_points(V, np.array([[1, 1, 0], [1, -1, 0], [-1, 1, 0], [-1, -1, 0], [0, 0, 1.0]]))


@pytest.mark.parametrize("nx", [3, 4])
def test_every_vertex_degenerate(nx):
    # the cross-polytope |x|_1 <= 1: 2^nx facets, 2^(nx-1) of them through each of its 2 nx vertices
    A = np.array(list(itertools.product([-1.0, 1.0], repeat=nx)))
    V, status = walk(A, np.ones(len(A)), np.full(nx, 0.01))
    assert status == _vertices.OK
    assert_same_points(V, np.vstack([np.eye(nx), -np.eye(nx)]))


def test_a_redundant_row_is_walked_past():
    # the unit cube and a row that cuts nothing: the same 8 vertices
    A = np.vstack([np.eye(3), -np.eye(3), [[1, 1, 1]]])
    b = np.array([1, 1, 1, 0, 0, 0, 5.0])
    V, status = walk(A, b, [0.5, 0.5, 0.5])
    assert status == _vertices.OK
    assert_same_points(V, np.array(list(itertools.product([0.0, 1.0], repeat=3))))


def test_a_weakly_redundant_row_falls_back_to_qhull():
    # a row through one corner of the cube only: a facet has at least 3 vertices, so a row
    # through 1 or 2 means a missed vertex as far as the walk can tell; Qhull answers instead
    A = np.vstack([np.eye(3), -np.eye(3), [[1, 1, 1]]])
    b = np.array([1, 1, 1, 0, 0, 0, 3.0])
    assert walk(A, b, [0.5, 0.5, 0.5])[1] == _vertices.INCOMPLETE
    V = region_vertices([region(A, b, [0.5, 0.5, 0.5])])[0]
    assert_same_points(V, np.array(list(itertools.product([0.0, 1.0], repeat=3))))


def test_regions_the_walk_cannot_take_go_to_qhull():
    # a 70-gon has more rows than a 64-bit basis mask holds; a cube walked with too few bases
    angles = 2 * np.pi * np.arange(70) / 70
    polygon = region(np.column_stack([np.cos(angles), np.sin(angles)]), np.ones(70), [0.0, 0.0])
    A = np.vstack([np.eye(3), -np.eye(3)])
    cube = region(A, np.ones(6), [0.1, 0.2, 0.3])
    assert walk(polygon.polytope.A, polygon.polytope.b, [0, 0])[1] == _vertices.BAD_ROWS
    assert walk(A, np.ones(6), [0.1, 0.2, 0.3], max_bases=3)[1] == _vertices.TOO_MANY_BASES
    assert _walked_vertices([polygon], 20_000) == [None]
    assert _walked_vertices([cube], 3) == [None]
    got_polygon = region_vertices([polygon])[0]
    got_cube = region_vertices([cube], max_bases=3)[0]
    assert_same_points(got_polygon, qhull_vertices(polygon.polytope.A, polygon.polytope.b, np.zeros(2)))
    assert_same_points(got_cube, np.array(list(itertools.product([-1.0, 1.0], repeat=3))))


def test_an_unbounded_set_is_not_walked():
    A = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, -1.0]])  # a wedge open towards +x, +y
    assert walk(A, np.zeros(3), [1.0, 2.0])[1] == _vertices.UNBOUNDED


def test_a_near_tie_in_the_ratio_test_makes_no_false_vertex():
    # region 8,120 of coupled_masses(N=10): two rows meet at a small angle just beyond a
    # vertex, tied with it in the ratio test to 1e-9; the basis of the row not through it lay
    # 1.9e-6 from every vertex, violating a row by 1e-9, and was listed as a twelfth vertex
    A = np.array([[-0.5295735735408541, 0.3459996958466794, -0.21571020735365296, -0.7438448407595627],
                  [-0.42038997118405874, -0.12777383458299632, -0.05117847293042038, -0.8968427304897629],
                  [0.45543598466249424, 0.039534476085057065, 0.058511024606244806, 0.8874635480258961],
                  [0.4093875347819957, 0.15770956773619169, 0.04986674936143295, 0.8972417990250499],
                  [-0.4165741155326698, -0.1375382246701767, -0.051219254061049824, -0.8971765885466358],
                  [-0.37233418113418193, -0.2619320943249254, -0.04346973023391482, -0.8893082806738546],
                  [0.41595234471378295, 0.13919709238489508, 0.05106587392345049, 0.897217974028124]])
    b = np.array([-1.4678703402656925, -1.167186884812904, 1.3051230839317163, 1.1159083337798534,
                  -1.1497180952267279, -0.9302039716764088, 1.1470552034992778])
    c = np.array([0.8709970897588197, -1.482709269758833, -1.664076599455336, 1.1993845703660946])
    V, status = walk(A, b, c)
    assert status == _vertices.OK
    assert np.all(A @ V.T <= b[:, None] + 1e-12)
    assert_same_points(V, qhull_vertices(A, b, c))  # its 11 vertices, exact to 4e-12 (checked in rationals)


def test_the_walk_vertices_are_read_only(example):
    V = region_vertices(example("double_integrator_N3")[1].regions)
    with pytest.raises(ValueError):
        V[0][0, 0] = 0.0


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_max_bases_is_checked(bad):
    cube = region(np.vstack([np.eye(2), -np.eye(2)]), np.ones(4), [0.0, 0.0])
    with pytest.raises((empc.ArgumentError, empc.InvalidValueError), match="max_bases"):
        region_vertices([cube], max_bases=bad)


def polygon(n, radius=1.0):
    """A regular n-gon's region (n rows, n simple vertices) around the origin."""
    angles = 2 * np.pi * np.arange(n) / n
    return region(np.column_stack([np.cos(angles), np.sin(angles)]), np.full(n, radius), [0.0, 0.0])


def counted_walk(monkeypatch, budget):
    """Let ``_walked_vertices`` call the compiled walk at most ``budget`` times: the list of
    calls made so far.  Where the driver loops for ever, the test fails instead of hanging."""
    real, calls = _vertices.region_vertices, []

    def bounded(*args):
        calls.append(args[6])  # the region it starts from
        if len(calls) > budget:
            raise AssertionError(f"the walk was called {len(calls)} times, from regions {calls}")
        return real(*args)

    monkeypatch.setattr(_vertices, "region_vertices", bounded)
    return calls


@pytest.mark.parametrize("key", ["6d", "8d"])
def test_a_first_region_with_more_vertices_than_the_buffer_is_walked(monkeypatch, key):
    # issue 15: the driver's buffer holds 4 (nx + 1) vertices a region; it grew only when the
    # walk stopped after the first region, so a first region with more (here 521 and 824 of
    # 28 and 36 rows) was walked again and again, for ever (the driver, whatever the cap)
    monkeypatch.setattr(empc.lookup, "MAX_WALK_DIM", 8)
    data = np.load(ISSUE_15)
    r = region(data[f"A_{key}"], data[f"b_{key}"], data[f"c_{key}"])
    calls = counted_walk(monkeypatch, budget=2)
    (V,) = _walked_vertices([r], 20_000)
    assert calls == [0, 0]  # stopped once at the region, then a buffer it fits
    assert V is not None and len(V) > 4 * (r.polytope.A.shape[1] + 1)
    assert_same_points(V, qhull_vertices(r.polytope.A, r.polytope.b, r.interior_point))


def test_the_buffer_grows_in_any_dimension_the_walk_serves(monkeypatch):
    # the same loop in 2-D, within MAX_WALK_DIM: a 40-gon alone (buffer of 12 vertices), then
    # behind a square (its 4 fit, the 40-gon stops the walk at region 1)
    calls = counted_walk(monkeypatch, budget=4)
    square = region(np.vstack([np.eye(2), -np.eye(2)]), np.ones(4), [0.0, 0.0])
    (V,) = region_vertices([polygon(40)])
    got = region_vertices([square, polygon(40)])
    assert calls == [0, 0, 0, 1]
    assert_same_points(V, qhull_vertices(polygon(40).polytope.A, np.ones(40), np.zeros(2)))
    assert_same_points(got[1], V)
    assert_same_points(got[0], np.array(list(itertools.product([-1.0, 1.0], repeat=2))))


def test_a_region_past_the_work_bound_goes_to_qhull_behind_one_that_fills_the_buffer(monkeypatch):
    # a 30-gon (30 bases) fills the buffer of 2 regions (24 vertices); the 60-gon behind it
    # needs 60 bases, past max_bases = 40: the walk says TOO_MANY_BASES and Qhull answers it
    small, large = polygon(30), polygon(60)
    assert walk(large.polytope.A, large.polytope.b, [0, 0], max_bases=40)[1] == _vertices.TOO_MANY_BASES
    calls = counted_walk(monkeypatch, budget=4)
    walked = _walked_vertices([small, large], 40)
    assert walked[0] is not None and walked[1] is None
    got = region_vertices([small, large], max_bases=40)
    assert calls == [0, 0, 0, 0]
    for r, V in zip([small, large], got):
        assert_same_points(V, qhull_vertices(r.polytope.A, r.polytope.b, r.interior_point))


# ---- minimal rows (facets) by rays and the walk: empc._facets.minimal_rows ----------------


def lp_facets(A, b, tol=1e-7):
    """Facets by LPs: row ``j`` is one when ``max a_j x`` over the other rows exceeds ``b_j``
    (HiGHS; a reference independent of the walk).  With its default primal feasibility
    tolerance (1e-7) HiGHS reached 0.0028 past a redundant row of a coupled_masses(N=10) region
    by violating another row by 9e-8; with 1e-10, as cddlib, it found the row 0.0025 inside."""
    from scipy.optimize import linprog
    out = np.zeros(len(b), dtype=bool)
    for j in range(len(b)):
        others = np.delete(np.arange(len(b)), j)
        res = linprog(-A[j], A_ub=A[others], b_ub=b[others], bounds=[(None, None)] * A.shape[1], method="highs",
                      options=dict(primal_feasibility_tolerance=1e-10))
        out[j] = res.status == 3 or (res.status == 0 and -res.fun - b[j] > tol * np.linalg.norm(A[j]))
    return out


def walk_facets(A, b, max_bases=1024):
    facet = np.zeros(len(b), dtype=bool)
    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    status = _facets.minimal_rows(A, b, 1e-9, max_bases, facet, np.empty((max_bases, A.shape[1])),
                                  np.zeros(1, dtype=np.int64))
    return facet, int(status)


@pytest.mark.parametrize("nx", [2, 3, 4, 5])
def test_minimal_rows_are_the_facets_an_lp_finds(nx):
    """Random polytopes around the origin with many redundant rows (bounded by a box of
    half-width 5, itself often redundant): the facets are the LPs'."""
    rng = np.random.default_rng(nx)
    for _ in range(25):
        m = int(rng.integers(nx + 3, 50))
        A = np.vstack([rng.standard_normal((m, nx)), np.eye(nx), -np.eye(nx)])
        b = np.concatenate([rng.uniform(0.2, 2.0, m) * np.linalg.norm(A[:m], axis=1), np.full(2 * nx, 5.0)])
        facet, status = walk_facets(A, b)
        assert status == _vertices.OK
        np.testing.assert_array_equal(facet, lp_facets(A, b))


@pytest.mark.parametrize("nx", [4, 6])
def test_minimal_rows_get_past_an_ill_conditioned_corner_of_the_facets_found_so_far(nx):
    data = np.load(ILL_CONDITIONED_FIRST_WALK)
    A, b = data[f"A_{nx}"], data[f"b_{nx}"]
    facet, status = walk_facets(A, b)
    assert status == _vertices.OK  # ILL_CONDITIONED without the ray towards the corner
    np.testing.assert_array_equal(facet, lp_facets(A, b, tol=1e-9))


def test_minimal_rows_batch_is_minimal_rows_of_each_polytope_about_its_centre():
    """Polytopes one after the other, each shifted to a centre of its own, one of them
    unbounded: the batch answers each as minimal_rows does, status included."""
    rng = np.random.default_rng(7)
    nx, polys = 3, []
    for i in range(12):
        m = int(rng.integers(nx + 3, 30))
        A = np.vstack([rng.standard_normal((m, nx)), np.eye(nx), -np.eye(nx)])
        A /= np.linalg.norm(A, axis=1)[:, None]
        c = rng.uniform(-1, 1, nx)
        b = A @ c + np.concatenate([rng.uniform(0.2, 2.0, m), np.full(2 * nx, 5.0)])
        if i == 5:  # no box: unbounded
            A, b = A[:nx], b[:nx]
        polys.append((A, b, c))
    row_ptr = np.cumsum([0] + [len(b) for _, b, _ in polys])
    facet, status = np.zeros(row_ptr[-1], dtype=bool), np.zeros(len(polys), dtype=np.int64)
    v_ptr = np.zeros(len(polys) + 1, dtype=np.int64)
    V = _facets.minimal_rows_batch(np.vstack([A for A, _, _ in polys]), np.concatenate([b for _, b, _ in polys]),
                                   row_ptr, np.array([c for _, _, c in polys]), 1e-9, 1024, facet, status, v_ptr)
    for i, (A, b, c) in enumerate(polys):
        alone, alone_status = walk_facets(A, b - A @ c)
        assert status[i] == alone_status
        if alone_status == _vertices.OK:
            np.testing.assert_array_equal(facet[row_ptr[i]:row_ptr[i + 1]], alone)
            # the vertices, as offsets from the centre, are Qhull's
            assert_same_points(c + V[v_ptr[i]:v_ptr[i + 1]], qhull_vertices(A, b, c))
        else:
            assert v_ptr[i + 1] == v_ptr[i]
    assert status[5] != _vertices.OK and np.sum(status == _vertices.OK) == 11
    # one polytope of more vertices than the array's first size (32 a polytope): it grows
    A = rng.standard_normal((60, nx))
    A /= np.linalg.norm(A, axis=1)[:, None]
    b = np.ones(60)
    one_ptr = np.zeros(2, dtype=np.int64)
    V = _facets.minimal_rows_batch(A, b, np.array([0, 60]), np.zeros((1, nx)), 1e-9, 1024, np.zeros(60, dtype=bool),
                                   np.zeros(1, dtype=np.int64), one_ptr)
    expected = qhull_vertices(A, b, np.zeros(nx))
    assert len(expected) > 32
    assert_same_points(V[:one_ptr[1]], expected)


def test_minimal_rows_of_a_cube_with_duplicated_scaled_and_weakly_redundant_rows():
    """Duplicates and scaled copies of a facet are facets (the caller merges them, as after
    DAQP's minrep); a row through one vertex only (weakly redundant) and a far row are not."""
    A = np.vstack([np.eye(3), -np.eye(3), [[1, 0, 0], [2, 0, 0], [1, 1, 1], [1, 1, 0]]])
    b = np.array([1, 1, 1, 1, 1, 1, 1, 2, 3, 5.0])
    facet, status = walk_facets(A, b)
    assert status == _vertices.OK
    np.testing.assert_array_equal(facet, [True] * 6 + [True, True, False, False])


def test_minimal_rows_with_rows_out_of_reach_before_between_and_after_the_facets():
    """Once a walk bounds ``P_S``, the rows beyond its farthest vertex leave the search
    (``_keep_near``) and the others move forward: the facets, a facet's duplicate behind far
    rows, a row just beyond a vertex and one just cutting it keep their own places."""
    rng = np.random.default_rng(3)
    far = rng.standard_normal((40, 3))
    far_b = np.linalg.norm(far, axis=1) * rng.uniform(1.8, 50.0, 40)  # beyond √3, the cube's reach
    A = np.vstack([far[:15], np.eye(3), far[15:30], -np.eye(3), far[30:], [[2.0, 0, 0]], [[1, 1, 1]], [[1, 1, 1]]])
    b = np.concatenate([far_b[:15], np.ones(3), far_b[15:30], np.ones(3), far_b[30:], [2.0], [3.0 + 1e-6],
                        [3.0 - 1e-6]])
    facet, status = walk_facets(A, b)
    assert status == _vertices.OK
    expected = np.zeros(len(b), dtype=bool)
    expected[15:18] = expected[33:36] = True  # the cube
    expected[-3] = expected[-1] = True  # the duplicate of x ≤ 1; the row cutting a corner off
    np.testing.assert_array_equal(facet, expected)


def test_minimal_rows_from_a_simplex_whose_axis_rays_find_too_few_facets():
    """The rays along the axes meet only some facets of a long simplex: the start then aims
    where no facet found so far stops a ray."""
    A = np.array([[-1.0, 0, 0], [0, -1, 0], [0, 0, -1], [1, 1, 1], [1, 0, 0]])
    b = np.array([1e-3, 1e-3, 1e-3, 10.0, 20.0])
    facet, status = walk_facets(A, b)
    assert status == _vertices.OK
    np.testing.assert_array_equal(facet, [True, True, True, True, False])


@pytest.mark.parametrize("A, b", [
    ([[1.0, 0], [0, 1], [-1, 0]], [1.0, 1, 1]),  # unbounded: no row stops the ray along -y
    ([[1.0, 0], [0, 1], [-1, 0], [0, -1]], [1.0, 1, 1, 0]),  # the origin is on a row, not inside
    ([[1.0, 0], [0, 0], [-1, 0], [0, -1], [0, 1]], [1.0, 1, 1, 1, 1]),  # a zero row
])
def test_minimal_rows_refuses_what_it_cannot_certify(A, b):
    facet, status = walk_facets(A, b)
    assert status == _vertices.BAD_ROWS


def test_minimal_rows_past_its_bases_fails_rather_than_guesses():
    """A 4-cube has 16 vertices; with 8 bases the walk stops, and says so."""
    A = np.vstack([np.eye(4), -np.eye(4)])
    assert walk_facets(A, np.ones(8), max_bases=8)[1] == _vertices.TOO_MANY_BASES
    assert walk_facets(A, np.ones(8))[1] == _vertices.OK


def test_minimal_rows_where_every_axis_ray_meets_a_vertex():
    """A square turned by 45° (a diamond) about its centre: each ray along an axis meets a
    vertex, two rows at once, so no facet is certain from them; other directions find them."""
    A = np.array([[1.0, 1], [1, -1], [-1, 1], [-1, -1], [1, 0]])
    facet, status = walk_facets(A, np.array([1, 1, 1, 1, 2.0]))
    assert status == _vertices.OK
    np.testing.assert_array_equal(facet, [True] * 4 + [False])
