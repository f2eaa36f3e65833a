"""The compiled point location of :mod:`empc.lookup` (numba): the stacked scan, the tree
descent, the loops that write ``u``, ``∂u/∂x`` and ``V`` per state, and the tree's greedy build.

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

# The helpers take a state as (X, n) and a leaf as (table, row) rather than as slices, so the
# loops over states create no array views.


@numba.njit(cache=True, inline="always")
def _worst_row(A_pad, b_pad, r, X, n):
    """Largest violation ``max_i (A[r, i] x - b[r, i])`` of region ``r``'s padded rows at ``X[n]``."""
    worst = -np.inf
    for i in range(A_pad.shape[1]):
        s = 0.0
        for k in range(X.shape[1]):
            s += A_pad[r, i, k] * X[n, k]
        worst = max(worst, s - b_pad[r, i])
    return worst


@numba.njit(cache=True, inline="always")
def _most_inside(X, n, cand, leaf, A_pad, b_pad, tol):
    """Among the regions ``cand[leaf]`` (increasing, -1 padded at the end) the one ``X[n]`` is
    most inside, or -1."""
    best, chosen = np.inf, -1
    for j in range(cand.shape[1]):
        r = cand[leaf, j]
        if r < 0:
            break
        w = _worst_row(A_pad, b_pad, r, X, n)
        if w < best:  # ties keep the lower index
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
        best, chosen = np.inf, -1
        for r in range(R):
            inbox = True
            for k in range(nx):
                if not (X[n, k] >= lb[r, k] - tol and X[n, k] <= ub[r, k] + tol):
                    inbox = False
                    break
            if inbox:
                w = _worst_row(A_pad, b_pad, r, X, n)
                if w < best:  # regions in increasing order: ties keep the lower index
                    best, chosen = w, r
        out[n] = chosen if best <= tol else -1


#: States descended together: their paths are independent, so the processor overlaps the
#: latencies of one state's chain of loads with the others' (one at a time, each step waits on
#: the last).
BLOCK = 16


@numba.njit(cache=True, inline="always")
def _descend_block(X, start, count, M, c, child, depth, leaf, margin):
    """Leaves ``leaf[:count]`` of ``X[start:start + count]`` and their smallest distances
    ``margin[:count]`` to a hyperplane on their paths.

    ``M`` (n + 1, nx), ``c`` (n + 1,) hold the n inner nodes' unit hyperplanes and a last row
    that reads ``+inf``; ``child`` (n + leaves, 2) makes node ``n + j`` leaf ``j``, absorbing.
    Every state takes ``depth`` steps and every leaf reads the last row: no branch depends on
    the state, so none is mispredicted.
    """
    n = M.shape[0] - 1
    for j in range(count):
        leaf[j], margin[j] = 0, np.inf
    for _ in range(depth):
        for j in range(count):
            node = leaf[j]
            row = min(node, n)
            s = 0.0
            for k in range(X.shape[1]):
                s += M[row, k] * X[start + j, k]
            v = s - c[row]
            margin[j] = min(margin[j], abs(v))
            leaf[j] = child[node, 1 if v > 0 else 0]
    for j in range(count):
        leaf[j] -= n


@numba.njit(cache=True)
def _most_inside_near(X, n, M, c, child, leaf_candidates, A_pad, b_pad, tol, reach, stack):
    """The region ``X[n]`` is most inside among the candidates of every leaf it reaches when a
    hyperplane within ``reach`` of it is passed on both sides, or -1 (a state near a
    hyperplane on its path: the region that holds it to ``tol`` may lie on the other side).

    ``stack`` (≥ depth + 2,) is scratch for the depth-first walk.
    """
    n_inner = M.shape[0] - 1
    best, chosen = np.inf, -1
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if node >= n_inner:
            leaf = node - n_inner
            for j in range(leaf_candidates.shape[1]):
                r = leaf_candidates[leaf, j]
                if r < 0:
                    break
                w = _worst_row(A_pad, b_pad, r, X, n)
                if w < best or (w == best and r < chosen):  # ties keep the lower index
                    best, chosen = w, r
            continue
        s = 0.0
        for k in range(X.shape[1]):
            s += M[node, k] * X[n, k]
        v = s - c[node]
        if v > -reach:
            stack[top] = child[node, 1]
            top += 1
        if v <= reach:
            stack[top] = child[node, 0]
            top += 1
    return chosen if best <= tol else -1


@numba.njit(cache=True)
def tree_locate(X, M, c, child, depth, leaf_candidates, A_pad, b_pad, tol, reach, out):
    """Region per state ``out`` (N,): descend, then the exact test among the leaf's candidates
    (among those of every leaf within ``reach`` for a state that near a hyperplane on its
    path: :func:`_most_inside_near`).

    ``M``, ``c``, ``child`` as :func:`_descend_block` takes them, ``depth`` the steps taken.
    """
    margin = np.empty(BLOCK)
    stack = np.empty(depth + 2, dtype=np.int64)
    for start in range(0, X.shape[0], BLOCK):
        count = min(BLOCK, X.shape[0] - start)
        _descend_block(X, start, count, M, c, child, depth, out[start:start + count], margin)
        for j in range(count):
            n = start + j
            if margin[j] <= reach:
                out[n] = _most_inside_near(X, n, M, c, child, leaf_candidates, A_pad, b_pad, tol, reach, stack)
            else:
                out[n] = _most_inside(X, n, leaf_candidates, out[n], A_pad, b_pad, tol)


@numba.njit(cache=True)
def leaf_domain_rows(h, beta, children, leaf_candidates, V, V_ptr, touched, tol, first_row, n_rows):
    """The rows a state of each leaf's cell is tested against for the domain.

    A leaf with a single candidate tests that region's rows where they are fewer than the
    domain rows it would test otherwise: in its cell, only that region can hold a state of
    the domain.

    A leaf whose closed cell holds a vertex or the centre of one of its candidates (a point of
    the domain, given in ``V``)
    needs only the domain rows on which a candidate has a vertex: a state of the cell outside
    the domain leaves it, on the segment from that vertex, through a point ``p`` of the row
    it first crosses; the region holding ``p`` meets the cell, so it is a candidate, and its
    face on that row holds one of its vertices.  Any other leaf keeps every row.

    Parameters
    ----------
    h : ndarray, shape (n, nx)
    beta : ndarray, shape (n,)
        The inner nodes' unit hyperplanes ``hᵀx ≤ β`` (left) / ``≥`` (right).
    children : ndarray of int64, shape (n, 2)
        ``-1 - j`` is leaf ``j``.
    leaf_candidates : ndarray of int64, shape (n_leaves, c_max)
    V : ndarray, shape (n_vertices, nx)
    V_ptr : ndarray of int64, shape (R + 1,)
        Region ``r``'s vertices are ``V[V_ptr[r]:V_ptr[r + 1]]``; none where they are unknown.
    touched : ndarray of bool, shape (R, m)
        A vertex of region ``r`` lies on domain row ``i`` (every row where its vertices are
        unknown).
    tol : float
        A vertex within ``tol`` of a hyperplane lies on both of its sides.
    first_row, n_rows : ndarray of int64, shape (R,)
        Region ``r``'s rows in the stacked table, after the ``m`` rows of the domain.

    Returns
    -------
    row_ptr : ndarray of int64, shape (n_leaves + 1,)
    rows : ndarray of int64, shape (row_ptr[-1],)
        Leaf ``j`` tests rows ``rows[row_ptr[j]:row_ptr[j + 1]]`` of the stacked table.
    """
    n_leaves, m = leaf_candidates.shape[0], touched.shape[1]
    need = np.zeros((n_leaves, m), dtype=np.bool_)  # a leaf met twice (a dummy root) needs both
    path_node = np.empty(max(h.shape[0], 1), dtype=np.int64)
    path_side = np.empty(max(h.shape[0], 1), dtype=np.int64)
    # depth first: (node code, depth, parent, side taken there); a node's step is written to
    # the path when it is popped, after its sibling's whole subtree, which writes deeper only
    stack = [(0 if h.shape[0] else -1, 0, -1, 0)]
    while len(stack):
        code, depth, parent, side = stack.pop()
        if depth:
            path_node[depth - 1], path_side[depth - 1] = parent, side
        if code >= 0:
            for s in range(2):
                stack.append((children[code, s], depth + 1, code, s))
            continue
        leaf = -1 - code
        r = leaf_candidates[leaf, 0]
        if leaf_candidates.shape[1] == 1 or leaf_candidates[leaf, 1] < 0:
            touches = 0
            for i in range(m):
                touches += touched[r, i]
            if n_rows[r] < touches:  # its own rows win with or without a witness (below)
                need[leaf] = True
                continue
        witness = False
        for j in range(leaf_candidates.shape[1]):
            r = leaf_candidates[leaf, j]
            if r < 0 or witness:
                break
            for v in range(V_ptr[r], V_ptr[r + 1]):
                inside = True
                for e in range(depth):
                    k = path_node[e]
                    s = -beta[k]
                    for a in range(V.shape[1]):
                        s += h[k, a] * V[v, a]
                    if (s > tol) if path_side[e] == 0 else (s < -tol):
                        inside = False
                        break
                if inside:
                    witness = True
                    break
        if not witness:
            need[leaf] = True
            continue
        for j in range(leaf_candidates.shape[1]):
            r = leaf_candidates[leaf, j]
            if r < 0:
                break
            for i in range(m):
                need[leaf, i] |= touched[r, i]
    single = np.full(n_leaves, -1, dtype=np.int64)
    row_ptr = np.zeros(n_leaves + 1, dtype=np.int64)
    for leaf in range(n_leaves):
        count = 0
        for i in range(m):
            count += need[leaf, i]
        r = leaf_candidates[leaf, 0]
        if (leaf_candidates.shape[1] == 1 or leaf_candidates[leaf, 1] < 0) and n_rows[r] < count:
            single[leaf], count = r, n_rows[r]
        row_ptr[leaf + 1] = row_ptr[leaf] + count
    rows = np.empty(row_ptr[-1], dtype=np.int64)
    for leaf in range(n_leaves):
        e = row_ptr[leaf]
        if single[leaf] >= 0:
            for i in range(n_rows[single[leaf]]):
                rows[e + i] = first_row[single[leaf]] + i
            continue
        for i in range(m):
            if need[leaf, i]:
                rows[e] = i
                e += 1
    return row_ptr, rows


@numba.njit(cache=True)
def tree_evaluate(X, M, c, child, depth, leaf_candidates, A_pad, b_pad, tol, reach, D, d, row_ptr, rows,
                  leaf_law, law_ids, gains, offsets, law, u, J, want_u, want_J):
    """Law per state ``law`` (N,), -1 outside the domain (to ``tol``), and ``u``, ``J`` as
    :func:`apply_laws` writes them.  A state of leaf ``j`` is tested against the unit rows
    ``rows[row_ptr[j]:row_ptr[j + 1]]`` of the table ``D x ≤ d`` (the domain's rows, then the
    regions': :func:`leaf_domain_rows`).  Those rows are exact for a state strictly inside
    them; a state within ``tol`` of one of them takes the exact test among the leaf's
    candidates, and a state within ``reach`` of a hyperplane on its path the exact test among
    the candidates of every leaf within ``reach`` (:func:`_most_inside_near`), before any
    domain row: the region that holds it may lie on the other side.

    The leaf decides where its candidates share a law and the state is farther than ``reach``
    from every hyperplane on its path; elsewhere the exact test.  Those states are marked
    ``-2 - leaf`` (``-2 - n_leaves`` near a hyperplane) in a first loop and tested in a
    second: the first stays small enough for the compiler to keep it tight (with the test
    inlined in it, it ran three times slower).
    """
    leaf = np.empty(BLOCK, dtype=np.int64)
    margin = np.empty(BLOCK)
    stack = np.empty(depth + 2, dtype=np.int64)
    near = -2 - leaf_candidates.shape[0]
    for start in range(0, X.shape[0], BLOCK):
        count = min(BLOCK, X.shape[0] - start)
        _descend_block(X, start, count, M, c, child, depth, leaf, margin)
        for j in range(count):
            n = start + j
            if margin[j] <= reach:
                law[n] = near
                continue
            worst = -np.inf
            for e in range(row_ptr[leaf[j]], row_ptr[leaf[j] + 1]):
                i = rows[e]
                s = 0.0
                for k in range(X.shape[1]):
                    s += D[i, k] * X[n, k]
                worst = max(worst, s - d[i])
            if not worst <= tol:
                law[n] = -1
            elif leaf_law[leaf[j]] < 0 or worst > -tol:
                law[n] = -2 - leaf[j]
            else:
                law[n] = leaf_law[leaf[j]]
    for n in range(X.shape[0]):
        if law[n] == near:
            r = _most_inside_near(X, n, M, c, child, leaf_candidates, A_pad, b_pad, tol, reach, stack)
            law[n] = law_ids[r] if r >= 0 else -1
        elif law[n] <= -2:
            r = _most_inside(X, n, leaf_candidates, -2 - law[n], A_pad, b_pad, tol)
            law[n] = law_ids[r] if r >= 0 else -1
    if want_u or want_J:
        apply_laws(X, law, gains, offsets, u, J, want_u, want_J)


@numba.njit(cache=True)
def apply_laws(X, law, gains, offsets, u, J, want_u, want_J):
    """``u[n] = gains[law[n]] x_n + offsets[law[n]]`` and ``J[n] = gains[law[n]]``; NaN where
    ``law[n] < 0``.  Only the outputs asked for (``want_u``, ``want_J``) are written, each in a
    loop of its own (one loop testing both flags per state ran twice as long).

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
    if want_u:
        for n in range(X.shape[0]):
            g = law[n]
            for i in range(nu):
                if g < 0:
                    u[n, i] = np.nan
                else:
                    s = 0.0
                    for k in range(nx):
                        s += gains[g, i, k] * X[n, k]
                    u[n, i] = s + offsets[g, i]
    if want_J:
        for n in range(X.shape[0]):
            g = law[n]
            for i in range(nu):
                for k in range(nx):
                    J[n, i, k] = gains[g, i, k] if g >= 0 else np.nan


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


@numba.njit(cache=True)
def greedy_tree(side, law_ids, max_nodes, max_work):
    """The search tree's greedy build (Tøndel et al. 2003) on the table of region sides.

    Parameters
    ----------
    side : ndarray of int8, shape (H, R)
        ``-1`` region ``r`` entirely in ``h_kᵀx ≤ β_k``, ``+1`` entirely ``≥``, ``0`` cut.
    law_ids : ndarray of int64, shape (R,)
    max_nodes : int
        The build stops, failed, when it needs more inner nodes.
    max_work : int
        ... or when it has read more entries of ``side`` (a deterministic bound on its time).

    Returns
    -------
    node_k : ndarray of int64, shape (n,)
        Each inner node's hyperplane; ``n = -1`` (an empty array, ``ok`` False) on failure.
    children : ndarray of int64, shape (n, 2)
        Left (``≤``) and right child; ``-1 - j`` is leaf ``j``.
    leaves : list of ndarray of int64
        Each leaf's candidate regions, increasing.
    depth : int
    ok : bool

    Notes
    -----
    A node splits on the hyperplane that minimizes its larger child, among those that leave
    neither child with all its candidates (ties to the lowest index); it stays a leaf where its
    candidates share one law or no hyperplane splits them.  A hyperplane that does not split a
    node's candidates does not split any subset of them, so each node hands its children only
    the splitting ones.  Nodes are expanded depth first, left child first.
    """
    R, n_h = side.shape[1], side.shape[0]
    cands = [np.arange(R)]
    usefuls = [np.arange(n_h)]
    depths = [0]
    parents = [-1]
    which = [0]
    node_k = []
    left = []
    right = []
    leaves = [np.arange(0)]
    leaves.pop()
    max_depth, work = 0, 0
    while len(cands):
        cand, useful, depth, parent, w = cands.pop(), usefuls.pop(), depths.pop(), parents.pop(), which.pop()
        max_depth = max(max_depth, depth)
        node, child_useful = -1, useful[:0]
        multi = False
        for j in range(1, len(cand)):
            if law_ids[cand[j]] != law_ids[cand[0]]:
                multi = True
                break
        if multi and len(useful):
            work += len(useful) * len(cand)
            if work > max_work:
                return np.zeros(0, np.int64), np.zeros((0, 2), np.int64), leaves, max_depth, False
            keep = np.empty(len(useful), np.int64)
            nk, best, best_j = 0, len(cand) + 1, -1
            for a in range(len(useful)):
                k = useful[a]
                n_left, n_right = 0, 0
                for r in cand:
                    s = side[k, r]
                    if s <= 0:
                        n_left += 1
                    if s >= 0:
                        n_right += 1
                if n_left < len(cand) and n_right < len(cand):
                    worst = max(n_left, n_right)
                    if worst < best:
                        best, best_j = worst, nk
                    keep[nk] = k
                    nk += 1
            if nk:
                node = keep[best_j]
                child_useful = np.concatenate((keep[:best_j], keep[best_j + 1:nk]))
        if node >= 0 and len(node_k) >= max_nodes:
            return np.zeros(0, np.int64), np.zeros((0, 2), np.int64), leaves, max_depth, False
        if node < 0:
            code = -1 - len(leaves)
            leaves.append(cand)
        else:
            code = len(node_k)
            node_k.append(node)
            left.append(0)
            right.append(0)
            n_l, n_r = 0, 0
            for r in cand:
                n_l += side[node, r] <= 0
                n_r += side[node, r] >= 0
            lc, rc = np.empty(n_l, np.int64), np.empty(n_r, np.int64)
            i_l, i_r = 0, 0
            for r in cand:
                if side[node, r] <= 0:
                    lc[i_l] = r
                    i_l += 1
                if side[node, r] >= 0:
                    rc[i_r] = r
                    i_r += 1
            cands.append(rc)  # the left child is pushed last, so popped first
            cands.append(lc)
            usefuls.append(child_useful)
            usefuls.append(child_useful)
            depths.append(depth + 1)
            depths.append(depth + 1)
            parents.append(code)
            parents.append(code)
            which.append(1)
            which.append(0)
        if parent >= 0:
            if w == 0:
                left[parent] = code
            else:
                right[parent] = code
    n = len(node_k)
    children = np.empty((n, 2), np.int64)
    out_k = np.empty(n, np.int64)
    for i in range(n):
        out_k[i], children[i, 0], children[i, 1] = node_k[i], left[i], right[i]
    return out_k, children, leaves, max_depth, True
