"""The compiled test of candidate active sets of the mpLDP (numba): the kernel, a certified
least-distance feasibility test, and the batch loop over candidates.

All compiled code lives in this one module on purpose: numba's on-disk cache
(``cache=True``) is invalidated by changes to a function's own file only, so a kernel that
called into another module could keep running stale machine code of its callee.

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

The least-distance test: ``min ½‖θ‖²  s.t.  A θ ≤ b`` is solved through its dual, the
non-negative least-squares problem ``min ‖E y - f‖, y ≥ 0`` with ``E = [-Aᵀ; -bᵀ]`` and
``f = e_{n+1}`` (Lawson & Hanson 1974, Ch. 23).  Its answer is never taken on trust:
"feasible" only when the recovered ``θ`` satisfies every row in floating point (to
``PRIMAL_TOL``), "infeasible" only when ``y`` is a Farkas certificate (``y ≥ 0``,
``Aᵀy ≈ 0``, ``bᵀy < 0`` by a margin that ``‖Aᵀy‖`` times the largest ``‖θ‖`` cannot close);
otherwise "uncertain".  Where neither test is certain, the candidate's Chebyshev LP
(:func:`chebyshev_centre`, a primal active-set method) decides with its multipliers as the
Farkas certificate (:func:`_lp_verdict`); only where that fails too does the caller ask DAQP.
On coupled_masses(N=10) the least-distance tests left 414 of 49,202 candidates uncertain
(near-degenerate sets with a Chebyshev radius within 1e-5 of zero), and the LP decided all
of them: the search then took 36,455 candidates, since a thin set with a point of it adds
only the rows that touch it there (:func:`thin_moves`).

Notes
-----
Arnström & Axehill, CDC 2024 (arXiv 2404.05511), §IV; ParametricDAQP.jl ``isoptimal``.
C. L. Lawson, R. J. Hanson, *Solving Least Squares Problems*, Prentice-Hall 1974, Ch. 23
(algorithms NNLS and LDP).
"""

import numba
import numpy as np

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
def _dependency(C, i, alpha):
    """``alpha[:i]`` with ``m_i ≈ Σ_q alpha[q] m_q``: ``C[i, :i] = C_{<i}⁻¹ K_{<i, i}``, so one
    back solve with ``C_{<i}ᵀ`` gives the coefficients."""
    for q in range(i - 1, -1, -1):
        v = C[i, q]
        for r in range(q + 1, i):
            v -= C[r, q] * alpha[r]
        alpha[q] = v / C[q, q]


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _needs_qr(C):
    """Whether the set whose ``K_AA`` has the Cholesky factor ``C`` is formed from ``M``."""
    return C.shape[0] > 0 and _inverse_norm2(C) * LICQ_EIG > 1.0


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def candidate_rows(K, M, D, d_scale, nz, active, is_active, A_lp, b_lp, flags, alpha):
    """Rows of the critical set of ``active``, or the linear dependency that breaks LICQ.

    Parameters
    ----------
    K : ndarray, shape (m, m)
    M : ndarray, shape (m, nz)
        The unit rows with ``K = M Mᵀ`` (a nearly dependent set is formed from them).
    D : ndarray, shape (m, nθ + 1)
    d_scale : float
        ``max |D|``: the floor of the scale against which a row counts as zero.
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
    pivot, from_m, Q, R, inv2 = _licq(K, M, nz, active, C, alpha)
    if pivot >= 0:
        return DEPENDENT, pivot
    X = np.empty((k, nt + 1))
    for i in range(k):
        X[i, :] = D[active[i]]
    if from_m:
        W = _qr_solve(Q, R, X)  # X = K_AA⁻¹ D_A, W = M_Aᵀ X
    else:
        _cholesky_solve(C, X)  # X = K_AA⁻¹ D_A by two triangular solves, (k, nθ + 1)
        W = np.zeros((0, nt + 1))
    xnorm = np.empty(k)
    for i in range(k):
        v = 0.0
        for c in range(nt + 1):
            v += X[i, c] * X[i, c]
        xnorm[i] = np.sqrt(v)
    wnorm = np.empty(W.shape[0])
    for a in range(W.shape[0]):
        v = 0.0
        for c in range(nt + 1):
            v += W[a, c] * W[a, c]
        wnorm[a] = np.sqrt(v)
    # rounding in X grows with ‖K_AA⁻¹‖, at most 1 / min pivot² (‖R⁻¹‖_F² from M): the
    # scale of a zero λ row
    lam_size = 0.0
    min_pivot = 1.0
    for i in range(k):
        min_pivot = min(min_pivot, C[i, i])
        for c in range(nt + 1):
            lam_size += abs(D[active[i], c])
    amplification = inv2 if from_m else 1.0 / (min_pivot * min_pivot)
    # the data's own rounding (d_scale) passes through K_AA⁻¹ too: with the rows of a set
    # through the unconstrained optimum (D_A of 1e-16), a basis of eigenvalue 1e-6 gave λ rows
    # of 2.5e-10 noise, which unit rows made into halfspaces (degenerate fuzz seed 1678: the
    # region of such a set was cut to a 2e-6 sliver and left a hole of 20 % of the feasible set)
    lam_size = max(lam_size, d_scale) * amplification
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
            # μ_j ≥ 0  ⇔  (K_jA X - D_j)[:nθ] θ ≤ (D_j - K_jA X)[nθ], with K_jA X = M_j W
            # for a set formed from M
            size = 0.0
            for c in range(nt + 1):
                v = -D[j, c]
                size += abs(D[j, c])
                row[c] = v
            if from_m:
                for a in range(nz):
                    mja = M[j, a]
                    if mja != 0.0:
                        for c in range(nt + 1):
                            row[c] += mja * W[a, c]
                        size += abs(mja) * wnorm[a]
            else:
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
        # rounding of the terms that formed the row, and at least that of the data itself (a
        # row with d_j ≡ 0, through the unconstrained optimum, is zero, not noise to normalise)
        size = max(size, d_scale)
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


FEASIBLE, INFEASIBLE, UNCERTAIN = 1, 0, -1
#: Largest violation of a row (unit normals) still accepted as satisfied by the recovered θ
#: (a ball test shrunk by the thinness radius 2e-8 then certifies at least 95 % of it).
PRIMAL_TOL = 1e-9


@numba.njit(cache=True)
def _least_squares(A, b, f, cols, p, z, C, rhs):
    """``z[cols[:p]] = argmin ‖E[:, cols] z - f‖`` by the normal equations (``p ≤ n + 1``
    columns of ``E = [-Aᵀ; -bᵀ]``, never formed, in increasing order).

    Returns False when they are singular (dependent columns): the caller gives up.
    """
    n = A.shape[1]
    for i in range(p):
        ci = cols[i]
        v = 0.0
        for r in range(n):
            v += -A[ci, r] * f[r]
        rhs[i] = v + -b[ci] * f[n]
        for j in range(i + 1):
            cj = cols[j]
            v = 0.0
            for r in range(n):
                v += A[ci, r] * A[cj, r]
            C[i, j] = v + b[ci] * b[cj]
    # Cholesky in place, then two triangular solves
    for i in range(p):
        for j in range(i + 1):
            s = C[i, j]
            for q in range(j):
                s -= C[i, q] * C[j, q]
            if i == j:
                if s <= 1e-14 * max(1.0, C[i, i]):
                    return False
                C[i, i] = np.sqrt(s)
            else:
                C[i, j] = s / C[j, j]
    for i in range(p):
        s = rhs[i]
        for q in range(i):
            s -= C[i, q] * rhs[q]
        rhs[i] = s / C[i, i]
    for i in range(p - 1, -1, -1):
        s = rhs[i]
        for q in range(i + 1, p):
            s -= C[q, i] * rhs[q]
        rhs[i] = s / C[i, i]
    for i in range(p):
        z[cols[i]] = rhs[i]
    return True


@numba.njit(cache=True)
def feasible(A, b, theta, theta_bound, y):
    """Whether ``{θ : A θ ≤ b}`` is non-empty, decided with a certificate.

    Parameters
    ----------
    A : ndarray, shape (M, n)
        Unit rows (include the box).
    b : ndarray, shape (M,)
    theta : ndarray, shape (n,)
        Output: the least-norm point when ``FEASIBLE``.
    theta_bound : float
        A bound on ``‖θ‖`` over the box that ``A`` includes (for the Farkas margin).
    y : ndarray, shape (≥ M,)
        Output: the dual point; when ``INFEASIBLE`` a Farkas certificate (:func:`farkas`).

    Returns
    -------
    int
        ``FEASIBLE``, ``INFEASIBLE`` or ``UNCERTAIN``.

    Notes
    -----
    The passive set is kept as a sorted list of at most ``n + 1`` columns, and ``y`` is zero
    off it, so that an iteration costs one pass over the columns (the search for the entering
    one) and work in the passive set only.
    """
    M, n = A.shape
    f = np.zeros(n + 1)
    f[n] = 1.0
    y[:M] = 0.0
    z = np.zeros(M)
    passive = np.zeros(M, dtype=np.bool_)
    cols = np.empty(n + 2, dtype=np.int64)  # the passive columns, in increasing order
    n_passive = 0
    C = np.empty((n + 2, n + 2))
    rhs = np.empty(n + 2)
    r = np.empty(n + 1)
    scale = 1.0
    for j in range(M):
        scale = max(scale, abs(b[j]))
    tol = 1e-13 * scale
    for _ in range(3 * M + 10):
        for c in range(n + 1):
            r[c] = f[c]
        for i in range(n_passive):
            j = cols[i]
            if y[j] != 0.0:
                for c in range(n):
                    r[c] -= -A[j, c] * y[j]
                r[n] -= -b[j] * y[j]
        rr = 0.0
        for c in range(n + 1):
            rr += r[c] * r[c]
        # f lies in the cone of E: a Farkas certificate (checked below).  A feasible system
        # leaves ‖r‖ ≥ 1 / (1 + ‖θ‖²) (below), so a residual this small is no LDP solution
        if rr <= 1e-16:
            break
        best, t = tol, -1
        for j in range(M):
            if not passive[j]:
                v = 0.0  # E[:, j] · r, summed in E's order
                for c in range(n):
                    v += -A[j, c] * r[c]
                v += -b[j] * r[n]
                if v > best:
                    best, t = v, j
        if t < 0:
            break
        if n_passive == n + 1:
            break  # n + 1 columns already fit f to rounding: let the certificates decide
        passive[t] = True
        pos = n_passive
        while pos > 0 and cols[pos - 1] > t:
            cols[pos] = cols[pos - 1]
            pos -= 1
        cols[pos] = t
        n_passive += 1
        for _inner in range(3 * M + 10):
            if not _least_squares(A, b, f, cols, n_passive, z, C, rhs):
                return UNCERTAIN
            alpha = 2.0
            for i in range(n_passive):
                j = cols[i]
                if z[j] <= 0.0:
                    alpha = min(alpha, y[j] / (y[j] - z[j]))
            if alpha >= 2.0:
                for i in range(n_passive):
                    y[cols[i]] = z[cols[i]]
                break
            kept = 0
            for i in range(n_passive):
                j = cols[i]
                y[j] += alpha * (z[j] - y[j])
                if y[j] <= 1e-15:
                    y[j] = 0.0
                    passive[j] = False
                else:
                    cols[kept] = j
                    kept += 1
            n_passive = kept
        else:
            return UNCERTAIN
    else:
        return UNCERTAIN
    # r = E y - f
    for c in range(n + 1):
        r[c] = -f[c]
    for i in range(n_passive):
        j = cols[i]
        for c in range(n):
            r[c] += -A[j, c] * y[j]
        r[n] += -b[j] * y[j]
    # At the optimum r ⊥ E y, so ‖r‖² = -r[n] and ‖θ‖² = -1/r[n] - 1 for the LDP solution
    # θ = -r[:n] / r[n]: a feasible system gives -r[n] = 1 / (1 + ‖θ‖²) ≥ 1 / (1 + bound²).
    # Nearer zero, r is no solution's residual but rounding in a Farkas certificate (with a
    # threshold of -1e-9, 9 in 10 of the infeasible sets DAQP had to decide on
    # coupled_masses(N=8) came here and failed the row check)
    if r[n] < -0.5 / (1.0 + theta_bound * theta_bound):  # θ checked row by row
        for c in range(n):
            theta[c] = -r[c] / r[n]
        for j in range(M):
            v = -b[j]
            for c in range(n):
                v += A[j, c] * theta[c]
            if v > PRIMAL_TOL:
                return UNCERTAIN
        return FEASIBLE
    return INFEASIBLE if farkas(A, b, y, 0.0, theta_bound) else UNCERTAIN


@numba.njit(cache=True)
def farkas(A, b, y, shift, theta_bound):
    """Whether ``y ≥ 0`` certifies that no ``θ`` with ``‖θ‖ ≤ theta_bound`` satisfies
    ``A θ ≤ b + shift``: ``(b + shift)ᵀy ≤ -1/2`` and ``‖Aᵀy‖ · theta_bound`` below half of it
    (then ``yᵀA θ ≤ yᵀ(b + shift)`` has no solution).  ``A`` (M, n), ``b`` and ``y`` (≥ M,)."""
    M, n = A.shape
    by = 0.0
    for j in range(M):
        by += (b[j] + shift) * y[j]
    res = 0.0
    for c in range(n):
        v = 0.0
        for j in range(M):
            v += A[j, c] * y[j]
        res += v * v
    return by < -0.5 and np.sqrt(res) * theta_bound < -0.5 * by


#: Iterations of :func:`chebyshev_centre` before it gives up (DAQP decides then).
LP_ITERATIONS = 200
#: A multiplier of :func:`chebyshev_centre` above ``-LP_DUAL_TOL`` counts as non-negative.
LP_DUAL_TOL = 1e-12


@numba.njit(cache=True)
def _null_step(G, W, k, c, d, mult):
    """Project ``c`` onto the null space of the working rows ``G[W[:k]]``: ``d = c - G_Wᵀ μ``
    with ``μ`` (``mult[:k]``) the least-squares multipliers, by the rows' QR (:func:`_qr`).
    Returns False when the rows are dependent (a pivot below rounding)."""
    n = G.shape[1]
    Q, R = _qr(G, W[:k])  # G_Wᵀ = Q R
    for i in range(k):
        if R[i, i] <= 1e-12:
            return False
    for a in range(n):
        d[a] = c[a]
    proj = np.zeros(k)
    for i in range(k):
        dot = 0.0
        for a in range(n):
            dot += Q[a, i] * c[a]
        proj[i] = dot
        for a in range(n):
            d[a] -= dot * Q[a, i]
    for i in range(k - 1, -1, -1):  # R μ = Qᵀc
        v = proj[i]
        for q in range(i + 1, k):
            v -= R[i, q] * mult[q]
        mult[i] = v / R[i, i]
    return True


@numba.njit(cache=True)
def chebyshev_centre(G, h, x, y):
    """``max x[-1]  s.t.  G x ≤ h`` from a feasible ``x`` (updated in place), by the primal
    active-set method for LPs (Nocedal & Wright, *Numerical Optimization*, 2nd ed., §16.5,
    with a zero Hessian; a vertex optimum is reached through steps along the objective
    projected on the working rows' null space, and a row with a negative multiplier leaves).

    For the Chebyshev ball of a candidate's set, ``G`` holds the unit rows ``[a_i, 1]``, the
    box as ``[±e_c, 0]`` and ``[0, 1] ≤ t_max``.  Returns True at an optimum (every multiplier
    ``≥ -LP_DUAL_TOL``), with the multipliers in ``y`` (M,) (those below zero by rounding set to
    zero: ``Gᵀy ≈ e_n``, a certificate for :func:`farkas`), False after ``LP_ITERATIONS``
    steps or a dependent working set: the caller asks DAQP then.  The caller certifies the ball
    at ``x`` (its rows' slacks) in any case.
    """
    M, n = G.shape
    c = np.zeros(n)
    c[n - 1] = 1.0
    W = np.empty(n, dtype=np.int64)
    in_w = np.zeros(M, dtype=np.bool_)
    d = np.empty(n)
    mult = np.empty(n)
    k = 0
    for _ in range(LP_ITERATIONS):
        if not _null_step(G, W, k, c, d, mult):
            return False
        dd = 0.0
        for a in range(n):
            dd += d[a] * d[a]
        if k == n or dd <= 1e-24:
            worst, leave = -LP_DUAL_TOL, -1
            for i in range(k):
                if mult[i] < worst:
                    worst, leave = mult[i], i
            if leave < 0:
                y[:M] = 0.0
                for i in range(k):
                    y[W[i]] = max(mult[i], 0.0)
                return True
            in_w[W[leave]] = False
            for i in range(leave, k - 1):
                W[i] = W[i + 1]
            k -= 1
            continue
        step, block = np.inf, -1
        for r in range(M):
            if in_w[r]:
                continue
            gd = 0.0
            gx = 0.0
            for a in range(n):
                gd += G[r, a] * d[a]
                gx += G[r, a] * x[a]
            if gd > 1e-14:
                ratio = max(h[r] - gx, 0.0) / gd
                if ratio < step:
                    step, block = ratio, r
        if block < 0:
            return False  # unbounded: the caller bounds t
        for a in range(n):
            x[a] += step * d[a]
        W[k] = block
        in_w[block] = True
        k += 1
    return False


# verdicts of evaluate_batch
KIND_DEPENDENT, KIND_INFEASIBLE, KIND_THIN, KIND_REGION, KIND_UNCERTAIN = 0, 1, 2, 3, 4
#: Coefficients of a linear dependency below this (relative) are not part of the circuit.
CIRCUIT_TOL = 1e-9
#: A circuit coefficient of the entering row's sign below this (relative) still counts as
#: opposite (:func:`region_swaps`): rounding cannot prune a swap.
SWAP_SIGN_TOL = 1e-7
#: Two unit rows agreeing to this much are the same hyperplane (:func:`region_swaps`).
SAME_ROW_TOL = 1e-9
#: A row touches a thin critical set when its slack at a point of the set is below this (in θ).
THIN_TOUCH = 1e-6


@numba.njit(cache=True)
def dependent_moves(active, pivot, alpha, exhaustive, out):
    """The drops from an LICQ-violating set, written to ``out``; returns their number.

    Row ``active[pivot]`` is a combination of the rows before it: dropping a member of that
    circuit restores independence, dropping any other row does not (so only the circuit is
    dropped, unless ``exhaustive``).
    """
    k = active.shape[0]
    if exhaustive:
        out[:k] = active
        return k
    top = 1.0
    for q in range(pivot):
        top = max(top, abs(alpha[q]))
    n = 0
    for q in range(pivot):
        if abs(alpha[q]) > CIRCUIT_TOL * top:
            out[n] = active[q]
            n += 1
    out[n] = active[pivot]
    return n + 1


@numba.njit(cache=True)
def _same_row(A_lp, b_lp, i, j, nt):
    """Whether the unit rows ``i`` and ``j`` of ``A_lp θ ≤ b_lp`` are one hyperplane (to ``SAME_ROW_TOL``)."""
    dot = 0.0
    for c in range(nt):
        dot += A_lp[i, c] * A_lp[j, c]
    return dot > 1.0 - SAME_ROW_TOL and abs(b_lp[i] - b_lp[j]) < SAME_ROW_TOL * max(1.0, abs(b_lp[i]))


@numba.njit(cache=True)
def region_swaps(K, M, nz, active, adds, A_lp, b_lp, is_facet, out_adds, out_swaps):
    """Split the adds of a full-dimensional region into adds and swaps.

    Across the facet ``μ_j = 0`` of the region of the independent set ``A`` (``active``) the
    optimal active set gains ``j``.  Where ``A ∪ {j}`` violates LICQ, with the circuit
    ``Σ β_i m_i = 0`` (``β_j ≠ 0``), the multipliers on the facet are ``λ(t) = (λ_A, 0) + t β``
    up to scale, and moving across it is the dual simplex step: ``t`` grows from 0 (the sign
    of ``β_j``) until the first row of the circuit with the opposite sign reaches zero and
    leaves.  So the set beyond the facet is ``(A ∪ {j}) − {q}`` with ``β_q β_j < 0`` (which
    ``q`` depends on the point of the facet), and with no such ``q`` the problem is infeasible
    beyond it (Arnström & Axehill 2024, §IV; the dual simplex ratio test).  Other swaps of the
    circuit give infeasible sets, which :func:`dependent_moves` would search through: a pruning
    rule checked against the exhaustive search in the tests.  The argument needs ``λ_q > 0``
    on the facet; a row ``q`` whose λ row is the facet's own hyperplane (``is_facet[q]`` and
    the same row of ``A_lp``, ``b_lp``: a degenerate region) leaves whatever its sign.

    Writes the adds whose set is independent to ``out_adds`` and the swaps ``(j, q)`` to
    ``out_swaps`` (shape (≥ n, 2)); returns their numbers.
    """
    nt = A_lp.shape[1] - 1
    k = active.shape[0]
    T = np.empty(k + 1, dtype=np.int64)
    C = np.zeros((k + 1, k + 1))
    alpha = np.zeros(k + 1)
    n_adds = 0
    n_swaps = 0
    for a in range(adds.shape[0]):
        j = adds[a]
        pj = k  # T = A ∪ {j}, sorted, with j at position pj
        for i in range(k):
            if active[i] > j:
                pj = i
                break
        for i in range(k + 1):
            T[i] = active[i] if i < pj else (j if i == pj else active[i - 1])
        pivot, _, _, _, _ = _licq(K, M, nz, T, C, alpha)
        if pivot < 0:
            out_adds[n_adds] = j
            n_adds += 1
            continue
        top = 1.0
        for q in range(pivot):
            top = max(top, abs(alpha[q]))
        bj = 1.0 if pj == pivot else (-alpha[pj] if pj < pivot else 0.0)
        if abs(bj) <= CIRCUIT_TOL * top:  # j outside the circuit (A itself dependent): searched as it is
            out_adds[n_adds] = j
            n_adds += 1
            continue
        for q in range(pivot + 1):
            bq = 1.0 if q == pivot else -alpha[q]
            # a coefficient of the sign of β_j only by rounding still leaves: SWAP_SIGN_TOL
            if q == pj or abs(bq) <= CIRCUIT_TOL * top:
                continue
            if bq * np.sign(bj) < SWAP_SIGN_TOL * top or (is_facet[T[q]] and _same_row(A_lp, b_lp, j, T[q], nt)):
                out_swaps[n_swaps, 0] = j
                out_swaps[n_swaps, 1] = T[q]
                n_swaps += 1
    return n_adds, n_swaps


@numba.njit(cache=True)
def thin_moves(active, nz, flags, A_lp, b_lp, theta, has_point, exhaustive, out):
    """The moves from a lower-dimensional critical set: every drop, and some adds.

    A thin set is mostly the common facet of two regions that differ by a swap, reached from
    one of them and left to the other by a drop; its adds matter only where regions meet in
    lower dimension.  With a point ``theta`` of the set (``has_point``), only rows whose slack
    there is within ``THIN_TOUCH`` (or that are identically zero on it) are added: a pruning
    rule checked against the exhaustive search in the tests.  Without one, every row that is
    not constant.  With ``nz`` rows active an add would make the set dependent, and the swaps
    it would lead to are the drops of the sets around: through them ``coupled_masses(N=10)``
    cascaded into millions of candidates (74,000 without), so then there are no adds.

    Writes the adds, then the drops, to ``out``; returns their numbers.
    """
    m = flags.shape[0]
    k = active.shape[0]
    nt = theta.shape[0]
    n_adds = 0
    if k < nz or (exhaustive and k <= nz):
        pos = 0
        for j in range(m):
            if pos < k and active[pos] == j:
                pos += 1
                continue
            if not exhaustive:
                if flags[j] == ROW_CONSTANT:
                    continue
                if has_point and flags[j] != ROW_IDENTICAL:
                    slack = b_lp[j]
                    for c in range(nt):
                        slack -= A_lp[j, c] * theta[c]
                    if slack > THIN_TOUCH:
                        continue
            out[n_adds] = j
            n_adds += 1
    out[n_adds:n_adds + k] = active
    return n_adds, k


@numba.njit(cache=True)
def _chebyshev_from(rows, rhs, n_ball, nr, t_max, theta, G, h, x, y):
    """The Chebyshev radius of ``rows[:nr] θ ≤ rhs[:nr]`` (the first ``n_ball`` rows bound the
    ball, the rest, the box, its centre), at most ``t_max``, from ``theta`` in the box (outside
    the set, the radius is minus its distance); its centre in ``x[:-1]`` and the LP's
    multipliers in ``y``.  NaN where :func:`chebyshev_centre` fails."""
    nt = rows.shape[1]
    t0 = t_max
    for j in range(nr):
        G[j, :nt] = rows[j]
        G[j, nt] = 1.0 if j < n_ball else 0.0
        h[j] = rhs[j]
        slack = rhs[j]
        for c in range(nt):
            slack -= rows[j, c] * theta[c]
        if j < n_ball:
            t0 = min(t0, slack)
    G[nr, :] = 0.0
    G[nr, nt] = 1.0
    h[nr] = t_max
    x[:nt] = theta
    x[nt] = t0
    if not chebyshev_centre(G[:nr + 1], h[:nr + 1], x, y):
        return np.nan
    return x[nt]


@numba.njit(cache=True)
def _lp_verdict(rows, rhs, t, x, y, region_radius, feasibility_tol, bound, shifted):
    """What the Chebyshev LP of ``rows θ ≤ rhs`` (every row, the box's too, bounding the ball:
    optimum ``t`` at ``x``, multipliers ``y``) proves, where the least-distance tests (which
    shrink and relax the box's rows as well) could not: ``KIND_REGION`` when the ball at ``x``
    clears ``region_radius`` in every row and the box; else ``KIND_THIN`` when the rows shrunk by
    ``region_radius`` have a Farkas certificate in ``y`` and ``x`` satisfies them relaxed by
    ``feasibility_tol``; ``KIND_INFEASIBLE`` when the relaxed rows have one; ``KIND_THIN``
    also when only the shrunk rows have one (a set judged thin that is empty by a hair costs
    time only, as in ``Workspace.test``); otherwise ``KIND_UNCERTAIN``.  Returns the kind and
    whether ``x`` is a point of the thin set.  ``shifted`` is scratch of the rows' length.

    On random_mpc(0, nx=6, N=3), 92 nearly degenerate sets went to DAQP before the last
    case; in the four looked at, the LP's primal point violated a row by 3e-6 to 2e-5 (steps
    along a projection onto nearly dependent working rows), while its multipliers still
    certified that no region was there."""
    nr, nt = rows.shape
    if not t == t:
        return KIND_UNCERTAIN, False
    worst = np.inf  # the smallest slack at x, of all rows
    for j in range(nr):
        v = rhs[j]
        for c in range(nt):
            v -= rows[j, c] * x[c]
        worst = min(worst, v)
    if t > region_radius and worst > region_radius:
        return KIND_REGION, False
    # y's certificate, scaled so that its right-hand side is -1 on the rows shifted
    for shift in (-region_radius, feasibility_tol):
        by = 0.0
        for j in range(nr):
            by += (rhs[j] + shift) * y[j]
        certified = by < 0.0
        if certified:
            for j in range(nr):
                shifted[j] = y[j] / -by
            certified = farkas(rows, rhs, shifted[:nr], shift, bound)
        if shift < 0.0:
            if not certified:
                return KIND_UNCERTAIN, False
            if worst >= -feasibility_tol + PRIMAL_TOL:  # no region: a thin set x is a point of
                return KIND_THIN, True
        elif not certified:
            return KIND_THIN, False
    return KIND_INFEASIBLE, False


@numba.njit(cache=True)
def evaluate_batch(K, M, D, d_scale, nz, theta_A, theta_b, lo, hi, region_radius, feasibility_tol, t_max, exhaustive,
                   flat, ptr, kinds, flags, thetas, radii, moves, n_adds, n_drops, live_A, live_b):
    """Test the candidates ``flat[ptr[c]:ptr[c + 1]]`` (sorted active sets), c = 0, 1, ...

    Per candidate: :func:`candidate_rows`, then the compiled least-distance test
    (:func:`feasible`) of the critical set with every row shrunk by ``region_radius``
    (feasible: a full-dimensional region) and, failing that, relaxed by ``feasibility_tol``
    (feasible: a thin set, searched through; infeasible: a dead end).  Where the first test's
    Farkas certificate holds for the relaxed rows as well (:func:`farkas`), the second is not
    solved: so it is for most infeasible sets.

    Outputs, one row per candidate: ``kinds`` (``KIND_*``); ``flags`` (the row flags);
    ``thetas`` (for ``KIND_REGION`` the centre of the set's Chebyshev ball, of radius
    ``radii``, at most ``t_max``, by :func:`chebyshev_centre`, or where that fails a point of
    the shrunk set and a NaN radius; for ``KIND_THIN`` a point of the relaxed set); the moves
    of a dependent or thin set, ``moves[c, :n_adds[c]]`` to add and the next ``n_drops[c]`` to
    drop (:func:`dependent_moves`, :func:`thin_moves`); and for ``KIND_REGION`` the rows of
    :func:`candidate_rows`, ``live_A[c]`` and ``live_b[c]``.
    Where neither test was certified the Chebyshev LP decides (:func:`_lp_verdict`), and
    where it cannot either, ``KIND_UNCERTAIN``: the caller decides with DAQP.
    """
    m = K.shape[0]
    p = theta_A.shape[0]
    nt = D.shape[1] - 1
    A_lp = np.zeros((m, nt + 1))
    b_lp = np.zeros(m)
    is_active = np.zeros(m, dtype=np.bool_)
    alpha = np.zeros(m)
    rowflags = np.zeros(m, dtype=np.int8)
    rows = np.empty((m + p + 2 * nt, nt))
    rhs = np.empty(m + p + 2 * nt)
    shifted = np.empty(m + p + 2 * nt)
    y = np.empty(m + p + 2 * nt)
    theta = np.zeros(nt)
    y_lp = np.empty(m + p + 2 * nt + 1)
    G = np.zeros((m + p + 2 * nt + 1, nt + 1))  # the Chebyshev LP's rows over (θ, t)
    h = np.empty(m + p + 2 * nt + 1)
    x = np.empty(nt + 1)
    bound = 0.0
    for c in range(nt):
        bound += max(lo[c] * lo[c], hi[c] * hi[c])
    bound = np.sqrt(bound)
    for cand in range(ptr.shape[0] - 1):
        active = flat[ptr[cand]:ptr[cand + 1]]
        for i in active:
            is_active[i] = True
        status, pivot = candidate_rows(K, M, D, d_scale, nz, active, is_active, A_lp, b_lp, rowflags, alpha)
        for i in active:
            is_active[i] = False
        flags[cand, :] = rowflags
        n_adds[cand] = 0
        n_drops[cand] = 0
        if status == DEPENDENT:
            kinds[cand] = KIND_DEPENDENT
            n_drops[cand] = dependent_moves(active, pivot, alpha, exhaustive, moves[cand])
            continue
        if status == CONSTANT_INFEASIBLE:
            kinds[cand] = KIND_INFEASIBLE
            continue
        nr = 0
        for j in range(m):
            if rowflags[j] == ROW_LIVE:
                rows[nr, :] = A_lp[j, :nt]
                rhs[nr] = b_lp[j]
                nr += 1
        for j in range(p):
            rows[nr, :] = theta_A[j]
            rhs[nr] = theta_b[j]
            nr += 1
        for c in range(nt):
            rows[nr, :] = 0.0
            rows[nr, c] = 1.0
            rhs[nr] = hi[c]
            rows[nr + 1, :] = 0.0
            rows[nr + 1, c] = -1.0
            rhs[nr + 1] = -lo[c]
            nr += 2
        for j in range(nr):
            shifted[j] = rhs[j] - region_radius
        full = feasible(rows[:nr], shifted[:nr], theta, bound, y)
        if full == INFEASIBLE and farkas(rows[:nr], shifted[:nr], y, region_radius + feasibility_tol, bound):
            kinds[cand] = KIND_INFEASIBLE  # the certificate holds for the relaxed rows too
            continue
        if full == FEASIBLE:
            kinds[cand] = KIND_REGION
            live_A[cand] = A_lp
            live_b[cand] = b_lp
            radii[cand] = _chebyshev_from(rows, rhs, nr - 2 * nt, nr, t_max, theta, G, h, x, y_lp)
            thetas[cand, :] = x[:nt] if radii[cand] == radii[cand] else theta
            continue
        for j in range(nr):
            shifted[j] = rhs[j] + feasibility_tol
        some = feasible(rows[:nr], shifted[:nr], theta, bound, y)
        if some == INFEASIBLE:
            kinds[cand] = KIND_INFEASIBLE
        elif some == FEASIBLE and full == INFEASIBLE:
            kinds[cand] = KIND_THIN
            thetas[cand, :] = theta
            n_adds[cand], n_drops[cand] = thin_moves(active, nz, rowflags, A_lp, b_lp, theta, True, exhaustive,
                                                     moves[cand])
        else:
            # the least-distance tests could not certify: the Chebyshev LP and its multipliers may
            for c in range(nt):
                theta[c] = 0.5 * (lo[c] + hi[c])
            t = _chebyshev_from(rows, rhs, nr, nr, t_max, theta, G, h, x, y_lp)
            kinds[cand], has_point = _lp_verdict(rows[:nr], rhs[:nr], t, x, y_lp, region_radius, feasibility_tol,
                                                 bound, shifted)
            if kinds[cand] == KIND_REGION:
                live_A[cand] = A_lp
                live_b[cand] = b_lp
                radii[cand] = t
                thetas[cand, :] = x[:nt]
            elif kinds[cand] == KIND_THIN:
                thetas[cand, :] = x[:nt]
                n_adds[cand], n_drops[cand] = thin_moves(active, nz, rowflags, A_lp, b_lp, x[:nt], has_point,
                                                         exhaustive, moves[cand])


@numba.njit(cache=True)
def region_laws(K, M, Rx, Rc, HinvGT, LinvT, HinvF, Hinvc, H, F, Y, c, flat, ptr, Z, z0, L, l, Pv, q, r):
    """The laws of the output regions with active sets ``flat[ptr[i]:ptr[i + 1]]`` (independent).

    For a basis ``B`` the scaled multipliers are ``λ̃_B(x) = L̃ x + l̃`` with
    ``K_BB [L̃ l̃] = -[Rx_B Rc_B]``, the optimizer ``z(x) = Z x + z0`` with
    ``Z = -H⁻¹F - H⁻¹G̃_Bᵀ L̃`` and ``z0 = -H⁻¹c - H⁻¹G̃_Bᵀ l̃``, and the value function
    ``½xᵀPx + qᵀx + r`` of ``½zᵀHz + (Fx + c)ᵀz + ½xᵀYx``.

    Outputs: ``Z`` (n, nz, nx), ``z0`` (n, nz), ``L`` and ``l`` (rows ``ptr[i]:ptr[i + 1]``:
    one per entry of ``flat``), ``Pv`` (n, nx, nx), ``q`` (n, nx), ``r`` (n,).

    A nearly dependent basis (``LICQ_EIG``) has its laws formed from ``M`` (m, nz) by QR, as
    :func:`candidate_rows` forms its rows: ``H⁻¹G̃_Bᵀ L̃ = LinvT M_Bᵀ L̃``, with ``LinvT``
    (nz, nz) of :class:`empc._mpldp.MPLDP`.
    """
    nz, nx = HinvF.shape
    for i in range(ptr.shape[0] - 1):
        B = flat[ptr[i]:ptr[i + 1]]
        k = B.shape[0]
        # Cholesky of K_BB and two triangular solves for the k × (nx + 1) right-hand side
        C = np.zeros((k, k))
        _cholesky(K, B, C, 0.0, k)
        X = np.empty((k, nx + 1))
        for a in range(k):
            X[a, :nx] = Rx[B[a]]
            X[a, nx] = Rc[B[a]]
        from_m = _needs_qr(C)
        if from_m:
            Q, R = _qr(M, B)
            W = _qr_solve(Q, R, X)  # M_Bᵀ K_BB⁻¹ [Rx Rc]
        else:
            _cholesky_solve(C, X)
        for a in range(k):
            for col in range(nx):
                L[ptr[i] + a, col] = -X[a, col]
            l[ptr[i] + a] = -X[a, nx]
        for row in range(nz):
            for col in range(nx + 1):
                v = -HinvF[row, col] if col < nx else -Hinvc[row]
                if from_m:
                    for t in range(nz):
                        v += LinvT[row, t] * W[t, col]
                else:
                    for a in range(k):
                        v += HinvGT[row, B[a]] * X[a, col]
                if col < nx:
                    Z[i, row, col] = v
                else:
                    z0[i, row] = v
        # value function: P = ZᵀHZ + FᵀZ + ZᵀF + Y, q = ZᵀH z0 + Fᵀz0 + Zᵀc, r = ½z0ᵀHz0 + cᵀz0
        HZ = np.zeros((nz, nx + 1))  # H [Z z0]
        for row in range(nz):
            for col in range(nx + 1):
                v = 0.0
                for t in range(nz):
                    v += H[row, t] * (Z[i, t, col] if col < nx else z0[i, t])
                HZ[row, col] = v
        for a in range(nx):
            for b_ in range(nx + 1):
                v = Y[a, b_] if b_ < nx else 0.0
                for t in range(nz):
                    zb = Z[i, t, b_] if b_ < nx else z0[i, t]
                    v += Z[i, t, a] * HZ[t, b_] + F[t, a] * zb
                    if b_ < nx:
                        v += Z[i, t, a] * F[t, b_]
                    else:
                        v += Z[i, t, a] * c[t]
                if b_ < nx:
                    Pv[i, a, b_] = v
                else:
                    q[i, a] = v
        for a in range(nx):
            for b_ in range(a):
                Pv[i, a, b_] = Pv[i, b_, a] = 0.5 * (Pv[i, a, b_] + Pv[i, b_, a])
        v = 0.0
        for t in range(nz):
            v += z0[i, t] * (0.5 * HZ[t, nx] + c[t])
        r[i] = v


@numba.njit(cache=True)
def coinciding(A, b, ptr, tol):
    """For each unit row ``a_i x ≤ b_i`` the first row of its block ``ptr[k]:ptr[k + 1]``
    that is the same hyperplane, shape (p,) (global indices; one call for many regions)."""
    p, n = A.shape
    first = np.arange(p)
    for k in range(ptr.shape[0] - 1):
        for i in range(ptr[k], ptr[k + 1]):
            for j in range(ptr[k], i):
                if first[j] != j:
                    continue
                dot = 0.0
                for col in range(n):
                    dot += A[i, col] * A[j, col]
                if dot > 1.0 - tol and abs(b[i] - b[j]) < tol * max(1.0, abs(b[i])):
                    first[i] = j
                    break
    return first
