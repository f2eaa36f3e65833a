"""Self-check of an explicit solution against the online QP at sampled states.

:func:`verify` (also :meth:`Partition.verify`) follows the test protocol of ParametricDAQP
(Arnström & Axehill): draw states uniformly in a box around the feasible set, locate each in
the partition, solve the QP online there, and count the states no region holds (holes),
the states held by several regions (overlaps), and the largest errors of the explicit laws.
"""

from dataclasses import dataclass

import numpy as np

from ._validation import KeepsArraysReadOnly, as_count, as_positive, readonly
from .exceptions import ArgumentError, InfeasibleError
from .partition import Partition, PartitionKind

__all__ = ["VerificationReport", "verify"]

#: Example points kept per kind of failure.
MAX_EXAMPLES = 10
#: Entries of the (points × stacked region rows) slack matrix formed at once (32 MiB).
_CHUNK_ENTRIES = 2**22


@dataclass(frozen=True, eq=False)
class VerificationReport(KeepsArraysReadOnly):
    """What :func:`verify` found (see there for exactly what is counted).

    Attributes
    ----------
    n_samples : int
        States checked: one interior point per region, then the uniform draws.
    n_feasible : int
        QP-feasible states.
    n_located : int
        States that :meth:`Partition.locate` puts in a region.
    n_boundary : int
        States at the feasibility boundary, left out of the three failure counts.
    holes : int
        QP-feasible states that no region contains.
    overlaps : int
        States strictly inside two or more regions.
    located_infeasible : int
        States located in a region where the QP is infeasible.
    max_error_u : float
        ``max |u_explicit − u_online|`` over the located QP-feasible states (0 if none).
    max_error_lambda : float
        The same for the multipliers of every row of ``G z ≤ w + S x``, over the states in
        non-degenerate regions; NaN for a partition of merged or clipped regions, which hold
        no multipliers.
    scale_u, scale_lambda : float
        ``max(1, max |u_online|)`` and ``max(1, max |λ_online|)`` over the same states: the
        errors are judged relative to them (multipliers grow with the scale of the cost: with
        ``Q = 1e8·I`` they are about 1e8).
    atol : float
        The tolerance :attr:`ok` applies to both errors, times ``scale_u`` and ``scale_lambda``.
    hole_points, overlap_points, located_infeasible_points : ndarray, shape (k, nx)
        The first ``k ≤ 10`` states of each kind, read-only.
    """

    n_samples: int
    n_feasible: int
    n_located: int
    n_boundary: int
    holes: int
    overlaps: int
    located_infeasible: int
    max_error_u: float
    max_error_lambda: float
    scale_u: float
    scale_lambda: float
    atol: float
    hole_points: np.ndarray
    overlap_points: np.ndarray
    located_infeasible_points: np.ndarray

    @property
    def ok(self):
        """True iff no holes, overlaps or located infeasible states, and both errors ≤ ``atol``
        times their scale (the multipliers' where there are any)."""
        return (self.holes == self.overlaps == self.located_infeasible == 0
                and self.max_error_u <= self.atol * self.scale_u
                and (np.isnan(self.max_error_lambda) or self.max_error_lambda <= self.atol * self.scale_lambda))

    def summary(self):
        """A few lines for a person: the counts, the errors, and the verdict."""
        return "\n".join([
            f"verified {self.n_samples} states: {self.n_feasible} QP-feasible, {self.n_located} located, "
            f"{self.n_boundary} at the feasibility boundary (not counted below)",
            f"  holes {self.holes}, overlaps {self.overlaps}, located but infeasible {self.located_infeasible}",
            f"  max |u - u_qp| = {self.max_error_u:.3g}, max |lambda - lambda_qp| = {self.max_error_lambda:.3g}"
            f" (atol {self.atol:.3g} times {self.scale_u:.3g} and {self.scale_lambda:.3g})",
            f"  {'OK' if self.ok else 'FAILED'}",
        ])

    def __repr__(self):
        return (f"VerificationReport(ok={self.ok}, n_samples={self.n_samples}, holes={self.holes}, "
                f"overlaps={self.overlaps}, located_infeasible={self.located_infeasible}, "
                f"max_error_u={self.max_error_u:.3g}, max_error_lambda={self.max_error_lambda:.3g})")


def _unit_rows(A, b):
    norms = np.linalg.norm(A, axis=1)
    safe = np.where(norms > 0, norms, 1.0)
    return A / safe[:, None], b / safe


def _strict_counts(X, regions, margin):
    """How many regions hold each row of ``X`` (N, nx) with every row slack ≥ ``margin``, (N,)."""
    counts = np.zeros(len(X), dtype=np.int64)
    if not regions:
        return counts
    A, b = _unit_rows(np.vstack([r.polytope.A for r in regions]), np.concatenate([r.polytope.b for r in regions]))
    starts = np.cumsum([0] + [r.polytope.n_constraints for r in regions[:-1]])
    step = max(1, _CHUNK_ENTRIES // len(b))
    for lo in range(0, len(X), step):
        worst = np.maximum.reduceat(X[lo:lo + step] @ A.T - b, starts, axis=1)  # (chunk, R)
        counts[lo:lo + step] = (worst <= -margin).sum(axis=1)
    return counts


def _online(mpqp, X):
    """Online solutions ``z`` (N, nz) and multipliers (N, m) at the rows of ``X``, each polished
    (:func:`_polished`); NaN where infeasible."""
    Z = np.full((len(X), mpqp.nz), np.nan)
    lam = np.full((len(X), mpqp.n_constraints), np.nan)
    for i, x in enumerate(X):
        try:
            sol = mpqp.solve_at(x)
        except InfeasibleError:
            continue
        Z[i], lam[i] = _polished(mpqp, x, sol.z, sol.multipliers)
    return Z, lam


#: Besides exceeding its slack, an active row's multiplier exceeds this fraction of the largest
#: (an interior-point method leaves every multiplier slightly positive).
POLISH_ACTIVE = 1e-9
#: The polish stops after this many changes of its active set (then Clarabel's answer stands).
POLISH_STEPS = 20
#: The polished solution is kept when it violates no row, and has no multiplier below zero,
#: by more than this (relative).
POLISH_TOL = 1e-12


def _polished(mpqp, x, z, lam):
    """The QP's solution at ``x`` from the KKT equations of its active rows, found from
    Clarabel's ``(z, lam)``; ``(z, lam)`` as they are where that fails.

    An interior-point solution is accurate to its tolerance only where the problem is well
    posed: at a state 1.5e-7 inside a sliver of coupled_masses(N=10), where two multipliers are
    nearly zero, Clarabel's input was 1.35e-6 off the exact one (its tolerance 1e-10) while
    the region's law solved the KKT equations to 1e-14.  The polish takes the rows whose
    multiplier exceeds their slack (and :data:`POLISH_ACTIVE`) as active (OSQP's rule:
    Stellato et al., Math. Prog. Comp. 12, 2020, §5.2), solves
    ``[H G_Aᵀ; G_A 0] [z; λ_A] = [-(F x + c); w_A + S_A x]``, then drops the most negative
    multiplier or else adds the most violated row, one at a time (a primal active-set step:
    Nocedal & Wright, *Numerical Optimization*, §16.5), until the solution is feasible with
    ``λ_A ≥ 0`` (both to :data:`POLISH_TOL`), the KKT conditions of the convex QP, so its
    optimum.  Singular equations (dependent active rows) or :data:`POLISH_STEPS` changes
    leave Clarabel's answer.
    """
    rhs = mpqp.w + mpqp.S @ x
    size = np.maximum(1.0, np.abs(rhs))
    floor = POLISH_ACTIVE * max(1.0, float(np.abs(lam).max(initial=0.0)))
    working = set(np.flatnonzero(lam > np.maximum(rhs - mpqp.G @ z, floor)).tolist())
    q = mpqp.F @ x + mpqp.c
    for _ in range(POLISH_STEPS):
        active = np.array(sorted(working), dtype=int)
        k = len(active)
        G_A = mpqp.G[active]
        kkt = np.block([[mpqp.H, G_A.T], [G_A, np.zeros((k, k))]])
        try:
            sol = np.linalg.solve(kkt, np.concatenate([-q, rhs[active]]))
        except np.linalg.LinAlgError:
            return z, lam
        if not np.all(np.isfinite(sol)):
            return z, lam
        z_p, lam_a = sol[: mpqp.nz], sol[mpqp.nz:]
        scale_lam = max(1.0, float(np.abs(lam_a).max(initial=0.0)))
        if k and lam_a.min() < -POLISH_TOL * scale_lam:
            working.discard(int(active[np.argmin(lam_a)]))  # first: a row too many, or dependent
            continue
        excess = (mpqp.G @ z_p - rhs) / size
        worst = int(np.argmax(excess))
        if excess[worst] > POLISH_TOL:
            if worst in working:  # rounding of nearly dependent rows
                return z, lam
            working.add(worst)
            continue
        lam_p = np.zeros_like(lam)
        lam_p[active] = np.maximum(lam_a, 0.0)
        return z_p, lam_p
    return z, lam


def _law_errors(part, X, idx, Z_qp, lam_qp, compare):
    """Largest ``u`` and multiplier errors of the located regions' laws on the ``compare`` rows."""
    err_u = err_lam = 0.0
    laws_only = part.kind is not PartitionKind.OPTIMIZER
    for j, r in enumerate(part.regions):
        sel = np.flatnonzero(compare & (idx == j))
        if not len(sel):
            continue
        u = X[sel] @ r.K.T + r.k
        if part.input_bounds is not None:
            u = np.clip(u, *part.input_bounds)
        err_u = max(err_u, float(np.abs(u - Z_qp[sel, : part.nu]).max()))
        if r.degenerate or laws_only:
            continue  # LICQ fails: the multipliers are not unique, any choice may differ
        lam = np.zeros((len(sel), lam_qp.shape[1]))
        lam[:, list(r.active_set)] = X[sel] @ r.L.T + r.l
        err_lam = max(err_lam, float(np.abs(lam - lam_qp[sel]).max()))
    if not np.any(compare):
        return err_u, np.nan if laws_only else err_lam, 1.0, 1.0
    scale_u = max(1.0, float(np.abs(Z_qp[compare, :part.nu]).max()))
    scale_lam = max(1.0, float(np.abs(lam_qp[compare]).max()))
    return err_u, np.nan if laws_only else err_lam, scale_u, scale_lam


def verify(part, n=10_000, rng=None, *, margin=0.1, atol=1e-6, tol=1e-9, overlap_margin=1e-7,
           boundary_tol=1e-8, feas_tol=1e-10):
    r"""Check a partition against the online QP at sampled states: holes, overlaps, law errors.

    The states are the interior point of every region, then ``n`` uniform draws from the
    bounding box of ``part.domain`` widened by ``margin`` times its side on every side.  At
    each, the QP is solved online (:meth:`MPQP.solve_at`, Clarabel, ~1 ms: the default
    ``n`` takes about 10 s), its answer polished on the KKT equations of its active rows
    (:func:`_polished`), and the state is located (:meth:`Partition.locate`).  With
    ``s`` the longest side of the domain's bounding box, a state is

    * *QP-feasible* when the online solution violates no row of :math:`G z \le w + S x` by
      more than ``feas_tol · max(1, |w_i + S_i x|)``;
    * *at the feasibility boundary* when its signed distance to the boundary of
      ``part.domain`` (the largest over its unit-normal rows of :math:`a_i^\top x - b_i`) is
      at most ``boundary_tol · s`` in absolute value, or when the QP returned a solution
      that is not QP-feasible by the rule above.  There the QP's verdict and the lookup's may
      differ by rounding, so such a state counts as neither hole nor located-infeasible
      (``n_boundary`` says how many there were);
    * a *hole* when it is QP-feasible, not located, and not at the boundary;
    * *located infeasible* when it is located, the QP is infeasible, and not at the boundary;
    * an *overlap* when it lies inside two or more regions with every row slack at least
      ``overlap_margin · s`` (so shared facets do not count).

    The errors compare, over the located QP-feasible states, the region's input law
    :math:`K x + k` (clipped on a ``CLIPPED`` partition) with the online ``u``, and its
    multiplier law :math:`L x + l` (extended by zeros to the rows off its active set) with the
    online multipliers (not on a partition of merged or clipped regions).  Regions with
    ``degenerate=True`` are skipped in the multiplier check: their multipliers are not unique.

    Parameters
    ----------
    part : Partition
    n : int
        Number of uniform draws (at least 1).
    rng : numpy.random.Generator, optional
        Source of the draws; ``None`` uses ``np.random.default_rng(0)``, so repeated calls agree.
    margin : float
        Widening of the sampling box, relative to each side of the domain's bounding box.
    atol : float
        Largest (relative) error :attr:`VerificationReport.ok` accepts, for ``u`` and the
        multipliers.
    tol : float
        Distance tolerance of the lookup, as in :meth:`Partition.locate`.
    overlap_margin : float
        Slack, relative to ``s``, a state needs inside two regions to count as an overlap.
    boundary_tol : float
        Width, relative to ``s``, of the band around the domain's boundary left out of the counts.
    feas_tol : float
        Largest relative row violation of an online solution that still counts as feasible.

    Returns
    -------
    VerificationReport

    Raises
    ------
    ArgumentError
        If ``part`` is not a :class:`Partition`, ``rng`` is not a ``numpy.random.Generator``,
        ``n`` is not an integer or a tolerance not a real number.
    InvalidValueError
        If ``n`` is below 1 or a tolerance is negative or not finite.
    SolverError
        If the online QP solver fails at a state.

    Notes
    -----
    The protocol of the ParametricDAQP test suite (Arnström & Axehill, "A high-performant
    multi-parametric quadratic programming solver", CDC 2024): uniform states, point location
    in every region, and the primal and dual solutions against the online QP
    (``test/runtests.jl`` of ParametricDAQP.jl, 10,000 states, no holes allowed).
    """
    if not isinstance(part, Partition):
        raise ArgumentError(f"part must be a Partition, got {type(part).__name__}")
    n = as_count(n, "n", minimum=1)
    if rng is None:
        rng = np.random.default_rng(0)
    elif not isinstance(rng, np.random.Generator):
        raise ArgumentError(f"rng must be a numpy.random.Generator or None, got {type(rng).__name__}")
    margin, atol, tol, overlap_margin, boundary_tol, feas_tol = (
        as_positive(v, name, strict=False) for v, name in (
            (margin, "margin"), (atol, "atol"), (tol, "tol"), (overlap_margin, "overlap_margin"),
            (boundary_tol, "boundary_tol"), (feas_tol, "feas_tol")))

    lb, ub = part.domain.bounding_box()
    side = ub - lb
    scale = max(float(side.max()), 1e-12)
    draws = rng.uniform(lb - margin * side, ub + margin * side, size=(n, part.nx))
    X = np.vstack([np.array([r.interior_point for r in part.regions]).reshape(-1, part.nx), draws])

    q = part.mpqp
    Z_qp, lam_qp = _online(q, X)
    solved = ~np.isnan(Z_qp[:, 0])
    rhs = q.w + X @ q.S.T
    viol = np.where(solved[:, None], Z_qp @ q.G.T - rhs, 0.0) / np.maximum(1.0, np.abs(rhs))
    feasible = solved & (viol.max(axis=1, initial=0.0) <= feas_tol)
    A, b = _unit_rows(part.domain.A, part.domain.b)
    # max over rows: minus the distance to the boundary inside, a lower bound on it outside
    boundary = (np.abs((X @ A.T - b).max(axis=1)) <= boundary_tol * scale) | (solved & ~feasible)

    idx = part.locate(X, tol=tol) if part.regions else np.full(len(X), -1)
    located = idx >= 0
    is_hole = feasible & ~located & ~boundary
    is_located_infeasible = located & ~solved & ~boundary
    is_overlap = _strict_counts(X, part.regions, overlap_margin * scale) >= 2
    err_u, err_lam, scale_u, scale_lam = _law_errors(part, X, idx, Z_qp, lam_qp, located & feasible)

    def examples(mask):
        return readonly(X[mask][:MAX_EXAMPLES])

    return VerificationReport(
        n_samples=len(X), n_feasible=int(feasible.sum()), n_located=int(located.sum()),
        n_boundary=int(boundary.sum()), holes=int(is_hole.sum()), overlaps=int(is_overlap.sum()),
        located_infeasible=int(is_located_infeasible.sum()), max_error_u=err_u, max_error_lambda=err_lam,
        scale_u=scale_u, scale_lambda=scale_lam,
        atol=atol, hole_points=examples(is_hole), overlap_points=examples(is_overlap),
        located_infeasible_points=examples(is_located_infeasible))
