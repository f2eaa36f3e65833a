"""The combinatorial enumerator: parity with the geometric walk, pruning against the exhaustive
search, honest limits under a fake clock, and parallel runs equal to the serial one."""

import concurrent.futures
import itertools

import numpy as np
import pytest

import empc
from empc import MPQP, EnumerationStatus, Polytope, Region
from empc._candidate import region_swaps
from empc._feasibility import chebyshev_centre
from empc._combinatorial import solve_combinatorial
from empc.solvers import solve_lp
from fuzz_problems import degenerate_mpqp


# one xdist worker runs the modules that share conftest's solved problems (pyproject.toml)
pytestmark = pytest.mark.xdist_group("solved_problems")


def keys(part):
    return sorted(r.active_set for r in part.regions)


def same_regions(a, b):
    """Equal partitions: the same active sets, each with the same rows and law."""
    ra = {r.active_set: r for r in a.regions}
    rb = {r.active_set: r for r in b.regions}
    assert ra.keys() == rb.keys()
    for k, r in ra.items():
        s = rb[k]
        np.testing.assert_allclose(r.polytope.A, s.polytope.A, atol=1e-12)
        np.testing.assert_allclose(r.polytope.b, s.polytope.b, atol=1e-12)
        np.testing.assert_allclose(r.Z, s.Z, atol=1e-12)
        np.testing.assert_allclose(r.z0, s.z0, atol=1e-12)


def thin_difference(a, b, scale_tol=100):
    """Active sets found by one method only, each with its radius relative to the box."""
    ra = {r.active_set: r.radius / a.stats["scale"] for r in a.regions}
    rb = {r.active_set: r.radius / b.stats["scale"] for r in b.regions}
    return {k: ra.get(k, rb.get(k)) for k in set(ra) ^ set(rb)}


# the partitions of the default (combinatorial) method come from conftest, shared with
# test_explicit and test_lookup
@pytest.mark.parametrize("name", ["double_integrator_N3", "double_integrator_N10", "triple_integrator_N5",
                                  "coupled_masses_N3", "coupled_masses_N5"])
def test_same_regions_as_the_walk_on_the_examples(name, example):
    q, comb = example(name)
    walk = empc.solve_explicit(q, method="geometric")
    assert comb.status is walk.status is EnumerationStatus.COMPLETE
    assert keys(comb) == keys(walk)
    # the same polytopes: every region's Chebyshev centre lies in the walk's region of that set
    by_key = {r.active_set: r for r in walk.regions}
    for r in comb.regions:
        assert by_key[r.active_set].polytope.contains(r.interior_point[None], tol=1e-9)[0]


@pytest.mark.slow
def test_same_regions_as_the_walk_on_triple_integrator_N10(example):
    q, comb = example("triple_integrator_N10")
    assert keys(comb) == keys(empc.solve_explicit(q, method="geometric"))


RANDOM = [(seed, 2) for seed in range(120)] + [(seed, 3) for seed in range(60)] + [(seed, 4) for seed in range(25)]


@pytest.mark.parametrize("seed,nx", RANDOM, ids=[f"nx{nx}-seed{s}" for s, nx in RANDOM])
def test_same_regions_as_the_walk_on_random_problems(seed, nx, random_problem):
    q, comb = random_problem(seed, nx=nx, N=2 if nx == 4 else None)
    walk = empc.solve_explicit(q, method="geometric")
    assert comb.status is EnumerationStatus.COMPLETE
    # where the two differ, the region is thin enough for the thinness tolerance to decide
    diff = thin_difference(comb, walk)
    assert all(r < 1e-5 for r in diff.values()), diff


# name: None for an example of conftest, (seed, nx) for random_mpc
SMALL = {"double_integrator_N3": None, "triple_integrator_N5": None,
         **{f"random_nx{nx}_seed{s}": (s, nx) for s, nx in itertools.product(range(8), (2, 3))}}


@pytest.fixture(scope="session")
def small(example, random_problem):
    """``small(name)``: ``(mpqp, partition)`` of a problem of ``SMALL``, solved once."""

    def get(name):
        return example(name) if SMALL[name] is None else random_problem(SMALL[name][0], nx=SMALL[name][1])

    return get


@pytest.mark.parametrize("name", SMALL)
def test_pruned_search_finds_what_the_exhaustive_one_does(name, small):
    q, pruned = small(name)
    full = empc.solve_explicit(q, exhaustive=True)
    assert full.status is EnumerationStatus.COMPLETE
    assert keys(pruned) == keys(full)
    assert pruned.stats["candidates"] <= full.stats["candidates"]


@pytest.mark.parametrize("seed", range(40))
def test_pruned_search_finds_what_the_exhaustive_one_does_on_degenerate_problems(seed):
    # the swaps from a region's dependent adds (region_swaps) keep only the circuit's rows of
    # the other sign: checked where rows are duplicated, scaled, parallel or sums of others
    q = degenerate_mpqp(seed)
    pruned, full = empc.solve_explicit(q), empc.solve_explicit(q, exhaustive=True)
    assert full.status is EnumerationStatus.COMPLETE
    assert keys(pruned) == keys(full)


def _swaps(M, active, adds, facets=(), nt=1, D=None, V=None):
    """``region_swaps`` of the mpLDP rows ``M`` (m, nz), with ``facets`` the region's λ rows
    that are facets (every row of the set the same hyperplane ``θ·1/√nt ≤ 1``), the
    right-hand sides ``D`` (m, nt + 1) and the region's vertices ``V`` (none: no filter)."""
    M = np.asarray(M, dtype=float)
    m, nz = M.shape
    A_lp = np.hstack([np.ones((m, nt)) / np.sqrt(nt), np.ones((m, 1))])
    is_facet = np.isin(np.arange(m), facets)
    D = np.zeros((m, nt + 1)) if D is None else np.asarray(D, dtype=float)
    V = np.zeros((0, nt)) if V is None else np.asarray(V, dtype=float)
    out_adds, out_swaps = np.zeros(m, dtype=np.int64), np.zeros((m * m, 2), dtype=np.int64)
    n_adds, n_swaps = region_swaps(M @ M.T, M, D, nz, np.array(active, dtype=np.int64),
                                   np.array(adds, dtype=np.int64), A_lp, np.ones(m), is_facet, V, out_adds, out_swaps)
    return out_adds[:n_adds].tolist(), sorted(map(tuple, out_swaps[:n_swaps].tolist()))


def test_a_swap_that_cannot_leave_anywhere_on_the_facet_is_dropped():
    # m_2 = m_0 + m_1: adding 2 leaves 0 or 1, whichever multiplier reaches zero first, λ_0 or
    # λ_1 (β of the same size): λ_A = -D_A [θ; 1] here (K_AA = I)
    M = [[1, 0], [0, 1], [1, 1]]
    facet_vertex = [[np.sqrt(1.0)]]  # θ = 1: the facet θ ≤ 1 of a 1-D region [-1, 1]
    V = [[-1.0], facet_vertex[0]]
    # λ_0 = 1 and λ_1 = 5 on the facet: 0 leaves, always
    assert _swaps(M, [0, 1], [2], D=[[0, -1], [0, -5], [0, 0]], V=V) == ([], [(2, 0)])
    # λ_1 = 10 θ: 10 on the facet (only its vertex counts; -10 at the other end)
    assert _swaps(M, [0, 1], [2], D=[[0, -1], [-10, 0], [0, 0]], V=V) == ([], [(2, 0)])
    # λ_1 = θ / 2: 1 leaves
    assert _swaps(M, [0, 1], [2], D=[[0, -1], [-0.5, 0], [0, 0]], V=V) == ([], [(2, 1)])
    # equal on the facet: both may leave
    assert _swaps(M, [0, 1], [2], D=[[0, -1], [-1, 0], [0, 0]], V=V) == ([], [(2, 0), (2, 1)])
    # a 2-D region whose facet x + y = √2 runs from (√2, 0) to (0, √2): λ_0 = 1 everywhere,
    # λ_1 = 3x/√2, below λ_0 near (0, √2) only; both leave somewhere
    r = np.sqrt(2.0)
    V2 = [[r, 0.0], [0.0, r], [-1.0, -1.0]]
    D2 = [[0, 0, -1], [-3 / r, 0, 0], [0, 0, 0]]
    assert _swaps(M, [0, 1], [2], nt=2, D=D2, V=V2) == ([], [(2, 0), (2, 1)])
    # without vertices, no filter
    assert _swaps(M, [0, 1], [2], D=[[0, -1], [0, -5], [0, 0]]) == ([], [(2, 0), (2, 1)])


def test_a_dependent_add_swaps_only_the_rows_of_the_other_sign():
    # m_1 = m_0 (a tighter bound on the same direction): across the facet row 1 replaces row 0
    assert _swaps([[1.0], [1.0]], [0], [1]) == ([], [(1, 0)])
    # m_1 = -m_0 (the opposite bound): both active only on a thin set, nothing lies beyond
    assert _swaps([[1.0], [-1.0]], [0], [1]) == ([], [])
    # m_2 = m_0 + m_1: adding 2 leaves 0 or 1; m_2 = m_0 - m_1 leaves 0 only
    for row, leaving in (([1, 1], [(2, 0), (2, 1)]), ([1, -1], [(2, 0)])):
        assert _swaps([[1, 0], [0, 1], row], [0, 1], [2]) == ([], leaving)
    # in any order of the rows: m_0 = m_1 + m_2 with 1 and 2 active and 0 added
    assert _swaps([[1, 1], [1, 0], [0, 1]], [1, 2], [0]) == ([], [(0, 1), (0, 2)])
    # an independent add stays an add
    assert _swaps(np.eye(3), [0, 1], [2]) == ([2], [])
    # a λ row on the facet's own hyperplane (a degenerate region) leaves whatever its sign
    assert _swaps([[1.0], [-1.0]], [0], [1], facets=[0]) == ([], [(1, 0)])


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_compiled_chebyshev_ball_is_the_lps(n):
    # random polytopes about the origin, some with duplicated rows and a box that binds
    from scipy.optimize import linprog

    rng = np.random.default_rng(n)
    for trial in range(50):
        m = int(rng.integers(n + 1, 40))
        A = rng.normal(size=(m, n))
        if trial % 3 == 0:
            A[1] = A[0]  # a duplicated row: a degenerate vertex
        A /= np.linalg.norm(A, axis=1)[:, None]
        b = rng.uniform(0.01, 2.0, size=m)
        hi = np.full(n, 0.5 if trial % 2 else 3.0)
        G = np.vstack([np.hstack([A, np.ones((m, 1))]), np.hstack([np.eye(n), np.zeros((n, 1))]),
                       np.hstack([-np.eye(n), np.zeros((n, 1))]), np.eye(n + 1)[-1:]])
        h = np.concatenate([b, hi, hi, [4.0]])
        x = np.zeros(n + 1)
        x[-1] = b.min()
        assert chebyshev_centre(G, h, x, np.zeros(len(h)))
        c = np.zeros(n + 1)
        c[-1] = -1.0
        ref = linprog(c, A_ub=G, b_ub=h, bounds=[(None, None)] * (n + 1), method="highs")
        assert np.all(G @ x <= h + 1e-10)  # rounding of the steps: the caller certifies the ball
        assert x[-1] == pytest.approx(-ref.fun, abs=1e-9)


# ----------------------------------------------------------------------------- degeneracy
def test_weakly_active_row_on_a_whole_region_gives_one_region():
    # row 2 duplicates the sum of rows 0 and 1 in z, and holds with equality wherever both
    # do: on the region where 0 and 1 are active it is weakly active (slack ≡ 0, λ ≡ 0), and
    # A and A ∪ {2} used to be output as two identical regions (volumes 1.33x the set)
    H, F = np.eye(2), -np.eye(2)
    G = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    S = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    w = np.array([0.5, 0.5, 1.0, 2.0, 2.0])
    q = MPQP(H, F, G, w, S, domain=Polytope.from_box([-2, -2], [2, 2]))
    part = empc.solve_explicit(q)
    area = sum(r.polytope.volume() for r in part.regions)
    assert area == pytest.approx(16.0, rel=1e-9)
    assert len(keys(part)) == len(set(keys(part)))
    assert part.verify(n=300).ok


def test_row_hashes_are_linear_modulo_2_64_and_refuse_what_they_cannot_hash():
    from empc._hrep import _HASH_MULTIPLIERS, row_hashes

    rng = np.random.default_rng(3)
    keys = rng.integers(-2**61, 2**61, (200, 5)).astype(float)
    expected = [sum(int(k) * int(c) for k, c in zip(row, _HASH_MULTIPLIERS)) % 2**64 for row in keys]
    assert row_hashes(keys).tolist() == expected
    assert np.array_equal(row_hashes(0.0 - keys), np.uint64(0) - row_hashes(keys))
    assert row_hashes(keys[:, :0]).tolist() == [0] * 200
    for bad in (2.0**62, -2.0**62, np.nan, np.inf):
        spoiled = keys.copy()
        spoiled[7, 2] = bad
        assert row_hashes(spoiled) is None
    assert row_hashes(np.zeros((2, 65))) is None


@pytest.mark.parametrize("hashes", ["real", "colliding", "mirrors colliding", "too large"])
def test_distinct_planes_and_their_mirrors(hashes, monkeypatch):
    from empc import _combinatorial
    from empc._hrep import plane_table

    if hashes == "colliding":  # every key one hash: the exact check must notice
        monkeypatch.setattr(_combinatorial, "row_hashes", lambda keys: np.zeros(len(keys), dtype=np.uint64))
    rng = np.random.default_rng(7)
    keys = rng.integers(-3, 4, (300, 3)).astype(float)
    if hashes == "too large":
        keys[0, 0] = 2.0**63
    if hashes == "mirrors colliding":  # the first column alone, distinct but for one key whose
        # hash is the negation of row 99's although the key is not: only the mirror check sees it
        monkeypatch.setattr(_combinatorial, "row_hashes", lambda keys: keys[:, 0].astype(np.int64).view(np.uint64))
        keys[:, 0] = np.arange(1, 301)
        keys = np.vstack([keys, [[-100.0, -keys[99, 1] + 1, -keys[99, 2]]]])
        assert not plane_table(keys, _combinatorial.row_hashes(keys))[2]
    keys = np.vstack([keys, -keys[:40]]) + 0.0
    first, mirrored = _combinatorial._distinct_planes(keys)
    rows = [tuple(k) for k in keys]
    expected = sorted({row: i for i, row in reversed(list(enumerate(rows)))}.values())
    assert first.tolist() == expected
    present = set(rows)
    assert mirrored.tolist() == [tuple(0.0 - keys[i]) in present for i in first]


@pytest.mark.parametrize("name", ["triple_integrator_N5", "coupled_masses_N5", "random_nx3_seed1"])
def test_the_feasible_set_is_in_minimal_representation(name, example, small):
    # rows on hyperplanes that support it are facets by construction; only near twins and
    # rows kept without support go through the redundancy LPs
    domain = (small if name.startswith("random") else example)(name)[1].domain
    assert domain.minimal().n_constraints == domain.n_constraints


@pytest.mark.parametrize("problem", ["coupled_masses_N5", "random_nx3_seed1", "degenerate_4", "degenerate_7",
                                     "degenerate_30"])
def test_support_certificates_hold_and_certify_nothing_false(problem, monkeypatch):
    # a lone facet row certified by multipliers on its region's active set and the facet's
    # constraint needs no LP: each such row must be one the LPs find supporting, a lowered
    # row or multipliers on the wrong rows must not pass, and on the plain problems most
    # primal rows must pass (degenerate_4's one primal row is not certified)
    from empc import _combinatorial
    from empc._supports import certified_supports

    q = {"coupled_masses_N5": lambda: empc.examples.coupled_masses(N=5).to_mpqp(),
         "random_nx3_seed1": lambda: empc.examples.random_mpc(1, nx=3).to_mpqp()}.get(
        problem, lambda: degenerate_mpqp(int(problem.split("_")[1])))()
    calls = []

    def spy(*args):
        calls.append((args, certified_supports(*args)))
        return calls[-1][1]

    monkeypatch.setattr(_combinatorial, "certified_supports", spy)
    empc.solve_explicit(q)
    (A_lp, b_lp, radius, rows_of, A, b, tol), certified = calls[0]
    tried = np.array([len(rows) > 0 for rows in rows_of])
    assert tried.any()
    if not problem.startswith("degenerate"):
        assert certified.sum() >= 0.9 * tried.sum()
    nz = A_lp.shape[1] - A.shape[1]
    verdicts = _combinatorial.support_verdicts(A[certified], b[certified], nz, A_lp, b_lp, radius, (tol, 1e-5))
    assert np.all(verdicts == _combinatorial.SUPPORTS)
    assert not certified_supports(A_lp, b_lp, radius, rows_of, A, b - 10 * tol, tol).any()
    rng = np.random.default_rng(0)
    wrong = [tuple(sorted(rng.choice(len(b_lp), size=min(len(rows), len(b_lp)), replace=False))) if len(rows) else ()
             for rows in rows_of]
    chance = certified_supports(A_lp, b_lp, radius, wrong, A, b, tol)
    lp = _combinatorial.support_verdicts(A[chance], b[chance], nz, A_lp, b_lp, radius, (tol, 1e-5))
    assert np.all(lp == _combinatorial.SUPPORTS)
    assert not certified_supports(A_lp, b_lp, None, rows_of, A, b, tol).any()


def test_a_support_certificate_charges_its_residual():
    # {x : ∃z, z - x ≤ 1, -z ≤ 0, |x| ≤ 5} = [-1, 5]: rows 0 and 1 combine into -x ≤ 1 exactly;
    # row 0 alone fits -x ≤ 0.5 only in least squares (λ = 1/2, residual (1/2, -1/2)), whose
    # λᵀw = 1/2 would pass without the residual's charge although the row cuts [-1, -1/2]
    from empc._supports import certified_supports

    A_lp = np.array([[1.0, -1.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    w = np.array([1.0, 0.0, 5.0, 5.0])
    radius = np.array([10.0, 10.0])
    a = np.array([[-1.0], [-1.0], [-1.0]])
    got = certified_supports(A_lp, w, radius, [(0, 1), (0,), (0, 1)], a, np.array([1.0, 0.5, 1.0 - 1e-6]), 1e-9)
    assert got.tolist() == [True, False, False]


@pytest.mark.parametrize("seed", range(0, 40, 3))
def test_the_feasible_set_of_a_degenerate_problem_is_minimal(seed):
    domain = empc.solve_explicit(degenerate_mpqp(seed)).domain
    assert domain.minimal().n_constraints == domain.n_constraints


def test_feasible_set_far_from_the_box_centre_is_found():
    # 6 parameters, the feasible set a thin slab away from the domain's centre: the start set
    # comes from a deep interior point of the lifted set, not from the box centre
    rng = np.random.default_rng(3)
    nz, nx = 2, 6
    G = np.vstack([np.eye(nz), -np.eye(nz), rng.normal(size=(6, nz))])
    S = np.vstack([np.zeros((2 * nz, nx)), rng.normal(size=(6, nx))])
    w = np.concatenate([np.ones(2 * nz), np.full(6, 0.3)])
    Gx = np.zeros((2, nz))  # 3.5 ≤ x_1 ≤ 4 only
    Sx = np.zeros((2, nx))
    Sx[0, 0], Sx[1, 0] = 1.0, -1.0
    q = MPQP(np.eye(nz), rng.normal(size=(nz, nx)), np.vstack([G, Gx]), np.concatenate([w, [-3.5, 4.0]]),
             np.vstack([S, Sx]), domain=Polytope.from_box(-5 * np.ones(nx), 5 * np.ones(nx)))
    part = empc.solve_explicit(q)
    assert part.status is EnumerationStatus.COMPLETE and len(part.regions) > 0
    rep = part.verify(n=300, rng=np.random.default_rng(0))
    assert rep.ok, rep.summary()


# ----------------------------------------------------------------------------- limits
class FakeClock:
    """A clock that advances one second at each reading."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        self.now += 1.0
        return self.now


def run_with_clock(q, time_limit):
    return solve_combinatorial(q, region_tol=1e-8, max_regions=100_000, time_limit=time_limit, executor=None,
                               progress=False, exhaustive=False, clock=FakeClock())


# random_nx3_seed1 reads the clock 144 times: 145 runs, one to each deadline (slow)
@pytest.mark.parametrize("name", ["double_integrator_N3", pytest.param("random_nx3_seed1", marks=pytest.mark.slow)])
def test_every_deadline_gives_an_honest_status(name, small):
    q, full = small(name)
    exact = {r.active_set: r for r in full.regions}
    readings = FakeClock()
    solve_combinatorial(q, region_tol=1e-8, max_regions=100_000, time_limit=np.inf, executor=None,
                        progress=False, exhaustive=False, clock=readings)
    statuses = set()
    for limit in range(1, int(readings.now) + 2):
        part = run_with_clock(q, float(limit))
        statuses.add(part.status)
        if part.status is EnumerationStatus.COMPLETE:
            assert keys(part) == keys(full)
            assert part.feasible_set is not None
        else:
            assert part.status is EnumerationStatus.TIME_LIMIT
            assert part.feasible_set is None  # never a domain with rows missing
            for r in part.regions:  # every region found so far is exact
                np.testing.assert_allclose(r.polytope.A, exact[r.active_set].polytope.A, atol=1e-12)
                np.testing.assert_allclose(r.Z, exact[r.active_set].Z, atol=1e-12)
    assert statuses == {EnumerationStatus.TIME_LIMIT, EnumerationStatus.COMPLETE}


def test_deadline_before_the_first_candidate_gives_an_empty_time_limited_partition(example):
    part = run_with_clock(example("double_integrator_N3")[0], 1.0)
    assert part.status is EnumerationStatus.TIME_LIMIT and len(part.regions) == 0
    assert np.isnan(part.evaluate(np.zeros((3, 2)))).all()


def test_region_limit_is_never_exceeded(example):
    q, part = example("triple_integrator_N5")
    total = len(part.regions)
    for limit in (1, 2, 9, total - 1, total, total + 1):
        part = empc.solve_explicit(q, max_regions=limit)
        assert len(part.regions) == min(limit, total)
        expected = EnumerationStatus.REGION_LIMIT if limit < total else EnumerationStatus.COMPLETE
        assert part.status is expected


def test_progress_line(capsys, example):
    empc.solve_explicit(example("triple_integrator_N5")[0], progress=True)
    err = capsys.readouterr().err
    assert "regions 121" in err and "candidates" in err and "frontier" in err and err.endswith("\n")
    empc.solve_explicit(example("double_integrator_N3")[0])
    assert capsys.readouterr().err == ""


def test_the_collector_resumes_without_walking_what_the_search_made():
    import gc

    from empc._combinatorial import _collector_paused

    assert gc.isenabled() and gc.get_freeze_count() == 0
    with _collector_paused():
        made = [[i] for i in range(10_000)]
    # in the oldest generation, not all young at once (a collection would walk them all)
    oldest = {id(o) for o in gc.get_objects(generation=2)}
    assert all(id(o) in oldest for o in made) and gc.get_count()[0] < 100
    # a caller's frozen objects stay frozen: the collector then resumes plainly
    del made, oldest
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        with _collector_paused():
            made = [[i] for i in range(1_000)]
        assert gc.get_freeze_count() == frozen and gc.isenabled() and len(made) == 1_000
    finally:
        gc.unfreeze()


def test_the_collector_is_paused_during_the_search_only(example, monkeypatch):
    import gc

    from empc import _combinatorial

    q = example("double_integrator_N3")[0]
    search, seen = _combinatorial.search_regions, []

    def recording(*args, **kwargs):
        seen.append(gc.isenabled())
        return search(*args, **kwargs)

    monkeypatch.setattr(_combinatorial, "search_regions", recording)
    assert gc.isenabled()
    empc.solve_explicit(q)
    assert seen == [False] and gc.isenabled()
    gc.disable()
    try:
        empc.solve_explicit(q)
        assert not gc.isenabled()  # a caller's choice stands
    finally:
        gc.enable()

    def failing(*args, **kwargs):
        raise RuntimeError("search failed")

    monkeypatch.setattr(_combinatorial, "search_regions", failing)
    with pytest.raises(RuntimeError, match="search failed"):
        empc.solve_explicit(q)
    assert gc.isenabled()


# ----------------------------------------------------------------------------- parallel
def same_as_serial(parallel, serial):
    """The serial partition, region for region and in the same order."""
    assert parallel.status is serial.status
    assert [r.active_set for r in parallel.regions] == [r.active_set for r in serial.regions]
    same_regions(parallel, serial)
    if serial.feasible_set is not None:
        np.testing.assert_allclose(parallel.feasible_set.A, serial.feasible_set.A, atol=1e-12)
        np.testing.assert_allclose(parallel.feasible_set.b, serial.feasible_set.b, atol=1e-12)
    counters = ("candidates", "infeasible", "thin", "dependent", "full_dimensional", "duplicates", "waves")
    assert {k: parallel.stats[k] for k in counters} == {k: serial.stats[k] for k in counters}


@pytest.fixture
def small_tasks(monkeypatch):
    """Tasks of 5 candidates: many chunks in flight even on the small problems here."""
    from empc import _parallel

    monkeypatch.setattr(_parallel, "TASK_CHUNK", 5)


def test_process_pool_gives_the_serial_partition(example, small_tasks):
    q, serial = example("coupled_masses_N3")
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        parallel = empc.solve_explicit(q, executor=pool)
    same_as_serial(parallel, serial)
    assert parallel.stats["tasks"] >= parallel.stats["candidates"] / 5 > 1
    for r in parallel.regions:  # read-only, as the serial search's
        assert not (r.polytope.A.flags.writeable or r.Z.flags.writeable or r.L.flags.writeable)


def test_dask_cluster_gives_the_serial_partition(example, small_tasks):
    distributed = pytest.importorskip("distributed")
    q, serial = example("triple_integrator_N5")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        parallel = empc.solve_explicit(q, executor=client.get_executor())
    same_as_serial(parallel, serial)


@pytest.mark.parametrize("name, workers", [("triple_integrator_N5", 3), ("random_nx3_seed1", 4),
                                           ("double_integrator_N3", 1)])
def test_every_number_of_workers_gives_the_serial_partition(name, workers, small, small_tasks):
    # threads: the tasks are the same, and the test stays cheap
    q, serial = small(name)
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        parallel = empc.solve_explicit(q, executor=pool)
        exhaustive = empc.solve_explicit(q, executor=pool, exhaustive=True)
    same_as_serial(parallel, serial)
    same_as_serial(exhaustive, empc.solve_explicit(q, exhaustive=True))


@pytest.mark.parametrize("seed", [4, 6, 16, 40, 41, 0, 1, 2])
def test_the_executor_gives_the_serial_partition_of_degenerate_problems(seed, small_tasks):
    # duplicated, summed, scaled and zero rows: regions built apart (rows merged, rows
    # identically weakly active) come back from the workers as objects
    q = degenerate_mpqp(seed)
    serial = empc.solve_explicit(q)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        parallel = empc.solve_explicit(q, executor=pool)
    same_as_serial(parallel, serial)


@pytest.mark.parametrize("seed", [36, 1])
def test_the_feasible_set_where_qhull_fails_is_the_same_on_a_pool(seed, monkeypatch):
    # where Qhull fails (as on the 6-state random_mpc(0, nx=6, N=3)), the rows left to LPs go
    # by groups of near twins, on the workers where there is an executor: the same rows
    # serially and on a process pool, minimal, and those Qhull keeps where it decides but for
    # facets that cut less than the LPs' tolerance (seed 36: four rows left to LPs, two of
    # them twins, one of which cuts 6.5e-10 beyond the other)
    from empc import _hrep

    q = degenerate_mpqp(seed)
    decided = empc.solve_explicit(q)
    monkeypatch.setattr(_hrep, "_dual_hull", lambda *args: None)  # Qhull runs on the driver
    serial = empc.solve_explicit(q)
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        parallel = empc.solve_explicit(q, executor=pool)
    for part in (serial, parallel):
        np.testing.assert_array_equal(part.feasible_set.A, serial.feasible_set.A)
        np.testing.assert_array_equal(part.feasible_set.b, serial.feasible_set.b)
        assert part.feasible_set.minimal().n_constraints == part.feasible_set.n_constraints
    by_lps, by_qhull = serial.feasible_set, decided.feasible_set
    distance = np.abs(by_qhull.A[:, None] - by_lps.A[None]).sum(axis=2) + np.abs(by_qhull.b[:, None] - by_lps.b[None])
    assert np.all(distance.min(axis=0) == 0.0)  # every row kept is one Qhull keeps
    for a, beta in zip(by_qhull.A[distance.min(axis=1) > 0], by_qhull.b[distance.min(axis=1) > 0]):
        assert -solve_lp(-a, by_lps.A, by_lps.b).fun <= beta + 1e-9


@pytest.mark.slow
def test_the_six_state_feasible_set_is_the_same_on_a_pool():
    # Qhull fails on its 1,086 rows; 31 are left to LPs, in groups of near twins
    q = empc.examples.random_mpc(0, nx=6, N=3).to_mpqp()
    serial = empc.solve_explicit(q)
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        parallel = empc.solve_explicit(q, executor=pool)
    np.testing.assert_array_equal(parallel.feasible_set.A, serial.feasible_set.A)
    np.testing.assert_array_equal(parallel.feasible_set.b, serial.feasible_set.b)


@pytest.mark.parametrize("problem", ["random_nx3_seed1", "degenerate seed 1"])
def test_a_candidates_outcome_does_not_depend_on_its_batch(problem, small):
    # the serial search and an executor cut the queue into different chunks: every candidate
    # must get the same outcome (moves, swaps filtered by the region's vertices, key) in any,
    # whatever the mix of kinds that the batch's packed outcomes interleave
    import time

    from empc._candidates import Kind, evaluate
    from empc._combinatorial import search_regions
    from empc._mpldp import to_mpldp

    q = degenerate_mpqp(1) if problem.startswith("degenerate") else small(problem)[0]
    P = to_mpldp(q)
    search = search_regions(q, P, 2e-8, 10_000, np.inf, False, False, time.perf_counter)
    queue = search.candidates + [c + (j,) for c in search.candidates[:20] for j in range(P.m) if j not in c][:200]
    queue = list(dict.fromkeys(tuple(sorted(c)) for c in queue))

    def moves(size):
        out = []
        for start in range(0, len(queue), size):
            out += [(o.kind, o.adds, o.drops, o.swaps, o.key, o.by_daqp, o.region is None)
                    for o in evaluate(P, q, queue[start:start + size], 2e-8, False)]
        return out

    whole = moves(len(queue))
    assert any(kind is Kind.REGION and swaps for kind, _, _, swaps, *_ in whole)
    assert {kind for kind, *_ in whole} >= {Kind.REGION, Kind.INFEASIBLE}
    if problem.startswith("degenerate"):  # keys that are not the candidate, dependent sets
        assert any(kind is Kind.REGION and key != c for (kind, *_, key, _, _), c in zip(whole, queue))
        assert any(kind is Kind.DEPENDENT and (adds or drops) for kind, adds, drops, *_ in whole)
    for size in (1, 7, 64):
        assert moves(size) == whole


def test_the_batch_kernels_agree_with_their_numpy_and_per_region_forms(example):
    # walk_rows against the numpy gathering it replaced; region_moves against region_swaps
    # called region by region with the region's vertices, as the search did before
    import time

    from empc._candidate import FREE, KIND_REGION, evaluate_batch, walk_rows
    from empc._candidates import _walked_moves, _walked_regions
    from empc._combinatorial import search_regions
    from empc._mpldp import to_mpldp

    q = example("coupled_masses_N5")[0]
    P = to_mpldp(q)
    search = search_regions(q, P, 2e-8, 10_000, np.inf, False, False, time.perf_counter)
    queue = search.candidates[:300]
    n, m, nt, p = len(queue), P.m, P.ntheta, len(P.theta_b)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum([len(a) for a in queue], out=ptr[1:])
    flat = np.array([j for a in queue for j in a], dtype=np.int64)
    kinds, flags = np.empty(n, dtype=np.int8), np.empty((n, m), dtype=np.int8)
    thetas, radii = np.zeros((n, nt)), np.full(n, np.nan)
    moves, n_adds, n_drops = np.zeros((n, m), dtype=np.int64), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    live_A, live_b = np.zeros((n, m, nt + 1)), np.zeros((n, m))
    evaluate_batch(P.K, P.M, P.D, P.d_scale, P.nz, P.theta_A, P.theta_b, P.lo, P.hi, 2e-8, 1e-7, 4.0, False, flat,
                   ptr, kinds, flags, thetas, radii, moves, n_adds, n_drops, live_A, live_b)
    chosen = np.flatnonzero(~np.isnan(radii))
    # the numpy form
    mask = np.concatenate([live_b[chosen] < FREE, np.ones((len(chosen), p), dtype=bool)], axis=1)
    slack = live_b[chosen] - np.einsum("kij,kj->ki", live_A[chosen, :, :nt], thetas[chosen])
    certified = np.minimum(np.min(slack, axis=1, where=mask[:, :m], initial=np.inf),
                           np.min(P.theta_b[None] - thetas[chosen] @ P.theta_A.T, axis=1, initial=np.inf))
    walk = (certified > 2e-8) & (mask.sum(axis=1) > nt)
    k = len(chosen)
    taken = mask & walk[:, None]
    A_rows = np.concatenate([live_A[chosen, :, :nt], np.broadcast_to(P.theta_A, (k, p, nt))], axis=1)[taken]
    ids = np.nonzero(taken)[1]
    got_walk, got_certified = np.zeros(k, dtype=bool), np.zeros(k)
    got_A, got_b = np.empty((k * (m + p), nt)), np.empty(k * (m + p))
    got_ids, row_ptr = np.empty(k * (m + p), dtype=np.int64), np.zeros(k + 1, dtype=np.int64)
    walked_count = walk_rows(live_A, live_b, chosen, P.theta_A, P.theta_b, thetas, 2e-8, got_walk, got_certified, got_A,
                             got_b, got_ids, row_ptr)
    assert walked_count == walk.sum() > 100 and np.array_equal(got_walk, walk)
    np.testing.assert_allclose(got_certified, certified, rtol=1e-12, atol=1e-12)
    assert np.array_equal(got_A[:row_ptr[walked_count]], A_rows) and np.array_equal(got_ids[:len(ids)], ids)
    # region_moves against region_swaps region by region
    regions = np.flatnonzero(kinds == KIND_REGION)
    walked, _ = _walked_regions(P, queue, regions, live_A, live_b, flags, thetas, radii, 2e-8)
    batch = _walked_moves(P, walked, flat, ptr, live_A, live_b)
    is_facet = np.zeros(m, dtype=bool)
    out_adds, out_swaps = np.zeros(m, dtype=np.int64), np.zeros((m * (P.nz + 1), 2), dtype=np.int64)
    some_swaps = 0
    for i, c in enumerate(walked.cands.tolist()):
        facets = walked.facet_ids[walked.facet_ptr[i]:walked.facet_ptr[i + 1]]
        facets = facets[facets < m]
        active = np.array(queue[c], dtype=np.int64)
        drops = tuple(j for j in facets.tolist() if j in queue[c])
        adds = np.array([j for j in facets.tolist() if j not in queue[c]], dtype=np.int64)
        if len(active) > P.nz:
            assert batch[c] == ((), drops, ())
            continue
        is_facet[facets] = True
        vertices = walked.centres[i] + walked.V[walked.v_ptr[i]:walked.v_ptr[i + 1]]
        a, sw = region_swaps(P.K, P.M, P.D, P.nz, active, adds, live_A[c], live_b[c], is_facet, vertices, out_adds,
                             out_swaps)
        is_facet[facets] = False
        assert batch[c] == (tuple(out_adds[:a].tolist()), drops, tuple(map(tuple, out_swaps[:sw].tolist())))
        some_swaps += sw
    assert some_swaps > 0


def test_region_batches_travel_whole():
    # what a worker sends back: pickled and loaded, the same regions, read-only
    import pickle
    import time
    from dataclasses import fields

    from empc._candidates import evaluate_packed, with_regions
    from empc._combinatorial import search_regions
    from empc._mpldp import to_mpldp

    q = degenerate_mpqp(4)
    P = to_mpldp(q)
    search = search_regions(q, P, 2e-8, 10_000, np.inf, False, False, time.perf_counter)
    outcomes, batch = evaluate_packed(P, q, search.candidates, 2e-8, False)
    assert 0 < len(batch.special) < len(search.candidates)  # some regions are built apart
    here = with_regions(outcomes, batch.regions(P.row_sources, q.nu), search.candidates)
    loaded, loaded_batch = pickle.loads(pickle.dumps((outcomes, batch), protocol=4))
    there = with_regions(loaded, loaded_batch.regions(P.row_sources, q.nu), search.candidates)
    assert [o[:3] + o[4:] for o in here] == [o[:3] + o[4:] for o in there]  # all but the regions
    for a, b in ((a.region, b.region) for a, b in zip(here, there) if a.region is not None):
        # made without Region.trusted's checks: exactly its fields, C-contiguous rows
        assert vars(b).keys() == {f.name for f in fields(type(b))} and vars(b.polytope).keys() == {"A", "b"}
        assert b.polytope.A.flags.c_contiguous and Region.trusted(**vars(b)).polytope is b.polytope
        for f in fields(type(a)):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if f.name == "polytope":
                np.testing.assert_array_equal(x.A, y.A)
                np.testing.assert_array_equal(x.b, y.b)
                assert not (y.A.flags.writeable or y.b.flags.writeable)
            elif isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y)
                assert not y.flags.writeable
            else:
                assert x == y, f.name

@pytest.mark.parametrize("seed", [2, 4])
def test_the_regions_rows_stack_from_their_batches(seed):
    # the feasible set's rows, read from the batches: the regions' own rows in their order,
    # with duplicates dropped and regions built apart (merged rows) holding rows of their own
    import time

    from empc._combinatorial import search_regions
    from empc._critical_region import stacked_rows
    from empc._mpldp import to_mpldp

    q = degenerate_mpqp(seed)
    search = search_regions(q, to_mpldp(q), 2e-8, 10_000, np.inf, False, False, time.perf_counter)
    assert search.stats["duplicates"] > 0 and any(batch.special for batch, _ in search.blocks)

    def one_by_one(regions):
        return (np.concatenate([r.polytope.A for r in regions]), np.concatenate([r.polytope.b for r in regions]),
                [len(r.polytope.b) for r in regions])

    for regions in (search.regions, search.regions[1:], search.regions[::-1]):  # the last two: not the search's
        A, b, counts = stacked_rows(regions, search.blocks)
        A1, b1, counts1 = one_by_one(regions)
        np.testing.assert_array_equal(A, A1)
        np.testing.assert_array_equal(b, b1)
        assert counts.tolist() == counts1
    assert sum(len(made) for _, made in search.blocks) > len(search.regions)  # the duplicates were made



def test_limits_on_an_executor_are_the_serial_runs(small, small_tasks, capsys):
    # the limits are checked on the driver, before each candidate, as in the serial search:
    # the regions kept are the serial run's, at every region limit and every deadline
    q, serial = small("random_nx3_seed1")
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        for limit in (1, 7, len(serial.regions) - 1, len(serial.regions)):
            part = empc.solve_explicit(q, executor=pool, max_regions=limit)
            same_as_serial(part, empc.solve_explicit(q, max_regions=limit))
        readings = FakeClock()
        solve_combinatorial(q, region_tol=1e-8, max_regions=100_000, time_limit=np.inf, executor=pool,
                            progress=False, exhaustive=False, clock=readings)
        for limit in range(1, int(readings.now) + 2, 7):
            part = solve_combinatorial(q, region_tol=1e-8, max_regions=100_000, time_limit=float(limit),
                                       executor=pool, progress=False, exhaustive=False, clock=FakeClock())
            same_as_serial(part, run_with_clock(q, float(limit)))
        empc.solve_explicit(q, executor=pool, progress=True)
    err = capsys.readouterr().err
    assert f"regions {len(serial.regions)}" in err and err.endswith("\n")


def test_two_searches_at_once_share_a_thread_pool(small, small_tasks):
    # the workers keep the problem of their last task: two problems in turn on the same threads
    import threading

    problems = [small("random_nx3_seed1"), small("triple_integrator_N5")]
    results = [None, None]
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        def run(i):
            results[i] = empc.solve_explicit(problems[i][0], executor=pool)

        threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    for (_, serial), parallel in zip(problems, results):
        same_as_serial(parallel, serial)


def test_a_search_stopped_early_cancels_its_tasks(small, small_tasks):
    # one worker, tasks queued behind it: after a region limit the pool runs the next search
    q, serial = small("random_nx3_seed1")
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        part = empc.solve_explicit(q, executor=pool, max_regions=1)
        assert len(part.regions) == 1 and part.status is EnumerationStatus.REGION_LIMIT
        same_as_serial(empc.solve_explicit(q, executor=pool), serial)


def test_an_error_on_a_worker_reaches_the_caller(small, monkeypatch):
    from empc import _parallel

    def broken(*args):
        raise RuntimeError("worker failed")

    monkeypatch.setattr(_parallel, "evaluate_task", broken)
    with concurrent.futures.ThreadPoolExecutor(2) as pool, pytest.raises(RuntimeError, match="worker failed"):
        empc.solve_explicit(small("random_nx3_seed1")[0], executor=pool)


def test_thin_region_keeps_daqps_rows_when_highs_gives_up(monkeypatch):
    # a 6-state problem had HiGHS fail inside Qhull's minimal rows of a thin region; DAQP's
    # minimal rows must then stand, and the partition stay exact
    from empc import _candidates
    from empc.exceptions import SolverError

    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        raise SolverError("HiGHS failed (injected)")

    monkeypatch.setattr(_candidates, "minimal_rows", failing)
    q = empc.examples.triple_integrator(N=10).to_mpqp()  # has regions thinner than 1e-5
    part = empc.solve_explicit(q)
    assert calls and part.status is EnumerationStatus.COMPLETE and len(part.regions) == 329
    rep = part.verify(n=500, rng=np.random.default_rng(2))
    assert rep.holes == rep.overlaps == rep.located_infeasible == 0 and rep.max_error_u < 1e-6, rep.summary()


@pytest.mark.parametrize("cost_scale, input_scale", [(1e-12, 1e-12), (1e8, 1e8), (1e300, 1e300), (1e16, 1.0),
                                                     (1e300, 1.0)])
def test_a_cost_of_any_scale_gives_the_same_partition(cost_scale, input_scale):
    # Q = 1e300·I scaled the presolve's unit rows by 1e150: their duplicate keys overflowed
    # int64 and merged distinct rows, and the partition covered an area of 67 instead of 65
    mpc = empc.examples.double_integrator(N=3)
    base = empc.solve_explicit(mpc.to_mpqp())
    scaled = empc.LinearMPC(mpc.A, mpc.B, cost_scale * mpc.Q, input_scale * mpc.R, mpc.N, mpc.X, mpc.U)
    part = empc.solve_explicit(scaled.to_mpqp())
    assert part.status is empc.EnumerationStatus.COMPLETE
    assert sum(r.polytope.volume() for r in part.regions) == pytest.approx(65.0, rel=1e-9)
    if input_scale == cost_scale:  # the same problem: the same active sets and inputs
        assert sorted(r.active_set for r in part.regions) == sorted(r.active_set for r in base.regions)
    report = part.verify(n=500, rng=np.random.default_rng(3))
    assert report.ok, report.summary()


def test_nearly_dependent_sets_get_their_regions_from_m(random_problem):
    # random_mpc(143): the active sets of two slivers are nearly dependent (λ_min(K_AA) =
    # 1.5e-10 < LICQ_EIG); with K_AA's Cholesky factor their rows carried errors of the
    # slivers' width, so they were treated as dependent and the slivers held no region
    from empc._linalg import LICQ_EIG
    from empc._mpldp import to_mpldp

    q, part = random_problem(143)
    P = to_mpldp(q)
    row_of = {int(o): j for j, o in enumerate(P.origin)}
    nearly = [r for r in part.regions if len(r.active_set) > 1
              and np.linalg.eigvalsh(P.K[np.ix_(*[[row_of[i] for i in r.active_set]] * 2)])[0] < LICQ_EIG]
    assert nearly  # the QR route was taken
    for r in nearly:
        np.testing.assert_allclose(r.K @ r.interior_point + r.k, q.solve_at(r.interior_point).u, atol=1e-8)


def test_the_compiled_test_decides_every_candidate():
    # its least-distance solver had called 7.5 % of coupled_masses(N=6)'s candidates
    # uncertain, nearly all infeasible sets whose NNLS residual it mistook for an LDP solution
    # (threshold -1e-9 on r[n] instead of the -1 / (1 + bound²) a solution must reach); then
    # the least-distance tests left 11 of 5,533 uncertain, which the Chebyshev LP's
    # multipliers now decide (_lp_verdict)
    part = empc.solve_explicit(empc.examples.coupled_masses(N=6).to_mpqp())
    assert len(part.regions) == 1273
    assert part.stats["by_daqp"] == 0


def _lp_kind(A, b, lo=-1.0, hi=1.0, region_radius=4e-8, feasibility_tol=1e-7):
    """``_lp_verdict`` of ``{A θ ≤ b}`` (unit rows) in the box ``[lo, hi]ⁿ``, from its centre."""
    from empc._candidate import _chebyshev_from, _lp_verdict

    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    n = A.shape[1]
    rows = np.vstack([A, np.eye(n), -np.eye(n)])
    rhs = np.concatenate([b, np.full(n, hi), np.full(n, -lo)])
    nr = len(rhs)
    G, h, x, y = np.zeros((nr + 1, n + 1)), np.zeros(nr + 1), np.zeros(n + 1), np.zeros(nr + 1)
    t = _chebyshev_from(rows, rhs, nr, nr, 4.0, np.zeros(n), G, h, x, y)
    return _lp_verdict(rows, rhs, t, x, y, region_radius, feasibility_tol, np.sqrt(n) * hi, np.zeros(nr))[0]


def test_the_chebyshev_lp_decides_what_the_least_distance_tests_cannot():
    from empc._candidate import KIND_INFEASIBLE, KIND_REGION, KIND_THIN

    e = np.array([[1.0, 0.0], [-1.0, 0.0]])
    assert _lp_kind(e, [0.5, 0.5]) == KIND_REGION  # a strip 1 wide
    assert _lp_kind(e, [0.0, 0.0]) == KIND_THIN  # the segment x_0 = 0
    assert _lp_kind(e, [1e-8, 1e-8]) == KIND_THIN  # a strip 2e-8 wide, under the thinness bound
    assert _lp_kind(e, [-1e-6, 0.0]) == KIND_INFEASIBLE  # x_0 ≤ -1e-6 and x_0 ≥ 0
    assert _lp_kind(e, [-1e-8, 0.0]) == KIND_THIN  # empty, but not by more than the tolerance


def test_a_six_state_region_keeps_the_facet_daqps_minrep_missed():
    # the region (0, 10, 15, 32, 33, 38) of random_mpc(0, nx=6, N=3): about its compiled
    # Chebyshev centre DAQP's minrep dropped its λ row of mpQP row 32, a facet that cuts
    # 1.9e-6 deep, and the region overlapped its neighbour (0, 10, 15, 33, 38) there
    from empc._candidates import evaluate
    from empc._mpldp import to_mpldp
    from test_explicit import random_mpc
    from test_vertices import lp_facets

    q = random_mpc(0, nx=6, N=3).to_mpqp()
    P = to_mpldp(q)
    row_of = {int(o): j for j, o in enumerate(P.origin)}
    wide, narrow = (tuple(sorted(row_of[i] for i in s)) for s in [(0, 10, 15, 32, 33, 38), (0, 10, 15, 33, 38)])
    region, neighbour = (out.region for out in evaluate(P, q, [wide, narrow], 4e-8, False))
    # every facet an LP finds among the candidate's rows is a row of the region
    A, b = region.polytope.A, region.polytope.b
    assert np.min(b - A @ neighbour.interior_point) < -0.5 * neighbour.radius  # the centre lies beyond a row
    assert lp_facets(A, b, tol=1e-9).all()  # and no row too many


def test_candidates_decided_by_daqp_give_the_same_partition(example, monkeypatch):
    # the reference path (Workspace.test) for every candidate: the compiled test's verdicts
    # all replaced by "uncertain"
    from empc import _candidate, _candidates

    q, part = example("triple_integrator_N5")
    batch = _candidates.evaluate_batch

    def uncertain(*args):
        batch(*args)
        args[15][:] = _candidate.KIND_UNCERTAIN  # kinds (after K, M, D, …, flat, ptr)

    monkeypatch.setattr(_candidates, "evaluate_batch", uncertain)
    by_daqp = empc.solve_explicit(q)
    assert by_daqp.stats["by_daqp"] == by_daqp.stats["candidates"]
    assert keys(by_daqp) == keys(part)


def test_daqps_multipliers_bound_the_lp_from_below():
    # the certificate that lets _feasible_set skip cddlib: min cᵀx ≥ lower for every LP, and
    # lower is tight (DAQP's multipliers are near-exact); bounds that are too loose break it
    from empc import _daqp
    from empc.solvers import solve_lp

    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(2, 7))
        A = np.vstack([rng.standard_normal((3 * n, n)), np.eye(n), -np.eye(n)])
        b = np.concatenate([rng.uniform(0.1, 2.0, 3 * n), np.ones(2 * n)])
        c = rng.standard_normal(n)
        value, lower = _daqp.lp_min_bound(c, A, b, np.full(n, 2.0))
        exact = solve_lp(c, A, b).fun
        assert lower <= exact
        assert exact - lower < 1e-9 * (1 + abs(exact))
        assert abs(value - exact) < 1e-7 * (1 + abs(exact))
        # many objectives over one set: the same answers, bit for bit
        C = np.vstack([c, rng.standard_normal((3, n))])
        answers = _daqp.lp_min_bounds(C, A, b, np.full(n, 2.0))
        assert answers == [_daqp.lp_min_bound(row, A, b, np.full(n, 2.0)) for row in C]
        assert answers[0] == (value, lower)


@pytest.mark.slow
def test_a_facet_cutting_less_than_daqps_tolerance_is_kept():
    # a region of coupled_masses(N=8) (radius 4e-5 in θ) lost the facet to a sliver beside it
    # (cut 7e-7 deep, under DAQP's tolerance 1e-6) and overlapped it: 2 of 10,505 states lay
    # inside both.  Its minimal rows are now found about its centre, scaled by its radius
    part = empc.solve_explicit(empc.examples.coupled_masses(N=8).to_mpqp())
    report = part.verify(n=5000, rng=np.random.default_rng(0))
    assert report.overlaps == 0 and report.holes == 0
    assert report.ok


def test_minimal_rows_come_from_the_walk_then_qhull_where_it_cannot_certify_and_daqp_above(monkeypatch):
    """A region's rows: the compiled walk decides in 2-8 dimensions; a basis too ill-conditioned
    for it (two rows 1e-7 apart in angle) goes to Qhull's dual hull with certified LPs (DAQP's
    tolerance dropped such a facet: degenerate fuzz seed 900), and a 9-D region to DAQP."""
    from empc import _candidates, _daqp
    daqp_calls, qhull_calls = [], []
    real_daqp, real_qhull = _daqp.redundant_rows, _candidates.minimal_rows
    monkeypatch.setattr(_daqp, "redundant_rows", lambda A, b: daqp_calls.append(len(b)) or real_daqp(A, b))
    monkeypatch.setattr(_candidates, "minimal_rows",
                        lambda A, b, **kw: qhull_calls.append(len(b)) or real_qhull(A, b, **kw))
    cube = np.vstack([np.eye(3), -np.eye(3), [[1.0, 1, 1]]])
    np.testing.assert_array_equal(_candidates._irredundant(cube, np.array([1.0] * 6 + [5]), np.zeros(3), 1.0),
                                  [True] * 6 + [False])
    assert daqp_calls == qhull_calls == []
    e = 1e-7
    wedge = np.array([[0, 1.0], [e, 1.0], [-1, 0], [0, -1], [1, 0]])
    facets = _candidates._irredundant(wedge, np.array([1, 1 + e / 2, 1, 1, 1]), np.zeros(2), 0.5)
    assert qhull_calls == [5] and daqp_calls == []
    np.testing.assert_array_equal(facets, [True] * 5)  # the second row cuts 5e-8 deep at x = 1
    five = np.vstack([np.eye(5), -np.eye(5)])
    np.testing.assert_array_equal(_candidates._irredundant(five, np.ones(10), np.zeros(5), 1.0), [True] * 10)
    assert daqp_calls == []  # the walk's
    nine = np.vstack([np.eye(9), -np.eye(9)])
    np.testing.assert_array_equal(_candidates._irredundant(nine, np.ones(18), np.zeros(9), 1.0), [True] * 18)
    assert daqp_calls == [18]


def test_every_kernel_module_that_imports_another_ones_kernels_is_in_the_chain():
    # a module's compiled code holds that of the kernels it imports from another module: both
    # must be invalidated together (empc._jit.CHAIN)
    import ast
    import pathlib

    from empc._jit import CHAIN

    root = pathlib.Path(empc.__file__).parent
    compiled = {path.stem for path in root.glob("*.py") if "njit" in path.read_text() or "@kernel" in path.read_text()}
    for path in root.glob("*.py"):
        if path.stem not in compiled:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module in compiled - {"_jit"}:
                assert path.stem in CHAIN and node.module in CHAIN, (path.stem, node.module)


def test_a_change_to_one_kernel_module_clears_the_cache_of_its_whole_chain(tmp_path):
    # numba checks a cached kernel against its own file only: a caller would keep its callee's
    # old machine code (empc._jit)
    from empc._jit import refresh_chain_cache

    src, cache = tmp_path / "src", tmp_path / "cache"
    src.mkdir()
    cache.mkdir()
    for name in ("a", "b"):
        (src / f"{name}.py").write_text(f"# {name}\n")
    files = [cache / "a.f-3.py311.nbi", cache / "b.g-7.py311.nbc", cache / "c.h-1.py311.nbi"]
    assert refresh_chain_cache(src, ("a", "b"), [cache])  # no stamp yet: cleared
    for path in files:
        path.write_text("")
    assert not refresh_chain_cache(src, ("a", "b"), [cache])  # unchanged: kept
    assert all(path.exists() for path in files)
    (src / "a.py").write_text("# a, edited\n")
    assert refresh_chain_cache(src, ("a", "b"), [cache])
    assert [path.exists() for path in files] == [False, False, True]  # c is not in the chain
