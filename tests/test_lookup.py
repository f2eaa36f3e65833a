import dataclasses
from enum import Enum

import numpy as np
import pytest
from _helpers import assert_optimal_laws, facet_probes, lookup_failures, sample_feasible

import empc
from empc import DimensionError, FileFormatError, InfeasibleError, InvalidValueError

# one xdist worker runs the modules that share conftest's solved problems (pyproject.toml)
pytestmark = pytest.mark.xdist_group("solved_problems")


PROBLEMS = ["double_integrator_N3", "triple_integrator_N5", "coupled_masses_N3"]


@pytest.fixture(params=PROBLEMS)
def problem(request, example):
    return example(request.param)


@pytest.mark.parametrize("name", PROBLEMS)
def test_both_methods_match_online_qp_on_the_shared_sample(name, example, oracle):
    # feasibility by an LP at box draws, region centres and just beyond every facet (conftest,
    # shared with test_explicit) and the laws certified by the KKT conditions, where 10,000
    # Fourier–Motzkin samples of the feasible set and their online QPs took 5-7 s a problem;
    # the scan and the tree are then compared with each other on 20,000 more box draws
    q, part = example(name)
    o = oracle(name)
    laws = {}
    for method in ("scan", "tree"):
        idx, failures = lookup_failures(part, o, method=method)
        assert not failures, (method, failures)
        both = (idx >= 0) & o.feasible
        u, K = part.evaluate_and_jacobian(o.X, method=method)
        assert_optimal_laws(q, part, o.X[both], idx[both], u[both])
        np.testing.assert_array_equal(K, part.jacobian(o.X, method=method))
        np.testing.assert_array_equal(u, part.evaluate(o.X, method=method))
        laws[method] = np.where(idx >= 0, part.law_ids[idx], -1)
    np.testing.assert_array_equal(laws["scan"], laws["tree"])
    lb, ub = part.domain.bounding_box()
    X = np.random.default_rng(11).uniform(lb - 0.1 * (ub - lb), ub + 0.1 * (ub - lb), size=(20_000, part.nx))
    scan, tree = part.locate(X, method="scan"), part.locate(X, method="tree")
    np.testing.assert_array_equal(scan >= 0, tree >= 0)
    np.testing.assert_array_equal(part.law_ids[scan[scan >= 0]], part.law_ids[tree[tree >= 0]])
    np.testing.assert_array_equal(part.evaluate(X, method="scan"), part.evaluate(X, method="tree"))


def test_points_just_outside_are_outside(problem):
    q, part = problem
    K = part.domain
    rng = np.random.default_rng(12)
    X = sample_feasible(q, 500, rng)
    # push each sample just beyond the feasible set along a random ray
    d = rng.normal(size=X.shape)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (K.b[None, :] - X @ K.A.T) / (d @ K.A.T)
    t = np.where(t > 0, t, np.inf).min(axis=1)
    outside = X + (t + 1e-6)[:, None] * d
    inside = X + (t - 1e-6)[:, None] * d
    for method in ("scan", "tree"):
        assert np.all(part.locate(outside, method=method) == -1)
        assert np.all(part.locate(inside, method=method) >= 0)
        assert np.isnan(part.evaluate(outside, method=method)).all()
        assert np.isnan(part.jacobian(outside, method=method)).all()
        assert np.isnan(part.value(outside, method=method)).all()
        with pytest.raises(InfeasibleError):
            part.locate(outside[:3], method=method, strict=True)


def test_shared_facets_get_a_valid_law(problem):
    q, part = problem
    pts = []
    for r in part.regions[:40]:
        for f, srcs in enumerate(r.facet_sources):
            if srcs[0].kind in (empc.FacetKind.PRIMAL, empc.FacetKind.DUAL):
                a, b = r.polytope.A[f], r.polytope.b[f]
                x = r.interior_point + (b - a @ r.interior_point) * a  # on the facet's hyperplane
                if r.polytope.contains(x, tol=1e-9):
                    pts.append(x)
    pts = np.array(pts)
    online = q.solve_many(pts)
    keep = ~np.isnan(online).any(axis=1)
    for method in ("scan", "tree"):
        u = part.evaluate(pts[keep], method=method, tol=1e-7)
        np.testing.assert_allclose(u, online[keep], atol=1e-6)



def test_states_rounded_across_a_split_hyperplane_find_their_region(problem):
    # the tree sends a region to one side of a hyperplane when its vertices lie within
    # side_tol of that side; a state rounded just across it, within tol of the region, must
    # still find it (a vertex of the triple integrator on the feasible set's boundary evaluated
    # to NaN on an AMD EPYC, session 9).  Jitter of 4e-10 a coordinate violates a unit row by
    # at most 7e-10 in 3-D, inside tol = 1e-9.
    _, part = problem
    V = np.vstack([r.polytope.vertices() for r in part.regions])
    rng = np.random.default_rng(0)
    X = np.vstack([V + rng.uniform(-4e-10, 4e-10, V.shape) for _ in range(3)])
    scan = part.locate(X, method="scan", tol=1e-9)
    assert (scan >= 0).mean() > 0.3
    np.testing.assert_array_equal(part.locate(X, method="tree", tol=1e-9) >= 0, scan >= 0)
    u = part.evaluate(X, method="scan", tol=1e-9)
    for method in ("tree", "auto"):
        np.testing.assert_allclose(part.evaluate(X, method=method, tol=1e-9), u, rtol=0, atol=1e-8)

def test_tree_reports_structure(problem):
    _, part = problem
    tree = part.locator("tree")
    assert tree.depth >= 1
    assert tree.nbytes > 0
    assert tree.leaf_candidates.max() < len(part.regions)


def test_tree_leaves_test_fewer_rows_than_the_feasible_set(problem):
    # where a leaf decides the law, its states are tested against its single candidate's rows
    # or the feasible set's rows its candidates touch (test_points_just_outside_are_outside and
    # the box draws of the first test check the answers)
    _, part = problem
    A, b, row_ptr, rows = part._tree_domain
    m = part.feasible_set.n_constraints
    assert len(row_ptr) == len(part.locator("tree").leaf_law) + 1 and rows.max() < len(b)
    if part.nx > 2:
        assert np.diff(row_ptr).mean() < 0.5 * m


def test_tree_law_lookup_tests_each_leaf_against_enough_rows(example):
    # coupled masses N=5: 146 rows of the feasible set, and leaves whose single candidate has
    # fewer rows than it touches of the feasible set (a leaf that skipped its witness search
    # tested no row at all, and 2.7 % of box draws outside the domain got an input)
    _, part = example("coupled_masses_N5")
    tree = part.locator("tree")
    A, b, row_ptr, rows = part._tree_domain
    m = part.feasible_set.n_constraints
    single = (tree.leaf_candidates[:, 1] < 0) if tree.leaf_candidates.shape[1] > 1 else np.ones(len(row_ptr) - 1, bool)
    # every region of this partition touches the feasible set's boundary, so every leaf tests
    # a row; some single-candidate leaves test their region's rows (indices from m on)
    assert (np.diff(row_ptr) > 0).all() and (rows[row_ptr[:-1][single]] >= m).any()
    lb, ub = part.domain.bounding_box()
    X = np.random.default_rng(5).uniform(lb - 0.2 * (ub - lb), ub + 0.2 * (ub - lb), size=(50_000, part.nx))
    np.testing.assert_array_equal(part.evaluate(X, method="tree"), part.evaluate(X, method="scan"))


def test_auto_uses_the_tree_within_its_node_budget_and_the_scan_beyond(monkeypatch):
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    X = sample_feasible(q, 2_000, np.random.default_rng(3))
    within = empc.solve_explicit(q)
    assert within._auto_method == "tree"
    assert within.locator() is within.locator("tree")
    # the tree needs 747 inner nodes for 121 regions: a budget of 1 per region is exceeded
    monkeypatch.setattr(empc.partition, "AUTO_TREE_NODES_PER_REGION", 1)
    beyond = empc.solve_explicit(q)
    assert beyond._auto_method == "scan"
    assert beyond.locator() is beyond.locator("scan")
    assert "tree" not in beyond._locators  # the abandoned build is not kept
    np.testing.assert_array_equal(beyond.locate(X), within.locate(X))
    np.testing.assert_array_equal(beyond.evaluate_and_jacobian(X)[1], within.evaluate_and_jacobian(X)[1])
    regions, V, ids = within.regions, within._vertices, within.law_ids
    assert empc.lookup.BinarySearchTree.build(regions, V, ids, max_nodes=100) is None
    assert len(empc.lookup.BinarySearchTree.build(regions, V, ids, max_nodes=747).h) == 747


def test_large_batches_are_chunked(di_partition):
    _, part = di_partition
    X = np.random.default_rng(0).uniform(-5, 5, size=(70_000, 2))
    a = part.evaluate(X, method="tree")
    b = np.vstack([part.evaluate(X[i:i + 1000], method="scan") for i in range(0, len(X), 1000)])
    np.testing.assert_array_equal(a, b)


def test_bad_lookup_arguments(di_partition):
    _, part = di_partition
    with pytest.raises(DimensionError):
        part.locate(np.zeros((3, 3)))
    with pytest.raises(InvalidValueError):
        part.locate(np.zeros((3, 2)), method="bsp")
    with pytest.raises(InvalidValueError):
        part.locate(np.zeros((3, 2)), tol=-1.0)
    with pytest.raises(InvalidValueError):
        part.evaluate([[np.nan, 0.0]])


def _grid_probe_states(part, grid, rng):
    """Box draws 10 % past the feasible set, jittered region vertices, states just either side
    of every facet, and grid nodes: every way a state can meet a cell's proofs."""
    lb, ub = part.domain.bounding_box()
    V = np.vstack([r.polytope.vertices() for r in part.regions])
    probes = facet_probes(part, 1e-6)
    centres = np.vstack([r.interior_point for r in part.regions])
    nodes = lb + grid.step * rng.integers(0, grid.shape + 1, size=(5_000, part.nx))
    return np.vstack([rng.uniform(lb - 0.1 * (ub - lb), ub + 0.1 * (ub - lb), size=(20_000, part.nx)),
                      V + rng.uniform(-4e-10, 4e-10, V.shape), probes, probes - 2e-6 * (probes - centres.mean(0)),
                      nodes])


def _tree_laws(part, X, grid, tol=1e-9):
    u, J = np.empty((len(X), part.nu)), np.empty((len(X), part.nu, part.nx))
    law = part.locator("tree").evaluate_laws(X, tol, part._tree_domain, part.law_ids, *part._distinct_laws, u, J,
                                             grid=grid)
    return law, u, J


@pytest.mark.parametrize("cells", [4096, None])
def test_the_law_grid_gives_the_trees_answers(problem, cells):
    # the grid only skips work whose outcome it has proven on its cells' boxes: every answer
    # is the tree's without it, bit for bit, inside, outside and on every boundary
    _, part = problem
    D, d = part.feasible_set._unit[:2]
    lb, ub = part.domain.bounding_box()
    grid = empc.lookup.LawGrid.build(part.locator("tree"), D, d, part.law_ids, lb, ub, cells=cells)
    X = _grid_probe_states(part, grid, np.random.default_rng(5))
    with_grid, without = _tree_laws(part, X, grid), _tree_laws(part, X, None)
    for a, b in zip(with_grid, without):
        np.testing.assert_array_equal(a, b)
    # and it decides (a law, or outside) for many cells: 49 % of 8⁴ on the coarsest, in 4-D
    assert grid.decided > 0.4
    assert {-2, -1} <= set(np.unique(grid.law)) and (grid.law >= 0).any()


def test_the_law_grids_cells_claim_only_what_holds(problem):
    # each claim a cell makes, checked at states drawn in its box by the exact scan
    _, part = problem
    D, d = part.feasible_set._unit[:2]
    lb, ub = part.domain.bounding_box()
    grid = empc.lookup.LawGrid.build(part.locator("tree"), D, d, part.law_ids, lb, ub, cells=4096)
    rng = np.random.default_rng(8)
    cells = rng.choice(len(grid.law), size=min(400, len(grid.law)), replace=False)
    corner = lb + grid.step * np.array(np.unravel_index(cells, tuple(grid.shape))).T
    X = (corner[:, None, :] + grid.step * rng.uniform(size=(len(cells), 25, part.nx))).reshape(-1, part.nx)
    cell = np.repeat(cells, 25)
    region = part.locate(X, method="scan")
    law = np.where(region >= 0, part.law_ids[np.maximum(region, 0)], -1)
    outside = grid.law[cell] == -1
    assert outside.any() and (law[outside] == -1).all()
    decided = (grid.law[cell] >= 0) & (region >= 0)
    assert decided.any()
    np.testing.assert_array_equal(law[decided], grid.law[cell][decided])
    excess = X @ D.T - d  # the rows a cell does not list hold by more than its margin
    for n in np.flatnonzero(~outside):
        listed = grid.rows[grid.row_ptr[cell[n]]:grid.row_ptr[cell[n] + 1]]
        assert (np.delete(excess[n], listed) <= -grid.margin).all()


def test_a_large_law_lookup_builds_the_grid_once(monkeypatch):
    monkeypatch.setattr(empc.lookup, "GRID_MIN_STATES", 1_000)
    part = empc.solve_explicit(empc.examples.double_integrator().to_mpqp())
    lb, ub = part.domain.bounding_box()
    X = np.random.default_rng(3).uniform(lb, ub, size=(2_000, 2))
    part.evaluate(X[:999])
    assert "_grid" not in part.__dict__
    u = part.evaluate(X)
    grid = part.__dict__["_grid"]
    assert grid.nbytes > 0 and len(grid.law) == np.prod(grid.shape)
    part.jacobian(X)
    assert part.__dict__["_grid"] is grid
    np.testing.assert_array_equal(u, part.evaluate(X, method="scan"))
    monkeypatch.setattr(empc.lookup, "GRID_MAX_DIM", 1)
    fresh = empc.solve_explicit(empc.examples.double_integrator().to_mpqp())
    fresh.evaluate(X)
    assert "_grid" not in fresh.__dict__


def test_a_tol_beyond_the_grids_margin_does_not_use_it(di_partition):
    # states 5e-4 outside the feasible set lie in cells the grid proves outside; with
    # tol = 1e-3 they are inside, so the grid must stand aside
    _, part = di_partition
    D, d = part.feasible_set._unit[:2]
    lb, ub = part.domain.bounding_box()
    grid = empc.lookup.LawGrid.build(part.locator("tree"), D, d, part.law_ids, lb, ub)
    V = part.domain.vertices()
    X = V + 5e-4 * (V - V.mean(axis=0)) / np.linalg.norm(V - V.mean(axis=0), axis=1, keepdims=True)
    assert (part.locate(X, tol=1e-3) >= 0).all()
    law, _, _ = _tree_laws(part, X, grid, tol=1e-3)
    np.testing.assert_array_equal(law, _tree_laws(part, X, None, tol=1e-3)[0])
    assert (law >= 0).all()


@pytest.mark.parametrize("cells", [256, None])
def test_the_cell_index_gives_the_full_scans_answers(problem, cells):
    _, part = problem
    lb, ub = part.domain.bounding_box()
    scan = part.locator("scan")
    index = empc.lookup.CellIndex.build(scan, lb, ub, cells=cells)
    X = _grid_probe_states(part, index, np.random.default_rng(6))
    for tol in (1e-9, 1e-7):
        np.testing.assert_array_equal(index.locate(scan, X, tol), scan.locate(X, tol))
    # each cell lists every region its states may lie in, in increasing order
    inside = np.stack([(X @ r.polytope.A.T - r.polytope.b).max(axis=1) <= index.margin for r in part.regions], 1)
    t = (X - index.lo) * index.inv_step  # as the index finds a state's cell: outside where t rounds to the end
    cell = np.flatnonzero(np.all((t >= 0) & (t < index.shape), axis=1))
    flat = np.ravel_multi_index(tuple(t[cell].astype(int).T), tuple(index.shape))
    for n, c in zip(cell, flat):
        listed = index.regions[index.ptr[c]:index.ptr[c + 1]]
        assert set(np.flatnonzero(inside[n])) <= set(listed) and np.all(np.diff(listed) > 0)
    assert np.diff(index.ptr).mean() < 0.5 * len(part.regions) or len(part.regions) < 20


def test_a_large_scan_builds_the_cell_index_once(monkeypatch):
    monkeypatch.setattr(empc.lookup, "GRID_MIN_STATES", 1_000)
    part = empc.solve_explicit(empc.examples.triple_integrator(N=5).to_mpqp())
    lb, ub = part.domain.bounding_box()
    X = np.random.default_rng(4).uniform(lb - 0.1 * (ub - lb), ub + 0.1 * (ub - lb), size=(3_000, 3))
    reference = part.locator("scan").locate(X, 1e-9)
    part.locate(X[:999], method="scan")
    assert "_index" not in part.__dict__
    np.testing.assert_array_equal(part.locate(X, method="scan"), reference)
    index = part.__dict__["_index"]
    part.evaluate(X, method="scan")
    assert part.__dict__["_index"] is index and "_grid" not in part.__dict__
    # beyond the index's margin the full scan answers: states 5e-4 outside, tol = 1e-3
    V = part.domain.vertices()
    out = V + 5e-4 * (V - V.mean(axis=0)) / np.linalg.norm(V - V.mean(axis=0), axis=1, keepdims=True)
    Y = np.vstack([out] * 400)
    assert (part.locate(Y, method="scan", tol=1e-3) >= 0).all()


def test_the_cell_index_of_a_partition_stopped_by_a_limit_needs_no_feasible_set(monkeypatch):
    # over the regions' boxes: a stopped search records no feasible set, and projecting one
    # for a grid's box could cost more than the search
    monkeypatch.setattr(empc.lookup, "GRID_MIN_STATES", 1_000)
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    part = empc.solve_explicit(q, max_regions=40)
    assert part.feasible_set is None
    monkeypatch.setattr(type(q), "feasible_set", lambda self: pytest.fail("projected the feasible set"))
    scan = part.locator("scan")
    X = np.random.default_rng(9).uniform(scan.lb.min(0) - 1, scan.ub.max(0) + 1, size=(3_000, 3))
    np.testing.assert_array_equal(part.locate(X, method="scan"), scan.locate(X, 1e-9))
    assert "_index" in part.__dict__


def _most_inside_reference(part, X, tol=1e-9):
    """The lookup rule in plain numpy over every region: the smallest worst row violation, ties
    to the lowest index, -1 beyond ``tol``; also whether the answer is clear of rounding (the
    runner-up, or ``tol`` for a point outside, is more than 1e-12 away)."""
    worst = np.stack([(X @ r.polytope.A.T - r.polytope.b).max(axis=1) for r in part.regions], axis=1)
    order = np.sort(worst, axis=1)
    best = np.argmin(worst, axis=1)
    clear = np.where(order[:, 0] <= tol, order[:, 1] - order[:, 0] > 1e-12, order[:, 0] > tol + 1e-12)
    return np.where(order[:, 0] <= tol, best, -1), clear


def test_compiled_lookup_follows_the_most_inside_rule(problem):
    q, part = problem
    rng = np.random.default_rng(21)
    lb, ub = part.domain.bounding_box()
    X = rng.uniform(lb - 0.2 * (ub - lb), ub + 0.2 * (ub - lb), size=(20_000, q.nx))
    ref, clear = _most_inside_reference(part, X)  # where two regions tie to rounding, either is right
    assert clear.mean() > 0.99 and (ref < 0).any() and (ref >= 0).any()
    for method in ("scan", "tree"):
        idx = part.locate(X, method=method)
        np.testing.assert_array_equal(idx[clear], ref[clear])
        u, J = part.evaluate_and_jacobian(X, method=method)
        inside = idx >= 0
        gains, offsets = part._distinct_laws  # one representative per law, for every region of it
        K, k = gains[part.law_ids[idx[inside]]], offsets[part.law_ids[idx[inside]]]
        np.testing.assert_allclose(u[inside], np.einsum("nij,nj->ni", K, X[inside]) + k, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J[inside], K, rtol=0, atol=1e-12)
        assert np.isnan(u[~inside]).all() and np.isnan(J[~inside]).all()
        found = [part.regions[i] for i in idx[inside]]
        P, qv, r = np.stack([g.P for g in found]), np.stack([g.q for g in found]), np.array([g.r for g in found])
        x = X[inside]
        V = 0.5 * np.einsum("ni,nij,nj->n", x, P, x) + np.einsum("ni,ni->n", qv, x) + r
        Vc = part.value(X, method=method)
        np.testing.assert_allclose(Vc[inside], V, rtol=1e-12, atol=1e-12)
        assert np.isnan(Vc[~inside]).all()


def test_non_contiguous_states_are_read_as_given(problem):
    q, part = problem
    X = sample_feasible(q, 300, np.random.default_rng(4))
    wide = np.zeros((len(X), 2 * q.nx))
    wide[:, ::2] = X
    np.testing.assert_array_equal(part.evaluate(wide[:, ::2]), part.evaluate(X))
    np.testing.assert_array_equal(part.evaluate(np.asfortranarray(X)), part.evaluate(X))


def test_auto_does_not_start_a_tree_whose_side_table_is_too_large(monkeypatch):
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    monkeypatch.setattr(empc.partition, "AUTO_TREE_SIDE_ENTRIES", 1000)
    part = empc.solve_explicit(q)
    calls = []
    monkeypatch.setattr(empc.lookup.BinarySearchTree, "build", lambda *a, **k: calls.append(1))
    assert part._auto_method == "scan"
    assert not calls  # predicted, not tried


def test_auto_does_not_start_a_tree_whose_side_table_costs_too_much(monkeypatch):
    # the 905-region 6-D partition spent 0.9 s of its first call filling the side table of a
    # tree it then gave up; its cost (hyperplanes × vertices × nx) is predicted from the vertices
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    part = empc.solve_explicit(q)
    monkeypatch.setattr(empc.partition, "AUTO_TREE_SIDE_FLOPS", 1e5)  # TI5 needs 8.7e5
    calls = []
    monkeypatch.setattr(empc.lookup.BinarySearchTree, "build", lambda *a, **k: calls.append(1))
    assert part._auto_method == "scan"
    assert not calls


def test_auto_bounds_the_tree_build_by_its_work():
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    part = empc.solve_explicit(q)
    regions, V, ids = part.regions, part._vertices, part.law_ids
    full = empc.lookup.BinarySearchTree.build(regions, V, ids)
    assert empc.lookup.BinarySearchTree.build(regions, V, ids, max_work=1000) is None
    assert empc.lookup.BinarySearchTree.build(regions, V, ids, deadline=0.0) is None
    again = empc.lookup.BinarySearchTree.build(regions, V, ids, max_work=10**9)
    np.testing.assert_array_equal(again.children, full.children)


def test_auto_falls_back_to_the_scan_past_its_work_budget(monkeypatch):
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    monkeypatch.setattr(empc.partition, "AUTO_TREE_WORK_PER_SECOND", 1e-3)
    part = empc.solve_explicit(q)
    assert part._auto_method == "scan"
    assert "tree" not in part._locators


def test_regions_without_vertices_are_still_found(monkeypatch):
    q = empc.examples.coupled_masses(N=3).to_mpqp()
    part = empc.solve_explicit(q)
    X = sample_feasible(q, 3_000, np.random.default_rng(8))
    want = part.locate(X, method="scan")
    # the compiled walk fails on region 0, and Qhull and cddlib then fail too, from its point
    # and from a fresh centre alike
    bad = part.regions[0].polytope
    real, real_walk = empc.lookup.vertices, empc.lookup._walked_vertices

    def failing(A, b, interior=None):
        if A is bad.A:
            raise empc.SolverError("no vertices")
        return real(A, b, interior)

    def walk_failing(regions, max_bases):
        return [None if r.polytope is bad else V for r, V in zip(regions, real_walk(regions, max_bases))]

    monkeypatch.setattr(empc.lookup, "vertices", failing)
    monkeypatch.setattr(empc.lookup, "_walked_vertices", walk_failing)
    V = empc.lookup.region_vertices(part.regions)
    assert V[0] is None and all(v is not None for v in V[1:])
    scan = empc.lookup.StackedHalfspaces.build(part.regions, V)
    tree = empc.lookup.BinarySearchTree.build(part.regions, V, part.law_ids)
    assert np.all(np.isinf(scan.lb[0])) and (tree.leaf_candidates == 0).any(axis=1).all()
    np.testing.assert_array_equal(scan.locate(X, 1e-9), want)
    np.testing.assert_array_equal(tree.locate(X, 1e-9), want)


def test_vertices_are_retried_from_a_fresh_centre(monkeypatch):
    part = empc.solve_explicit(empc.examples.double_integrator().to_mpqp())
    real = empc.lookup.vertices

    def no_interior(A, b, interior=None):
        if interior is not None:
            raise empc.SolverError("feasible point is not clearly inside halfspace")
        return real(A, b)

    monkeypatch.setattr(empc.lookup, "vertices", no_interior)
    monkeypatch.setattr(empc.lookup, "_walked_vertices", lambda regions, max_bases: [None] * len(regions))
    for r, V in zip(part.regions, empc.lookup.region_vertices(part.regions)):
        assert V is not None and len(V) >= 3 and r.polytope.contains(V, tol=1e-7).all()


@pytest.fixture(scope="module")
def thin_six_state():
    """A 6-state partition of about 4,500 regions, some of them thin."""
    q = empc.examples.random_mpc(0, nx=6, N=3).to_mpqp()
    return q, empc.solve_explicit(q)


@pytest.mark.slow
def test_a_thin_region_does_not_break_the_first_lookup(thin_six_state):
    # region 255 of this partition: Qhull and cddlib both fail from its centre, 1.7e-7 from a facet
    q, part = thin_six_state
    # states of the domain (in 6-D, sampling the feasible set by projection took 107 s)
    X = empc.hit_and_run(part.domain, 2_000, rng=np.random.default_rng(9))
    u = part.evaluate(X)
    assert not np.isnan(u).any()
    np.testing.assert_allclose(u[:200], q.solve_many(X[:200]), atol=1e-6, rtol=0)


@pytest.mark.slow
def test_every_stored_ball_lies_in_its_region_so_a_thin_partition_loads(thin_six_state, tmp_path):
    # DAQP's Chebyshev radius exceeded the slack of its own centre by its tolerance, and
    # cddlib's float LP put the centres of four regions 4e-8 outside a kept row: the file
    # saved, and load refused it ("region 255: its Chebyshev ball does not lie in its polytope")
    _, part = thin_six_state
    for i, r in enumerate(part.regions):  # to the rounding of x = centre + s θ
        assert np.min(r.polytope.b - r.polytope.A @ r.interior_point) >= r.radius * (1 - 1e-9) - 1e-12, i
    part.save(tmp_path / "six.npz")
    loaded = empc.Partition.load(tmp_path / "six.npz")
    assert len(loaded.regions) == len(part.regions)


# ----------------------------------------------------------------------------- files
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    part = empc.solve_explicit(empc.examples.triple_integrator(N=3).to_mpqp())
    path = tmp_path_factory.mktemp("files") / "part.npz"
    part.save(path)
    return part, path


def _assert_same(a, b, what):
    """``a`` and ``b`` equal bit for bit: arrays (and their dtype), polytopes, tuples, values;
    an enum only as the same member."""
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype, what
        np.testing.assert_array_equal(a, b, err_msg=what)
    elif isinstance(a, empc.Polytope):
        _assert_same(a.A, b.A, f"{what}.A")
        _assert_same(a.b, b.b, f"{what}.b")
    elif isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), what
        for k, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{what}[{k}]")
    else:
        assert a == b and (type(a) is type(b) or not isinstance(a, Enum)), what


def test_round_trip_is_bit_exact(saved):
    part, path = saved
    loaded = empc.Partition.load(path)
    for f in dataclasses.fields(empc.Partition):
        if f.name not in ("regions", "mpqp"):
            _assert_same(getattr(part, f.name), getattr(loaded, f.name), f.name)
    for f in dataclasses.fields(empc.MPQP):
        _assert_same(getattr(part.mpqp, f.name), getattr(loaded.mpqp, f.name), f"mpqp.{f.name}")
    assert len(loaded.regions) == len(part.regions)
    for i, (a, b) in enumerate(zip(part.regions, loaded.regions)):
        for f in dataclasses.fields(empc.Region):
            _assert_same(getattr(a, f.name), getattr(b, f.name), f"regions[{i}].{f.name}")
    X = np.random.default_rng(1).uniform(-4, 4, size=(2000, 3))
    np.testing.assert_array_equal(loaded.evaluate(X), part.evaluate(X))


def _rewrite(path, out, **changes):
    with np.load(path) as f:
        data = {k: f[k] for k in f.files}
    for k, v in changes.items():
        if v is None:
            del data[k]
        else:
            data[k] = v
    np.savez(out, **data)


# numpy's np.load leaks its file handle when a file that starts like a zip archive is not one
# (it gives the handle to NpzFile, which raises): the truncated archive's ResourceWarning
@pytest.mark.filterwarnings("ignore:Exception ignored in. <_io.FileIO name='.*bad.npz'"
                            ":pytest.PytestUnraisableExceptionWarning")
@pytest.mark.parametrize(
    "corrupt",
    [
        lambda p, out: out.write_bytes(b"this is not an archive"),
        lambda p, out: out.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]),
        lambda p, out: np.savez(out, x=np.arange(3)),
        lambda p, out: _rewrite(p, out, version=np.array(99)),
        lambda p, out: _rewrite(p, out, Z=None),
        lambda p, out: _rewrite(p, out, polytope_b=np.zeros(3)),
        lambda p, out: _rewrite(p, out, z0=np.full_like(np.load(p)["z0"], np.nan)),
        lambda p, out: _rewrite(p, out, format=np.array("something.else")),
    ],
)
def test_malformed_files_raise_file_format_error(saved, tmp_path, corrupt):
    _, path = saved
    out = tmp_path / "bad.npz"
    corrupt(path, out)
    with pytest.raises(FileFormatError):
        empc.Partition.load(out)

