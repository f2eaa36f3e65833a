"""Compiled vertex enumeration of many small bounded polytopes at once (numba): a pivoting walk,
which :mod:`empc._facets` also uses for minimal representations.

:func:`empc.lookup.region_vertices` needs every region's vertices on a partition's first
lookup (for the scan's boxes and the tree's sides).  Qhull's halfspace intersection, called
from Python once a region, cost about 64 µs a region in 4-D and 190 µs in 6-D; this walk, one
compiled loop over the regions, 11 µs and 105 µs in the same run (coupled_masses(N=10),
14,623 regions of 8.4 rows and 17 vertices on average; random_mpc(0, nx=6, N=3), 4,514
regions of 14 rows and 99 vertices; process time, best of 3, on a loaded 2-core machine).

The walk visits the *feasible bases* of ``{A x ≤ b}``: sets of ``nx`` rows whose hyperplanes
meet in one point that satisfies every row.  From a basis ``B``, releasing the row in position
``j`` gives the edge ``d = -A_B⁻¹ e_j``; the rows that stop it first (the ratio test) enter in
its place.  Every row tied in that test (within the tolerance) is tried, so a degenerate
vertex (more than ``nx`` rows through it) is reached through its bases and listed once; a
tried basis whose point violates a row beyond rounding (a near tie, not a vertex) is dropped.
Each basis' vertex is solved from its own rows, ``A_B v = b_B``: with its inverse computed
afresh by Gaussian elimination with partial pivoting every ``REFRESH`` pivots and updated by
each pivot in between, then one step of iterative refinement, so no position is carried from
one vertex to the next.  The walk starts from a basis found by moving from the region's
interior point until ``nx`` rows are tight.

Each region answers only if it passes self-checks; otherwise its status is negative and the
caller falls back to Qhull (exact answers first).  The checks: at least ``nx + 1`` vertices;
every vertex satisfies every row (to rounding); every row through at least one vertex is
through at least ``nx`` (a facet has ``nx`` vertices or more, so fewer means a vertex was
missed or the row is only weakly redundant); no basis with a condition number beyond
``MAX_CONDITION``; no edge without end (unbounded); at most ``max_bases`` bases; at most 64
rows (bases are bit masks).

The walk ends by construction, degenerate or not: a basis is keyed by the bit mask of its rows
(a set, the same whatever the order of its positions or the pivots that reached it), each
mask enters the queue once (the open-addressing table, at most half full, so each probe ends),
and the queue holds at most ``max_bases`` bases; past that the region fails with
``TOO_MANY_BASES`` and goes to Qhull.  A region's work is thus at most ``max_bases`` times
``nx`` ratio tests of ``m`` rows, two pivots and a look-up among its degenerate vertices; no
pivoting rule against cycling (Bland's, lexicographic) is needed, as no basis is left to
revisit.  (Issue 15, a first lookup that never ended in 6 and 8 dimensions, was the caller's
buffer that never grew: :func:`empc.lookup._walked_vertices`.)

This module calls no compiled code of another module; :mod:`empc._facets` calls its walk, so
both are in the chain of modules whose numba cache is invalidated together (:mod:`empc._jit`).

Notes
-----
M. L. Balinski, "An algorithm for finding all vertices of convex polyhedral sets", J. SIAM
9(1), 1961 (the pivoting enumeration); M. E. Dyer, "The complexity of vertex enumeration
methods", Math. Oper. Res. 8(3), 1983.  Why taking every tied row reaches every vertex: any
feasible basis is lexicographically feasible for a perturbation ``b_i + ε^{k_i}`` that gives
the rows outside it the lowest powers; the perturbed polytope is simple, its graph is
connected (Balinski's theorem), and each of its edges is a lexicographic ratio-test pivot,
which is among the tied pivots the walk takes.  Compared with enumerating every ``nx``-subset
of a region's rows and solving each: those regions of random_mpc(0, nx=6, N=3) have
``sum C(m, 6)`` = 58 million subsets, the walk visits 0.44 million bases (coupled_masses(N=10):
5.0 million and 0.25 million).
"""

import numba
import numpy as np

#: Status of a region the walk answered; the negative statuses are the failures below.
OK = 0
#: More than 64 rows, a zero row, or fewer than ``nx + 1`` rows.
BAD_ROWS = -1
#: The start from the interior point found no ``nx`` independent tight rows.
NO_START = -2
#: A basis' condition number (``‖A_B‖∞ ‖A_B⁻¹‖∞``) exceeds ``MAX_CONDITION``, or it is singular.
ILL_CONDITIONED = -3
#: The start's basis violates a row beyond rounding.
INFEASIBLE = -4
#: An edge that no row stops: the set is unbounded.
UNBOUNDED = -5
#: More than ``max_bases`` bases.
TOO_MANY_BASES = -6
#: A self-check on the result failed (too few vertices, a row through 1 to nx - 1 of them).
INCOMPLETE = -7

#: Rows a region may have: a basis is a bit mask of its rows, in 64 bits.
MAX_ROWS = 64
#: A vertex of a basis with a larger condition number is uncertain beyond the tolerance
#: (rounding of its rows alone moves it by about ``condition · 1e-16`` of its size): such
#: regions go to Qhull.
MAX_CONDITION = 1e6
#: A basis is infeasible when its point violates a row by more than ``FEASIBILITY · condition ·
#: size``: beyond the rounding of its solve.
FEASIBILITY = 1e-13
#: A basis' inverse is computed afresh every ``REFRESH`` pivots from the start (by elimination),
#: and in between updated by each pivot (Sherman–Morrison, ``nx²`` rather than ``nx³``), so that
#: its rounding error grows over a few pivots only.
REFRESH = 8
#: A row is parallel to an edge when ``|a·d|`` is at most this fraction of ``‖d‖∞``.
PARALLEL = 1e-12
#: Fibonacci hashing of a basis' bit mask (Knuth, TAOCP vol. 3, §6.4).
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@numba.njit(cache=True)
def _invert(A, basis, nx, M, inv):
    """``inv = A[basis]⁻¹`` by Gauss–Jordan elimination with partial pivoting.

    Returns the condition number ``‖A_B‖∞ ‖A_B⁻¹‖∞``, ``inf`` when singular.
    """
    norm = 0.0
    for i in range(nx):
        row = 0.0
        for k in range(nx):
            M[i, k] = A[basis[i], k]
            inv[i, k] = 1.0 if i == k else 0.0
            row += abs(M[i, k])
        norm = max(norm, row)
    for col in range(nx):
        p, big = col, abs(M[col, col])
        for i in range(col + 1, nx):
            if abs(M[i, col]) > big:
                p, big = i, abs(M[i, col])
        if big == 0.0:
            return np.inf
        if p != col:
            for k in range(nx):
                M[col, k], M[p, k] = M[p, k], M[col, k]
                inv[col, k], inv[p, k] = inv[p, k], inv[col, k]
        piv = 1.0 / M[col, col]
        for k in range(col + 1, nx):  # the columns left of col are done, col itself becomes e_col
            M[col, k] *= piv
        for k in range(nx):
            inv[col, k] *= piv
        for i in range(nx):
            if i != col:
                f = M[i, col]
                if f != 0.0:
                    for k in range(col + 1, nx):
                        M[i, k] -= f * M[col, k]
                    for k in range(nx):
                        inv[i, k] -= f * inv[col, k]
    norm_inv = 0.0
    for i in range(nx):
        row = 0.0
        for k in range(nx):
            row += abs(inv[i, k])
        norm_inv = max(norm_inv, row)
    return norm * norm_inv


@numba.njit(cache=True)
def _condition(A, basis, nx, inv):
    """The condition number ``‖A_B‖∞ ‖inv‖∞`` of a basis with the (updated) inverse ``inv``."""
    norm, norm_inv = 0.0, 0.0
    for i in range(nx):
        row, row_inv = 0.0, 0.0
        for k in range(nx):
            row += abs(A[basis[i], k])
            row_inv += abs(inv[i, k])
        norm, norm_inv = max(norm, row), max(norm_inv, row_inv)
    return norm * norm_inv


@numba.njit(cache=True)
def _start(A, b, m, nx, c, basis, Q):
    """A feasible basis from the interior point ``c``: from ``c``, move along a direction
    orthogonal to the rows already tight until a row stops it, ``nx`` times.  Writes
    ``basis`` (nx,); returns False where it cannot."""
    x = c.copy()
    d = np.empty(nx)
    tight = np.uint64(0)
    for step in range(nx):
        # the unit vector farthest from the span of the tight rows, projected off it
        best = -1.0
        for e in range(nx):
            norm2 = 1.0
            for q in range(step):
                norm2 -= Q[q, e] * Q[q, e]
            if norm2 > best:
                best = norm2
                for k in range(nx):
                    d[k] = 1.0 if k == e else 0.0
                for q in range(step):
                    for k in range(nx):
                        d[k] -= Q[q, e] * Q[q, k]
        hit = -1
        for sign in (1.0, -1.0):
            t_best, hit = np.inf, -1
            for i in range(m):
                if (tight >> np.uint64(i)) & np.uint64(1):
                    continue  # d is orthogonal to it only to rounding, amplified on thin regions
                ad, ax = 0.0, 0.0
                for k in range(nx):
                    ad += A[i, k] * d[k]
                    ax += A[i, k] * x[k]
                ad *= sign
                if ad > PARALLEL:
                    t = max(b[i] - ax, 0.0) / ad
                    if t < t_best:
                        t_best, hit = t, i
            if hit >= 0:
                for k in range(nx):
                    x[k] += sign * t_best * d[k]
                break
        if hit < 0:
            return False
        basis[step] = hit
        tight |= np.uint64(1) << np.uint64(hit)
        # Gram–Schmidt, twice: the new tight row's direction orthogonal to the others (one
        # pass leaves a residue of rounding / its norm, large where the row nearly lies in
        # their span, as on thin regions)
        for k in range(nx):
            Q[step, k] = A[hit, k]
        for _ in range(2):
            for q in range(step):
                dot = 0.0
                for k in range(nx):
                    dot += Q[q, k] * Q[step, k]
                for k in range(nx):
                    Q[step, k] -= dot * Q[q, k]
        norm = 0.0
        for k in range(nx):
            norm += Q[step, k] * Q[step, k]
        norm = np.sqrt(norm)
        if norm < 1e-9:
            return False
        for k in range(nx):
            Q[step, k] /= norm
    return True


@numba.njit(cache=True)
def _slot(table, masks, mask, shift):
    """The slot of ``mask`` in the open-addressing ``table`` (indices into ``masks``, -1
    empty): where it is, or the empty slot where it belongs."""
    size = table.shape[0]
    h = np.int64((mask * _GOLDEN) >> np.uint64(shift))
    while table[h] >= 0 and masks[table[h]] != mask:
        h = (h + 1) & (size - 1)
    return h


@numba.njit(cache=True, inline="always")
def _pivot(X, n_rows, T, i, j, out):
    """``out[:n_rows] = X - X[:, j] (T[i] + e_j)ᵀ / T[i, j]``, column ``j`` ``X[:, j] / -T[i, j]``:
    the pivot on row ``i`` entering for basis position ``j``, of the inverse or of ``T``."""
    piv = T[i, j]
    for q in range(n_rows):
        f = X[q, j] / piv
        for k in range(X.shape[1]):
            out[q, k] = X[q, k] - f * T[i, k]
        out[q, j] = X[q, j] / -piv


@numba.njit(cache=True)
def _workspace(max_bases, rows, nx):
    """The buffers of :func:`_walk` for regions of up to ``rows`` rows (at most ``MAX_ROWS``)."""
    bits = 1
    while (1 << bits) < 2 * max_bases:
        bits += 1
    return (np.empty((rows, nx)), np.empty(rows), np.empty((max_bases, nx), dtype=np.int64),
            np.empty(max_bases, dtype=np.uint64), np.empty(max_bases, dtype=np.int64),
            np.full(1 << bits, -1, dtype=np.int64), 64 - bits, np.empty((nx, nx)), np.empty((max_bases, nx, nx)),
            np.empty(max_bases, dtype=np.int64), np.empty(max_bases, dtype=np.int64),
            np.empty((max_bases, rows, nx)),  # untouched pages are never committed
            np.empty(nx), np.empty(rows), np.empty(rows, dtype=np.int64), np.empty(max_bases, dtype=np.uint64),
            np.empty(max_bases, dtype=np.bool_))


@numba.njit(cache=True)
def _walk(A_in, b_in, m, c, tol_rel, max_bases, work, V, ray):
    """Vertices of one region into ``V`` (max_bases, nx) (returns their count, or a negative
    status), with the buffers ``work`` of :func:`_workspace`.  On ``UNBOUNDED``, ``ray`` (nx,)
    holds the direction of the edge that no row stops; on ``ILL_CONDITIONED``, the point of the
    ill-conditioned basis, as far as its inverse gives it (not refined)."""
    A, b, bases, masks, slots, table, shift, M, invs, depth, back, Ts, res, s, cand, V_mask, V_degenerate = work
    nx = A_in.shape[1]
    if m > MAX_ROWS or m < nx + 1:
        return BAD_ROWS
    scale = 1.0
    for k in range(nx):
        scale = max(scale, abs(c[k]))
    for i in range(m):  # unit rows, so that the tolerances are distances
        norm = 0.0
        for k in range(nx):
            norm += A_in[i, k] * A_in[i, k]
        norm = np.sqrt(norm)
        if norm == 0.0:
            return BAD_ROWS
        for k in range(nx):
            A[i, k] = A_in[i, k] / norm
        b[i] = b_in[i] / norm
        scale = max(scale, abs(b[i]))
    tol = tol_rel * scale
    if not _start(A, b, m, nx, c, bases[0], M):
        return NO_START
    mask = np.uint64(0)
    for k in range(nx):
        mask |= np.uint64(1) << np.uint64(bases[0, k])
    masks[0] = mask
    h = _slot(table, masks, mask, shift)
    table[h], slots[0] = 0, h
    depth[0], back[0] = 0, -1
    n_bases, nv, status = 1, 0, OK
    head = 0
    v = np.empty(nx)
    dn = np.empty(nx)
    while head < n_bases and status == OK:
        basis = bases[head]
        mask = masks[head]
        head += 1
        inv = invs[head - 1]
        T = Ts[head - 1]
        if depth[head - 1] % REFRESH == 0:
            condition = _invert(A, basis, nx, M, inv)
            # T = -A inv: row i's rate of change along each edge, d_j = -inv[:, j] leaving basis[j]
            for i in range(m):
                for k in range(nx):
                    T[i, k] = 0.0
                for q in range(nx):
                    a = A[i, q]
                    for k in range(nx):
                        T[i, k] -= a * inv[q, k]
            # the basis' own rows exactly -e_q: no edge leaves through them, and the pivots
            # below keep them exact (their factor T[B_q, j] / T[i, j] is 0)
            for q in range(nx):
                for k in range(nx):
                    T[basis[q], k] = -1.0 if k == q else 0.0
        else:
            condition = _condition(A, basis, nx, inv)
        if condition > MAX_CONDITION:
            status = ILL_CONDITIONED
            for k in range(nx):  # its point, for the caller: a facet not yet found may cut it off
                acc = 0.0
                for q in range(nx):
                    acc += inv[k, q] * b[basis[q]]
                ray[k] = acc
            break
        # v = inv b_B and one step of iterative refinement, for an inverse updated by pivots
        for k in range(nx):
            acc = 0.0
            for q in range(nx):
                acc += inv[k, q] * b[basis[q]]
            v[k] = acc
        for q in range(nx):
            acc = b[basis[q]]
            for k in range(nx):
                acc -= A[basis[q], k] * v[k]
            res[q] = acc
        for k in range(nx):
            acc = 0.0
            for q in range(nx):
                acc += inv[k, q] * res[q]
            v[k] += acc
        active = np.uint64(0)
        n_active = 0
        worst = 0.0
        for i in range(m):
            acc = 0.0
            for k in range(nx):
                acc += A[i, k] * v[k]
            s[i] = b[i] - acc
            worst = min(worst, s[i])
            if s[i] <= tol:
                active |= np.uint64(1) << np.uint64(i)
                n_active += 1
        if worst < -FEASIBILITY * condition * scale:
            # a row tied with the ratio test's minimum to the tolerance, but not through the
            # vertex: its basis' point lies just beyond that row (in an ill-conditioned corner,
            # micrometres away from any vertex), so it is not a vertex and is not walked from
            if head == 1:
                status = INFEASIBLE
                break
            continue
        # a vertex with exactly nx rows through it has one basis, visited once; one with more
        # is looked up among the degenerate vertices found so far
        new = True
        if n_active > nx:
            for w in range(nv):
                if V_degenerate[w]:
                    close = True
                    for k in range(nx):
                        if abs(V[w, k] - v[k]) > tol:
                            close = False
                            break
                    if close:
                        new = False
                        break
        if new:
            for k in range(nx):
                V[nv, k] = v[k]
            V_mask[nv] = active
            V_degenerate[nv] = n_active > nx
            nv += 1
        for k in range(nx):
            dn[k] = 0.0
        for q in range(nx):
            for k in range(nx):
                dn[k] = max(dn[k], abs(inv[q, k]))
        for j in range(nx):
            if j == back[head - 1]:
                # leaving the row that just entered leads back to the parent (only there: it
                # was the one row tied on that edge, and the parent's vertex is not degenerate)
                continue
            # the ratio test min s_i / a_i over the rows whose rate a_i = T[i, j] along the
            # edge is > 0 (the basis' rows have -1 or 0), compared as fractions
            best_s, best_a = 1.0, 0.0
            n_cand = 0
            for i in range(m):
                a = T[i, j]
                if a > PARALLEL * dn[j]:
                    cand[n_cand] = i
                    n_cand += 1
                    si = max(s[i], 0.0)
                    if si * best_a < best_s * a:
                        best_s, best_a = si, a
            if best_a == 0.0:
                for k in range(nx):
                    ray[k] = -inv[k, j]
                status = UNBOUNDED
                break
            t_best = best_s / best_a
            leaving = np.uint64(1) << np.uint64(basis[j])
            first_child, n_ties = n_bases, 0
            for c_i in range(n_cand):
                i = cand[c_i]
                if s[i] - t_best * T[i, j] <= tol:
                    n_ties += 1
                    nmask = (mask & ~leaving) | (np.uint64(1) << np.uint64(i))
                    h = _slot(table, masks, nmask, shift)
                    if table[h] >= 0:
                        continue
                    if n_bases == max_bases:
                        status = TOO_MANY_BASES
                        break
                    for k in range(nx):
                        bases[n_bases, k] = basis[k]
                    bases[n_bases, j] = i
                    # the child's inverse by the pivot (Sherman–Morrison): with w = a_iᵀ inv,
                    # inv' = inv - inv[:, j] (w - e_j)ᵀ / w_j, where w = -T[i] and w_j = -T[i, j]
                    _pivot(inv, nx, T, i, j, invs[n_bases])
                    # and its T by the same pivot: T' = T - T[:, j] (T[i] + e_j)ᵀ / T[i, j]
                    _pivot(T, m, T, i, j, Ts[n_bases])
                    depth[n_bases], back[n_bases] = depth[head - 1] + 1, j
                    masks[n_bases] = nmask
                    table[h], slots[n_bases] = n_bases, h
                    n_bases += 1
            if n_ties > 1 or n_active > nx:
                # the way back from a child may also reach the other bases of a degenerate
                # vertex, which only that edge may lead to: the child walks it
                for q in range(first_child, n_bases):
                    back[q] = -1
            if status != OK:
                break
    for q in range(n_bases):  # empty the table for the next region
        table[slots[q]] = -1
    if status != OK:
        return status
    if nv < nx + 1:
        return INCOMPLETE
    for i in range(m):
        through = 0
        bit = np.uint64(1) << np.uint64(i)
        for w in range(nv):
            if V_mask[w] & bit:
                through += 1
        if 0 < through < nx:
            return INCOMPLETE
    return nv


@numba.njit(cache=True)
def region_vertices(A_rows, b_rows, row_ptr, interior, tol_rel, max_bases, start, V_out, ptr, status):
    """Vertices of the regions ``start, start + 1, …`` into ``V_out`` until it is full.

    Parameters
    ----------
    A_rows : ndarray, shape (M, nx)
    b_rows : ndarray, shape (M,)
        All regions' rows, one region after the other.
    row_ptr : ndarray of int64, shape (R + 1,)
        Region ``r``'s rows are ``A_rows[row_ptr[r]:row_ptr[r + 1]]``.
    interior : ndarray, shape (R, nx)
        A point strictly inside each region.
    tol_rel : float
        A row is through a vertex within ``tol_rel · max(1, ‖c‖∞, max|b|)`` (unit rows), and
        degenerate vertices that close are one.
    max_bases : int
        Bases visited per region before it fails with ``TOO_MANY_BASES``.
    start : int
        The first region to answer.
    V_out : ndarray, shape (cap, nx)
        Written: the vertices, region after region.
    ptr : ndarray of int64, shape (R + 1,)
        Written: region ``r``'s vertices are ``V_out[ptr[r]:ptr[r + 1]]`` (none where it failed);
        ``ptr[start]`` is read as the first free row.
    status : ndarray of int64, shape (R,)
        Written: ``OK`` or a negative failure code per region.

    Returns
    -------
    int
        The first region not answered: ``R`` when all were, less when ``V_out`` filled up
        (the caller grows it and calls again from there).  A region has at most
        ``max_bases`` vertices (one a basis), so with ``V_out`` of ``ptr[r] + max_bases``
        rows or more the call from the region ``r`` it stopped at answers ``r`` at least.
    """
    R, nx = len(row_ptr) - 1, A_rows.shape[1]
    m_max = 1
    for r in range(R):
        m_max = max(m_max, min(row_ptr[r + 1] - row_ptr[r], MAX_ROWS))  # more rows fail at once
    work = _workspace(max_bases, m_max, nx)
    V = np.empty((max_bases, nx))
    ray = np.empty(nx)
    for r in range(start, R):
        lo, hi = row_ptr[r], row_ptr[r + 1]
        nv = _walk(A_rows[lo:hi], b_rows[lo:hi], hi - lo, interior[r], tol_rel, max_bases, work, V, ray)
        first = ptr[r]
        if nv < 0:
            status[r] = nv
            ptr[r + 1] = first
            continue
        if first + nv > V_out.shape[0]:
            return r
        for w in range(nv):
            for k in range(nx):
                V_out[first + w, k] = V[w, k]
        status[r] = OK
        ptr[r + 1] = first + nv
    return R
