"""Certificates that a region's facet hyperplane supports the feasible parameter set, without an LP.

The feasible set is the projection ``{x : ∃z, G z - S x ≤ w}`` (with the domain's rows).  A
row ``aᵀx ≤ β`` holds on all of it when multipliers ``λ ≥ 0`` combine the lifted rows into it:
with ``Gᵀλ = 0`` and ``-Sᵀλ = a``, ``λᵀ(G z - S x) ≤ λᵀw`` reads ``aᵀx ≤ λᵀw`` (weak
duality of the LP ``max aᵀx`` over the lifted set).  On a facet of the feasible set that is
a primal facet of a region with active set ``A``, crossing the facet's constraint ``j``
leaves the feasible set: the rows ``A ∪ {j}`` are the ones active at the LP's optimum there,
so the multipliers are found on them by least squares, with no LP.  Their bound is taken only as weak duality gives
it, whatever the least squares' accuracy: the residual of the combination, times bounds on
the lifted variables, and a margin for the rounding of the sums are charged against it
(the bound of :func:`empc._daqp.lp_min_bound`, from other multipliers).

On coupled_masses(N=10) these certify 1,178 of the 1,212 rows that took a support LP each;
the 34 left (one a dual facet) all cut the feasible set, which no multipliers can certify,
and their LPs find so.

Part of one call chain of cached kernels (:mod:`empc._jit`).
"""

import numpy as np

from ._jit import kernel
from ._linalg import _cholesky, _cholesky_solve


@kernel
def _certified(A_lp, w, radius, flat, ptr, targets, betas, tol):
    """Whether the multipliers on rows ``flat[ptr[i]:ptr[i + 1]]`` of ``A_lp`` (m, n) certify
    ``targets[i] · x ≤ betas[i] + tol`` on the lifted set ``{p : A_lp p ≤ w}``, for each ``i``.

    ``targets`` (k, nx) are the rows in ``x``, the last ``nx`` of the ``n`` lifted variables;
    ``radius`` (n,) bounds ``|p|``.  The multipliers solve the normal equations of
    ``A_Tᵀ λ = (0, a)`` (a Cholesky of ``A_T A_Tᵀ``; none where it is singular), clipped at
    zero; the bound is :func:`empc._daqp._dual_bound`'s.
    """
    m, n = A_lp.shape
    nx = targets.shape[1]
    nz = n - nx
    out = np.zeros(len(betas), dtype=np.bool_)
    eps = np.finfo(np.float64).eps
    for i in range(len(betas)):
        T = flat[ptr[i]:ptr[i + 1]]
        k = len(T)
        if k == 0:
            continue
        c = np.zeros(n)  # the LP's objective: min cᵀp with c = (0, -a)
        for col in range(nx):
            c[nz + col] = -targets[i, col]
        gram = np.empty((k, k))
        lam = np.empty((k, 1))
        largest = 1.0
        for a in range(k):
            v = 0.0
            for col in range(n):
                v -= A_lp[T[a], col] * c[col]
            lam[a, 0] = v
            for b_ in range(a + 1):  # the lower triangle: all that the factorization reads
                v = 0.0
                for col in range(n):
                    v += A_lp[T[a], col] * A_lp[T[b_], col]
                gram[a, b_] = v
            largest = max(largest, gram[a, a])
        C = np.zeros((k, k))
        if _cholesky(gram, np.arange(k), C, 1e-12 * largest, k) >= 0:
            continue  # dependent rows: the LP decides
        _cholesky_solve(C, lam)
        # weak duality: cᵀp ≥ -λᵀw - |c + A_Tᵀλ|ᵀradius - rounding for every feasible p
        lam_w = 0.0
        size = 0.0
        for a in range(k):
            lam[a, 0] = max(lam[a, 0], 0.0)
            lam_w += lam[a, 0] * w[T[a]]
            size += lam[a, 0] * abs(w[T[a]])
        residual = 0.0
        for col in range(n):
            v = c[col]
            s = abs(c[col])
            for a in range(k):
                v += A_lp[T[a], col] * lam[a, 0]
                s += lam[a, 0] * abs(A_lp[T[a], col])
            residual += abs(v) * radius[col]
            size += s * radius[col]
        bound = -lam_w - residual - (m + n) * eps * size
        out[i] = -bound <= betas[i] + tol
    return out


def certified_supports(A_lp, w, radius, supports, targets, betas, tol):
    """Which rows ``targets[i] · x ≤ betas[i]`` are certified to hold on the feasible set to
    within ``tol`` by multipliers on the lifted rows ``supports[i]``.

    Parameters
    ----------
    A_lp : ndarray, shape (m, nz + nx)
        The lifted set's rows ``[G, -S]`` (and the domain's), ``A_lp p ≤ w``.
    w : ndarray, shape (m,)
    radius : ndarray, shape (nz + nx,) or None
        Bounds on ``|p|`` over the lifted set (:func:`empc._daqp.extent_bounds`); without them
        nothing is certified.
    supports : list of sequences of int
        For each row, the lifted rows that may combine into it (empty: no certificate tried).
    targets : ndarray, shape (k, nx)
    betas : ndarray, shape (k,)
    tol : float

    Returns
    -------
    ndarray of bool, shape (k,)
    """
    if radius is None or not len(betas):
        return np.zeros(len(betas), dtype=bool)
    ptr = np.zeros(len(supports) + 1, dtype=np.int64)
    np.cumsum([len(s) for s in supports], out=ptr[1:])
    flat = np.fromiter((j for s in supports for j in s), dtype=np.int64, count=ptr[-1])
    return _certified(np.ascontiguousarray(A_lp, dtype=float), np.ascontiguousarray(w, dtype=float),
                      np.ascontiguousarray(radius, dtype=float), flat, ptr,
                      np.ascontiguousarray(targets, dtype=float), np.ascontiguousarray(betas, dtype=float),
                      float(tol))
