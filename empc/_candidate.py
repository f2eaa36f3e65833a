"""The compiled test of one candidate active set of the mpLDP (numba).

For an active set ``A`` of the mpLDP (:mod:`empc._mpldp`) the multipliers and slacks are affine
in ``θ``:

.. math::

    \\lambda_A(θ) = -K_{AA}^{-1} d_A(θ), \\qquad
    \\mu_I(θ) = d_I(θ) - K_{IA} K_{AA}^{-1} d_A(θ),

and ``A`` is optimal exactly on ``{θ : λ_A(θ) ≥ 0, μ_I(θ) ≥ 0}``.  :func:`candidate_rows`
factors ``K_AA`` (Cholesky without pivoting: a pivot below ``LICQ_TOL`` means row ``p`` lies in
the span of the earlier ones, and the dependency's coefficients come from the same factor),
then writes the ``m`` rows ``a θ + t ≤ b`` (unit ``a``) of the Chebyshev LP of the set: the λ
row of each active constraint, the μ row of each inactive one.

Notes
-----
Arnström & Axehill, CDC 2024 (arXiv 2404.05511), §IV; ParametricDAQP.jl ``isoptimal``.
"""

import numba
import numpy as np

#: A Cholesky pivot ``‖m_p - proj‖²`` below this (a distance of 1e-5 between unit rows and the
#: span of the earlier ones) means the rows violate LICQ.
LICQ_TOL = 1e-10
#: A row of the set whose coefficients are this small relative to the terms that formed it is
#: constant: ``0 ≤ b``.  With ``|b|`` as small too, the constraint is identically weakly active.
ZERO_TOL = 1e-10
#: Right-hand side written for a row that constrains nothing (DAQP's infinity).
FREE = 1e30

# statuses
OK, DEPENDENT, CONSTANT_INFEASIBLE = 0, 1, 2
# row flags
ROW_LIVE, ROW_CONSTANT, ROW_IDENTICAL = 0, 1, 2


@numba.njit(cache=True)
def candidate_rows(K, D, nz, active, is_active, A_lp, b_lp, flags, alpha):
    """Rows of the critical set of ``active``, or the linear dependency that breaks LICQ.

    Parameters
    ----------
    K : ndarray, shape (m, m)
    D : ndarray, shape (m, nθ + 1)
    nz : int
        Number of decision variables (the rank of ``K``).
    active : ndarray of int64, shape (k,)
        Sorted.
    is_active : ndarray of bool, shape (m,)
        True at the entries of ``active`` (scratch, set by the caller).
    A_lp : ndarray, shape (≥ m, nθ + 1)
        Output: row ``i < m`` is ``[a_i, 1]`` of ``a_i θ + t ≤ b_i`` (``[0, 0]`` if not live).
    b_lp : ndarray, shape (≥ m,)
        Output: ``b_i`` (``FREE`` if not live).
    flags : ndarray of int8, shape (m,)
        Output: ``ROW_LIVE``, ``ROW_CONSTANT`` (``0 ≤ b`` with ``b > 0``) or ``ROW_IDENTICAL``
        (``0 ≤ 0``: an inactive constraint weakly active, or an active multiplier zero, on the
        whole set).
    alpha : ndarray, shape (≥ k,)
        Output, when ``DEPENDENT``: ``m_p = Σ_q alpha[q] m_{active[q]}`` over ``q < p``.

    Returns
    -------
    status : int
        ``OK``, ``DEPENDENT`` or ``CONSTANT_INFEASIBLE``.
    pivot : int
        The position in ``active`` of the dependent row (``DEPENDENT``), else -1.
    """
    m = K.shape[0]
    nt = D.shape[1] - 1
    k = active.shape[0]
    C = np.zeros((k, k))
    for i in range(k):
        ai = active[i]
        for j in range(i + 1):
            s = K[ai, active[j]]
            for q in range(j):
                s -= C[i, q] * C[j, q]
            if i == j:
                # more than nz rows in ℝ^nz are dependent whatever rounding says: the first
                # nz (independent, or the factor would have stopped) span row nz
                if s <= LICQ_TOL or i >= nz:
                    # C[i, :i] = C_{<i}⁻¹ K_{<i, i}: the coefficients follow by one back solve
                    for q in range(i - 1, -1, -1):
                        v = C[i, q]
                        for r in range(q + 1, i):
                            v -= C[r, q] * alpha[r]
                        alpha[q] = v / C[q, q]
                    return DEPENDENT, i
                C[i, i] = np.sqrt(s)
            else:
                C[i, j] = s / C[j, j]
    # X = K_AA⁻¹ D_A by two triangular solves, (k, nθ + 1)
    X = np.empty((k, nt + 1))
    for c in range(nt + 1):
        for i in range(k):
            v = D[active[i], c]
            for q in range(i):
                v -= C[i, q] * X[q, c]
            X[i, c] = v / C[i, i]
        for i in range(k - 1, -1, -1):
            v = X[i, c]
            for q in range(i + 1, k):
                v -= C[q, i] * X[q, c]
            X[i, c] = v / C[i, i]
    xnorm = np.empty(k)
    for i in range(k):
        v = 0.0
        for c in range(nt + 1):
            v += X[i, c] * X[i, c]
        xnorm[i] = np.sqrt(v)
    # rounding in X grows with ‖K_AA⁻¹‖ ≤ 1 / min pivot²: the scale of a zero λ row
    lam_size = 0.0
    min_pivot = 1.0
    for i in range(k):
        min_pivot = min(min_pivot, C[i, i])
        for c in range(nt + 1):
            lam_size += abs(D[active[i], c])
    lam_size /= min_pivot * min_pivot
    row = np.empty(nt + 1)
    status = OK
    pos = 0  # position of j in the (sorted) active set
    for j in range(m):
        if is_active[j]:
            # λ_j ≥ 0  ⇔  X_j[:nθ] θ ≤ -X_j[nθ]
            for c in range(nt + 1):
                row[c] = X[pos, c]
            pos += 1
            size = lam_size
        else:
            # μ_j ≥ 0  ⇔  (K_jA X - D_j)[:nθ] θ ≤ (D_j - K_jA X)[nθ]
            size = 0.0
            for c in range(nt + 1):
                v = -D[j, c]
                size += abs(D[j, c])
                row[c] = v
            for q in range(k):
                kq = K[j, active[q]]
                if kq != 0.0:
                    for c in range(nt + 1):
                        row[c] += kq * X[q, c]
                    size += abs(kq) * xnorm[q]
        a2 = 0.0
        for c in range(nt):
            a2 += row[c] * row[c]
        a = np.sqrt(a2)
        b = -row[nt]
        if a <= ZERO_TOL * size:
            for c in range(nt + 1):
                A_lp[j, c] = 0.0
            b_lp[j] = FREE
            if b < -ZERO_TOL * size:
                status = CONSTANT_INFEASIBLE
                flags[j] = ROW_CONSTANT
            elif b <= ZERO_TOL * size:
                flags[j] = ROW_IDENTICAL
            else:
                flags[j] = ROW_CONSTANT
        else:
            for c in range(nt):
                A_lp[j, c] = row[c] / a
            A_lp[j, nt] = 1.0
            b_lp[j] = b / a
            flags[j] = ROW_LIVE
    return status, -1
