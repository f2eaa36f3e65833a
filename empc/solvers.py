"""Adapters to the numerical optimization backends (the only importer of clarabel and scipy.optimize).

Two problem classes are needed:

* :func:`solve_qp` -- a convex QP ``min ½ zᵀPz + qᵀz  s.t.  Gz ≤ h`` solved by the
  interior-point solver Clarabel with tight tolerances.  It is the *online* reference that
  every explicit solution is checked against.
* :func:`solve_lp` -- a small dense LP ``min cᵀx  s.t.  Ax ≤ b, A_eq x = b_eq``.  The enumerator
  and the polytope operations solve thousands of these, so the fast path is cddlib's simplex
  (about 70 µs per call from Python, against about 1.3 ms for HiGHS through scipy); any status
  other than "optimal" is re-decided by HiGHS, whose infeasible/unbounded report is
  unambiguous, and HiGHS alone takes the LPs with nearly rank-deficient rows, on which float
  cddlib crashed the interpreter.
"""

from dataclasses import dataclass
from enum import Enum

import numpy as np

from . import _cdd
from .exceptions import InvalidValueError, SolverError

__all__ = ["LPStatus", "LPResult", "QPResult", "solve_lp", "solve_qp"]


class LPStatus(Enum):
    """Outcome of an LP or QP solve."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"


@dataclass(frozen=True)
class LPResult:
    """Result of :func:`solve_lp`.

    Attributes
    ----------
    status : LPStatus
    x : ndarray, shape (n,) or None
        A minimizer when ``status`` is optimal, else ``None``.
    fun : float
        The optimal value (``inf`` if infeasible, ``-inf`` if unbounded).
    multipliers : ndarray, shape (m,) or None
        At an optimum, the multipliers ``y ≥ 0`` of the rows ``A_ub x ≤ b_ub`` (cddlib's,
        which the certificate checked, or HiGHS's), else ``None``.
    """

    status: LPStatus
    x: np.ndarray | None
    fun: float
    multipliers: np.ndarray | None = None

    @property
    def optimal(self):
        return self.status is LPStatus.OPTIMAL


@dataclass(frozen=True)
class QPResult:
    """Result of :func:`solve_qp`.

    Attributes
    ----------
    status : LPStatus
    z : ndarray, shape (n,)
        The minimizer.
    multipliers : ndarray, shape (m,)
        Lagrange multipliers of the inequalities ``Gz ≤ h`` (non-negative).
    fun : float
        ``½ zᵀPz + qᵀz`` at the minimizer.
    """

    status: LPStatus
    z: np.ndarray
    multipliers: np.ndarray
    fun: float


def solve_lp(c, A_ub, b_ub, A_eq=None, b_eq=None, *, method="cdd"):
    """Solve ``min cᵀx  s.t.  A_ub x ≤ b_ub,  A_eq x = b_eq`` with all variables free.

    Parameters
    ----------
    c : ndarray, shape (n,)
    A_ub : ndarray, shape (m, n)
    b_ub : ndarray, shape (m,)
    A_eq : ndarray, shape (p, n), optional
    b_eq : ndarray, shape (p,), optional
    method : {"cdd", "highs"}
        ``"cdd"`` tries cddlib's dual simplex first; HiGHS decides any non-optimal status
        and any claimed optimum whose primal-dual certificate fails (relative tolerance
        ``1e-9``), which float cddlib produces on degenerate LPs, and every LP whose rows
        are nearly but not exactly rank deficient (:func:`_nearly_rank_deficient`), on
        which float cddlib corrupts its memory.  (cddlib's criss-cross
        method, tried in between until session 9, certified 12 of 291 such LPs on the 6-state
        random_mpc(0, nx=6, N=3), ran up to 8,000 pivots on the others and printed a line to
        the terminal each time it gave up);
        ``"highs"`` uses HiGHS only.

    Returns
    -------
    LPResult

    Raises
    ------
    SolverError
        If the backend fails to decide the problem.
    InvalidValueError
        If ``method`` is not one of the two.
    """
    if method == "cdd":
        res = None if _nearly_rank_deficient(A_ub, A_eq) else _cdd.solve_lp(c, A_ub, b_ub, A_eq, b_eq)
        if res is not None and _certified(c, A_ub, b_ub, A_eq, b_eq, *res):
            return LPResult(LPStatus.OPTIMAL, res[0], res[1], res[2][:len(b_ub)])
    elif method != "highs":
        raise InvalidValueError(f"method must be 'cdd' or 'highs', got {method!r}")
    return _solve_lp_highs(c, A_ub, b_ub, A_eq, b_eq)


#: Float cddlib's dual simplex is not given rows whose smallest singular value, relative to the
#: largest (unit rows), lies in this band: on random LPs of 5-39 unit rows in 2-7 variables,
#: bounded only by a row parallel to the objective, with one direction squashed to a relative
#: size ``e``, it corrupted its heap and took the interpreter down (segfault, bus error or
#: ``free(): invalid size``) in batches of 4,000 LPs for ``e`` = 1e-9, 1e-8 and 1e-7, and in none
#: for ``e`` = 0, 1e-14 to 1e-10, 3e-7 and 1e-6 to 1e-3, nor in 15,000 LPs without squashing.
#: Of 651 LPs that came here in the solves of two benchmark problems and 40 degenerate ones,
#: none lay in the band (6 had rows of exactly lower rank, ratios near 1e-16).
NEAR_RANK_DEFICIENT = (1e-13, 1e-5)


def _nearly_rank_deficient(A_ub, A_eq=None):
    """Whether the LP's rows (those of ``A_ub`` and ``A_eq``, scaled to unit length) have a
    smallest singular value within :data:`NEAR_RANK_DEFICIENT` of their largest."""
    A = A_ub if A_eq is None or not len(A_eq) else np.vstack([A_ub, A_eq])
    norms = np.linalg.norm(A, axis=1)
    A = A[norms > 0] / norms[norms > 0, None]
    if A.shape[0] < A.shape[1] or not A.size:
        return False  # of lower rank by its shape
    s = np.linalg.svd(A, compute_uv=False)
    low, high = NEAR_RANK_DEFICIENT
    return bool(low * s[0] < s[-1] < high * s[0])


def _certified(c, A_ub, b_ub, A_eq, b_eq, x, fun, y, rtol=1e-9):
    """Check an LP optimum by its certificate: primal and dual feasibility and zero gap.

    Float cddlib was seen to return points that are infeasible, or feasible but not
    optimal, on degenerate LPs; an optimum is trusted only with a valid dual certificate.
    Every test is relative to the magnitude of the terms it sums (row by row, and weighted
    by the multipliers), so a far-away row with a huge right-hand side, which has a zero
    multiplier, cannot loosen the tolerance of the others.
    """
    m = len(b_ub)
    A, b = A_ub, b_ub
    if A_eq is not None and len(b_eq):
        A = np.vstack([A_ub, A_eq, -A_eq])
        b = np.concatenate([b_ub, b_eq, -b_eq])
    absA, absb, absy = np.abs(A), np.abs(b), np.abs(y)
    tol_rows = rtol * (1.0 + absb + absA @ np.abs(x))
    resid = A @ x - b
    if not (np.all(resid[:m] <= tol_rows[:m]) and np.all(np.abs(resid[m:]) <= tol_rows[m:])):
        return False
    if y.min(initial=0.0) < -rtol * (1.0 + absy.max(initial=0.0)):
        return False
    if np.any(np.abs(c + A.T @ y) > rtol * (1.0 + np.abs(c) + absA.T @ absy)):
        return False
    return bool(abs(c @ x + b @ y) <= rtol * (1.0 + np.abs(c) @ np.abs(x) + absb @ absy))


def _solve_lp_highs(c, A_ub, b_ub, A_eq, b_eq):
    from scipy.optimize import linprog

    n = len(c)
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                  bounds=[(None, None)] * n, method="highs")
    if res.status == 0:
        y = None if res.ineqlin is None else np.maximum(-np.asarray(res.ineqlin.marginals, dtype=float), 0.0)
        return LPResult(LPStatus.OPTIMAL, np.asarray(res.x, dtype=float), float(res.fun), y)
    if res.status == 2:
        return LPResult(LPStatus.INFEASIBLE, None, np.inf)
    if res.status == 3:
        return LPResult(LPStatus.UNBOUNDED, None, -np.inf)
    raise SolverError(f"HiGHS failed on an LP with {n} variables: {res.message}")


def solve_qp(P, q, G, h, *, tol=1e-10, max_iter=200, polish=True):
    """Solve the convex QP ``min ½ zᵀPz + qᵀz  s.t.  Gz ≤ h`` with Clarabel.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Symmetric positive semidefinite.
    q : ndarray, shape (n,)
    G : ndarray, shape (m, n)
    h : ndarray, shape (m,)
    tol : float
        Clarabel's absolute/relative gap and feasibility tolerances.
    max_iter : int
    polish : bool
        Refine the interior-point solution on its guessed active set (see Notes).

    Returns
    -------
    QPResult
        With ``status`` optimal, or infeasible (then ``z`` and ``multipliers`` are NaN).

    Raises
    ------
    SolverError
        If Clarabel stops without a usable answer (numerical error, iteration limit) at
        ``tol`` and again at ``RETRY_TOL``, or its bindings raise (a Rust panic included).

    Notes
    -----
    An objective whose largest coefficient lies outside ``[1, 1024]`` is divided by a power
    of two that brings it inside, which changes neither the minimizer nor (after scaling
    back) the multipliers, and is exact in floating point.  Clarabel's tolerances are
    absolute: the double integrator's cost scaled by ``1e8`` or ``1e-8`` gave inputs off by
    1e-2, and scaled by ``1e20`` was called infeasible.

    An interior-point solution stays a little inside the constraints (slacks of order
    ``√tol``), which would blur a 1e-6 comparison near active bounds.  Polishing, as in OSQP
    (Stellato et al., *Math. Prog. Comp.* 12, 2020, §4.2), guesses the active set from the
    slacks, solves the equality-constrained KKT system on it (least squares, so LICQ may fail)
    and keeps the result only if it satisfies the KKT conditions to rounding: primal and dual
    feasibility and stationarity.  Otherwise the unpolished solution is returned.

    Where Clarabel stops short at ``tol`` (below ``RETRY_TOL``) it is run again at
    ``RETRY_TOL``: on the triple integrator, a state on the feasible set's boundary (4e-14
    outside it) ran to the iteration limit at 1e-10 and was solved at 1e-9, and polishing then
    makes the answer exact.

    Goulart & Chen, "Clarabel: An interior-point solver for conic programs with quadratic
    objectives", 2024.
    """
    import clarabel

    n = len(q)
    m = len(h)
    P, q = np.asarray(P, float), np.asarray(q, float)
    alpha = _objective_scale(P, q)
    Ps, qs = P / alpha, q / alpha
    status, z, lam = _run_clarabel(Ps, qs, G, h, tol, max_iter)
    S = clarabel.SolverStatus
    if status not in (S.Solved, S.AlmostSolved, S.PrimalInfeasible, S.AlmostPrimalInfeasible) and tol < RETRY_TOL:
        # a degenerate QP (a parameter on the feasible set's boundary) can stall Clarabel at
        # a tolerance near rounding; polishing recovers the exact answer from a looser one
        status, z, lam = _run_clarabel(Ps, qs, G, h, RETRY_TOL, max_iter)
    if status in (S.Solved, S.AlmostSolved):
        lam = np.maximum(lam, 0.0)
        if polish:
            z, lam = _polish(Ps, qs, G, h, z, lam)
        return QPResult(LPStatus.OPTIMAL, z, alpha * lam, float(0.5 * z @ P @ z + q @ z))
    if status in (S.PrimalInfeasible, S.AlmostPrimalInfeasible):
        nan = np.full(n, np.nan)
        return QPResult(LPStatus.INFEASIBLE, nan, np.full(m, np.nan), np.inf)
    raise SolverError(f"Clarabel stopped with status {status} on a QP with {n} variables and {m} constraints")


#: Tolerance of the second Clarabel run where the first stops short of ``tol`` (see solve_qp).
RETRY_TOL = 1e-8


#: Clarabel's absolute tolerances suit objectives whose largest coefficient is of this order:
#: on the double integrator (36 unscaled) inputs agreed to 1e-13 from 4e-3 to 4e4, and were off
#: by 2e-10 at 4e7, 2e-2 at 4e9 and 4e-3 at 4e-7.  Inside the range a QP is left as it is.
_OBJECTIVE_RANGE = (1.0, 1024.0)


def _objective_scale(P, q):
    """The power of two that brings ``max(|P|, |q|)`` into :data:`_OBJECTIVE_RANGE` (1 if inside)."""
    top = max(float(np.abs(P).max(initial=0.0)), float(np.abs(q).max(initial=0.0)))
    lo, hi = _OBJECTIVE_RANGE
    if top > hi:
        return 2.0 ** np.ceil(np.log2(top / hi))
    if 0 < top < lo:
        return 2.0 ** np.floor(np.log2(top / lo))
    return 1.0


#: Exceptions that are no failure of the solver and pass through :func:`_run_clarabel` as they are.
_NOT_SOLVER_FAILURES = (KeyboardInterrupt, SystemExit, GeneratorExit)


def _run_clarabel(P, q, G, h, tol, max_iter):
    """Clarabel's ``(status, x, z)`` for ``min ½ zᵀPz + qᵀz  s.t.  Gz ≤ h``.

    Every other exception from its bindings arrives as :class:`SolverError` ``from`` the
    original, including pyo3's ``PanicException`` for a panic in the Rust code, which derives
    from ``BaseException`` and so escapes ``except Exception`` (qpsolvers'
    ``solvers/clarabel_.py`` does the same).
    """
    import clarabel
    from scipy import sparse

    try:
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = tol
        settings.tol_gap_rel = tol
        settings.tol_feas = tol
        settings.tol_ktratio = tol
        settings.max_iter = max_iter
        P_upper = sparse.triu(sparse.csc_matrix(P), format="csc")
        solver = clarabel.DefaultSolver(P_upper, q, sparse.csc_matrix(G), np.asarray(h, float),
                                        [clarabel.NonnegativeConeT(len(h))], settings)
        sol = solver.solve()
        return sol.status, np.array(sol.x, dtype=float), np.array(sol.z, dtype=float)
    except _NOT_SOLVER_FAILURES:
        raise
    except BaseException as exc:
        raise SolverError(f"Clarabel failed on a QP with {len(q)} variables and {len(h)} constraints: "
                          f"{type(exc).__name__}: {exc}") from exc


def _polish(P, q, G, h, z, lam):
    """Exact KKT solution on the active set guessed from an approximate one (or the input)."""
    n = len(q)
    scale = max(1.0, np.abs(h).max(), np.abs(q).max())
    slack = h - G @ z
    for thr in (1e-9, 1e-8, 1e-7, 1e-6, 1e-5):
        act = np.flatnonzero(slack <= thr * scale)
        GA = G[act]
        k = len(act)
        KKT = np.block([[P, GA.T], [GA, np.zeros((k, k))]])
        sol = np.linalg.lstsq(KKT, np.concatenate([-q, h[act]]), rcond=None)[0]
        z_p, lam_a = sol[:n], sol[n:]
        feas = np.all(G @ z_p - h <= 1e-11 * scale)
        dual = np.all(lam_a >= -1e-11 * scale)
        stat = np.abs(P @ z_p + q + GA.T @ lam_a).max() <= 1e-10 * scale
        if feas and dual and stat:
            lam_p = np.zeros(len(h))
            lam_p[act] = np.maximum(lam_a, 0.0)
            return z_p, lam_p
    return z, lam
