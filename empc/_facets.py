"""Minimal representations of small bounded polytopes by rays and the vertex walk (numba).

:func:`minimal_rows` finds the facets of ``{x : A x ≤ b}`` about a point strictly inside it by
Clarkson's output-sensitive scheme with the LPs replaced by the vertex walk of
:mod:`empc._vertices`: rays from the point find facets (the row a ray meets first is one), and
the vertices of the polytope of the facets found so far show whether a row is still missing
(some vertex violates it) or not (the facets found are all).  :func:`minimal_rows_batch` does
many polytopes in one call: the combinatorial enumerator's regions
(:func:`empc._candidates._walked_regions`).

Its kernels call the walk's, so this module and :mod:`empc._vertices` are in the chain of
modules whose numba cache is invalidated together (:mod:`empc._jit`).

Notes
-----
K. L. Clarkson, "More output-sensitive geometric algorithms", FOCS 1994; M. L. Balinski, "An
algorithm for finding all vertices of convex polyhedral sets", J. SIAM 9(1), 1961.
"""

import numpy as np

from ._jit import kernel
from ._vertices import _GOLDEN, BAD_ROWS, ILL_CONDITIONED, MAX_ROWS, OK, PARALLEL, UNBOUNDED, _walk, _workspace


#: Rows hit by a ray within this fraction of the first hit's distance tie with it.
TIE = 1e-9
#: Directions tried to start (at least ``nx + 1`` facets) and to get past a tie, per ray.
MAX_TRIES = 64
#: Walks of a polytope that may fail on an ill-conditioned basis before it fails: after each,
#: the ray towards that basis' point finds a facet.  On coupled_masses(N=10) 208 of its 14,623
#: regions failed at the first walk (164 of them on the facets the axis rays found), and 32 so;
#: on random_mpc(0, nx=6, N=3) 379 of 4,514, and 26 so.
MAX_RETRIES = 8


@kernel
def _same_row(A, b, i, j, tol):
    """Whether unit rows ``i`` and ``j`` are the same hyperplane to ``tol``."""
    if abs(b[i] - b[j]) > tol:
        return False
    for k in range(A.shape[1]):
        if abs(A[i, k] - A[j, k]) > tol:
            return False
    return True


@kernel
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


@kernel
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


@kernel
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


@kernel
def _axis_hits(A, b, m, tol, hits):
    """:func:`_shoot` along each axis both ways, ``hits[2 k]`` along ``+e_k`` and ``hits[2 k + 1]``
    along ``-e_k`` (without the ``-3`` of a row of ``S``): two passes over the rows for all
    ``2 nx`` rays instead of two for each.  Bitwise the same answers: along ``±e_k`` the rate
    ``a·d`` is ``±A[i, k]`` exactly."""
    nx = A.shape[1]
    t_best = np.full(2 * nx, np.inf)
    hits[:] = -1
    for i in range(m):
        for k in range(nx):
            a = A[i, k]
            if a > PARALLEL:
                t = b[i] / a
                if t < t_best[2 * k]:
                    t_best[2 * k], hits[2 * k] = t, i
            elif -a > PARALLEL:
                t = b[i] / -a
                if t < t_best[2 * k + 1]:
                    t_best[2 * k + 1], hits[2 * k + 1] = t, i
    for i in range(m):
        for r in range(2 * nx):
            hit = hits[r]
            if hit < 0 or i == hit:
                continue
            a = A[i, r // 2] if r % 2 == 0 else -A[i, r // 2]
            if a > PARALLEL and b[i] <= t_best[r] * (1.0 + TIE) * a and not _same_row(A, b, i, hit, tol):
                hits[r] = -2


@kernel
def _keep_near(A, b, m, in_S, S, n_S, orig, V, nv, tol):
    """Move the rows that ``P_S`` (vertices ``V[:nv]``, about the origin) may reach to the front
    of the unit rows ``A[:m]``, ``b[:m]``, in order, with the rows of ``S`` (``in_S``, and
    ``S[:n_S]`` renumbered; ``orig``, each row's index in the input); returns their count.

    A unit row with ``b_i`` beyond the largest ``‖v‖`` is met by no point of ``P_S``, nor of any
    smaller ``P_S`` or of the polytope, nor by any ray from the origin before a row of theirs,
    so neither the vertex test nor the rays need it again; the margin covers rounding and the
    ties of :data:`TIE`.  Rows the same hyperplane as a facet are near, as the facet is.
    Bitwise the same answers, a fifth faster on coupled_masses(N=10), whose regions have 100
    rows of which 8.3 are facets.
    """
    nx = A.shape[1]
    reach = 0.0
    for w in range(nv):
        r2 = 0.0
        for k in range(nx):
            r2 += V[w, k] * V[w, k]
        reach = max(reach, r2)
    bound = np.sqrt(reach) * (1.0 + 1e3 * TIE) + 2.0 * tol
    position = np.empty(m, dtype=np.int64)
    n = 0
    for i in range(m):
        if in_S[i] or b[i] <= bound:
            if n != i:
                for k in range(nx):
                    A[n, k] = A[i, k]
                b[n], in_S[n], orig[n] = b[i], in_S[i], orig[i]
            position[i] = n
            n += 1
    for q in range(n_S):
        S[q] = position[S[q]]
    return n


@kernel
def minimal_rows(A_in, b_in, tol_rel, max_bases, facet, V, n_vertices):
    """The facets of a bounded polytope ``{x : A x ≤ b}`` that holds the origin strictly inside,
    found by rays from the origin and by the walk of :mod:`empc._vertices` over the facets
    found so far.

    Clarkson's output-sensitive scheme with the LPs replaced by vertices: ``S`` starts with the
    rows that rays along the axes meet first (each such row is a facet), and while it has too
    few rows to bound ``P_S``, those met by rays that no row of ``S`` stops.  Then the walk lists
    the vertices of ``P_S = {A_S x ≤ b_S}``, which contains the polytope; a row that no vertex
    violates (beyond the tolerance) is redundant, since ``P_S`` is their convex hull, and the
    ray towards a vertex that violates some row meets a row outside ``S`` first, a new facet.
    Where ``P_S`` is unbounded the ray along its unbounded edge does the same, and where the
    walk meets a basis too ill-conditioned to trust (mostly a far corner of ``P_S``, where nearly
    parallel facets of ``S`` meet, which a facet not yet found cuts off) the ray towards that
    basis' point, up to :data:`MAX_RETRIES` times.  Once a walk has bounded ``P_S``, the rows
    beyond its farthest vertex leave the search (:func:`_keep_near`).  Each round adds a facet, so at most
    ``min(m, MAX_ROWS)`` rounds; when no vertex violates a row,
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
    V : ndarray, shape (max_bases, nx)
        The walk's buffer; where the answer is ``OK``, its first ``n_vertices[0]`` rows are the
        polytope's vertices (those of the last walk, over its facets).
    n_vertices : ndarray of int64, shape (1,)
        Written: the number of vertices (0 where the answer is not ``OK``).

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
    n_vertices[0] = 0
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
    orig = np.arange(m)  # rows move to the front as the others fall out of reach
    S = np.empty(MAX_ROWS, dtype=np.int64)
    n_S = 0
    d = np.empty(nx)
    e = np.empty(nx)
    d_try = np.empty(nx)
    axis = np.empty(2 * nx, dtype=np.int64)
    _axis_hits(A, b, m, tol, axis)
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
        if attempt < 2 * nx:
            hit = -3 if axis[attempt] >= 0 and in_S[axis[attempt]] else axis[attempt]
        else:
            hit = _shoot_near(A, b, m, d, in_S, tol, e, d_try)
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
    origin = np.zeros(nx)
    nv = 0
    added = np.empty(MAX_ROWS, dtype=np.int64)
    retries = 0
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
        elif nv == ILL_CONDITIONED and retries < MAX_RETRIES:
            # d: the point of P_S's ill-conditioned basis; where the ray towards it meets no
            # row outside S first (the polytope's own corner), the walk's failure stands
            retries += 1
            hit = _shoot_near(A, b, m, d, in_S, tol, e, d_try) if np.all(np.isfinite(d)) else -1
            if hit < 0:
                return nv
            added[0] = hit
            n_added = 1
        elif nv < 0:
            return nv
        else:
            m = _keep_near(A, b, m, in_S, S, n_S, orig, V, nv, tol)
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
            facet[orig[i]] = True
            continue
        for q in range(n_S):
            if _same_row(A, b, i, S[q], tol):
                facet[orig[i]] = True
                break
    n_vertices[0] = nv
    return OK


@kernel
def minimal_rows_batch(A_rows, b_rows, row_ptr, centres, tol_rel, max_bases, facet, status, v_ptr):
    """:func:`minimal_rows` of many polytopes, each about its own centre, with their vertices.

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
    v_ptr : ndarray of int64, shape (R + 1,)
        Written: the vertices of polytope ``r`` are rows ``v_ptr[r]:v_ptr[r + 1]`` of the
        array returned (none where it failed).

    Returns
    -------
    ndarray, shape (≥ v_ptr[R], nx)
        The vertices, as offsets from each polytope's centre: every polytope answered has all
        of its vertices there (the array grows as needed), so what a polytope gets does not
        depend on the others of the batch.
    """
    nx = A_rows.shape[1]
    R = row_ptr.shape[0] - 1
    V = np.empty((max_bases, nx))
    V_out = np.empty((max(32 * R, 1), nx))
    n_vertices = np.zeros(1, dtype=np.int64)
    v_ptr[0] = 0
    for r in range(R):
        lo, hi = row_ptr[r], row_ptr[r + 1]
        slack = np.empty(hi - lo)
        for i in range(lo, hi):
            v = b_rows[i]
            for k in range(nx):
                v -= A_rows[i, k] * centres[r, k]
            slack[i - lo] = v
        status[r] = minimal_rows(A_rows[lo:hi], slack, tol_rel, max_bases, facet[lo:hi], V, n_vertices)
        nv = n_vertices[0]
        first = v_ptr[r]
        if first + nv > V_out.shape[0]:
            grown = np.empty((2 * V_out.shape[0] + nv, nx))
            grown[:first] = V_out[:first]
            V_out = grown
        for w in range(nv):
            for k in range(nx):
                V_out[first + w, k] = V[w, k]
        v_ptr[r + 1] = first + nv
    return V_out
