"""Compiled vertex enumeration of many small bounded polytopes at once (numba): a pivoting walk,
and minimal representations by it (:func:`minimal_rows`).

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

This module calls no compiled code of another module: numba's on-disk cache is invalidated by
changes to a function's own file only (see :mod:`empc._locate`).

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
    holds the direction of the edge that no row stops."""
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


#: Rows hit by a ray within this fraction of the first hit's distance tie with it.
TIE = 1e-9
#: Directions tried to start (at least ``nx + 1`` facets) and to get past a tie, per ray.
MAX_TRIES = 64


@numba.njit(cache=True)
def _same_row(A, b, i, j, tol):
    """Whether unit rows ``i`` and ``j`` are the same hyperplane to ``tol``."""
    if abs(b[i] - b[j]) > tol:
        return False
    for k in range(A.shape[1]):
        if abs(A[i, k] - A[j, k]) > tol:
            return False
    return True


@numba.njit(cache=True)
def _shoot(A, b, m, d, in_S, tol):
    """The row that the ray ``t d`` (``t > 0``, from the origin, strictly inside every unit row
    ``A x ≤ b``) meets first: a facet of the polytope, since the point where it meets that row
    satisfies every other row strictly.  Returns its index; ``-1`` if no row stops the ray;
    ``-2`` if a row of another hyperplane is met within :data:`TIE` of it (the ray hits a lower
    face, whose rows need not be facets); ``-3`` if the first row is one of ``in_S``."""
    norm = 0.0
    for k in range(A.shape[1]):
        norm = max(norm, abs(d[k]))
    t_best, hit = np.inf, -1
    for i in range(m):
        ad = 0.0
        for k in range(A.shape[1]):
            ad += A[i, k] * d[k]
        if ad > PARALLEL * norm:
            t = b[i] / ad
            if t < t_best:
                t_best, hit = t, i
    if hit < 0:
        return -1
    for i in range(m):
        if i == hit:
            continue
        ad = 0.0
        for k in range(A.shape[1]):
            ad += A[i, k] * d[k]
        if ad > PARALLEL * norm and b[i] <= t_best * (1.0 + TIE) * ad and not _same_row(A, b, i, hit, tol):
            return -2
    return -3 if in_S[hit] else hit


@numba.njit(cache=True)
def _direction(nx, seed, d):
    """A deterministic pseudo-random direction (a splitmix64 stream of ``seed``) into ``d``."""
    z = np.uint64(seed) * _GOLDEN
    for k in range(nx):
        z += _GOLDEN
        x = z
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
        d[k] = (x >> np.uint64(11)) * (1.0 / 9007199254740992.0) - 0.5


@numba.njit(cache=True)
def _shoot_near(A, b, m, d, in_S, tol, e, d_try):
    """:func:`_shoot` along ``d``, else along ``d`` turned a little (by 1e-3 of its size, in
    pseudo-random directions, ``MAX_TRIES`` at most) while the ray meets a lower face or a
    row of ``in_S``.  ``e`` and ``d_try`` (nx,) are work buffers."""
    size = 0.0
    for k in range(len(d)):
        size = max(size, abs(d[k]))
    hit = -2
    for attempt in range(MAX_TRIES):
        for k in range(len(d)):
            d_try[k] = d[k]
        if attempt > 0:
            _direction(len(d), attempt, e)
            for k in range(len(d)):
                d_try[k] += 1e-3 * size * e[k]
        hit = _shoot(A, b, m, d_try, in_S, tol)
        if hit != -2 and hit != -3:
            break
    return hit


@numba.njit(cache=True)
def minimal_rows(A_in, b_in, tol_rel, max_bases, facet):
    """The facets of a bounded polytope ``{x : A x ≤ b}`` that holds the origin strictly inside,
    found by rays from the origin and by this module's walk over the facets found so far.

    Clarkson's output-sensitive scheme with the LPs replaced by vertices: ``S`` starts with the
    rows that rays along the axes meet first (each such row is a facet), and while it has too
    few rows to bound ``P_S``, those met by rays that no row of ``S`` stops.  Then the walk lists
    the vertices of ``P_S = {A_S x ≤ b_S}``, which contains the polytope; a row that no vertex
    violates (beyond the tolerance) is redundant, since ``P_S`` is their convex hull, and the
    ray towards a vertex that violates some row meets a row outside ``S`` first, a new facet.
    Where ``P_S`` is unbounded the ray along its unbounded edge does the same.  Each round adds
    a facet, so at most ``min(m, MAX_ROWS)`` rounds; when no vertex violates a row,
    ``P_S`` is the polytope and ``S`` its facets.  Rows that are the same hyperplane as a facet
    count as facets too (``daqp.minrep`` keeps them as well; the caller merges them).

    Parameters
    ----------
    A_in : ndarray, shape (m, nx)
    b_in : ndarray, shape (m,)
        All ``b_in > 0`` (the origin strictly inside).
    tol_rel : float
        A row is redundant when no vertex violates it by more than ``tol_rel · max(1, max|b|)``
        (unit rows), the walk's tolerance too.
    max_bases : int
        Bases the walk may visit before it fails.
    facet : ndarray of bool, shape (m,)
        Written: whether each row is a facet.

    Returns
    -------
    int
        ``OK``, or a negative status where the answer is not certain (the caller decides with
        another method): the walk's failures, and ``BAD_ROWS`` for a zero row, a ``b ≤ 0``, a
        ray that no row stops, or one that meets a face of lower dimension or a facet already
        found in every direction tried about it (:func:`_shoot_near`).

    Notes
    -----
    K. L. Clarkson, "More output-sensitive geometric algorithms", FOCS 1994 (redundancy
    removal with one ray shot per facet found); the vertex test of a row against ``P_S`` is the
    walk's (Balinski 1961).
    """
    m, nx = A_in.shape
    A = np.empty((m, nx))
    b = np.empty(m)
    scale = 1.0
    for i in range(m):
        facet[i] = False
        norm = 0.0
        for k in range(nx):
            norm += A_in[i, k] * A_in[i, k]
        norm = np.sqrt(norm)
        if norm == 0.0 or not b_in[i] > 0.0:
            return BAD_ROWS
        for k in range(nx):
            A[i, k] = A_in[i, k] / norm
        b[i] = b_in[i] / norm
        scale = max(scale, b[i])
    tol = tol_rel * scale
    in_S = np.zeros(m, dtype=np.bool_)
    S = np.empty(MAX_ROWS, dtype=np.int64)
    n_S = 0
    d = np.empty(nx)
    e = np.empty(nx)
    d_try = np.empty(nx)
    # the start: rays along the axes; then, while S has at most nx rows (P_S is unbounded),
    # along a direction that no row of S stops: one where they do not change, or A_S d = -1
    # (pseudo-random directions while every ray so far met a lower face)
    for attempt in range(2 * nx + MAX_TRIES):
        if attempt < 2 * nx:
            for k in range(nx):
                d[k] = 0.0
            d[attempt // 2] = 1.0 if attempt % 2 == 0 else -1.0
        elif n_S > nx:
            break
        elif n_S == 0:
            _direction(nx, attempt, d)
        else:
            A_start = np.empty((n_S, nx))
            for p in range(n_S):
                for k in range(nx):
                    A_start[p, k] = A[S[p], k]
            _, sv, Vt = np.linalg.svd(A_start)
            if n_S < nx or sv[n_S - 1] < 1e-9:  # a direction along which no row of S changes
                for k in range(nx):
                    d[k] = Vt[nx - 1, k]
                if _shoot_near(A, b, m, d, in_S, tol, e, d_try) < 0:
                    for k in range(nx):
                        d[k] = -d[k]
            else:
                y = np.linalg.solve(A_start, -np.ones(n_S))
                for k in range(nx):
                    d[k] = y[k]
        hit = _shoot(A, b, m, d, in_S, tol) if attempt < 2 * nx else _shoot_near(A, b, m, d, in_S, tol, e, d_try)
        if hit == -1:
            return BAD_ROWS  # unbounded
        if hit >= 0:
            in_S[hit] = True
            S[n_S] = hit
            n_S += 1
        elif attempt >= 2 * nx:
            return BAD_ROWS
    if n_S <= nx:
        return BAD_ROWS
    work = _workspace(max_bases, MAX_ROWS, nx)
    A_S = np.empty((MAX_ROWS, nx))
    b_S = np.empty(MAX_ROWS)
    V = np.empty((max_bases, nx))
    origin = np.zeros(nx)
    added = np.empty(MAX_ROWS, dtype=np.int64)
    for _ in range(MAX_ROWS):
        for q in range(n_S):
            for k in range(nx):
                A_S[q, k] = A[S[q], k]
            b_S[q] = b[S[q]]
        nv = _walk(A_S[:n_S], b_S[:n_S], n_S, origin, tol_rel, max_bases, work, V, d)
        n_added = 0
        if nv == UNBOUNDED:
            hit = _shoot(A, b, m, d, in_S, tol)  # d: P_S's unbounded edge, which the polytope stops
            if hit < 0:
                return BAD_ROWS
            added[0] = hit
            n_added = 1
        elif nv < 0:
            return nv
        else:
            for w in range(nv):
                worst = tol
                for i in range(m):
                    if in_S[i]:
                        continue
                    acc = -b[i]
                    for k in range(nx):
                        acc += A[i, k] * V[w, k]
                    worst = max(worst, acc)
                if worst == tol:
                    continue
                # the ray to the vertex meets a violated row before the facets of S through it;
                # where it meets a lower face, aim a little off the vertex
                for k in range(nx):
                    d[k] = V[w, k]
                hit = _shoot_near(A, b, m, d, in_S, tol, e, d_try)
                if hit < 0:
                    return BAD_ROWS
                new = True
                for q in range(n_added):
                    if added[q] == hit:
                        new = False
                if new:
                    added[n_added] = hit
                    n_added += 1
                    if n_S + n_added > MAX_ROWS:
                        return BAD_ROWS
        if n_added == 0:
            break
        for q in range(n_added):
            in_S[added[q]] = True
            S[n_S] = added[q]
            n_S += 1
    else:
        return BAD_ROWS
    for i in range(m):
        if in_S[i]:
            facet[i] = True
            continue
        for q in range(n_S):
            if _same_row(A, b, i, S[q], tol):
                facet[i] = True
                break
    return OK


@numba.njit(cache=True)
def minimal_rows_batch(A_rows, b_rows, row_ptr, centres, tol_rel, max_bases, facet, status):
    """:func:`minimal_rows` of many polytopes, each about its own centre.

    Parameters
    ----------
    A_rows : ndarray, shape (M, nx)
    b_rows : ndarray, shape (M,)
        The polytopes' rows, one polytope after the other: polytope ``r`` is
        ``A_rows[row_ptr[r]:row_ptr[r + 1]]``.
    row_ptr : ndarray of int64, shape (R + 1,)
    centres : ndarray, shape (R, nx)
        A point strictly inside each polytope: the rows are shifted to it.
    tol_rel, max_bases
        As for :func:`minimal_rows`.
    facet : ndarray of bool, shape (M,)
        Written: whether each row is a facet of its polytope.
    status : ndarray of int64, shape (R,)
        Written: :func:`minimal_rows`'s status for each polytope.
    """
    nx = A_rows.shape[1]
    for r in range(row_ptr.shape[0] - 1):
        lo, hi = row_ptr[r], row_ptr[r + 1]
        slack = np.empty(hi - lo)
        for i in range(lo, hi):
            v = b_rows[i]
            for k in range(nx):
                v -= A_rows[i, k] * centres[r, k]
            slack[i - lo] = v
        status[r] = minimal_rows(A_rows[lo:hi], slack, tol_rel, max_bases, facet[lo:hi])
