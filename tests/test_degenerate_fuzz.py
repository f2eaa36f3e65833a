"""Degenerate fuzz campaign for :func:`empc.solve_explicit` (the default method).

Regression tests for three reported wrong answers:

* random mpQPs in 2–3 parameters with rows that are sums of two others (LICQ fails where both
  are active), duplicated, scaled or parallel rows, and zero rows in ``G``: 3 of 500 had holes
  of 0.06–0.7 % of the feasible set, each reported ``COMPLETE``;
* a row weakly active on a whole region (slack ≡ 0, λ ≡ 0): both ``A`` and ``A ∪ {j}`` were
  output with the same polytope and law, and the region volumes summed to 1.33× the
  feasible set;
* mpQPs in 5–8 parameters whose feasible set is a small part of the box: ``InfeasibleError``
  ("could not find a full-dimensional critical region near the interior point") although
  the feasible set had an interior.

Each seed is its own test, so a failing seed is reported by id and rebuilt on its own with
``fuzz_problems.degenerate_mpqp(seed)``.  Every check is against references independent of
the enumerator: the feasible set by certified LPs in the lifted space
(``_helpers.feasible_set_cut`` and ``feasible_set_excess``, which prove ``Partition.domain``
equal to it, a third of the time of a Fourier–Motzkin projection), volumes by Qhull
(``_helpers.regions_volume``), and the online QP (:meth:`MPQP.solve_at`).
"""

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from _helpers import feasible_set_cut, feasible_set_excess, regions_volume
from fuzz_problems import (
    PATTERNS,
    classic_weakly_active_mpqp,
    degenerate_mpqp,
    degenerate_row_kinds,
    small_feasible_set_mpqp,
)

import empc
from empc.verification import _polished
from empc import MPQP, EnumerationStatus, Polytope, SolverError

N_DEGENERATE = 500  # problems in 2–3 parameters
N_SMALL_SET = 20  # problems in 5–8 parameters
N_SAMPLES = 10  # states checked against the online QP per problem in 2–3 parameters
N_SAMPLES_SMALL_SET = 20  # and in 5–8 parameters
VOLUME_RTOL = 1e-6
U_ATOL = 1e-6


def _without_repeated_rows(q):
    """The same mpQP without ``G = 0`` rows and without repeated (positively scaled) rows.

    At a feasible parameter this has the same minimizer; only the online reference falls
    back on it, where Clarabel stalls on the original (it does so, rarely, on an exact
    duplicate row that is not even active).
    """
    rows = np.hstack([q.G, q.w[:, None], q.S])
    keep, seen = [], set()
    for i, row in enumerate(rows):
        if not np.any(q.G[i]):
            continue
        key = tuple(np.round(row / np.linalg.norm(row), 12))
        if key not in seen:
            seen.add(key)
            keep.append(i)
    return MPQP(q.H, q.F, q.G[keep], q.w[keep], q.S[keep], c=q.c, domain=q.domain, nu=q.nu)


def online_inputs(q, X):
    """``u*(x)`` (N, nu) at the rows of ``X`` (feasible parameters) by the online QP, polished
    on its active rows as ``Partition.verify`` does (Clarabel was 3.2e-6 off at a state of
    seed 2061, where the law solves the KKT equations to 2e-16)."""
    out = np.empty((len(X), q.nu))
    reduced = None
    for i, x in enumerate(X):
        try:
            sol = q.solve_at(x)
        except SolverError:
            reduced = _without_repeated_rows(q) if reduced is None else reduced
            out[i] = reduced.solve_at(x).u
            continue
        out[i] = _polished(q, x, sol.z, sol.multipliers)[0][: q.nu]
    return out


def law_failures(q, part, X):
    """What goes wrong where the partition is compared with the online QP at ``X`` (N, nx)."""
    failures = []
    # the scan: "auto" builds the search tree (a third of the test's time for 10 states),
    # which test_lookup checks against the scan
    idx = part.locate(X, method="scan")
    if np.any(idx < 0):
        failures.append(f"{np.sum(idx < 0)} of {len(X)} feasible states not located, first {X[idx < 0][0]}")
    inside = idx >= 0
    if inside.any():
        err = np.abs(part.evaluate(X[inside], method="scan") - online_inputs(q, X[inside])).max(axis=1)
        if err.max() > U_ATOL:
            failures.append(f"law differs from the online QP by {err.max():.2e} at {X[inside][err.argmax()]}")
    return failures


def lifted_samples(q, n, rng):
    """Feasible parameters (n, nx) without projecting: hit-and-run in ``{(z, x)}``, keep ``x``.

    ``z`` is not bounded in the lifted set (only ``x`` is), so it is boxed to within 1 of the
    set's Chebyshev centre; every sample is still a feasible parameter.
    """
    lifted = q.feasible_set_lifted
    center, _ = lifted.chebyshev_ball()
    zc = center[: q.nz]
    E = np.hstack([np.eye(q.nz), np.zeros((q.nz, q.nx))])
    boxed = Polytope(np.vstack([lifted.A, E, -E]), np.concatenate([lifted.b, zc + 1.0, 1.0 - zc]))
    return empc.hit_and_run(boxed, n, rng=rng, x0=center, burn_in=200, thin=5)[:, q.nz:]


# ----------------------------------------------------------------------------- 2–3 parameters
def test_generators_are_seeded_and_mix_every_pattern():
    """Same seed, same problem; every pattern occurs; each problem mixes at least three."""
    a, b = degenerate_mpqp(7), degenerate_mpqp(7)
    for name in ("H", "F", "G", "w", "S", "c"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(small_feasible_set_mpqp(3).S, small_feasible_set_mpqp(3).S)
    kinds = [set(degenerate_row_kinds(seed)) - {"base"} for seed in range(40)]
    assert min(len(k) for k in kinds) >= 3
    assert set().union(*kinds) == set(PATTERNS)


def test_classic_weakly_active_rows_give_one_region():
    """z1 ≤ x1, -z2 ≤ -x2, z1 + z2 ≤ x1 + x2 with z* = x: every active set has the same region."""
    q = classic_weakly_active_mpqp()
    part = empc.solve_explicit(q)
    assert part.status is EnumerationStatus.COMPLETE
    assert regions_volume(part) == pytest.approx(4.0, rel=VOLUME_RTOL)
    X = np.random.default_rng(0).uniform(-1, 1, size=(50, 2))
    np.testing.assert_allclose(part.evaluate(X), X, atol=U_ATOL, rtol=0)




@pytest.mark.parametrize("seed", range(N_DEGENERATE))
def test_degenerate_problem(seed):
    """Complete, the domain is the feasible set, no holes or overlaps (by volume), the online QP's law."""
    q = degenerate_mpqp(seed)
    part = empc.solve_explicit(q)
    if part.status is not EnumerationStatus.COMPLETE:
        pytest.fail(f"seed {seed} ({q}): status {part.status.name}")
    failures = []
    D = part.domain
    V = D.vertices()
    tol = 1e-9 * float(np.ptp(V, axis=0).max())
    cut, excess = feasible_set_cut(q, D), feasible_set_excess(q, D, V)
    if cut > tol:
        failures.append(f"the domain cuts {cut:.2e} off the feasible set")
    if excess > tol:
        failures.append(f"the domain reaches {excess:.2e} beyond the feasible set")
    target = ConvexHull(V).volume
    assert target > 0, "the generator promises a full-dimensional feasible set"
    covered = regions_volume(part)
    if covered != pytest.approx(target, rel=VOLUME_RTOL):
        kind = "holes" if covered < target else "overlaps"
        failures.append(f"{kind}: {len(part.regions)} regions cover {covered / target:.6f} × the feasible set")
    # the domain is the feasible set (checked above): samples of it need no projection
    X = empc.uniform_rejection(D, N_SAMPLES, rng=np.random.default_rng(seed))
    failures += law_failures(q, part, X)
    assert not failures, f"seed {seed} ({q}): " + "; ".join(failures)


def test_degenerate_problem_1678_rows_through_the_unconstrained_optimum_leave_no_hole():
    # four rows through the unconstrained optimum (d ≡ 0, dependent): the λ rows of their
    # bases were rounding noise (2.5e-10) that unit rows made into halfspaces, so their
    # region came out a 2e-6 sliver and left a hole of 20 % of the feasible set, COMPLETE
    # (found by a fuzz of seeds 500-3000, beyond the N_DEGENERATE above)
    test_degenerate_problem(1678)


def test_degenerate_problem_900_keeps_a_facet_nearly_parallel_to_another():
    # a region bounded by two λ rows 1e-6 apart in angle: the walk cannot certify the basis
    # where they meet, and DAQP's minrep dropped the one cutting 1.1e-6 deep, so the region
    # overlapped its neighbour (with another law) in a strip that wide; Qhull keeps it
    test_degenerate_problem(900)


def test_degenerate_problem_460_domain_does_not_cut_its_feasible_set():
    # two rows of Partition.domain cut 9.5e-7 off the feasible set while DAQP alone decided
    # which facet hyperplanes support it (found by the exact domain check above)
    q = degenerate_mpqp(460)
    D = empc.solve_explicit(q).domain
    assert feasible_set_cut(q, D) <= 1e-9 * float(np.ptp(D.vertices(), axis=0).max())


# ----------------------------------------------------------------------------- 5–8 parameters
@pytest.mark.parametrize("seed", range(N_SMALL_SET))
def test_small_feasible_set_problem(seed):
    """No InfeasibleError on a small off-centre feasible set; complete; the online QP's law.

    Volumes (and the Fourier–Motzkin feasible set) cost too much in 5–8 dimensions; the
    samples come from :func:`lifted_samples`.
    """
    q = small_feasible_set_mpqp(seed)
    part = empc.solve_explicit(q)
    failures = [] if part.status is EnumerationStatus.COMPLETE else [f"status {part.status.name}"]
    X = lifted_samples(q, N_SAMPLES_SMALL_SET, np.random.default_rng(seed))
    failures += law_failures(q, part, X)
    assert not failures, f"seed {seed} ({q}): " + "; ".join(failures)
