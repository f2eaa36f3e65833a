"""Cross-checks of the explicit solution against references independent of the enumerator: the
online QP, the KKT conditions of the located laws, and LPs on the feasible set."""

import numpy as np
import pytest
from _helpers import (
    assert_domain_is_the_feasible_set,
    assert_optimal_laws,
    feasible_set_cut,
    lookup_failures,
    regions_volume,
    sample_feasible,
    sample_in,
    strict_overlaps,
)

import empc
from empc.examples import random_mpc
from empc import (
    MPQP,
    EnumerationStatus,
    InfeasibleError,
    Polytope,
    UnboundedError,
)


# one xdist worker runs the modules that share conftest's solved problems (pyproject.toml)
pytestmark = pytest.mark.xdist_group("solved_problems")


def cross_check(mpqp, n_samples, rng, fd_regions=40, part=None, check_area=False):
    part = empc.solve_explicit(mpqp) if part is None else part
    assert part.status is EnumerationStatus.COMPLETE
    if check_area:
        # completeness, exactly: the domain is the feasible set (LPs, independent of the
        # enumerator), and the regions' volumes add up to its volume
        assert_domain_is_the_feasible_set(mpqp, part)
        assert regions_volume(part) == pytest.approx(part.domain.volume(), rel=1e-6)
    elif "unresolved_pieces" in part.stats:  # the geometric walk's own admission of a gap
        assert part.stats["unresolved_pieces"] == 0
    if n_samples:
        # after the check above the domain is the feasible set: no projection needed
        X = sample_in(part.domain, n_samples, rng) if check_area else sample_feasible(mpqp, n_samples, rng)
        idx = part.locate(X)
        assert np.all(idx >= 0), f"{np.sum(idx < 0)} feasible states not located"
        assert_optimal_laws(mpqp, part, X, idx)
    # gradients: central differences of the online solution at region interiors
    for r in part.regions[:fd_regions]:
        h = min(1e-4, r.radius / 4)
        x = r.interior_point
        fd = np.empty((mpqp.nu, mpqp.nx))
        for j in range(mpqp.nx):
            e = np.zeros(mpqp.nx)
            e[j] = h
            fd[:, j] = (mpqp.solve_at(x + e).u - mpqp.solve_at(x - e).u) / (2 * h)
        np.testing.assert_allclose(part.jacobian(x[None])[0], fd, atol=1e-5)
        np.testing.assert_allclose(r.K, fd, atol=1e-5)
    return part


@pytest.mark.parametrize("name", ["double_integrator_N3", "double_integrator_N5", "double_integrator_N10",
                                  "triple_integrator_N5", "triple_integrator_N10", "coupled_masses_N3"])
def test_examples_match_online_qp(name, example, oracle):
    # the oracle (conftest) decides feasibility by an LP at box draws, region centres and just
    # beyond every facet: "located ⇔ feasible" checks the outside too, and needs no
    # Fourier–Motzkin projection (23-27 s for the N = 10 problems); the laws are certified by
    # the KKT conditions, exact where the online QP's multipliers agree to 2.3e-4 only
    # (nearly parallel state rows of triple_integrator N=10 make them ill-conditioned)
    q, part = example(name)
    o = oracle(name)
    assert part.status is EnumerationStatus.COMPLETE
    idx, failures = lookup_failures(part, o)
    assert not failures, failures
    assert o.feasible[:len(part.regions)].sum() + o.feasible[-o.n_box:].sum() > 500  # centres and draws
    scale = float(np.ptp(part.domain.vertices(), axis=0).max())
    assert strict_overlaps(part, o.X, 1e-7 * scale) == 0
    both = (idx >= 0) & o.feasible
    assert_optimal_laws(q, part, o.X[both], idx[both])
    cross_check(q, 0, None, part=part)


def test_paper_problem_known_answer(di_partition):
    mpc, part = di_partition
    assert len(part.regions) == 9
    assert part.n_laws == 7
    # the unconstrained LQ law holds around the origin: u = -(B'PB... ) from the QP itself
    q = mpc.to_mpqp()
    K_unc = -np.linalg.solve(q.H, q.F)[:1]
    j = part.locate(np.zeros((1, 2)))[0]
    np.testing.assert_allclose(part.regions[j].K, K_unc, atol=1e-12)
    assert part.regions[j].active_set == ()


@pytest.mark.parametrize("name", ["double_integrator_N3", "double_integrator_N10"])
def test_region_areas_sum_to_feasible_area_and_are_disjoint(name, example):
    q, part = example(name)
    # the domain is the feasible set, by LPs: the Fourier–Motzkin projection took 19 s for N = 10
    assert_domain_is_the_feasible_set(q, part)
    area = regions_volume(part)
    assert part.domain.volume() == pytest.approx(area, rel=1e-9)
    regions = part.regions
    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            inter = regions[i].polytope.intersect(regions[j].polytope)
            assert not inter.is_full_dimensional(tol=1e-7), (i, j)


def test_value_function_and_multipliers(di_partition):
    mpc, part = di_partition
    q = mpc.to_mpqp()
    rng = np.random.default_rng(5)
    X = sample_feasible(q, 200, rng)
    V = part.value(X)
    for x, v in zip(X[:50], V[:50]):
        sol = q.solve_at(x)
        assert v == pytest.approx(sol.value, rel=1e-9, abs=1e-9)
    for r in part.regions:
        lam = r.L @ r.interior_point + r.l
        assert np.all(lam >= -1e-9)
        z = r.Z @ r.interior_point + r.z0
        assert np.all(q.G @ z <= q.w + q.S @ r.interior_point + 1e-9)


def test_facet_sources_name_real_constraints(di_partition):
    mpc, part = di_partition
    q = mpc.to_mpqp()
    kinds = set()
    for r in part.regions:
        assert len(r.facet_sources) == r.polytope.n_constraints
        for srcs in r.facet_sources:
            for s in srcs:
                kinds.add(s.kind)
                if s.kind in (empc.FacetKind.PRIMAL, empc.FacetKind.DUAL, empc.FacetKind.PARAMETER):
                    assert 0 <= s.index < q.n_constraints
    assert {empc.FacetKind.PRIMAL, empc.FacetKind.DUAL, empc.FacetKind.DOMAIN} <= kinds


# ----------------------------------------------------------------------------- random problems
# One test per seed (the partitions are shared with test_combinatorial through conftest);
# the domain is proved to be the feasible set by LPs and the regions' volumes fill it, so
# facet pieces left unresolved (stats) are slivers.
# random_mpc(143): two slivers of the feasible set 3.7e-6 deep (4e-7 of the domain's size)
# held no region (the geometric walk finds them), which the Fourier–Motzkin area check
# (rel. 1e-6) let pass.  Their active sets are nearly dependent (λ_min(K_AA) = 1.5e-10):
# their rows are now formed from M by QR (empc._linalg.LICQ_EIG_QR), and the test below
# proves the domain exact.


@pytest.mark.parametrize("seed", range(200))
def test_random_two_state_problem(seed, random_problem):
    q, part = random_problem(seed)
    cross_check(q, 40, np.random.default_rng(seed), fd_regions=3, part=part, check_area=True)


def test_random_problem_143_covers_its_feasible_set(random_problem):
    q, part = random_problem(143)
    assert_domain_is_the_feasible_set(q, part)


@pytest.mark.parametrize("seed", range(40))
def test_random_three_state_problem_fills_its_feasible_set(seed, random_problem):
    q, part = random_problem(seed, nx=3)
    cross_check(q, 200, np.random.default_rng(seed), fd_regions=3, part=part, check_area=True)


@pytest.fixture(scope="module")
def six_state():
    q = random_mpc(8, nx=6, N=2).to_mpqp()
    return q, empc.solve_explicit(q)


def _size(part):
    """The longest side of the domain's bounding box."""
    lb, ub = part.domain.bounding_box()
    return float((ub - lb).max())


@pytest.mark.slow
def test_six_state_problem_near_slivers_and_the_feasible_boundary(six_state):
    # Two regression cases in one 6-state problem (905 regions):
    # * two regions are separated by a slab thinner than region_tol, and one has a row nearly
    #   parallel to the other's facet; the part of the facet beyond that row is a piece whose
    #   centre lies within the containment tolerance of the region it was cut out of.  That
    #   region used to be found again and cut out again until the facet's budget of 2,000
    #   pieces ran out (12.7 s, against 2.9 s now);
    # * facets whose centre lies inside the feasible set, but closer to its boundary than the
    #   step across, were taken for boundary facets: their hyperplanes, which cut the feasible
    #   set, entered Partition.domain: 1 in 200,000 box samples, one the online QP solves, lay
    #   outside it.  Now the step stays inside the LP's margin.
    # One LP per row of the domain (HiGHS, 1 s) measures the depth of any cut exactly: the
    # test below (the combinatorial method's domain once cut 3.8e-5 off).
    q, part = six_state
    assert part.status is EnumerationStatus.COMPLETE and len(part.regions) == 905
    # the other way, domain ⊆ feasible set, at 2,000 states: each has a certified optimum
    X = sample_in(part.domain, 2000, np.random.default_rng(8))
    # the scan: deciding on the search tree costs a budgeted build of ~10 s here (issue 15)
    assert np.all(part.locate(X, method="scan") >= 0)
    u, J = part.evaluate_and_jacobian(X, method="scan")
    assert_optimal_laws(q, part, X, part.locate(X, method="scan"), u)
    np.testing.assert_array_equal(J, part.jacobian(X, method="scan"))


@pytest.mark.slow
def test_six_state_domain_does_not_cut_the_feasible_set(six_state):
    # a row of Partition.domain cut 3.8e-5 off the feasible set while DAQP alone decided which
    # facet hyperplanes support it (found by this test)
    q, part = six_state
    assert feasible_set_cut(q, part.domain) <= 1e-9 * _size(part)


# ----------------------------------------------------------------------------- degeneracy
def _di_rows():
    return empc.examples.double_integrator().to_mpqp()


def _with_rows(q, G, w, S):
    return MPQP(q.H, q.F, np.vstack([q.G, G]), np.concatenate([q.w, w]), np.vstack([q.S, S]),
                domain=q.domain, nu=q.nu, Y=q.Y)


def test_duplicated_and_scaled_rows():
    q = _di_rows()
    dup = _with_rows(q, np.vstack([q.G, 3 * q.G[:4]]), np.concatenate([q.w, 3 * q.w[:4]]),
                     np.vstack([q.S, 3 * q.S[:4]]))
    base = empc.solve_explicit(q)
    part = cross_check(dup, 2000, np.random.default_rng(1))
    assert len(part.regions) == len(base.regions)


def test_parallel_and_never_active_constraints():
    q = _di_rows()
    G = np.vstack([q.G[:1], q.G[:1], [[1.0, 0.0, 0.0]]])
    w = np.array([q.w[0] + 0.5, q.w[0] - 0.5, 100.0])  # a looser copy, a tighter copy, never active
    part = cross_check(_with_rows(q, G, w, np.zeros((3, 2))), 2000, np.random.default_rng(2))
    assert all(q.n_constraints + 2 not in r.active_set for r in part.regions)


def test_licq_violated_on_a_full_dimensional_region():
    # z1 ≤ x1, z2 ≥ x2 and z1 + z2 ≤ x1 + x2 (the difference of the first two): all three are
    # active together on a full-dimensional set, where LICQ fails.
    H = np.eye(2)
    F = -np.eye(2)
    c = np.array([-1.0, 1.0])  # pulls z towards (x1 + 1, x2 - 1)
    G = np.array([[1.0, 0.0], [0.0, -1.0], [1.0, 1.0]])
    S = np.array([[1.0, 0.0], [0.0, -1.0], [1.0, 1.0]])
    q = MPQP(H, F, G, np.zeros(3), S, c=c, domain=Polytope.from_box([-1, -1], [1, 1]))
    part = cross_check(q, 2000, np.random.default_rng(3))
    assert any(r.degenerate for r in part.regions)
    area = sum(r.polytope.volume() for r in part.regions)
    assert area == pytest.approx(4.0, rel=1e-9)


def test_more_active_constraints_than_variables_at_a_vertex():
    # one decision variable, constraints z ≤ x1, z ≤ x2, z ≤ 1 - x1 - x2 all meet at points
    H = np.array([[1.0]])
    F = np.array([[-1.0, -1.0]])
    G = np.ones((3, 1))
    S = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
    w = np.array([0.0, 0.0, 1.0])
    q = MPQP(H, F, G, w, S, c=np.array([-2.0]), domain=Polytope.from_box([-2, -2], [2, 2]))
    part = cross_check(q, 3000, np.random.default_rng(4))
    # the unconstrained optimum z = x1 + x2 + 2 is feasible only at x = (-2, -2), so
    # z* = min(x1, x2, 1 - x1 - x2): three regions meeting at (1/3, 1/3)
    assert sorted(r.active_set for r in part.regions) == [(0,), (1,), (2,)]
    assert sum(r.polytope.volume() for r in part.regions) == pytest.approx(16.0, rel=1e-9)


# ----------------------------------------------------------------------------- limits and errors
def test_region_and_time_limits_give_status():
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    part = empc.solve_explicit(q, max_regions=10)
    assert part.status is EnumerationStatus.REGION_LIMIT
    assert len(part.regions) >= 10
    part = empc.solve_explicit(q, time_limit=1e-3)
    assert part.status is EnumerationStatus.TIME_LIMIT


def test_unbounded_and_infeasible_problems():
    q = MPQP(np.eye(1), np.ones((1, 1)), np.array([[1.0]]), np.array([1.0]), np.zeros((1, 1)))
    with pytest.raises(UnboundedError):
        empc.solve_explicit(q)
    q = MPQP(np.eye(1), np.ones((1, 1)), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]), np.zeros((2, 1)),
             domain=Polytope.from_box([0], [1]))
    with pytest.raises(InfeasibleError):
        empc.solve_explicit(q)


@pytest.mark.parametrize("kwargs", [dict(region_tol=0), dict(step=-1), dict(max_regions=0), dict(time_limit=0),
                                    dict(time_limit=-1.0), dict(method="simplex")])
def test_bad_option_values(kwargs):
    with pytest.raises(empc.InvalidValueError):
        empc.solve_explicit(_di_rows(), **kwargs)


@pytest.mark.parametrize("kwargs", [dict(time_limit="soon"), dict(time_limit=True), dict(progress=1),
                                    dict(exhaustive="yes"), dict(executor=4), dict(max_regions=2.5),
                                    dict(method="geometric", exhaustive=True)])
def test_bad_option_types(kwargs):
    # time_limit=True is a bool, not one second
    with pytest.raises(empc.ArgumentError):
        empc.solve_explicit(_di_rows(), **kwargs)


def test_time_limit_takes_numpy_numbers():
    part = empc.solve_explicit(_di_rows(), time_limit=np.int64(5))
    assert part.status is EnumerationStatus.COMPLETE and len(part.regions) == 9


def test_bad_problem_type():
    with pytest.raises(empc.ArgumentError):
        empc.solve_explicit(empc.examples.double_integrator())


def test_thin_region_is_found_and_the_count_matches_ppopt():
    """A critical region of Chebyshev radius 1e-4 that an over-loose LP certificate once hid.

    PPOPT (geometric algorithm) finds 329 regions on this problem; so must we, including the
    region of active set {0, 2, 4, 6, 47} around x_m, which uniform sampling would miss.
    """
    q = empc.examples.triple_integrator(N=10).to_mpqp()
    part = empc.solve_explicit(q)
    assert part.status is EnumerationStatus.COMPLETE
    assert len(part.regions) == 329
    x_m = np.array([-3.16162386, 0.0788853, -1.16458921])
    j = part.locate(x_m[None], tol=0.0)[0]
    assert j >= 0 and part.regions[j].active_set == (0, 2, 4, 6, 47)
    np.testing.assert_allclose(part.evaluate(x_m[None])[0], q.solve_at(x_m).u, atol=1e-8)


def test_lp_certificate_is_not_loosened_by_a_far_row():
    from empc.solvers import _certified

    # min -r  s.t.  r ≤ 1  and a far-away row 1e-12 r ≤ 1e12: the point r = 0 is not optimal
    c, A, b = np.array([-1.0]), np.array([[1.0], [1e-12]]), np.array([1.0, 1e12])
    assert not _certified(c, A, b, None, None, np.array([0.0]), 0.0, np.zeros(2))
    assert _certified(c, A, b, None, None, np.array([1.0]), -1.0, np.array([1.0, 0.0]))


# A Chebyshev LP of a thin facet piece met while solving coupled_masses N=5: cddlib's dual
# simplex returns an optimum that fails its certificate, and HiGHS decides.
_INEXACT_LP_A = np.array([
    [-0.0624003720395059, 0.07000790527464733, -0.17076091483411476, 0.19481838534028695],
    [0.4809123860133181, 0.08420754626895091, 0.19033212512845035, 0.524017129229162],
    [0.508900593197901, 0.07651699115997894, 0.36906549871895805, 0.6332803534281046],
    [0.5504431675193737, 0.059356910978149734, 0.5325724174228074, 0.7682085025233724],
    [0.06092208734766725, -0.06852469457570241, 0.17186053364878504, 0.19479008578347942],
    [0.06125150371919287, -0.06887651495695359, 0.17162892446555172, 0.19481326631849233],
    [-0.0607981248688253, 0.0678466402823888, -0.1720455653204098, 0.19467731026391474],
    [-0.08018328759557475, 0.09011799409793425, -0.2217554553548204, 0.2524402789760258],
    [0.0, 0.0, 0.0, -1.0],
    [0.0, 0.0, 0.0, 1.0]])
_INEXACT_LP_B = np.array([4.8057663511213988e-04, 1.4484096034079563e-01, 2.7981391311626180e-01,
                          5.8326102293458826e-01, 8.7740689851401044e-05, 1.4603690449144224e-04,
                          1.3531265600974507e-04, -3.3666466043746901e-04, 1.0, 1e9])


def test_inexact_cddlib_optimum_is_resolved_by_highs(monkeypatch):
    from empc import _cdd, solvers

    c, A, b = np.array([0.0, 0.0, 0.0, -1.0]), _INEXACT_LP_A, _INEXACT_LP_B
    assert not solvers._certified(c, A, b, None, None, *_cdd.solve_lp(c, A, b))
    reference = solvers.solve_lp(c, A, b, method="highs").fun
    calls = []
    highs = solvers._solve_lp_highs
    monkeypatch.setattr(solvers, "_solve_lp_highs", lambda *args: calls.append(1) or highs(*args))
    res = solvers.solve_lp(c, A, b)
    assert calls == [1]
    assert res.optimal and abs(res.fun - reference) <= 1e-12
