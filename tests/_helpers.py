"""Oracles shared by the test modules, each independent of the enumerator it checks.

* :func:`assert_domain_is_the_feasible_set`: whether ``Partition.domain`` is the feasible
  parameter set, decided exactly by certified LPs instead of a Fourier–Motzkin projection,
  which takes 20–30 s on the N = 10 examples;
* :func:`online_oracle`: which states of a shared sample (box draws, region interior
  points, and points just beyond every facet) are feasible, by an LP each, with which
  ``located ⇔ feasible`` is checked;
* :func:`assert_optimal_laws`: the located laws are optimal, certified by the KKT conditions
  (the online QP where they cannot certify);
* :func:`regions_volume`: the regions' volumes by Qhull, from their interior points.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

import empc
from empc.polytope import vertices
from empc.solvers import solve_lp

EXAMPLES = {
    "double_integrator_N3": lambda: empc.examples.double_integrator(N=3),
    "double_integrator_N5": lambda: empc.examples.double_integrator(N=5),
    "double_integrator_N10": lambda: empc.examples.double_integrator(N=10),
    "triple_integrator_N5": lambda: empc.examples.triple_integrator(N=5),
    "triple_integrator_N10": lambda: empc.examples.triple_integrator(N=10),
    "coupled_masses_N3": lambda: empc.examples.coupled_masses(N=3),
    "coupled_masses_N5": lambda: empc.examples.coupled_masses(N=5),
}


def sample_in(P, n, rng):
    """``n`` uniform samples (n, dim) of the polytope ``P``: rejection from its bounding box."""
    lb, ub = P.bounding_box()
    out = []
    while sum(len(o) for o in out) < n:
        X = rng.uniform(lb, ub, size=(4 * n, P.dim))
        out.append(X[P.contains(X, tol=0.0)])
    return np.vstack(out)[:n]


def sample_feasible(mpqp, n, rng):
    """``n`` uniform samples (n, nx) of the mpQP's feasible parameter set.

    The set comes from Fourier–Motzkin projection (:meth:`MPQP.feasible_set`), independent
    of the enumerator: cheap for ``nz ≤ 5``.
    """
    return sample_in(mpqp.feasible_set(), n, rng)


def unit_rows(A, b):
    """``(A, b)`` with every row scaled to a unit normal (rows of ``A`` must be nonzero)."""
    norms = np.linalg.norm(A, axis=1)
    return A / norms[:, None], b / norms


def regions_volume(part):
    """Sum of the regions' volumes: Qhull's hull of each region's vertices.

    :meth:`Polytope.volume` computes the same hull after ``2 nx + 2`` LPs that a region of a
    partition does not need (it is bounded and has a certified interior point): 5× slower.
    """
    return sum(ConvexHull(vertices(r.polytope.A, r.polytope.b, r.interior_point)).volume
               for r in part.regions)


def _lp_optimum(c, A, b):
    """A minimizer of ``cᵀy s.t. A y ≤ b`` (bounded), with a primal-dual certificate.

    :func:`empc.solvers.solve_lp` (cddlib, HiGHS where cddlib's optimum fails its
    certificate): the enumerator's own LPs are DAQP's.
    """
    res = solve_lp(c, A, b)
    assert res.optimal, f"LP status {res.status}"
    return res.x


def feasible_set_cut(mpqp, D):
    """How deep the rows of ``D`` (a Polytope) cut the feasible parameter set ``K`` of ``mpqp``.

    ``max_j (max_{x ∈ K} aⱼᵀx − bⱼ)`` over the unit rows of ``D``, one LP per row in the
    lifted set ``{(z, x) : G z ≤ w + S x, x ∈ mpqp.domain}``: ``K ⊆ D`` iff it is ``≤ 0``.
    """
    nz = mpqp.nz
    An, bn = unit_rows(D.A, D.b)
    lifted = mpqp.feasible_set_lifted
    return max(float(a @ _lp_optimum(np.r_[np.zeros(nz), -a], lifted.A, lifted.b)[nz:] - beta)
               for a, beta in zip(An, bn))


def feasible_set_excess(mpqp, D, V=None):
    """How far the vertices of ``D`` (a Polytope) lie outside the feasible parameter set.

    ``max_v min{t ≥ -1 : G z ≤ w + S v + t}`` over the vertices ``v`` of ``D`` (``V``, shape
    (k, nx), when already computed), and how far a vertex lies outside ``mpqp.domain``:
    ``D ⊆ K`` iff it is ``≤ 0`` (both are convex).  One LP per vertex, so meant for ``nx ≤ 4``.
    """
    V = D.vertices() if V is None else V
    excess = float(infeasibility(mpqp, V).max())
    if mpqp.domain is not None:
        Pn, pn = unit_rows(mpqp.domain.A, mpqp.domain.b)
        excess = max(excess, float((V @ Pn.T - pn).max()))
    return excess


def assert_domain_is_the_feasible_set(mpqp, part, tol=1e-9):
    """``part.domain`` equals the feasible parameter set to within ``tol`` times its size.

    Exact, by the LPs of :func:`feasible_set_cut` and :func:`feasible_set_excess`: no
    Fourier–Motzkin projection (20–30 s on the N = 10 examples; these LPs take milliseconds).
    """
    scale = float(np.ptp(part.domain.vertices(), axis=0).max())
    cut, excess = feasible_set_cut(mpqp, part.domain), feasible_set_excess(mpqp, part.domain)
    assert cut <= tol * scale and excess <= tol * scale, f"cut {cut:.3g}, excess {excess:.3g} (size {scale:.3g})"


def facet_probes(part, eps):
    """A point ``eps`` beyond the centre of every facet of every region, shape (k, nx).

    The centre is the mean of the region's vertices on the facet (a point of its relative
    interior); a row with fewer than ``nx`` vertices on it is not a facet and gets no probe.
    Holes and wrong borders sit next to facets, so these points find what box draws miss.
    """
    scale = float(np.ptp(part.domain.vertices(), axis=0).max())
    out = []
    for r in part.regions:
        A, b = unit_rows(r.polytope.A, r.polytope.b)
        V = vertices(r.polytope.A, r.polytope.b, r.interior_point)
        on = np.abs(V @ A.T - b) <= 1e-9 * scale  # (vertices, rows)
        for f in np.flatnonzero(on.sum(axis=0) >= part.nx):
            out.append(V[on[:, f]].mean(axis=0) + eps * A[f])
    return np.array(out).reshape(-1, part.nx)


@dataclass(frozen=True)
class Oracle:
    """Which states of a shared sample are feasible parameters, decided by LPs.

    Attributes
    ----------
    X : ndarray, shape (N, nx)
        The region interior points, then the facet probes, then the box draws.
    n_box : int
        How many of the rows of ``X`` (the last ones) are box draws.
    feasible : ndarray of bool, shape (N,)
        Inside ``mpqp.domain`` and ``min{t : G z ≤ w + S x + t} ≤ 0``: the QP has a
        feasible point.
    boundary : ndarray of bool, shape (N,)
        Within ``1e-8 s`` of the boundary of ``part.domain`` (``s`` its longest side), or
        with ``|t| ≤ 1e-9 (1 + max |w + S x|)``: the LP's and the lookup's verdicts may
        differ there by rounding.
    """

    X: np.ndarray
    n_box: int
    feasible: np.ndarray
    boundary: np.ndarray


def infeasibility(mpqp, X):
    """``min{t ≥ -1 : G z ≤ w + S x + t}`` at each row of ``X`` (N, nx), one certified LP each.

    Positive where the QP at ``x`` has no feasible point, ``≤ 0`` where it has one.
    """
    nz, m = mpqp.nz, mpqp.n_constraints
    A = np.block([[mpqp.G, -np.ones((m, 1))], [np.zeros((1, nz)), -np.ones((1, 1))]])
    c = np.r_[np.zeros(nz), 1.0]
    return np.array([_lp_optimum(c, A, np.r_[mpqp.w + mpqp.S @ x, 1.0])[-1] for x in X])


def online_oracle(mpqp, part, n_box, rng, margin=0.1, probe_eps=1e-5):
    """The :class:`Oracle` of ``part`` (a complete partition of ``mpqp``).

    The box draws are uniform in the bounding box of ``part.domain`` widened by ``margin``
    times its sides; the facet probes lie ``probe_eps · s`` beyond each facet (at
    ``1e-6 s``, the online QP, Clarabel, stops at its iteration limit on 4 of the 40
    probes of the double integrator, which lie that close outside the feasible set).
    Feasibility is an LP per state (:func:`infeasibility`), a third of the time of a QP;
    the laws are then certified with :func:`assert_optimal_laws`.
    """
    lb, ub = part.domain.bounding_box()
    side = ub - lb
    scale = float(side.max())
    X = np.vstack([np.array([r.interior_point for r in part.regions]).reshape(-1, part.nx),
                   facet_probes(part, probe_eps * scale),
                   rng.uniform(lb - margin * side, ub + margin * side, size=(n_box, part.nx))])
    t = infeasibility(mpqp, X)
    outside = np.zeros(len(X))
    if mpqp.domain is not None:
        Pn, pn = unit_rows(mpqp.domain.A, mpqp.domain.b)
        outside = (X @ Pn.T - pn).max(axis=1)
    rhs = np.abs(mpqp.w + X @ mpqp.S.T).max(axis=1)
    A, b = unit_rows(part.domain.A, part.domain.b)
    boundary = ((np.abs((X @ A.T - b).max(axis=1)) <= 1e-8 * scale) | (np.abs(t) <= 1e-9 * (1.0 + rhs))
                | (np.abs(outside) <= 1e-9))
    return Oracle(X, n_box, (t <= 0) & (outside <= 0), boundary)


def lookup_failures(part, oracle, method="auto"):
    """What the lookup gets wrong on the oracle's sample: holes, located infeasible states.

    Returns
    -------
    idx : ndarray of int, shape (N,)
        :meth:`Partition.locate` of every state.
    failures : list of str
        Empty when every state off the boundary is located exactly where the QP is feasible.
    """
    idx = part.locate(oracle.X, method=method)
    located = idx >= 0
    failures = []
    for what, bad in (("holes", oracle.feasible & ~located), ("located infeasible", located & ~oracle.feasible)):
        bad &= ~oracle.boundary
        if bad.any():
            failures.append(f"{bad.sum()} {what}, first {oracle.X[bad][0]}")
    return idx, failures


def strict_overlaps(part, X, margin):
    """How many rows of ``X`` (N, nx) lie inside two regions with every slack ≥ ``margin``."""
    inside = np.zeros(len(X), dtype=np.int64)
    for r in part.regions:
        A, b = unit_rows(r.polytope.A, r.polytope.b)
        inside += np.all(X @ A.T - b <= -margin, axis=1)
    return int(np.sum(inside >= 2))


def kkt_failures(mpqp, part, X, idx, tol=1e-7):
    """Where the located region's law is not certified optimal by the KKT conditions.

    At ``x`` in a region with active set ``A``, ``z = Z x + z0`` and ``λ_A = L x + l`` solve
    the convex QP (``H ≻ 0``: the minimizer is unique) iff ``G z ≤ w + S x``, the rows of
    ``A`` hold with equality, ``λ_A ≥ 0`` and ``H z + F x + c + G_Aᵀ λ_A = 0``: an exact
    certificate, where the online QP agrees to its tolerance only, and needs no solver.
    Each condition is relative to the magnitude of its terms.  Inside the regions the worst
    of the examples and random problems is 2e-11; a state located within the lookup's
    tolerance (1e-9) outside its region violates a row by up to 5e-9: ``tol`` is 1e-7.

    Parameters
    ----------
    mpqp : MPQP
    part : Partition
    X : ndarray, shape (N, nx)
    idx : ndarray of int, shape (N,)
        The located region of each row of ``X`` (``-1`` rows are left out).
    tol : float

    Returns
    -------
    failures : list of str
        Empty when every state is certified.  Degenerate regions (LICQ fails) are not
        certified here: their least-norm multipliers need not be non-negative.
    """
    failures = []
    q = mpqp
    for j, r in enumerate(part.regions):
        x = X[idx == j]
        if not len(x) or r.degenerate:
            continue
        A = list(r.active_set)
        z = x @ r.Z.T + r.z0
        lam = x @ r.L.T + r.l
        rhs = q.w + x @ q.S.T
        slack = z @ q.G.T - rhs
        scale = 1.0 + np.abs(rhs) + np.abs(z) @ np.abs(q.G).T
        grad = z @ q.H + x @ q.F.T + q.c
        stat = grad + lam @ q.G[A]
        stat_scale = (1.0 + np.abs(z) @ np.abs(q.H) + np.abs(x) @ np.abs(q.F).T + np.abs(q.c)
                      + np.abs(lam) @ np.abs(q.G[A]))
        worst = {"primal": (slack / scale).max(initial=-np.inf),
                 "active rows": np.abs(slack[:, A] / scale[:, A]).max(initial=0.0),
                 "dual": (-lam).max(initial=-np.inf) / (1.0 + np.abs(lam).max(initial=0.0)),
                 "stationarity": (np.abs(stat) / stat_scale).max()}
        failures += [f"region {j}: {k} violated by {v:.2e} (relative)" for k, v in worst.items() if v > tol]
    return failures


def assert_optimal_laws(mpqp, part, X, idx, u=None):
    """``part.evaluate(X)`` (or ``u``, (N, nu)) is the QP's optimal input at the states ``X``.

    ``idx`` (N,) are the located regions (all ``≥ 0``).  The located region's law is
    certified by the KKT conditions (:func:`kkt_failures`, exact, no solver), and the
    applied ``u`` is that law; states in degenerate regions, whose multiplier law need not
    certify, are compared with the online QP (Clarabel) instead.
    """
    u = part.evaluate(X) if u is None else u
    failures = kkt_failures(mpqp, part, X, idx)
    assert not failures, failures[:5]
    K = np.array([r.K for r in part.regions])[idx]
    k = np.array([r.k for r in part.regions])[idx]
    np.testing.assert_allclose(u, np.einsum("nij,nj->ni", K, X) + k, atol=1e-6, rtol=0)
    degenerate = np.array([r.degenerate for r in part.regions])[idx]
    U_online = mpqp.solve_many(X[degenerate])
    assert not np.isnan(U_online).any()
    np.testing.assert_allclose(u[degenerate], U_online, atol=1e-6, rtol=0)


# ----------------------------------------------------------------------------- edited files
def rewrite_npz(path, out, *, forge=True, **changes):
    """Write the arrays of the ``.npz`` at ``path`` with ``changes`` to ``out`` and return ``out``.

    A change is the new array, a callable that gets a copy of the old one, or None to delete
    the entry; ``forge`` recomputes the checksum, as someone editing on purpose would.
    """
    from empc._npz import checksum

    with np.load(path) as f:
        data = {k: f[k] for k in f.files}
    for key, change in changes.items():
        if change is None:
            del data[key]
        else:
            data[key] = change(data[key].copy()) if callable(change) else change
    if forge:
        data["checksum"] = np.array(checksum(data))
    np.savez(out, **data)
    return out


def set_entry(index, value):
    """A change for :func:`rewrite_npz`: the array with ``a[index] = value``."""
    def change(a):
        a[index] = value
        return a

    return change
