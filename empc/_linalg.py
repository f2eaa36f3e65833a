"""Small dense linear algebra for the compiled kernels (numba): the Cholesky factor of a Gram
matrix ``K_AA`` with the LICQ screen and its linear dependency, the QR of its rows by
Gram–Schmidt for nearly dependent sets, and the test of two unit rows for one hyperplane.

Part of one call chain of cached kernels (:mod:`empc._jit`): :mod:`empc._feasibility`,
:mod:`empc._candidate` and :mod:`empc._critical_region` call these functions.
"""

import numpy as np

from ._jit import kernel

#: A Cholesky pivot ``‖m_p - proj‖²`` below this (a distance of 1e-4 between unit rows and the
#: span of the earlier ones) means the rows violate LICQ.
LICQ_TOL = 1e-8
#: Smallest eigenvalue of ``K_AA`` (bounded below through ``‖C⁻¹‖_F``) for the multipliers of
#: ``A`` to be computed from ``K_AA``'s Cholesky factor: below it, from ``M`` by QR.
LICQ_EIG = 1e-9
#: Smallest eigenvalue of ``K_AA`` (bounded below through ``‖R⁻¹‖_F``) for the multipliers to
#: be computed from ``M`` by QR (the sets between this and ``LICQ_EIG``, whose critical regions
#: are thin slivers): below it, the set counts as violating LICQ.
#: Forming ``K_AA = M_A M_Aᵀ`` first squares the condition number, so that its Cholesky
#: factor carries a relative error of ``ε / λ_min``; from ``M_A`` it is ``ε / √λ_min``.
LICQ_EIG_QR = 1e-13

@kernel
def _dependency(C, i, alpha):
    """``alpha[:i]`` with ``m_i ≈ Σ_q alpha[q] m_q``: ``C[i, :i] = C_{<i}⁻¹ K_{<i, i}``, so one
    back solve with ``C_{<i}ᵀ`` gives the coefficients."""
    for q in range(i - 1, -1, -1):
        v = C[i, q]
        for r in range(q + 1, i):
            v -= C[r, q] * alpha[r]
        alpha[q] = v / C[q, q]


@kernel
def _cholesky(K, rows, C, pivot_tol, max_rank):
    """Lower Cholesky factor ``C`` (k, k) of ``K[rows][:, rows]`` without pivoting.

    Stops at the first row ``i`` whose pivot ``‖m_i - proj‖²`` is at most ``pivot_tol`` or
    that is row ``max_rank`` or later, and returns ``i`` (rows ``< i`` of ``C`` are filled);
    returns -1 once the factor is complete.
    """
    k = rows.shape[0]
    for i in range(k):
        for j in range(i + 1):
            s = K[rows[i], rows[j]]
            for q in range(j):
                s -= C[i, q] * C[j, q]
            if i == j:
                if s <= pivot_tol or i >= max_rank:
                    return i
                C[i, i] = np.sqrt(s)
            else:
                C[i, j] = s / C[j, j]
    return -1


@kernel
def _cholesky_solve(C, X):
    """``X ← (C Cᵀ)⁻¹ X`` in place: two triangular solves, ``X`` of shape (k, ncol)."""
    k, ncol = X.shape
    for c in range(ncol):
        for i in range(k):
            v = X[i, c]
            for q in range(i):
                v -= C[i, q] * X[q, c]
            X[i, c] = v / C[i, i]
        for i in range(k - 1, -1, -1):
            v = X[i, c]
            for q in range(i + 1, k):
                v -= C[q, i] * X[q, c]
            X[i, c] = v / C[i, i]


@kernel
def _inverse_norm2(C):
    """``‖C⁻¹‖_F²`` of a lower triangular ``C`` (k, k), a bound ``≥ 1 / σ_min(C)²``."""
    k = C.shape[0]
    inv2 = 0.0
    Ci = np.zeros((k, k))
    for i in range(k):
        Ci[i, i] = 1.0 / C[i, i]
        for j in range(i):
            v = 0.0
            for q in range(j, i):
                v -= C[i, q] * Ci[q, j]
            Ci[i, j] = v / C[i, i]
        for j in range(i + 1):
            inv2 += Ci[i, j] * Ci[i, j]
    return inv2


@kernel
def _needs_qr(C):
    """Whether the set whose ``K_AA`` has the Cholesky factor ``C`` is formed from ``M``."""
    return C.shape[0] > 0 and _inverse_norm2(C) * LICQ_EIG > 1.0


@kernel
def _qr(M, rows):
    """Thin QR ``M[rows]ᵀ = Q R`` by Gram–Schmidt with one reorthogonalization (Giraud et
    al., "Rounding error analysis of the classical Gram–Schmidt orthogonalization process",
    Numer. Math. 2005: twice is enough): ``Q`` (nz, k) orthonormal, ``R`` (k, k) upper."""
    nz, k = M.shape[1], rows.shape[0]
    Q = np.zeros((nz, k))
    R = np.zeros((k, k))
    v = np.empty(nz)
    for i in range(k):
        for a in range(nz):
            v[a] = M[rows[i], a]
        for _ in range(2):
            for q in range(i):
                dot = 0.0
                for a in range(nz):
                    dot += Q[a, q] * v[a]
                R[q, i] += dot
                for a in range(nz):
                    v[a] -= dot * Q[a, q]
        norm = 0.0
        for a in range(nz):
            norm += v[a] * v[a]
        R[i, i] = np.sqrt(norm)
        if R[i, i] > 0.0:  # a zero column (a row in the span of the others) stays zero
            for a in range(nz):
                Q[a, i] = v[a] / R[i, i]
    return Q, R


@kernel
def _qr_solve(Q, R, X):
    """``X ← (RᵀR)⁻¹ X`` in place and ``W = Q R⁻ᵀ X`` (nz, ncol) for the ``X`` given, which
    is ``M_Aᵀ (M_A M_Aᵀ)⁻¹ X``: the product with ``M_A`` without forming ``M_A M_Aᵀ``."""
    k, ncol = X.shape
    W = np.zeros((Q.shape[0], ncol))
    for c in range(ncol):
        for i in range(k):  # Rᵀ y = x
            v = X[i, c]
            for q in range(i):
                v -= R[q, i] * X[q, c]
            X[i, c] = v / R[i, i]
        for a in range(Q.shape[0]):
            v = 0.0
            for i in range(k):
                v += Q[a, i] * X[i, c]
            W[a, c] = v
        for i in range(k - 1, -1, -1):  # R x = y
            v = X[i, c]
            for q in range(i + 1, k):
                v -= R[i, q] * X[q, c]
            X[i, c] = v / R[i, i]
    return W


@kernel
def _licq(K, M, nz, active, C, alpha):
    """The LICQ screen of ``active``: the Cholesky factor ``C`` (k, k) of ``K_AA``, and where
    the rows depend linearly, the dependency ``m_p = Σ_{q<p} alpha[q] m_{active[q]}``.

    Returns ``(pivot, from_m, Q, R, inv2)``: ``pivot`` the position ``p`` of the dependent row,
    -1 where LICQ holds; ``from_m`` whether the set's rows are formed from ``M`` by the QR
    ``Q``, ``R`` (a nearly dependent set), with ``inv2 = ‖R⁻¹‖_F²`` (1 otherwise).
    """
    k = active.shape[0]
    Q, R = np.zeros((0, 0)), np.zeros((0, 0))
    # more than nz rows in ℝ^nz are dependent whatever rounding says: the first nz
    # (independent, or the factor would have stopped) span row nz
    stop = _cholesky(K, active, C, LICQ_TOL, nz)
    if stop >= 0:
        _dependency(C, stop, alpha)
        return stop, False, Q, R, 1.0
    # LICQ holds, but is K_AA well enough conditioned for its multipliers to mean anything?
    # ‖C⁻¹‖_F² ≥ ‖K_AA⁻¹‖₂ = 1 / λ_min.  A nearly dependent set has its rows formed from M by
    # QR; one nearly dependent even so is treated as dependent, its last row taken as the
    # combination of the others
    from_m = _needs_qr(C)
    inv2 = 1.0
    if from_m:
        Q, R = _qr(M, active)
        inv2 = _inverse_norm2(np.ascontiguousarray(R.T))
        if inv2 * LICQ_EIG_QR > 1.0:
            _dependency(C, k - 1, alpha)
            return k - 1, True, Q, R, inv2
    return -1, from_m, Q, R, inv2


#: Two unit rows agreeing to this much are the same hyperplane.
SAME_ROW_TOL = 1e-9


@kernel
def same_hyperplane(A, b, i, j, n):
    """Whether the unit rows ``A[i, :n] x ≤ b[i]`` and ``A[j, :n] x ≤ b[j]`` are one hyperplane,
    to :data:`SAME_ROW_TOL`."""
    dot = 0.0
    for c in range(n):
        dot += A[i, c] * A[j, c]
    return dot > 1.0 - SAME_ROW_TOL and abs(b[i] - b[j]) < SAME_ROW_TOL * max(1.0, abs(b[i]))
