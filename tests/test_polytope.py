import numpy as np
import pytest

import empc
from empc import ArgumentError, DimensionError, InfeasibleError, InvalidValueError, Polytope, UnboundedError
from empc._hrep import minimal_rows
from empc.solvers import solve_lp


def test_box_basics():
    P = Polytope.from_box([-1, -2], [1, 2])
    assert P.dim == 2 and P.n_constraints == 4
    assert P.volume() == pytest.approx(8.0)
    c, r = P.chebyshev_ball()
    assert r == pytest.approx(1.0)
    assert abs(c[0]) < 1e-9
    V = P.vertices()
    assert len(V) == 4
    np.testing.assert_allclose(np.sort(np.abs(V), axis=0), [[1, 2]] * 4)
    assert P.contains([[0.0, 0.0], [1.0, 2.0], [1.1, 0.0]]).tolist() == [True, True, False]
    assert P.contains([1.0 + 1e-10, 0.0], tol=1e-9)


def test_minimal_removes_redundant_and_duplicate_rows():
    box = Polytope.from_box([-1, -1], [1, 1])
    A = np.vstack([box.A, [[1, 1], [2, 2], [1, 0], [0, 1]], box.A[:1] * 3])
    b = np.concatenate([box.b, [5.0, 2.0, 3.0, 1.0], box.b[:1] * 3])
    P = Polytope(A, b)
    M = P.minimal()
    assert M.n_constraints == 5  # the box plus x + y ≤ 1
    assert M.volume() == pytest.approx(3.5)
    assert P.equals(M)


def test_from_vertices_and_projection():
    rng = np.random.default_rng(0)
    V = rng.normal(size=(30, 3))
    P = Polytope.from_vertices(V)
    assert np.all(P.contains(V, tol=1e-9))
    # projection of a cube rotated about z onto (x, y) is the rotated square
    theta = 0.3
    R = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    cube = Polytope.from_box(-np.ones(3), np.ones(3)).affine_preimage(R.T)  # {R y : y ∈ cube}
    proj = cube.project([0, 1])
    assert proj.n_constraints == 4
    assert proj.volume() == pytest.approx(4.0)


def test_projection_of_simplex_cone_matches_brute_force():
    # {(x, y, z) ≥ 0, x + y + z ≤ 1} projects onto the triangle {x, y ≥ 0, x + y ≤ 1}
    P = Polytope(np.vstack([-np.eye(3), np.ones((1, 3))]), np.r_[0, 0, 0, 1.0])
    T = P.project([0, 1])
    assert T.volume() == pytest.approx(0.5)
    assert T.equals(Polytope(np.vstack([-np.eye(2), np.ones((1, 2))]), np.r_[0, 0, 1.0]))


def test_intersection_emptiness_boundedness():
    A = Polytope.from_box([0, 0], [1, 1])
    B = Polytope.from_box([2, 2], [3, 3])
    assert A.intersect(B).is_empty()
    assert not A.intersect(Polytope.from_box([0.5, 0.5], [2, 2])).is_empty()
    half = Polytope([[1.0, 0.0]], [1.0])
    assert not half.is_bounded
    with pytest.raises(UnboundedError):
        half.vertices()
    with pytest.raises(InfeasibleError):
        A.intersect(B).chebyshev_ball()
    assert A.is_full_dimensional()
    flat = Polytope(np.vstack([A.A, [[1, 0], [-1, 0]]]), np.r_[A.b, 0.5, -0.5])
    assert not flat.is_full_dimensional()
    assert flat.volume() == 0.0


@pytest.mark.parametrize(
    "make, error",
    [
        (lambda: Polytope([[1.0, np.nan]], [1.0]), InvalidValueError),
        (lambda: Polytope([[1.0, 0.0]], [np.inf]), InvalidValueError),
        (lambda: Polytope([[1.0, 0.0]], [1.0, 2.0]), DimensionError),
        (lambda: Polytope([1.0, 0.0], [1.0]), DimensionError),
        (lambda: Polytope("abc", [1.0]), ArgumentError),
        (lambda: Polytope.from_box([1, 0], [0, 1]), InvalidValueError),
        (lambda: Polytope.from_box([0, 0], [1, 1, 1]), DimensionError),
        (lambda: Polytope.from_vertices([[0, 0], [1, 1], [2, 2]]), InvalidValueError),
        (lambda: Polytope.from_box([0, 0], [1, 1]).contains(np.zeros((3, 3))), DimensionError),
        (lambda: Polytope.from_box([0, 0], [1, 1]).contains([[np.nan, 0.0]]), InvalidValueError),
        (lambda: Polytope.from_box([0, 0], [1, 1]).intersect(Polytope.from_box([0], [1])), DimensionError),
        (lambda: Polytope.from_box([0, 0], [1, 1]).project([0, 0]), InvalidValueError),
        (lambda: Polytope.from_box([0, 0], [1, 1]).intersect("box"), ArgumentError),
    ],
)
def test_bad_input_raises_a_typed_error(make, error):
    with pytest.raises(error):
        make()


def test_polytope_is_immutable():
    P = Polytope.from_box([0, 0], [1, 1])
    with pytest.raises(ValueError):
        P.A[0, 0] = 5.0
    with pytest.raises(AttributeError):
        P.A = np.eye(2)


def _square_pyramid():
    """Apex (0, 0, 1) over the square [-1, 1]² at z = 0: four facets meet at the apex."""
    A = [[0, 0, -1]] + [[s * 1.0, 0, 1] for s in (1, -1)] + [[0, s * 1.0, 1] for s in (1, -1)]
    return np.array(A, dtype=float), np.array([0, 1, 1, 1, 1], dtype=float)


def test_minimal_rows_with_vertices_on_a_degenerate_vertex():
    A, b = _square_pyramid()
    # a weakly redundant row touching only the apex, a redundant row, an exact duplicate
    A = np.vstack([A, [0, 0, 1], [1, 1, 0], A[1]])
    b = np.concatenate([b, [1, 5], b[1:2]])
    keep, V, incidence = minimal_rows(A, b, with_vertices=True)
    assert keep.tolist() == [0, 1, 2, 3, 4]
    expected = {(1, 1, 0), (1, -1, 0), (-1, 1, 0), (-1, -1, 0), (0, 0, 1)}
    assert {tuple(np.round(v, 9) + 0.0) for v in V} == expected
    for f, row in enumerate(keep):  # incidence says exactly which vertices lie on each facet
        on = np.abs(A[row] @ V.T - b[row]) < 1e-9
        assert np.array_equal(incidence[f], on)
    apex = np.flatnonzero(np.all(np.abs(V - [0, 0, 1]) < 1e-9, axis=1))
    assert incidence[:, apex].any(axis=1).sum() == 4  # the apex is on the four side facets


def random_polytopes(seed, count):
    """``count`` random polytopes ``(A, b)`` of 25 rows in 2 to 4 dimensions, the origin inside."""
    rng = np.random.default_rng(seed)
    for trial in range(count):
        yield rng.standard_normal((25, 2 + trial % 3)), rng.uniform(0.5, 2.0, 25)


def test_minimal_rows_agrees_with_lp_only_path_on_random_polytopes():
    for A, b in random_polytopes(3, 30):
        keep = minimal_rows(A, b)
        # a row is a facet iff dropping it enlarges the set: maximize its normal without it
        facets = []
        for i in range(len(b)):
            rest = np.arange(len(b)) != i
            res = solve_lp(-A[i], np.vstack([A[rest], A[i]]), np.r_[b[rest], b[i] + 1])
            facets.append(-res.fun > b[i] + 1e-9)
        assert keep.tolist() == np.flatnonzero(facets).tolist()


def test_minimal_rows_tests_only_the_rows_not_known_to_be_facets(monkeypatch):
    import empc._hrep as hrep

    for A, b in random_polytopes(5, 20):
        assert minimal_rows(A, b, facets=np.zeros(25, dtype=bool)).tolist() == minimal_rows(A, b).tolist()
    monkeypatch.setattr(hrep, "_dual_hull", lambda *args: None)  # where Qhull decides, it decides all
    for A, b in random_polytopes(5, 20):
        keep = minimal_rows(A, b)
        known = np.zeros(25, dtype=bool)
        known[keep[::2]] = True  # half the facets given: the LPs find the rest, and only them
        assert minimal_rows(A, b, facets=known).tolist() == keep.tolist()
        wrong = known.copy()
        wrong[np.setdiff1d(np.arange(25), keep)[:1]] = True  # a redundant row called a facet stays
        assert len(minimal_rows(A, b, facets=wrong)) == len(keep) + int(wrong.sum() > known.sum())


def test_twin_groups_are_the_components_a_brute_force_finds():
    import scipy.sparse.csgraph

    from empc._hrep import twin_groups

    rng = np.random.default_rng(2)
    for _ in range(40):
        k, n = int(rng.integers(1, 60)), int(rng.integers(1, 8))
        R = rng.standard_normal((k, n))
        twins = rng.integers(0, k, int(rng.integers(0, k + 1)))
        offsets = rng.uniform(-1, 1, (len(twins), n)) * 10.0 ** rng.uniform(-9, -5, (len(twins), 1))
        R = np.vstack([R, R[twins] + offsets])
        close = np.linalg.norm(R[:, None] - R[None], axis=2) <= 1e-6
        _, expected = scipy.sparse.csgraph.connected_components(close, directed=False)
        groups = twin_groups(R, 1e-6)
        # the same partition of the rows, whatever the labels
        assert np.array_equal(groups[:, None] == groups[None], expected[:, None] == expected[None])


@pytest.mark.parametrize("split", [False, True])
def test_grouped_redundancy_lps_keep_the_facets_serially_and_on_an_executor(split):
    """Where Qhull does not decide, the rows left to LPs are tested group by group (each
    against all rows but those its own group dropped), then taken in as one sequence of LPs
    would.  Two copies of each of three facets of a cube keep one of each, with and without an
    executor, also where the groups split the copies: where both copies of a facet are found
    redundant, each proven by the other, the second proof no longer holds once the first copy
    is gone, and its row is tested again."""
    import concurrent.futures

    from empc import _hrep

    A = np.vstack([np.eye(3), -np.eye(3), np.eye(3)])
    b = np.concatenate([np.ones(6), np.ones(3) + 1e-9])  # near copies of x_i ≤ 1
    A[6:] += 1e-9
    facets = np.array([False] * 3 + [True] * 3 + [False] * 3)
    groups = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8] if split else [0, 1, 2, 3, 4, 5, 0, 1, 2])
    tested = []  # for each call with rows to test: whether it began from all rows
    real = _hrep.redundancy_verdicts

    def recording(An, bn, alive, rows, *rest):
        if len(rows):
            tested.append(alive.all())
        return real(An, bn, alive, rows, *rest)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_hrep, "_dual_hull", lambda *args: None)  # as where Qhull fails
        mp.setattr(_hrep, "redundancy_verdicts", recording)
        serial = _hrep.minimal_rows(A, b, facets=facets, groups=groups)
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            parallel = _hrep.minimal_rows(A, b, facets=facets, groups=groups, executor=pool)
    assert serial.tolist() == parallel.tolist()
    assert len(serial) == 6 and set(serial.tolist()) >= {3, 4, 5}
    for i in range(3):  # one of each pair
        assert (i in serial) != (i + 6 in serial)
    retested = [everything for everything in tested if not everything]  # the replay's LPs
    assert len(retested) == (2 if split else 0)  # one pair both dropped, serially and on the pool


@pytest.mark.parametrize("decider", ["daqp", "cddlib"])
def test_minimal_rows_without_qhull_decides_by_proven_daqp_lps_or_cddlib(monkeypatch, decider):
    """Where Qhull fails (as on the 1,086 rows of a 6-D feasible set), each row the rays leave
    undecided gets an LP: DAQP's where its multipliers or a point prove the verdict, cddlib's
    otherwise; either way the facets are those the reference LPs find."""
    import empc._hrep as hrep
    monkeypatch.setattr(hrep, "_dual_hull", lambda *args: None)
    if decider == "cddlib":
        monkeypatch.setattr(hrep, "_facet_by_daqp", lambda *args: (None, None))
    decided = []
    real = hrep._facet_by_daqp
    monkeypatch.setattr(hrep, "_facet_by_daqp", lambda *args: decided.append(real(*args)) or decided[-1])
    rng = np.random.default_rng(4)
    for trial in range(20):
        n = 2 + trial % 4
        A = np.vstack([rng.standard_normal((30, n)), np.eye(n), -np.eye(n)])
        b = np.concatenate([rng.uniform(0.5, 2.0, 30) * np.linalg.norm(A[:30], axis=1), np.full(2 * n, 3.0)])
        keep = minimal_rows(A, b)
        facets = []
        for i in range(len(b)):
            rest = np.arange(len(b)) != i
            res = solve_lp(-A[i], np.vstack([A[rest], A[i]]), np.r_[b[rest], b[i] + 1])
            facets.append(-res.fun > b[i] + 1e-9 * np.linalg.norm(A[i]))
        assert keep.tolist() == np.flatnonzero(facets).tolist()
    proven = [v for v, _ in decided if v is not None]
    if decider == "daqp":
        assert len(proven) >= 0.9 * len(decided) and True in proven and False in proven
    else:
        assert proven == []


def test_dual_hull_test_in_chunks_gives_the_same_rows(monkeypatch):
    # the point-to-facet distances are formed in chunks (in higher dimensions the full matrix
    # reached 36,138 × 16,726); one row per chunk must give the same answer as one chunk
    rng = np.random.default_rng(5)
    A = rng.standard_normal((60, 4))
    b = rng.uniform(0.5, 2.0, 60)
    A = np.vstack([A, A[:5]])  # exact duplicates too
    b = np.concatenate([b, b[:5] + 0.1])
    whole = minimal_rows(A, b, with_vertices=True)
    monkeypatch.setattr(empc._hrep, "_DISTANCE_CHUNK", 1)
    chunked = minimal_rows(A, b, with_vertices=True)
    for w, c in zip(whole, chunked):
        np.testing.assert_array_equal(w, c)


def test_minimal_tolerance_drops_a_barely_cutting_row_only_when_asked():
    square = Polytope.from_box([-1, -1], [1, 1])
    cut = Polytope(np.vstack([square.A, [1.0, 1.0]]), np.r_[square.b, 2.0 - 1e-5])  # clips a corner
    assert cut.minimal().n_constraints == 5
    assert cut.minimal(tol=1e-3).n_constraints == 4


def test_slice_substitutes_the_fixed_coordinates():
    # the simplex x ≥ 0, x₁ + x₂ + x₃ ≤ 1 at x₂ = 0.25 is a triangle of legs 0.75 in (x₁, x₃)
    P = Polytope(np.vstack([-np.eye(3), np.ones((1, 3))]), np.array([0.0, 0.0, 0.0, 1.0]))
    S = P.slice({1: 0.25})
    assert S.dim == 2 and S.n_constraints == 3  # x₂ ≥ 0 holds there: dropped, not kept as 0 ≤ 0.25
    assert S.volume() == pytest.approx(0.75**2 / 2)
    assert S.contains([[0.7, 0.04], [0.5, 0.3]]).tolist() == [True, False]
    assert P.slice({0: 0.0, 1: 0.0}).vertices().ravel().tolist() == [0.0, 1.0]
    assert P.slice({1: -0.1}).is_empty()  # x₂ ≥ 0 violated: the section is empty, not the whole plane
    assert P.slice({1: 1.0}).chebyshev_ball()[1] == pytest.approx(0.0, abs=1e-9)  # the apex only


def test_slice_takes_a_row_perpendicular_to_the_free_coordinates_to_rounding_for_constant():
    # x₁ + 1e-14 x₂ ≤ 1 at x₁ = 1 - 1e-16: taken literally it would cut at x₂ ≤ 0.01
    P = Polytope(np.vstack([[1.0, 1e-14], np.eye(2)[1:], -np.eye(2)]), np.array([1.0, 5.0, 5.0, 5.0]))
    S = P.slice({0: 1.0 - 1e-16})
    assert S.vertices().ravel().tolist() == [-5.0, 5.0]


@pytest.mark.parametrize("fixed, error", [({0: 0.5, 1: 0.5}, DimensionError), ({2: 0.0}, InvalidValueError),
                                          ((0, 0.5), ArgumentError), ({0: None}, ArgumentError)], ids=repr)
def test_slice_bad_fixed(fixed, error):
    with pytest.raises(error, match="fixed"):
        Polytope.from_box([0, 0], [1, 1]).slice(fixed)
