"""Certified feasibility of small polyhedra for the compiled kernels (numba): the least-distance
problem by NNLS, Farkas certificates, and the Chebyshev LP by a primal active-set method.

The least-distance test: ``min ½‖θ‖²  s.t.  A θ ≤ b`` is solved through its dual, the
non-negative least-squares problem ``min ‖E y - f‖, y ≥ 0`` with ``E = [-Aᵀ; -bᵀ]`` and
``f = e_{n+1}`` (Lawson & Hanson 1974, Ch. 23).  Its answer is never taken on trust:
"feasible" only when the recovered ``θ`` satisfies every row in floating point (to
``PRIMAL_TOL``), "infeasible" only when ``y`` is a Farkas certificate (``y ≥ 0``,
``Aᵀy ≈ 0``, ``bᵀy < 0`` by a margin that ``‖Aᵀy‖`` times the largest ``‖θ‖`` cannot close);
otherwise "uncertain".  :func:`chebyshev_centre` solves the Chebyshev LP of a set; its
multipliers are a Farkas certificate where the set holds no ball.

Part of one call chain of cached kernels (:mod:`empc._jit`).

Notes
-----
C. L. Lawson, R. J. Hanson, *Solving Least Squares Problems*, Prentice-Hall 1974, Ch. 23
(algorithms NNLS and LDP); J. Nocedal, S. J. Wright, *Numerical Optimization*, 2nd ed.,
Springer 2006, §16.5.
"""

import numpy as np

from ._jit import kernel
from ._linalg import _qr

FEASIBLE, INFEASIBLE, UNCERTAIN = 1, 0, -1
#: Largest violation of a row (unit normals) still accepted as satisfied by the recovered θ
#: (a ball test shrunk by the thinness radius 2e-8 then certifies at least 95 % of it).
PRIMAL_TOL = 1e-9


@kernel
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


@kernel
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


@kernel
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


@kernel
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


@kernel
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
