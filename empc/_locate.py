"""The compiled point location of :mod:`empc.lookup` (numba): the stacked scan, the tree
descent, and the loops that write ``u``, ``∂u/∂x`` and ``V`` per state.

All compiled lookup code lives in this one module on purpose: numba's on-disk cache
(``cache=True``) is invalidated by changes to a function's own file only, so a kernel that
called into another module could keep running stale machine code of its callee.

Every kernel is a plain loop over the states (one core, no per-state Python).  The region a
state is given is the one it is *most inside* among its candidates: the smallest largest row
violation ``max_i (a_iᵀx - b_i)``, ties to the lowest region index, counted only when at most
``tol`` (:mod:`empc.lookup`'s rule, unchanged).
"""

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _worst_row(A_pad, b_pad, r, x):
    """Largest violation ``max_i (A[r, i] x - b[r, i])`` of region ``r``'s padded rows."""
    worst = -np.inf
    for i in range(A_pad.shape[1]):
        s = 0.0
        for k in range(x.shape[0]):
            s += A_pad[r, i, k] * x[k]
        v = s - b_pad[r, i]
        if v > worst:
            worst = v
    return worst


@numba.njit(cache=True)
def _most_inside(x, cand, A_pad, b_pad, tol):
    """Among the regions ``cand`` (-1 padded at the end) the one ``x`` is most inside, or -1."""
    best, chosen = np.inf, -1
    for j in range(cand.shape[0]):
        r = cand[j]
        if r < 0:
            break
        w = _worst_row(A_pad, b_pad, r, x)
        if w < best or (w == best and r < chosen):
            best, chosen = w, r
    return chosen if best <= tol else -1


@numba.njit(cache=True)
def scan_locate(X, lb, ub, A_pad, b_pad, tol, out):
    """Region per state ``out`` (N,) among all regions whose box holds it (to ``tol``).

    Parameters
    ----------
    X : ndarray, shape (N, nx)
    lb, ub : ndarray, shape (R, nx)
        The regions' boxes (``∓inf`` for none).
    A_pad : ndarray, shape (R, m, nx)
    b_pad : ndarray, shape (R, m)
    tol : float
    out : ndarray of int64, shape (N,)
        Written: region indices, -1 where none holds the state.
    """
    R, nx = lb.shape
    for n in range(X.shape[0]):
        x = X[n]
        best, chosen = np.inf, -1
        for r in range(R):
            inbox = True
            for k in range(nx):
                if not (x[k] >= lb[r, k] - tol and x[k] <= ub[r, k] + tol):
                    inbox = False
                    break
            if inbox:
                w = _worst_row(A_pad, b_pad, r, x)
                if w < best:  # regions in increasing order: ties keep the lower index
                    best, chosen = w, r
        out[n] = chosen if best <= tol else -1


@numba.njit(cache=True, inline="always")
def _descend(x, M, c, child, depth):
    """Leaf of ``x`` and its smallest distance to a hyperplane on its path.

    Node ``n`` (the number of inner nodes) onwards are the leaves, absorbing: every state takes
    ``depth`` steps, so the loop's trip count does not depend on the state.
    """
    n = M.shape[0]
    node, margin = 0, np.inf
    for _ in range(depth):
        if node < n:
            s = 0.0
            for k in range(x.shape[0]):
                s += M[node, k] * x[k]
            v = s - c[node]
            a = abs(v)
            if a < margin:
                margin = a
            node = child[node, 1 if v > 0 else 0]
    return node - n, margin


@numba.njit(cache=True)
def tree_locate(X, M, c, child, depth, leaf_candidates, A_pad, b_pad, tol, out):
    """Region per state ``out`` (N,): descend, then the exact test among the leaf's candidates.

    ``M`` (n, nx), ``c`` (n,) are the inner nodes' unit hyperplanes, ``child`` (n + leaves, 2)
    the children (leaves absorbing, see :func:`_descend`), ``depth`` the steps taken.
    """
    for n in range(X.shape[0]):
        leaf, _ = _descend(X[n], M, c, child, depth)
        out[n] = _most_inside(X[n], leaf_candidates[leaf], A_pad, b_pad, tol)


@numba.njit(cache=True)
def tree_locate_law(X, M, c, child, depth, leaf_candidates, A_pad, b_pad, tol, D, d, leaf_law,
                    law_ids, out):
    """Law per state ``out`` (N,), -1 outside the domain ``D x ≤ d`` (unit rows, to ``tol``).

    The leaf decides where its candidates share a law and the state is farther than ``tol``
    from every hyperplane on its path; elsewhere the exact test among the leaf's candidates.
    """
    for n in range(X.shape[0]):
        x = X[n]
        leaf, margin = _descend(x, M, c, child, depth)
        worst = -np.inf
        for i in range(D.shape[0]):
            s = 0.0
            for k in range(x.shape[0]):
                s += D[i, k] * x[k]
            v = s - d[i]
            if v > worst:
                worst = v
        if not worst <= tol:
            out[n] = -1
            continue
        law = leaf_law[leaf]
        if law < 0 or margin <= tol:
            r = _most_inside(x, leaf_candidates[leaf], A_pad, b_pad, tol)
            law = law_ids[r] if r >= 0 else -1
        out[n] = law


@numba.njit(cache=True)
def apply_laws(X, law, gains, offsets, u, J, want_u, want_J):
    """``u[n] = gains[law[n]] x_n + offsets[law[n]]`` and ``J[n] = gains[law[n]]``; NaN where
    ``law[n] < 0``.  Only the outputs asked for (``want_u``, ``want_J``) are written.

    Parameters
    ----------
    X : ndarray, shape (N, nx)
    law : ndarray of int64, shape (N,)
    gains : ndarray, shape (L, nu, nx)
    offsets : ndarray, shape (L, nu)
    u : ndarray, shape (N, nu)
    J : ndarray, shape (N, nu, nx)
    want_u, want_J : bool
    """
    nu, nx = gains.shape[1], gains.shape[2]
    for n in range(X.shape[0]):
        g = law[n]
        if g < 0:
            if want_u:
                u[n, :] = np.nan
            if want_J:
                J[n, :, :] = np.nan
            continue
        for i in range(nu):
            if want_u:
                s = 0.0
                for k in range(nx):
                    s += gains[g, i, k] * X[n, k]
                u[n, i] = s + offsets[g, i]
            if want_J:
                for k in range(nx):
                    J[n, i, k] = gains[g, i, k]


@numba.njit(cache=True)
def apply_values(X, region, P, q, r, V):
    """``V[n] = ½ xᵀP x + qᵀx + r`` of region ``region[n]``, NaN where it is -1.

    ``P`` (R, nx, nx), ``q`` (R, nx), ``r`` (R,), ``V`` (N,) written.
    """
    nx = X.shape[1]
    for n in range(X.shape[0]):
        j = region[n]
        if j < 0:
            V[n] = np.nan
            continue
        quad, lin = 0.0, 0.0
        for a in range(nx):
            s = 0.0
            for b in range(nx):
                s += P[j, a, b] * X[n, b]
            quad += X[n, a] * s
            lin += q[j, a] * X[n, a]
        V[n] = 0.5 * quad + lin + r[j]
