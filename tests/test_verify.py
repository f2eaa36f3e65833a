"""Partition.verify: the ParametricDAQP-style self-check against the online QP."""

import dataclasses

import numpy as np
import pytest

import empc
from empc.verification import verify

N = 300


@pytest.fixture(scope="module", params=["combinatorial", "geometric"])
def part(request):
    mpc = empc.examples.double_integrator()
    return empc.solve_explicit(mpc.to_mpqp(), method=request.param)


def rebuilt(part, regions):
    return empc.Partition(regions=tuple(regions), mpqp=part.mpqp, status=part.status, stats={},
                          feasible_set=part.feasible_set)


def with_kkt_multipliers(part):
    """The partition with each region's multiplier law recomputed from the KKT conditions,
    λ_A(x) = -M⁻¹ (w_A + S_A x + G_A H⁻¹ (F x + c)) with M = G_A H⁻¹ G_Aᵀ (LICQ holds on every
    region of this problem), independent of the enumerator's row scaling."""
    q = part.mpqp
    Hinv = np.linalg.inv(q.H)
    regions = []
    for r in part.regions:
        A = list(r.active_set)
        GA = q.G[A]
        M = GA @ Hinv @ GA.T
        L = -np.linalg.solve(M, q.S[A] + GA @ Hinv @ q.F) if A else r.L
        l = -np.linalg.solve(M, q.w[A] + GA @ Hinv @ q.c) if A else r.l
        regions.append(dataclasses.replace(r, L=L, l=l))
    return rebuilt(part, regions)


def test_exact_partition_is_ok(part):
    rep = with_kkt_multipliers(part).verify(n=N, rng=np.random.default_rng(1))
    assert rep.ok, rep.summary()
    assert rep.holes == rep.overlaps == rep.located_infeasible == rep.n_boundary == 0
    assert rep.n_samples == N + len(part.regions)
    assert 0 < rep.n_feasible == rep.n_located < rep.n_samples  # the box reaches past the feasible set
    assert rep.max_error_u < 1e-9 and rep.max_error_lambda < 1e-9
    assert rep.hole_points.shape == (0, 2) and not rep.hole_points.flags.writeable


def test_enumerated_partition_is_ok(part):
    # regression: the walk stored the multipliers of rows scaled to unit ‖[G_i S_i]‖ instead of
    # those of the mpQP's rows G z ≤ w + S x (errors of ~80 on this problem)
    rep = part.verify(n=N)
    assert rep.ok, rep.summary()
    assert rep.holes == rep.overlaps == rep.located_infeasible == 0
    assert rep.max_error_u <= rep.atol and rep.max_error_lambda <= 1e-9


def test_removed_region_is_a_hole(part):
    rep = rebuilt(part, part.regions[1:]).verify(n=N)
    assert rep.holes > 0 and not rep.ok
    assert rep.hole_points.shape == (min(rep.holes, 10), 2)
    assert not rep.hole_points.flags.writeable
    assert np.all(part.regions[0].polytope.contains(rep.hole_points))


def test_duplicated_region_overlaps(part):
    rep = rebuilt(part, part.regions + part.regions[:1]).verify(n=N)
    assert rep.overlaps > 0 and rep.holes == 0 and not rep.ok
    assert np.all(part.regions[0].polytope.contains(rep.overlap_points))


def test_region_outside_the_feasible_set_is_located_infeasible(part):
    box = empc.Polytope.from_box([5.2, -5.8], [5.8, -5.2])  # the domain lies in |x_i| ≤ 5
    fake = dataclasses.replace(part.regions[0], polytope=box, interior_point=np.array([5.5, -5.5]))
    rep = rebuilt(part, part.regions + (fake,)).verify(n=N)
    assert rep.located_infeasible > 0 and rep.holes == rep.overlaps == 0 and not rep.ok
    assert np.all(box.contains(rep.located_infeasible_points))


def test_perturbed_input_law_is_an_error(part):
    r = part.regions[0]
    regions = (dataclasses.replace(r, z0=r.z0 + 1e-3),) + part.regions[1:]
    rep = rebuilt(part, regions).verify(n=N)
    assert rep.max_error_u == pytest.approx(1e-3, rel=1e-6)
    assert rep.max_error_u > rep.atol and not rep.ok
    assert rep.holes == rep.overlaps == 0


def test_multiplier_law_checked_except_on_degenerate_regions(part):
    exact = with_kkt_multipliers(part)
    j = next(i for i, r in enumerate(exact.regions) if r.active_set)
    bad = dataclasses.replace(exact.regions[j], l=exact.regions[j].l + 1e-3)
    regions = list(exact.regions)
    regions[j] = bad
    assert rebuilt(part, regions).verify(n=N).max_error_lambda == pytest.approx(1e-3, rel=1e-6)
    regions[j] = dataclasses.replace(bad, degenerate=True)
    assert rebuilt(part, regions).verify(n=N).max_error_lambda < 1e-9


@pytest.mark.parametrize("kwargs,error", [
    (dict(n=0), empc.InvalidValueError),
    (dict(n=2.5), empc.ArgumentError),
    (dict(n=True), empc.ArgumentError),
    (dict(rng="a"), empc.ArgumentError),
    (dict(rng=0), empc.ArgumentError),
    (dict(atol=-1.0), empc.InvalidValueError),
    (dict(margin=np.nan), empc.InvalidValueError),
])
def test_bad_arguments(part, kwargs, error):
    with pytest.raises(error):
        part.verify(**kwargs)


def test_not_a_partition():
    with pytest.raises(empc.ArgumentError):
        verify("partition", n=10)


def test_deterministic(part):
    def fields(rep):
        return [np.asarray(getattr(rep, f.name)).tolist() for f in dataclasses.fields(rep)]

    a = part.verify(n=100, rng=np.random.default_rng(7))
    b = part.verify(n=100, rng=np.random.default_rng(7))
    assert fields(a) == fields(b)
    assert fields(part.verify(n=100)) == fields(part.verify(n=100))


def test_report_is_frozen_and_readable(part):
    rep = part.verify(n=50)
    assert isinstance(rep, empc.VerificationReport)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rep.holes = 1
    assert f"holes={rep.holes}" in repr(rep) and "ok=" in repr(rep)
    assert f"holes {rep.holes}" in rep.summary()


def test_boundary_band_is_not_counted(part):
    # a band wider than the box: every state is "at the boundary", so the hole is forgiven
    rep = rebuilt(part, part.regions[1:]).verify(n=N, boundary_tol=1.0)
    assert rep.holes == 0 and rep.n_boundary == rep.n_samples


def test_the_online_reference_is_polished_to_the_exact_solution():
    """Clarabel's answer off by 1e-6 (as it was 1.35e-6 off inside a sliver of coupled_masses
    N=10, where two multipliers nearly vanish): the polish finds the KKT point of the active
    rows, which is the region's law; where those rows are dependent it leaves the answer."""
    from empc.verification import _polished
    mpqp = empc.examples.double_integrator(N=3).to_mpqp()
    part = empc.solve_explicit(mpqp)
    rng = np.random.default_rng(1)
    for region in part.regions:
        x = region.interior_point
        exact = region.Z @ x + region.z0
        sol = mpqp.solve_at(x)
        noisy_z = sol.z + 1e-6 * rng.standard_normal(mpqp.nz)
        noisy_lam = np.abs(sol.multipliers + 1e-7 * rng.standard_normal(len(sol.multipliers)))
        z, lam = _polished(mpqp, x, noisy_z, noisy_lam)
        np.testing.assert_allclose(z, exact, atol=1e-12)
        expected = np.zeros(mpqp.n_constraints)
        expected[list(region.active_set)] = region.L @ x + region.l
        np.testing.assert_allclose(lam, expected, atol=1e-10)
    # a row repeated, both copies taken as active: a copy is dropped (its multiplier comes out
    # negative, or the equations are singular and the answer is left); either way the result
    # at x = 0 is the optimum z = 0 with non-negative multipliers
    twice = empc.MPQP(H=mpqp.H, F=mpqp.F, c=mpqp.c, G=np.vstack([mpqp.G, mpqp.G[:1]]),
                      w=np.r_[mpqp.w, mpqp.w[:1]], S=np.vstack([mpqp.S, mpqp.S[:1]]), Y=mpqp.Y, nu=mpqp.nu)
    z0, lam0 = np.zeros(mpqp.nz), np.r_[np.ones(1), np.zeros(mpqp.n_constraints - 1), np.ones(1)]
    z, lam = _polished(twice, np.zeros(mpqp.nx), z0, lam0)
    np.testing.assert_allclose(z, 0.0, atol=1e-12)
    assert np.all(lam >= 0)
