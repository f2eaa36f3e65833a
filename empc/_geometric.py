"""The geometric facet-crossing walk (``solve_explicit(method="geometric")``), kept as a cross-check.

The enumerator starts from a critical region around an interior point of the feasible set and
crosses each facet of each region found.  Across a facet the neighbour's active set is first
*guessed* (the facet's constraint enters or leaves, Tøndel, Johansen & Bemporad 2003); the
guess is accepted when its region contains the point just across the facet.  When the guess
fails, or when degeneracy may break the facet-to-facet property, the facet is *covered*: the
part not yet covered by found neighbours is split into disjoint polytopic pieces and a point
across each piece is located (in the regions found so far, else by solving the QP there and
reading its active set), until no full-dimensional piece remains.  Degenerate active sets
(violating LICQ) get their exact critical region as the projection of the dual cone.

Where the time goes, and what keeps it small (measured in ``benchmarks/RESULTS.md``):

* one region costs one LP (its Chebyshev ball) and one Qhull call, which gives its facets,
  vertices and facet-vertex incidence at once (:func:`empc._hrep.minimal_rows`);
* a facet is crossed at the centroid of its vertices (no LP), and a guessed neighbour is
  first screened by one KKT solve at the point across, so a wrong guess costs no LP;
* a facet on the feasible set's boundary costs one LP at its centre (its infeasibility
  margin is zero), and none when its hyperplane is already known to support the set;
* a facet covered from one side is not crossed again from the other.

Notes
-----
P. Tøndel, T. A. Johansen, A. Bemporad, "An algorithm for multi-parametric quadratic
programming and explicit MPC solutions", Automatica 39(3), 2003.
J. Spjøtvold, E. C. Kerrigan, C. N. Jones, P. Tøndel, T. A. Johansen, "On the facet-to-facet
property of solutions to convex parametric quadratic programs", Automatica 42(12), 2006.
F. Borrelli, A. Bemporad, M. Morari, *Predictive Control for Linear and Hybrid Systems*, 2017,
Ch. 6-7.
"""

import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ._hrep import chebyshev_ball, eliminate, facet_ball, minimal_rows, quantize, quantized_unique
from ._validation import readonly
from .exceptions import InfeasibleError, SolverError, UnboundedError
from .lookup import RegionStack
from .partition import EnumerationStatus, FacetKind, FacetSource, Partition, Region
from .polytope import Polytope
from .solvers import LPStatus, solve_lp, solve_qp

__all__ = ["solve_geometric"]

#: Returned by the point-location helpers for a point outside the parameter domain.
OUTSIDE_DOMAIN = -2


@dataclass
class _Prepared:
    """The mpQP with rows scaled, parameter-only rows and exact duplicates split off."""

    H: np.ndarray
    Hinv: np.ndarray
    F: np.ndarray
    c: np.ndarray
    G: np.ndarray  # (m', nz) rows that involve z, unit ‖[G_i S_i]‖
    w: np.ndarray
    S: np.ndarray
    origin: np.ndarray  # (m',) mpQP row of each kept row
    row_scale: np.ndarray  # (m',) factor each kept row was divided by (multipliers scale by its inverse)
    Px: np.ndarray  # parameter set rows Px x ≤ px (domain + x-only rows)
    px: np.ndarray
    psource: tuple  # FacetSource of each parameter row
    nu: int
    # Shared by the laws of every active set A (Borrelli et al. 2017, §6.2.2): with
    # M = G H⁻¹ Gᵀ, the multipliers are λ_A(x) = -M_AA⁻¹ (Rx_A x + Rc_A), and every row's
    # slack G z(x) - w - S x = -(Rx + M_{:A} L) x - (Rc + M_{:A} l) follows by one product.
    HinvGT: np.ndarray  # (nz, m') H⁻¹ Gᵀ
    M: np.ndarray  # (m', m') G H⁻¹ Gᵀ
    Rx: np.ndarray  # (m', nx) S + G H⁻¹ F
    Rc: np.ndarray  # (m',) w + G H⁻¹ c


def _prepare(mpqp, tol):
    G, w, S = mpqp.G, mpqp.w, mpqp.S
    norms = np.linalg.norm(np.hstack([G, S]), axis=1)
    zero = norms <= tol
    if np.any(w[zero] < -tol):
        raise InfeasibleError(f"constraint row {np.flatnonzero(zero & (w < -tol))[0]} reads 0 ≤ w with w < 0")
    scale = np.where(zero, 1.0, norms)
    Gn, wn, Sn = G / scale[:, None], w / scale, S / scale[:, None]
    x_only = ~zero & (np.linalg.norm(Gn, axis=1) <= tol)
    z_rows = np.flatnonzero(~zero & ~x_only)
    # Among rows with the same direction [G_i S_i] (unit norm, equal to ``tol``), only the
    # tightest (smallest w) can bind.  A split bin keeps a redundant row, which costs time only.
    first, _ = quantized_unique(np.hstack([Gn[z_rows], Sn[z_rows]]), tol, prefer=wn[z_rows])
    z_rows = np.sort(z_rows[first])

    Px, px, psrc = [], [], []
    if mpqp.domain is not None:
        Px.append(mpqp.domain.A)
        px.append(mpqp.domain.b)
        psrc += [FacetSource(FacetKind.DOMAIN, i) for i in range(mpqp.domain.n_constraints)]
    xr = np.flatnonzero(x_only)
    Px.append(-Sn[xr])
    px.append(wn[xr])
    psrc += [FacetSource(FacetKind.PARAMETER, int(i)) for i in xr]
    nx = mpqp.nx
    Hinv = np.linalg.inv(mpqp.H)
    Hinv = 0.5 * (Hinv + Hinv.T)
    G, w, S = Gn[z_rows], wn[z_rows], Sn[z_rows]
    HinvGT = Hinv @ G.T
    M = G @ HinvGT
    return _Prepared(mpqp.H, Hinv, mpqp.F, mpqp.c, G, w, S, z_rows, scale[z_rows], np.vstack(Px).reshape(-1, nx),
                     np.concatenate(px), tuple(psrc), mpqp.nu, HinvGT, 0.5 * (M + M.T),
                     S + HinvGT.T @ mpqp.F, w + HinvGT.T @ mpqp.c)


def _interior_point(prep, nx):
    """A parameter deep inside the feasible set: max t s.t. all rows hold with margin t."""
    m, nz = prep.G.shape
    mp = len(prep.px)
    A = np.block([[prep.G, -prep.S, np.ones((m, 1))],
                  [np.zeros((mp, nz)), prep.Px, np.linalg.norm(prep.Px, axis=1)[:, None]],
                  [np.zeros((1, nz + nx)), np.ones((1, 1))]])
    b = np.concatenate([prep.w, prep.px, [1.0]])
    c = np.zeros(nz + nx + 1)
    c[-1] = -1.0
    res = solve_lp(c, A, b)
    if res.status is LPStatus.UNBOUNDED:
        raise UnboundedError("the feasible parameter set is unbounded: give the MPQP a bounded domain")
    if not res.optimal or -res.fun <= 0:
        raise InfeasibleError("the mpQP's feasible parameter set has an empty interior")
    return res.x[nz:nz + nx]


def _bounding_box(prep, nx):
    """Bounding box ``lo ≤ x ≤ hi`` of the feasible parameter set (2·nx LPs in (z, x))."""
    m, nz = prep.G.shape
    A = np.block([[prep.G, -prep.S], [np.zeros((len(prep.px), nz)), prep.Px]])
    b = np.concatenate([prep.w, prep.px])
    lo, hi = np.zeros(nx), np.zeros(nx)
    for j in range(nx):
        e = np.zeros(nz + nx)
        e[nz + j] = 1.0
        low, high = solve_lp(e, A, b), solve_lp(-e, A, b)
        if low.status is LPStatus.UNBOUNDED or high.status is LPStatus.UNBOUNDED:
            raise UnboundedError("the feasible parameter set is unbounded: give the MPQP a bounded domain")
        lo[j], hi[j] = low.fun, -high.fun
    return lo, hi


@dataclass(frozen=True)
class _Laws:
    """The affine laws of one active set.

    ``λ_B(x) = L x + l`` for the rows ``basis`` (the active set, or a maximal independent
    subset of it when it violates LICQ), and every row's slack as ``slack_A x ≤ slack_b``
    (``G z(x) - w - S x ≤ 0``), shapes ``(m', nx)`` and ``(m',)``.  ``screenable`` is False
    when ``G_A H⁻¹ G_Aᵀ`` is too ill-conditioned to judge a point with.
    """

    L: np.ndarray
    l: np.ndarray
    slack_A: np.ndarray
    slack_b: np.ndarray
    degenerate: bool
    screenable: bool
    basis: np.ndarray


class _Enumerator:
    def __init__(self, mpqp, prep, *, box, scale, region_tol, step, active_tol, max_regions, time_limit,
                 max_pieces=2000):
        self.mpqp, self.prep, self.scale = mpqp, prep, scale
        self.box_mid, self.box_half = (box[0] + box[1]) / 2, (box[1] - box[0]) / 2
        self.max_pieces = max_pieces
        self.nx, self.nz = mpqp.nx, mpqp.nz
        self.region_tol, self.step, self.active_tol = region_tol, step, active_tol
        self.max_regions, self.time_limit = max_regions, time_limit
        self.regions = []  # list of Region
        self.boundary = {}  # rounded (a, β) -> (a, β): hyperplanes supporting the feasible set
        self.by_key = {}  # active set (prepared rows) -> region index, or None if not full-dim
        self.keys = []  # prepared-row active set of each region
        self.vertices = []  # per region: its vertices V, shape (nv, nx), and incidence (facets, nv)
        self.covered = set()  # (region, facet) known to be a covered facet of an explored region
        self.row_bases = {}  # active set -> orthonormal basis of its rows of G, shape (nz, k)
        self.laws_cache = {}  # active set -> _laws(active set)
        self.prepared_row = {int(i): k for k, i in enumerate(prep.origin)}  # mpQP row -> prepared row
        self.primal_source = [FacetSource(FacetKind.PRIMAL, int(i)) for i in prep.origin]
        self.dual_source = [FacetSource(FacetKind.DUAL, int(i)) for i in prep.origin]
        self.margin_lp = None  # (c, A) of the infeasibility-margin LP, built on first use
        self.found = RegionStack(self.nx)  # the regions' rows, for locating points among them
        self.stats = dict(regions_tried=0, guesses_rejected=0, qp_fallbacks=0, degenerate_regions=0, facets=0,
                          facets_certified=0, pieces=0, unresolved_pieces=0)

    # ------------------------------------------------------------------ one region
    def _laws(self, A):
        """Affine laws of active set ``A`` (sorted tuple of prepared rows), cached: a :class:`_Laws`."""
        laws = self.laws_cache.get(A)
        if laws is None:
            laws = self.laws_cache[A] = self._solve_laws(A)
        return laws

    def _solve_laws(self, A):
        p = self.prep
        A = np.asarray(A, dtype=np.int64)
        basis, degenerate, screenable = A, False, True
        if len(A):
            MA = p.M[np.ix_(A, A)]
            try:
                C = np.linalg.cholesky(MA)
                screenable = np.min(np.diag(C)) ** 2 >= 1e-10 * np.max(np.diag(MA))
            except np.linalg.LinAlgError:
                screenable = False
            if not screenable:  # nearly dependent rows: decide the rank on G_A itself
                GA = p.G[A]
                sv = np.linalg.svd(GA, compute_uv=False)
                rank = int(np.sum(sv > 1e-10 * max(1.0, sv[0])))
                if rank < len(A):
                    degenerate = True
                    _, _, piv = scipy.linalg.qr(GA.T, pivoting=True, mode="economic")
                    basis = A[np.sort(piv[:rank])]
        if len(basis):
            sol = np.linalg.solve(p.M[np.ix_(basis, basis)], np.column_stack([p.Rx[basis], p.Rc[basis]]))
            L, l = -sol[:, :-1], -sol[:, -1]
            MB = p.M[:, basis]
            slack_A, slack_b = -(p.Rx + MB @ L), p.Rc + MB @ l
        else:
            L, l = np.zeros((0, self.nx)), np.zeros(0)
            slack_A, slack_b = -p.Rx, p.Rc.copy()
        return _Laws(L, l, slack_A, slack_b, degenerate, screenable, basis)

    def _optimizer_laws(self, laws):
        """``Z, z0`` of ``z(x) = Z x + z0`` from the multiplier laws of the basis rows."""
        p = self.prep
        HGB = p.HinvGT[:, laws.basis]
        return -p.Hinv @ p.F - HGB @ laws.L, -p.Hinv @ p.c - HGB @ laws.l

    def _may_be_optimal_at(self, A, x):
        """False when active set ``A`` is clearly not optimal at ``x`` (no LP).

        Evaluates the (cached) laws of ``A`` at ``x``: primal feasibility and the multipliers'
        signs to within ``1e-3`` of the step.  An LICQ-violating ``A`` (a singular or nearly
        singular ``G_A H⁻¹ G_Aᵀ``) is not judged here: None.  A wrong answer costs time only,
        as callers fall back to the regions found and the online QP.
        """
        laws = self._laws(A)
        if not laws.screenable:
            return None
        tol = 1e-3 * self.step
        lam = laws.L @ x + laws.l
        if len(lam) and lam.min() < -tol * (1.0 + np.abs(lam).max()):
            return False
        return bool(np.max(laws.slack_A @ x - laws.slack_b) <= tol)

    def _independent_of(self, key, i):
        """Whether row ``i`` of ``G`` is independent of the (independent) rows ``key``.

        Then ``key ∪ {i}`` satisfies LICQ.  Tested by the residual of ``G_i`` off an
        orthonormal basis of the rows of ``key`` (cached per active set).
        """
        G = self.prep.G
        if len(key) >= self.nz:
            return False
        if key not in self.row_bases:
            self.row_bases[key] = np.linalg.qr(G[list(key)].T)[0] if key else np.zeros((self.nz, 0))
        Q = self.row_bases[key]
        g = G[i]
        return bool(np.linalg.norm(g - Q @ (Q.T @ g)) > 1e-10 * max(1.0, np.linalg.norm(g)))

    def _region(self, A, probe=None):
        """Critical region of active set ``A`` (sorted tuple of prepared rows), or None.

        With a ``probe`` point, an active set that is clearly not optimal there returns None
        before any LP and is not cached: the caller only wants a region containing the probe.
        """
        if A in self.by_key:
            return self.by_key[A]
        judged = None if probe is None else self._may_be_optimal_at(A, probe)
        if judged is False:
            self.stats["guesses_rejected"] += 1
            return None
        p = self.prep
        laws = self._laws(A)
        L, l, degenerate, basis = laws.L, laws.l, laws.degenerate, laws.basis
        Z, z0 = self._optimizer_laws(laws)
        Aarr = np.asarray(A, dtype=np.int64)
        inactive = np.ones(len(p.w), dtype=bool)
        inactive[Aarr] = False
        inactive = np.flatnonzero(inactive)
        rows_A = [laws.slack_A[inactive], p.Px]
        rows_b = [laws.slack_b[inactive], p.px]
        sources = [self.primal_source[i] for i in inactive] + list(p.psource)
        if not degenerate:
            rows_A.append(-L)
            rows_b.append(l)
            sources += [self.dual_source[i] for i in Aarr]
        if probe is not None and judged is None:  # the primal rows alone may exclude the probe
            RA, Rb = np.vstack(rows_A[:2]), np.concatenate(rows_b[:2])
            if np.any(RA @ probe - Rb > 1e-3 * self.step * np.maximum(np.linalg.norm(RA, axis=1), 1e-12)):
                self.stats["guesses_rejected"] += 1
                return None
        self.stats["regions_tried"] += 1
        if degenerate:
            # rows of A outside the basis must hold with equality identically, else the
            # region is lower-dimensional
            rest = np.setdiff1d(Aarr, basis)
            if np.abs(laws.slack_A[rest]).max() > 1e-8 or np.abs(laws.slack_b[rest]).max() > 1e-8:
                self.by_key[A] = None
                return None
            DA, Db = self._dual_cone(Aarr, Z, z0)
            rows_A.append(DA)
            rows_b.append(Db)
            sources += [FacetSource(FacetKind.DEGENERATE, -1)] * len(Db)
            pinv = np.linalg.pinv(p.G[Aarr].T)
            L = pinv @ -(p.H @ Z + p.F)
            l = pinv @ -(p.H @ z0 + p.c)
        RA, Rb = np.vstack(rows_A), np.concatenate(rows_b)
        norms = np.linalg.norm(RA, axis=1)
        nonzero = norms > 1e-12
        if np.any(Rb[~nonzero] < -1e-9):
            self.by_key[A] = None
            return None
        # Rows whose hyperplane lies beyond the feasible set's bounding box cannot bound the
        # region (a subset of that box).  Dropping them is exact, and it removes the rows of
        # constraints constant on the region (G_i Z = S_i up to rounding), whose normalized
        # direction is noise at a distance of ~1e12, the source of cddlib's wrong optima.
        reach = RA @ self.box_mid + np.abs(RA) @ self.box_half
        near = nonzero & (Rb <= reach + 1e-6 * self.scale * norms)
        kept = np.flatnonzero(near)
        RA, Rb = RA[kept] / norms[kept, None], Rb[kept] / norms[kept]
        center, radius = chebyshev_ball(RA, Rb)
        if center is None or radius <= self.region_tol:
            self.by_key[A] = None
            return None
        keep, V, incidence = minimal_rows(RA, Rb, ball=(center, radius), with_vertices=True)
        # a kept row may coincide with dropped rows of other origins: keep every source
        same = (np.abs(RA[keep] @ RA.T - 1.0) < 1e-9) & (np.abs(Rb[keep, None] - Rb) < 1e-9)
        facet_sources = [tuple(sorted({sources[j] for j in kept[row]})) for row in same]
        F, Y, c, H = self.mpqp.F, self.mpqp.Y, self.mpqp.c, self.mpqp.H
        Pv = Z.T @ H @ Z + F.T @ Z + Z.T @ F + Y
        region = Region(
            polytope=Polytope(RA[keep], Rb[keep]),
            active_set=tuple(int(p.origin[i]) for i in A),
            # multipliers of the mpQP's own rows, not of the unit-scaled ones
            Z=readonly(Z), z0=readonly(z0), L=readonly(L / p.row_scale[Aarr, None]), l=readonly(l / p.row_scale[Aarr]),
            P=readonly(0.5 * (Pv + Pv.T)), q=readonly(Z.T @ H @ z0 + F.T @ z0 + Z.T @ c),
            r=float(0.5 * z0 @ H @ z0 + c @ z0),
            interior_point=readonly(center), radius=float(radius),
            facet_sources=tuple(facet_sources), degenerate=degenerate, nu=self.prep.nu)
        index = len(self.regions)
        self.regions.append(region)
        self.keys.append(A)
        self.vertices.append((V, incidence))
        self.by_key[A] = index
        self.stats["degenerate_regions"] += degenerate
        self.found.append(region.polytope.A, region.polytope.b)
        return index

    def _dual_cone(self, A, Z, z0):
        """``{x : ∃λ ≥ 0, G_Aᵀλ = -(H z(x) + F x + c)}`` projected onto x (cddlib)."""
        p = self.prep
        E = -(p.H @ Z + p.F)
        e = -(p.H @ z0 + p.c)
        k = len(A)
        GT = p.G[A].T
        # variables (x, λ): -λ ≤ 0 and ±(G_Aᵀλ - E x) ≤ ±e
        Ay = np.vstack([np.hstack([np.zeros((k, self.nx)), -np.eye(k)]),
                        np.hstack([-E, GT]), np.hstack([E, -GT])])
        by = np.concatenate([np.zeros(k), e, -e])
        DA, Db = eliminate(Ay, by, range(self.nx, self.nx + k))
        return DA, Db

    # ------------------------------------------------------------------ locating a point
    def _known_region_at(self, x, tol):
        """The found region ``x`` is most inside, if within ``tol``; else None."""
        j = int(self.found.locate(x[None, :], tol)[0])
        return j if j >= 0 else None

    def _contains(self, index, x, tol=None):
        P = self.regions[index].polytope
        return bool(np.all(P.A @ x - P.b <= (1e-3 * self.step if tol is None else tol)))

    def _guessed_region_at(self, x, guesses):
        """Index of the first region of the ``guesses`` (active sets) that contains ``x``, or None."""
        for guess in guesses:
            j = self._region(guess, probe=x)
            if j is not None and self._contains(j, x):
                return j
        return None

    def _region_at(self, x, tol):
        """Index of a critical region containing ``x``, None if ``x`` is infeasible, else -1.

        Tries the regions found so far (containing ``x`` to within ``tol``), then the online QP.
        """
        j = self._known_region_at(x, tol)
        if j is not None:
            return j
        return self._region_from_qp(x)

    def _interior_depth(self, x):
        """How far inside the feasible parameter set the facet point ``x`` lies; 0 on its boundary.

        A relative-interior point of a facet lies on the boundary of the (convex) feasible set
        only if the whole facet does, so one LP at the facet's center decides that nothing
        lies across it: the infeasibility margin is zero there, and negative inside.  Inside,
        its magnitude bounds how far ``x`` may move and stay feasible: the rows of ``[G  -S]``
        have unit norm, so a step shorter than ``-margin`` keeps the same ``z`` feasible.
        """
        # On the benchmark problems the margin is at most 1.3e-14 (relative to the feasible
        # set's size) at boundary facets and at least 1.7e-7 inside: the threshold sits far
        # from both.  A boundary facet misjudged as inside costs time only (the walk then
        # finds nothing across); an inside one misjudged as boundary could hide a sliver.
        margin = self._infeasibility_margin(self.prep.w + self.prep.S @ x)
        return 0.0 if margin > -1e-4 * self.region_tol else -margin

    def _infeasibility_margin(self, h):
        """``min t  s.t.  G z ≤ h + t``, clipped below at -1: positive iff ``G z ≤ h`` is infeasible.

        Always feasible and bounded, so cddlib's optimum comes with a certificate, where a
        plain feasibility LP on an infeasible point would need HiGHS to decide (15× slower).
        """
        m = len(h)
        if self.margin_lp is None:  # (G | -1) and t ≥ -1; only h changes from call to call
            A = np.vstack([np.hstack([self.prep.G, -np.ones((m, 1))]), np.r_[np.zeros(self.nz), -1.0]])
            self.margin_lp = (np.r_[np.zeros(self.nz), 1.0], A)
        c, A = self.margin_lp
        res = solve_lp(c, A, np.r_[h, 1.0])
        if not res.optimal:
            raise SolverError("the infeasibility-margin LP, always feasible and bounded, was not solved")
        return res.fun

    def _region_from_qp(self, x):
        """Region around ``x`` from the active set of the online QP there.

        Returns its index, None if the QP at ``x`` is infeasible, -1 if ``x`` is outside the
        domain or no full-dimensional critical region containing ``x`` was identified (``x``
        on a thin or lower-dimensional piece).
        """
        p = self.prep
        self.stats["qp_fallbacks"] += 1
        if len(p.px) and np.any(p.Px @ x - p.px > 1e-3 * self.step):
            # outside the domain, which is not "infeasible": the caller retries closer, as a
            # facet at a sharp angle to the domain's boundary need not lie on the boundary
            return OUTSIDE_DOMAIN
        h = p.w + p.S @ x
        if self._infeasibility_margin(h) > 0:
            return None
        res = None
        for tol in (1e-12, 1e-10, 1e-8):  # near the feasible set's boundary tight tolerances can stall
            try:
                res = solve_qp(p.H, p.F @ x + p.c, p.G, h, tol=tol)
                break
            except SolverError:
                continue
        if res is None:
            return -1
        if res.status is LPStatus.INFEASIBLE:
            return None
        slack = p.w + p.S @ x - p.G @ res.z
        active = np.flatnonzero(slack <= self.active_tol)
        strong = active[res.multipliers[active] > self.active_tol]
        for cand in (active, strong):
            j = self._region(tuple(int(i) for i in cand))
            if j is not None and self._contains(j, x):
                return j
        return -1  # feasible, but no full-dimensional region found around x

    # ------------------------------------------------------------------ facets
    def _region_across(self, center, a, guesses, radius, exclude=()):
        """The region just across the facet point ``center`` (outward unit normal ``a``).

        ``guesses`` (an iterable of active sets, consumed once) are tried at the first step
        only; then the regions found so far and the online QP.  Regions in ``exclude`` (the
        facet's own region and those already cut out of the facet: the point lies outside
        them, if only by rounding) are not an answer.  Returns the region's index, None when
        ``center`` lies on the boundary of the feasible set (nothing is across), or -1 when no
        region found there reaches back to ``center`` even with steps down to 1e-4 of the
        first (some region thinner than the step lies in between).
        """
        step = min(self.step, radius / 10)  # stay clear of the piece's other facets
        outside = 0
        for attempt in range(5):
            x = center + step * a
            j = self._guessed_region_at(x, guesses) if attempt == 0 else None
            if j is None:
                if attempt == 0:
                    depth = self._interior_depth(center)
                    if depth == 0.0:
                        return None
                    # the center is inside the feasible set: so is every point closer than
                    # ``depth``, while a longer step may leave it where its boundary is near
                    step = min(step, depth / 2)
                    x = center + step * a
                # a region found so far must contain x by more than the step is long, or a
                # short step would be answered by the region the facet belongs to
                j = self._region_at(x, 1e-3 * step)
            # j None: x left the feasible set all the same (rounding); try closer
            if j == OUTSIDE_DOMAIN:
                outside += 1
            elif j is not None and j >= 0 and j not in exclude and self._contains(j, center):
                return j
            step /= 10
        return OUTSIDE_DOMAIN if outside == 5 else -1

    def _certified(self, region, f, neighbour, plain):
        """Facet-to-facet holds across a nondegenerate single-source facet (Tøndel et al. 2003).

        The neighbour must be the plain guess (the facet's constraint entered or left), satisfy
        LICQ, and own the mirror facet with the complementary single source.
        """
        nb = self.regions[neighbour]
        if plain is None or nb.degenerate or self.keys[neighbour] != plain:
            return False
        src = region.facet_sources[f][0]
        mirror = {FacetKind.PRIMAL: FacetKind.DUAL, FacetKind.DUAL: FacetKind.PRIMAL}[src.kind]
        match = self._mirror_facets(neighbour, region.polytope.A[f], region.polytope.b[f])
        return any(nb.facet_sources[g] == (FacetSource(mirror, src.index),) for g in match)

    def _mirror_facets(self, j, a, beta):
        """Facets of region ``j`` on the hyperplane ``aᵀx = β`` with the opposite normal."""
        nb = self.regions[j].polytope
        return np.flatnonzero((np.abs(nb.A @ a + 1.0) < 1e-9) & (np.abs(nb.b + beta) < 1e-9 * self.scale))

    def _plain_guess(self, key, sources):
        """The neighbour's likely active set across a facet with one primal or dual source.

        The facet's constraint enters (primal) or leaves (dual), Tøndel et al. 2003; None for
        a facet with several or other sources.
        """
        if len(sources) != 1 or sources[0].kind not in (FacetKind.PRIMAL, FacetKind.DUAL):
            return None
        i = self.prepared_row[sources[0].index]
        if sources[0].kind is FacetKind.DUAL:
            return tuple(j for j in key if j != i)
        return tuple(sorted(key + (i,)))

    def _guesses(self, key, plain):
        """The plain guess, or, if it violates LICQ, the swaps of one current constraint first.

        When entering makes the set violate LICQ (e.g. a first-step state bound parallel to
        an input bound), the neighbour usually trades the new constraint for one of the
        current ones.  A generator: the swaps are formed only when the plain guess failed.
        """
        if plain is None:
            return
        if len(plain) < len(key) or self._independent_of(key, set(plain).difference(key).pop()):
            yield plain
            return
        for drop in key:
            yield tuple(j for j in plain if j != drop)
        yield plain  # a degenerate neighbour, rarely full-dimensional

    def _facet_centers(self, index):
        """A relative-interior point of each facet of region ``index`` and its clearance.

        The centroid of a facet's vertices lies in the facet's relative interior; its
        distance, within the facet's hyperplane, to the other rows bounds the facet's
        Chebyshev radius from below.  No LP.  Returns shapes ``(k, nx)`` and ``(k,)``.
        """
        P = self.regions[index].polytope
        A, b = P.A, P.b
        V, incidence = self.vertices[index]
        X = (incidence @ V) / incidence.sum(axis=1)[:, None]
        X -= (np.sum(A * X, axis=1) - b)[:, None] * A  # exactly onto each facet's hyperplane
        # tangent[f, j] = ‖aⱼ - (aⱼ·a_f) a_f‖, formed directly: √(1 - cos²) loses half the digits
        tangent = np.linalg.norm(A[None, :, :] - (A @ A.T)[:, :, None] * A[:, None, :], axis=2)
        bounds = tangent > 1e-9  # excludes each facet itself and rows parallel to it
        with np.errstate(divide="ignore"):
            clearance = np.where(bounds, (b[None, :] - X @ A.T) / np.where(bounds, tangent, 1.0), np.inf)
        return X, clearance.min(axis=1)

    def _plane_keys(self, A, b):
        """A hashable key of each hyperplane ``aᵢᵀx = bᵢ`` (unit ``aᵢ``), quantized to 1e-9.

        ``β`` is taken relative to the feasible set's size.  Keys are looked up as regions
        come, so they are bins (:func:`empc._hrep.quantize`), not groups: a hyperplane whose
        rows fall on both sides of a bin boundary is not recognized as a known boundary, which
        costs one LP (:meth:`_interior_depth`) and never a wrong answer.
        """
        return [row.tobytes() for row in quantize(np.column_stack([A, b / self.scale]), 1e-9)]

    def _add_boundary(self, key, a, beta):
        """Record that the hyperplane ``aᵀx = β`` (with key ``key``) supports the feasible set.

        A facet on the boundary of the (convex) feasible set lies in a supporting hyperplane,
        so every later facet in the same hyperplane is on the boundary too: no LP for it.
        """
        self.boundary.setdefault(key, (a, beta))

    def _mark_mirror_covered(self, index, a, beta, j):
        """Mark the facets of region ``j`` that equal a covered facet of region ``index``.

        A facet of ``j`` on the hyperplane ``-aᵀx = -β`` whose vertices all lie in region
        ``index`` is covered by it (the two facets coincide), so exploring ``j`` skips it.
        """
        P = self.regions[index].polytope
        V, incidence = self.vertices[j]
        for g in self._mirror_facets(j, a, beta):
            if np.all(V[incidence[g]] @ P.A.T - P.b <= 1e-7 * self.scale):
                self.covered.add((j, int(g)))

    def _explore(self, index):
        """Find every region across every interior facet of region ``index``."""
        region = self.regions[index]
        key = self.keys[index]
        PA, Pb = region.polytope.A, region.polytope.b
        facet_centers, clearances = self._facet_centers(index)
        plane_keys = self._plane_keys(PA, Pb)
        vertices, incidence = self.vertices[index]
        for f, sources in enumerate(region.facet_sources):
            if any(s.kind in (FacetKind.DOMAIN, FacetKind.PARAMETER) for s in sources):
                self._add_boundary(plane_keys[f], PA[f], Pb[f])
                continue  # boundary of the feasible set
            if plane_keys[f] in self.boundary:
                continue  # in a hyperplane known to support the feasible set
            if time.perf_counter() > self.deadline:
                return
            if (index, f) in self.covered:
                continue  # the same facet of an explored neighbour was crossed from there
            self.stats["facets"] += 1
            plain = None if region.degenerate else self._plain_guess(key, sources)
            a, beta = PA[f], Pb[f]
            others = np.arange(len(Pb)) != f
            pieces = [(PA[others], Pb[others], ())]  # (rows, rhs, regions the piece was cut out of)
            first = True
            V = vertices[incidence[f]]
            budget = self.max_pieces
            while pieces:
                budget -= 1
                if budget < 0 or time.perf_counter() > self.deadline:
                    self.stats["unresolved_pieces"] += len(pieces)
                    break
                QA, Qb, cut_from = pieces.pop()
                center, r = (facet_centers[f], clearances[f]) if first else (None, 0.0)
                if r <= 100 * self.region_tol:  # a thin facet or piece: its exact Chebyshev ball
                    center, r = facet_ball(QA, Qb, a, beta, facet_centers[f], tol=1e-9 * self.scale)
                if center is None or r <= self.region_tol:
                    continue
                self.stats["pieces"] += 1
                j = self._region_across(center, a, self._guesses(key, plain) if first else (), r,
                                        cut_from + (index,))
                if j is None:
                    if first:  # beyond the feasible set: by convexity the whole facet is
                        self._add_boundary(plane_keys[f], a, beta)
                        break
                    continue
                if j == OUTSIDE_DOMAIN:
                    continue  # the piece lies on the domain's boundary
                if j < 0:  # no region found that touches the piece: report, never loop
                    self.stats["unresolved_pieces"] += 1
                    continue
                nb = self.regions[j].polytope
                if first:
                    first = False
                    if self._certified(region, f, j, plain) or np.all(V @ nb.A.T - nb.b <= 1e-7 * self.scale):
                        # the mirror test, or every facet vertex is in nb: the facet is covered
                        self.stats["facets_certified"] += 1
                        self._mark_mirror_covered(index, a, beta, j)
                        break
                # the piece minus the neighbour, as disjoint pieces Q ∩ {g₁ ≤ h₁, …, g_k ≥ h_k};
                # only rows that cut the facet (some facet vertex violates them) can matter
                cutting = np.max(V @ nb.A.T - nb.b, axis=0) > 1e-9 * self.scale
                acc_A, acc_b, cut_from = QA, Qb, cut_from + (j,)
                for g, h in zip(nb.A[cutting], nb.b[cutting]):
                    pieces.append((np.vstack([acc_A, -g]), np.concatenate([acc_b, [-h]]), cut_from))
                    acc_A, acc_b = np.vstack([acc_A, g]), np.concatenate([acc_b, [h]])

    # ------------------------------------------------------------------ the walk
    def run(self, x_start):
        t0 = time.perf_counter()
        self.deadline = t0 + self.time_limit
        rng = np.random.default_rng(0)  # fixed: the result must not depend on global state
        start = None
        for attempt in range(50):
            x = x_start if attempt == 0 else x_start + 1e3 * self.step * rng.standard_normal(self.nx)
            start = self._region_from_qp(x)
            if start is not None and start >= 0:
                break
        if start is None or start < 0:
            raise InfeasibleError("could not find a full-dimensional critical region near the interior point")
        queue = deque([start])
        explored = set()
        status = EnumerationStatus.COMPLETE
        while queue:
            if len(self.regions) >= self.max_regions:
                status = EnumerationStatus.REGION_LIMIT
                break
            if time.perf_counter() - t0 > self.time_limit:
                status = EnumerationStatus.TIME_LIMIT
                break
            index = queue.popleft()
            if index in explored:
                continue
            explored.add(index)
            before = len(self.regions)
            self._explore(index)
            queue.extend(range(before, len(self.regions)))
        self.stats["seconds"] = time.perf_counter() - t0
        return status


def solve_geometric(mpqp, *, region_tol, step, active_tol, max_regions, time_limit):
    """Explicit solution by the facet-crossing walk; the options come validated from
    :func:`empc.solve_explicit`, whose docstring describes them.

    Notes
    -----
    Geometric exploration with facet crossing (Tøndel, Johansen & Bemporad, Automatica 39(3),
    2003), complemented by facet covering for degenerate problems where the facet-to-facet
    property fails (Spjøtvold et al., Automatica 42(12), 2006), and exact degenerate regions
    as projections of the multiplier cone (Borrelli, Bemporad & Morari 2017, §6.3.3).
    """
    prep = _prepare(mpqp, 1e-12)
    box = _bounding_box(prep, mpqp.nx)
    scale = max(float(np.max(box[1] - box[0])), 1e-12)
    x0 = _interior_point(prep, mpqp.nx)
    abs_step = step * scale
    active = abs_step / 100 if active_tol is None else active_tol
    enum = _Enumerator(mpqp, prep, box=box, scale=scale, region_tol=region_tol * scale, step=abs_step,
                       active_tol=active, max_regions=max_regions, time_limit=float(time_limit))
    status = enum.run(x0)
    enum.stats["scale"] = scale
    feasible = None
    if status is EnumerationStatus.COMPLETE:
        A, b = (np.array(v) for v in zip(*enum.boundary.values()))
        feasible = Polytope(A, b).minimal()
    return Partition(tuple(enum.regions), mpqp, status, dict(enum.stats), feasible)
