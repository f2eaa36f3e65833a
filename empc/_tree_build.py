"""The search tree's compiled build (numba): the greedy choice of its hyperplanes
(:func:`greedy_tree`) and the rows of the feasible set each of its leaves must test
(:func:`leaf_domain_rows`), for :class:`empc.lookup.TreeLocator`.

These kernels call no compiled code of another module (numba's on-disk cache is invalidated by
changes to a function's own file only); the per-state loops are in :mod:`empc._locate`.
"""

import numba
import numpy as np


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
