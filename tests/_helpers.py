"""Oracles shared by the test modules, each independent of the enumerator it checks.

* :func:`assert_domain_is_the_feasible_set`: whether ``Partition.domain`` is the feasible
  parameter set, decided exactly by LPs (scipy's HiGHS) instead of a Fourier–Motzkin
  projection, which takes 20–30 s on the N = 10 examples;
* :func:`online_oracle`: the online QP at a shared sample (box draws, region interior
  points, and points just beyond every facet), with which ``located ⇔ QP-feasible`` and the
  laws are checked;
* :func:`regions_volume`: the regions' volumes by Qhull, from their interior points.
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

import empc
from empc import InfeasibleError
from empc.polytope import vertices

EXAMPLES = {
    "double_integrator_N3": lambda: empc.examples.double_integrator(N=3),
    "double_integrator_N5": lambda: empc.examples.double_integrator(N=5),
    "double_integrator_N10": lambda: empc.examples.double_integrator(N=10),
    "triple_integrator_N5": lambda: empc.examples.triple_integrator(N=5),
    "triple_integrator_N10": lambda: empc.examples.triple_integrator(N=10),
    "coupled_masses_N3": lambda: empc.examples.coupled_masses(N=3),
    "coupled_masses_N5": lambda: empc.examples.coupled_masses(N=5),
}

# HiGHS's default feasibility tolerances (1e-7, absolute) would hide a cut of that depth
_HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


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


def _lp_optimum(c, A, b, bounds):
    """A minimizer of ``cᵀy s.t. A y ≤ b`` by scipy's HiGHS (independent of empc's solvers)."""
    res = linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs", options=_HIGHS)
    assert res.status == 0, f"HiGHS: {res.message}"
    return res.x


def feasible_set_cut(mpqp, D):
    """How deep the rows of ``D`` (a Polytope) cut the feasible parameter set ``K`` of ``mpqp``.

    ``max_j (max_{x ∈ K} aⱼᵀx − bⱼ)`` over the unit rows of ``D``, one LP per row in the
    lifted set ``{(z, x) : G z ≤ w + S x, x ∈ mpqp.domain}``: ``K ⊆ D`` iff it is ``≤ 0``.
    """
    nz = mpqp.nz
    An, bn = unit_rows(D.A, D.b)
    lifted = mpqp.feasible_set_lifted
    free = [(None, None)] * (nz + mpqp.nx)
    return max(float(a @ _lp_optimum(np.r_[np.zeros(nz), -a], lifted.A, lifted.b, free)[nz:] - beta)
               for a, beta in zip(An, bn))


def feasible_set_excess(mpqp, D):
    """How far the vertices of ``D`` (a Polytope) lie outside the feasible parameter set.

    ``max_v min{t : G z ≤ w + S v + t}`` over the vertices ``v`` of ``D``, and how far a
    vertex lies outside ``mpqp.domain``: ``D ⊆ K`` iff it is ``≤ 0`` (both are convex).
    One LP per vertex, so meant for ``nx ≤ 4``.
    """
    nz = mpqp.nz
    V = D.vertices()
    Gt = np.hstack([mpqp.G, -np.ones((mpqp.n_constraints, 1))])
    bounds = [(None, None)] * nz + [(-1.0, None)]
    c = np.r_[np.zeros(nz), 1.0]
    excess = max(float(_lp_optimum(c, Gt, mpqp.w + mpqp.S @ v, bounds)[-1]) for v in V)
    if mpqp.domain is not None:
        Pn, pn = unit_rows(mpqp.domain.A, mpqp.domain.b)
        excess = max(excess, float((V @ Pn.T - pn).max()))
    return excess


def assert_domain_is_the_feasible_set(mpqp, part, tol=1e-9):
    """``part.domain`` equals the feasible parameter set to within ``tol`` times its size.

    Exact, by the LPs of :func:`feasible_set_cut` and :func:`feasible_set_excess`: no
    Fourier–Motzkin projection (20–30 s on the N = 10 examples, 40 ms here).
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
    """The online QP at a shared sample of states.

    Attributes
    ----------
    X : ndarray, shape (N, nx)
        The region interior points, then the facet probes, then the box draws.
    n_box : int
        How many of the rows of ``X`` (the last ones) are box draws.
    Z : ndarray, shape (N, nz)
        Online minimizers; NaN rows where the QP is infeasible.
    lam : ndarray, shape (N, m)
        Online multipliers; NaN rows where the QP is infeasible.
    feasible : ndarray of bool, shape (N,)
        The QP has a solution that violates no row by more than ``1e-10`` (relative).
    boundary : ndarray of bool, shape (N,)
        Within ``1e-8 s`` of the boundary of ``part.domain`` (``s`` its longest side), or
        solved with a larger violation: the QP's and the lookup's verdicts may differ there.
    """

    X: np.ndarray
    n_box: int
    Z: np.ndarray
    lam: np.ndarray
    feasible: np.ndarray
    boundary: np.ndarray


def online_oracle(mpqp, part, n_box, rng, margin=0.1, probe_eps=1e-5):
    """The :class:`Oracle` of ``part`` (a complete partition of ``mpqp``).

    The box draws are uniform in the bounding box of ``part.domain`` widened by ``margin``
    times its sides; the facet probes lie ``probe_eps · s`` beyond each facet (at
    ``1e-6 s``, Clarabel stops at its iteration limit on 4 of the 40 probes of the double
    integrator, which lie that close outside the feasible set).
    """
    lb, ub = part.domain.bounding_box()
    side = ub - lb
    scale = float(side.max())
    X = np.vstack([np.array([r.interior_point for r in part.regions]).reshape(-1, part.nx),
                   facet_probes(part, probe_eps * scale),
                   rng.uniform(lb - margin * side, ub + margin * side, size=(n_box, part.nx))])
    Z = np.full((len(X), mpqp.nz), np.nan)
    lam = np.full((len(X), mpqp.n_constraints), np.nan)
    for i, x in enumerate(X):
        try:
            sol = mpqp.solve_at(x)
        except InfeasibleError:
            continue
        Z[i], lam[i] = sol.z, sol.multipliers
    solved = ~np.isnan(Z[:, 0])
    rhs = mpqp.w + X @ mpqp.S.T
    viol = np.where(solved[:, None], Z @ mpqp.G.T - rhs, 0.0) / np.maximum(1.0, np.abs(rhs))
    feasible = solved & (viol.max(axis=1) <= 1e-10)
    A, b = unit_rows(part.domain.A, part.domain.b)
    boundary = (np.abs((X @ A.T - b).max(axis=1)) <= 1e-8 * scale) | (solved & ~feasible)
    return Oracle(X, n_box, Z, lam, feasible, boundary)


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


def law_errors(part, oracle, idx):
    """Largest errors of the located regions' laws on the oracle's QP-feasible states.

    Returns
    -------
    err_u : float
        ``max |K x + k − u_qp|``.
    err_lam : float
        ``max |λ − λ_qp|`` with ``λ`` the region's multiplier law extended by zeros, over the
        regions with ``degenerate=False`` (where LICQ fails the multipliers are not unique).
    """
    err_u = err_lam = 0.0
    for j, r in enumerate(part.regions):
        sel = np.flatnonzero((idx == j) & oracle.feasible)
        if not len(sel):
            continue
        X = oracle.X[sel]
        err_u = max(err_u, float(np.abs(X @ r.K.T + r.k - oracle.Z[sel, : part.nu]).max()))
        if r.degenerate:
            continue
        lam = np.zeros((len(sel), oracle.lam.shape[1]))
        lam[:, list(r.active_set)] = X @ r.L.T + r.l
        err_lam = max(err_lam, float(np.abs(lam - oracle.lam[sel]).max()))
    return err_u, err_lam
