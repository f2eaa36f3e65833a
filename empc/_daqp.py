"""Adapter to DAQP, the dual active-set QP solver (the only importer of ``daqp``).

Three calls serve the combinatorial enumerator: the Chebyshev LP of a candidate's critical
set, the minimal representation of an output region, and the least-distance problem at one
parameter (its start set).  Each costs 10–80 µs from Python (``benchmarks/RESULTS.md``).
A batch of least-distance problems serves the safety projection of several inputs.

Notes
-----
D. Arnström, A. Bemporad, D. Axehill, "A dual active-set solver for embedded quadratic
programming using recursive LDLᵀ updates", IEEE TAC 67(8), 2022.
"""

import daqp
import numpy as np

from .exceptions import SolverError

#: DAQP's exit flags that mean a solution was found (optimal, soft-optimal, and the two
#: "optimal up to the iteration/cycling limit" flags are not among them).
_SOLVED = (1, 2)
_INFEASIBLE = -1
#: Iteration limit of a Chebyshev LP: nθ + 1 ≤ 9 variables need a few dozen; past this DAQP
#: is cycling on a degenerate vertex (measured: triple_integrator N=10).
LP_ITERATIONS = 300


def _buffer(x):
    """``x`` as a C-contiguous, writable float array (DAQP's typed memoryviews need both)."""
    return np.require(x, dtype=float, requirements=("C", "W"))


def chebyshev_lp(A_lp, b_lp, lo, hi, t_max):
    """``max t  s.t.  A_lp [θ; t] ≤ b_lp,  lo ≤ θ ≤ hi,  t ≤ t_max``.

    Parameters
    ----------
    A_lp : ndarray, shape (p, n + 1)
        Unit rows ``[a_i, 1]`` (or ``[0, 0]`` for rows that constrain nothing).
    b_lp : ndarray, shape (p,)
    lo, hi : ndarray, shape (n,)
    t_max : float

    Returns
    -------
    theta : ndarray, shape (n,)
    t : float or None
        The optimal ``t``: the Chebyshev radius of the set when positive, minus its
        infeasibility (in the unit rows' metric) when negative; ``-inf`` when even
        ``t = -t_max`` is infeasible.  None when DAQP stopped without an answer (it can
        cycle on highly degenerate LPs): the caller decides with cddlib then.
    """
    n = len(lo)
    f = np.zeros(n + 1)
    f[-1] = -1.0
    bu = np.concatenate([hi, [t_max], b_lp])
    bl = np.concatenate([lo, [-t_max], np.full(len(b_lp), -1e30)])
    x, _, flag, _ = daqp.solve(None, f, _buffer(A_lp), bu, bl, np.zeros(len(bu), dtype=np.int32),
                               iter_limit=LP_ITERATIONS)
    if flag == _INFEASIBLE:
        return np.zeros(n), -np.inf
    if flag not in _SOLVED:
        return np.zeros(n), None
    return x[:n], float(x[n])


def redundant_rows(A, b):
    """Rows of ``A x ≤ b`` (a full-dimensional polytope) that are redundant, shape (p,) bool."""
    if len(b) == 0:
        return np.zeros(0, dtype=bool)
    flags = daqp.minrep(_buffer(A), _buffer(b))
    return np.asarray(flags, dtype=bool)


def least_distance(M, d):
    """``min ½‖u‖²  s.t.  M u ≤ d``: the minimizer (n,) and the multipliers (p,).

    Returns None if the problem is infeasible; raises :class:`SolverError` if DAQP stops
    without an answer.
    """
    n = M.shape[1]
    u, _, flag, info = daqp.solve(np.eye(n), np.zeros(n), _buffer(M), _buffer(d), np.full(len(d), -1e30),
                                  np.zeros(len(d), dtype=np.int32))
    if flag == _INFEASIBLE:
        return None
    if flag not in _SOLVED:
        raise SolverError(f"DAQP returned exit flag {flag} on a least-distance problem")
    return u, np.asarray(info["lam"])


#: Primal feasibility tolerance of the projections (DAQP's default is 1e-6), in the unit
#: rows' metric: the projected input may violate a row by this distance at most.
PROJECTION_PRIMAL_TOL = 1e-12


def least_distance_many(M, D):
    """``min ½‖v‖²  s.t.  M v ≤ D[t]`` for every row ``t`` of ``D``, one DAQP solve each.

    Parameters
    ----------
    M : ndarray, shape (p, n)
        Unit rows (the tolerance :data:`PROJECTION_PRIMAL_TOL` is a distance).
    D : ndarray, shape (T, p)

    Returns
    -------
    V : ndarray, shape (T, n)
        The minimizers; NaN rows where the problem is infeasible.

    Raises
    ------
    SolverError
        If DAQP stops without an answer on some row.
    """
    n = M.shape[1]
    H, f, A = np.eye(n), np.zeros(n), _buffer(M)
    lower, sense = np.full(M.shape[0], -1e30), np.zeros(M.shape[0], dtype=np.int32)
    V = np.full((len(D), n), np.nan)
    for t, d in enumerate(D):
        v, _, flag, _ = daqp.solve(H, f, A, _buffer(d), lower, sense, primal_tol=PROJECTION_PRIMAL_TOL)
        if flag == _INFEASIBLE:
            continue
        if flag not in _SOLVED:
            raise SolverError(f"DAQP returned exit flag {flag} on least-distance problem {t}")
        V[t] = v
    return V


def lp_min(c, A, b):
    """``min cᵀx  s.t.  A x ≤ b`` (bounded): the optimal value, or None if DAQP gave no answer."""
    answer = _lp(c, A, b)
    return None if answer is None else answer[1]


def lp_min_bound(c, A, b, radius):
    """``min cᵀx  s.t.  A x ≤ b``: DAQP's value and a certified lower bound on the true minimum,
    or None if DAQP gave no answer.

    With bounds ``|x_i| ≤ radius_i`` (shape (n,)) on the feasible set, DAQP's multipliers
    ``λ ≥ 0`` give the bound by weak duality: for feasible ``x``,
    ``cᵀx = (c + Aᵀλ)ᵀx - λᵀAx ≥ -|c + Aᵀλ|ᵀ radius - λᵀb``, whatever DAQP's tolerances (a
    margin covers the rounding of the sums).  Without bounds (``radius`` None) the bound is
    ``-inf``.
    """
    answer = lp_solve_bound(c, A, b, radius)
    return None if answer is None else answer[1:3]


def lp_solve_bound(c, A, b, radius):
    """:func:`lp_min_bound` with DAQP's minimizer first and its multipliers (clipped at zero)
    last: ``(x (n,), value, bound, lam (m,))`` or None."""
    answer = _lp(c, A, b)
    if answer is None:
        return None
    x, value, lam = answer
    lam = np.maximum(lam, 0.0)
    return x, value, _dual_bound(c, A, np.abs(A), b, np.abs(b), lam, radius), lam


def lp_min_bounds(C, A, b, radius):
    """:func:`lp_min_bound` for each objective, row of ``C`` (k, n), over one set
    ``A x ≤ b``: a list of ``(value, bound)`` or None, one a row.

    The same arithmetic as k calls of :func:`lp_min_bound`, with the arrays DAQP takes and
    the absolute values of the bound made once: the 1,212 support LPs of
    coupled_masses(N=10)'s feasible set took 0.073 s so, 0.090 s by single calls.
    """
    A, b = _buffer(A), _buffer(b)
    abs_A, abs_b = np.abs(A), np.abs(b)
    lower, sense = np.full(len(b), -1e30), np.zeros(len(b), dtype=np.int32)
    out = []
    for c in C:
        c = _buffer(c)
        answer = _lp_on(c, A, b, lower, sense)
        out.append(None if answer is None else
                   (answer[1], _dual_bound(c, A, abs_A, b, abs_b, np.maximum(answer[2], 0.0), radius)))
    return out


def _dual_bound(c, A, abs_A, b, abs_b, lam, radius):
    """The weak-duality lower bound of :func:`lp_min_bound` from multipliers ``lam ≥ 0``
    (``abs_A``, ``abs_b``: ``|A|``, ``|b|``), or ``-inf`` without ``radius``."""
    if radius is None:
        return -np.inf
    residual = np.abs(c + A.T @ lam) @ radius
    size = np.abs(lam) @ abs_b + (np.abs(lam) @ abs_A + np.abs(c)) @ radius
    rounding = (len(b) + len(c)) * np.finfo(float).eps * size
    return float(-(lam @ b) - residual - rounding)


def extent_bounds(A, b):
    """Bounds ``|p_i| ≤ radius_i`` on the set ``A p ≤ b`` (twice DAQP's extent, plus one, so
    that its tolerances cannot make them too small), or None where DAQP gives no extent."""
    n = A.shape[1]
    extent = np.zeros(n)
    for i in range(n):
        for sign in (1.0, -1.0):
            c = np.zeros(n)
            c[i] = -sign
            value = lp_min(c, A, b)
            if value is None:
                return None
            extent[i] = max(extent[i], abs(value))
    return 2.0 * extent + 1.0


def _lp(c, A, b):
    """DAQP's minimizer, optimal value and multipliers of ``min cᵀx  s.t.  A x ≤ b``, or None."""
    return _lp_on(_buffer(c), _buffer(A), _buffer(b), np.full(len(b), -1e30), np.zeros(len(b), dtype=np.int32))


def _lp_on(c, A, b, lower, sense):
    """:func:`_lp` on arrays as DAQP takes them (:func:`_buffer`), with the lower bounds and
    constraint types of its rows."""
    x, fval, flag, info = daqp.solve(None, c, A, b, lower, sense, iter_limit=LP_ITERATIONS)
    return (np.asarray(x), float(fval), np.asarray(info["lam"])) if flag in _SOLVED else None


def qp(H, f, A, b):
    """``min ½xᵀHx + fᵀx  s.t.  A x ≤ b`` (``H`` positive definite): minimizer and multipliers.

    Returns
    -------
    (x, lam) : ndarray, shape (n,), and ndarray, shape (p,)
        ``lam ≥ 0`` on the rows of DAQP's final working set, zero elsewhere; or None if the
        problem is infeasible.

    Raises
    ------
    SolverError
        If DAQP stops without an answer (iteration limit, cycling).
    """
    x, _, flag, info = daqp.solve(_buffer(H), _buffer(f), _buffer(A), _buffer(b), np.full(len(b), -1e30),
                                  np.zeros(len(b), dtype=np.int32))
    if flag == _INFEASIBLE:
        return None
    if flag not in _SOLVED:
        raise SolverError(f"DAQP returned exit flag {flag} on a QP")
    return np.asarray(x), np.asarray(info["lam"])
