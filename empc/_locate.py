"""The compiled point location of :mod:`empc.lookup` (numba): the stacked scan, the tree
descent, the cell grids, and the loops that write ``u``, ``∂u/∂x`` and ``V`` per state (the
tree's build is in :mod:`empc._tree_build`).

The kernels here call no compiled code of another module: numba's on-disk cache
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
def _worst_row(A_pad, b_pad, r, X, n, best, tol):
    """Largest violation ``max_i (A[r, i] x - b[r, i])`` of region ``r``'s padded rows at
    ``X[n]``, or ``+inf`` as soon as a row shows that the region cannot be chosen: its worst
    row passes ``best`` or ``tol``.  A most-inside search gives the same answer with it, and
    most candidates stop after a few rows."""
    worst = -np.inf
    for i in range(A_pad.shape[1]):
        s = 0.0
        for k in range(X.shape[1]):
            s += A_pad[r, i, k] * X[n, k]
        worst = max(worst, s - b_pad[r, i])
        if worst > best or worst > tol:
            return np.inf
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
        w = _worst_row(A_pad, b_pad, r, X, n, best, tol)
        if w < best:  # ties keep the lower index
            best, chosen = w, r
    return chosen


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
    for n in range(X.shape[0]):
        out[n] = _scan_one(X, n, lb, ub, A_pad, b_pad, tol)


@numba.njit(cache=True, inline="always")
def _scan_one(X, n, lb, ub, A_pad, b_pad, tol):
    """The region ``X[n]`` is most inside among all whose box holds it (to ``tol``), or -1."""
    best, chosen = np.inf, -1
    for r in range(lb.shape[0]):
        inbox = True
        for k in range(lb.shape[1]):
            if not (X[n, k] >= lb[r, k] - tol and X[n, k] <= ub[r, k] + tol):
                inbox = False
                break
        if inbox:
            w = _worst_row(A_pad, b_pad, r, X, n, best, tol)
            if w < best:  # regions in increasing order: ties keep the lower index
                best, chosen = w, r
    return chosen


@numba.njit(cache=True)
def cell_candidates(lo, step, shape, lb, ub, A_pad, b_pad, margin):
    """The regions that may meet each cell of a uniform grid (Bayat, Johansen & Jalali 2011).

    Region ``r`` is listed in every cell of its box (widened by ``margin``) unless one of its
    rows exceeds ``margin`` on the whole cell: a box lies outside a halfspace when its
    nearest corner does.  So a cell lists every region whose rows hold, to ``margin``, at
    one of its points, in increasing order.

    Parameters
    ----------
    lo, step : ndarray, shape (nx,)
        The grid's lowest corner and cell widths.
    shape : ndarray of int64, shape (nx,)
        Cells per axis, row-major.
    lb, ub : ndarray, shape (R, nx)
        The regions' boxes (``∓inf`` for none).
    A_pad : ndarray, shape (R, m, nx)
    b_pad : ndarray, shape (R, m)
    margin : float

    Returns
    -------
    ptr : ndarray of int64, shape (n_cells + 1,)
    regions : ndarray of int32, shape (ptr[-1],)
        Cell ``j`` lists ``regions[ptr[j]:ptr[j + 1]]``.
    """
    nx = lo.shape[0]
    n_cells = 1
    for k in range(nx):
        n_cells *= shape[k]
    first, last, at = np.empty(nx, np.int64), np.empty(nx, np.int64), np.empty(nx, np.int64)
    centre, half = np.empty(nx), 0.5 * step
    pair_cell = np.empty(1024, np.int64)
    pair_region = np.empty(1024, np.int32)
    count = np.zeros(n_cells + 1, np.int64)
    pairs = 0
    for r in range(lb.shape[0]):
        empty = False
        for k in range(nx):
            a = np.floor((lb[r, k] - margin - lo[k]) / step[k]) if np.isfinite(lb[r, k]) else 0.0
            b = np.floor((ub[r, k] + margin - lo[k]) / step[k]) if np.isfinite(ub[r, k]) else shape[k] - 1.0
            first[k], last[k] = max(0, int(max(a, -1.0))), min(shape[k] - 1, int(min(b, float(shape[k]))))
            if first[k] > last[k]:
                empty = True
            at[k] = first[k]
        while not empty:
            cell = 0
            for k in range(nx):
                centre[k] = lo[k] + (at[k] + 0.5) * step[k]
                cell = cell * shape[k] + at[k]
            meets = True
            for i in range(A_pad.shape[1]):  # min over the box of a_iᵀx - b_i
                s = -b_pad[r, i]
                for k in range(nx):
                    s += A_pad[r, i, k] * centre[k] - abs(A_pad[r, i, k]) * half[k]
                if s > margin:
                    meets = False
                    break
            if meets:
                if pairs == pair_cell.shape[0]:
                    grown_c, grown_r = np.empty(2 * pairs, np.int64), np.empty(2 * pairs, np.int32)
                    grown_c[:pairs], grown_r[:pairs] = pair_cell, pair_region
                    pair_cell, pair_region = grown_c, grown_r
                pair_cell[pairs], pair_region[pairs] = cell, r
                pairs += 1
                count[cell + 1] += 1
            k = nx - 1  # the next cell of the box, last axis fastest
            while k >= 0:
                at[k] += 1
                if at[k] <= last[k]:
                    break
                at[k] = first[k]
                k -= 1
            if k < 0:
                break
    ptr = np.cumsum(count)
    fill = ptr[:-1].copy()
    regions = np.empty(pairs, np.int32)
    for p in range(pairs):  # stable in p: each cell's regions stay increasing
        regions[fill[pair_cell[p]]] = pair_region[p]
        fill[pair_cell[p]] += 1
    return ptr, regions


@numba.njit(cache=True)
def cell_scan_locate(X, lo, inv_step, shape, ptr, cell_regions, lb, ub, A_pad, b_pad, tol, out):
    """:func:`scan_locate` through the lists of a grid's cells (:func:`cell_candidates`):
    the region each state is most inside among those its cell lists, all regions outside
    the grid.  The cell's list holds every region the state may lie in to ``tol`` (at most
    the list's margin), in increasing order, so the answer is the full scan's.

    ``out`` (N,) is written.
    """
    for n in range(X.shape[0]):
        cell = _grid_cell(X, n, lo, inv_step, shape)
        if cell < 0:
            out[n] = _scan_one(X, n, lb, ub, A_pad, b_pad, tol)
            continue
        best, chosen = np.inf, -1
        for e in range(ptr[cell], ptr[cell + 1]):
            r = cell_regions[e]
            w = _worst_row(A_pad, b_pad, r, X, n, best, tol)
            if w < best:  # increasing order: ties keep the lower index
                best, chosen = w, r
        out[n] = chosen


#: States descended together: their paths are independent, so the processor overlaps the
#: latencies of one state's chain of loads with the others' (one at a time, each step waits on
#: the last).
BLOCK = 16


@numba.njit(cache=True, inline="always")
def _descend(X, idx, count, M, c, child, steps, node, margin):
    """Leaves ``node[:count]`` of the states ``X[idx[:count]]``, from the nodes ``node[:count]``
    they start at, and their smallest distances ``margin[:count]`` to a hyperplane on the
    paths taken.

    ``M`` (n + 1, nx), ``c`` (n + 1,) hold the n inner nodes' unit hyperplanes and a last row
    that reads ``+inf``; ``child`` (n + leaves, 2) makes node ``n + j`` leaf ``j``, absorbing.
    Every state takes ``steps`` steps and every leaf reads the last row: no branch depends on
    the state, so none is mispredicted.
    """
    n = M.shape[0] - 1
    for j in range(count):
        margin[j] = np.inf
    for _ in range(steps):
        for j in range(count):
            at = node[j]
            row = min(at, n)
            s = 0.0
            for k in range(X.shape[1]):
                s += M[row, k] * X[idx[j], k]
            v = s - c[row]
            margin[j] = min(margin[j], abs(v))
            node[j] = child[at, 1 if v > 0 else 0]
    for j in range(count):
        node[j] -= n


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
                w = _worst_row(A_pad, b_pad, r, X, n, best, tol)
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

    ``M``, ``c``, ``child`` as :func:`_descend` takes them, ``depth`` the steps taken.
    """
    idx = np.empty(BLOCK, dtype=np.int64)
    leaf = np.empty(BLOCK, dtype=np.int64)
    margin = np.empty(BLOCK)
    stack = np.empty(depth + 2, dtype=np.int64)
    for start in range(0, X.shape[0], BLOCK):
        count = min(BLOCK, X.shape[0] - start)
        for j in range(count):
            idx[j], leaf[j] = start + j, 0
        _descend(X, idx, count, M, c, child, depth, leaf, margin)
        for j in range(count):
            n = start + j
            if margin[j] <= reach:
                out[n] = _most_inside_near(X, n, M, c, child, leaf_candidates, A_pad, b_pad, tol, reach, stack)
            else:
                out[n] = _most_inside(X, n, leaf_candidates, leaf[j], A_pad, b_pad, tol)


@numba.njit(cache=True, inline="always")
def _grid_cell(X, n, lo, inv_step, shape):
    """The cell of the grid that holds ``X[n]`` (row-major index), or -1 outside the grid."""
    cell = 0
    for k in range(X.shape[1]):
        t = (X[n, k] - lo[k]) * inv_step[k]
        if not (t >= 0.0 and t < shape[k]):  # NaN too
            return -1
        cell = cell * shape[k] + int(t)
    return cell


@numba.njit(cache=True, inline="always")
def _rows_worst(D, d, rows, first, last, X, n):
    """Largest ``D[i] x - d[i]`` over ``i`` in ``rows[first:last]`` at ``X[n]`` (-inf for none)."""
    worst = -np.inf
    for e in range(first, last):
        i = rows[e]
        s = 0.0
        for k in range(X.shape[1]):
            s += D[i, k] * X[n, k]
        worst = max(worst, s - d[i])
    return worst


@numba.njit(cache=True)
def tree_evaluate(X, M, c, child, depth, leaf_candidates, A_pad, b_pad, tol, reach, D, d, row_ptr, rows,
                  leaf_law, law_ids, gains, offsets, grid_lo, grid_inv_step, grid_shape, cell_law, cell_node,
                  cell_depth, cell_row_ptr, cell_rows, law, u, J, want_u, want_J):
    """Law per state ``law`` (N,), -1 outside the domain (to ``tol``), and ``u``, ``J`` as
    :func:`apply_laws` writes them.

    A state in a cell of the grid (:func:`law_grid`) that lies outside the domain is outside;
    one in a cell that decides a law has that law, once it passes the domain's rows that cross
    the cell, ``cell_rows[cell_row_ptr[cell]:cell_row_ptr[cell + 1]]``.  Any other state
    descends the tree, from the node ``cell_node`` at depth ``cell_depth`` its cell gives
    (from the root outside the grid).  A state of leaf ``j`` is then tested against the
    cell's crossing rows, or outside the grid against the unit rows
    ``rows[row_ptr[j]:row_ptr[j + 1]]`` of the table ``D x ≤ d`` (the domain's rows, then the
    regions': :func:`empc._tree_build.leaf_domain_rows`).  Those rows are exact for a state strictly inside
    them; a state within ``tol`` of one of them takes the exact test among the leaf's
    candidates, and a state within ``reach`` of a hyperplane on its path the exact test among
    the candidates of every leaf within ``reach`` (:func:`_most_inside_near`), before any
    domain row: the region that holds it may lie on the other side.

    The leaf decides where its candidates share a law and the state is farther than ``reach``
    from every hyperplane on its path; elsewhere the exact test.  Those states are marked
    ``-2 - leaf`` (``-2 - n_leaves`` near a hyperplane, or near a row of a cell that decides)
    in a first loop and tested in a second: the first stays small enough for the compiler to
    keep it tight (with the test inlined in it, it ran three times slower).  A grid with no
    cells (``grid_shape`` zeros) sends every state down from the root.
    """
    idx = np.empty(BLOCK, dtype=np.int64)
    leaf = np.empty(BLOCK, dtype=np.int64)
    cells = np.empty(BLOCK, dtype=np.int64)
    margin = np.empty(BLOCK)
    stack = np.empty(depth + 2, dtype=np.int64)
    near = -2 - leaf_candidates.shape[0]
    for start in range(0, X.shape[0], BLOCK):
        count = min(BLOCK, X.shape[0] - start)
        todo, shallowest = 0, depth
        for j in range(count):
            n = start + j
            cell = _grid_cell(X, n, grid_lo, grid_inv_step, grid_shape)
            if cell < 0:
                idx[todo], leaf[todo], cells[todo] = n, 0, -1
                shallowest = 0
                todo += 1
                continue
            known = cell_law[cell]
            if known >= -1:  # a law, or -1: the cell lies outside the domain
                worst = _rows_worst(D, d, cell_rows, cell_row_ptr[cell], cell_row_ptr[cell + 1], X, n)
                if known < 0 or not worst <= tol:
                    law[n] = -1
                elif worst > -tol:
                    law[n] = near
                else:
                    law[n] = known
                continue
            idx[todo], leaf[todo], cells[todo] = n, cell_node[cell], cell
            shallowest = min(shallowest, cell_depth[cell])
            todo += 1
        _descend(X, idx, todo, M, c, child, depth - shallowest, leaf, margin)
        for j in range(todo):
            n = idx[j]
            if margin[j] <= reach:
                law[n] = near
                continue
            if cells[j] >= 0:
                worst = _rows_worst(D, d, cell_rows, cell_row_ptr[cells[j]], cell_row_ptr[cells[j] + 1], X, n)
            else:
                worst = _rows_worst(D, d, rows, row_ptr[leaf[j]], row_ptr[leaf[j] + 1], X, n)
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


@numba.njit(cache=True, inline="always")
def _box_excess(a, beta, sign, centre, half):
    """``max over the box (centre ± half) of sign (aᵀx - β)``."""
    s = -sign * beta
    for k in range(centre.shape[0]):
        s += sign * a[k] * centre[k] + abs(a[k]) * half[k]
    return s


@numba.njit(cache=True)
def _box_law(M, c, child, leaf_law, leaf_candidates, A_pad, b_pad, law_ids, centre, half, margin, max_leaves,
             stack):
    """``(law, node, depth)`` of the box ``centre ± half`` in the tree: the law of every state
    of the box that lies in the domain (-2 where that is not proven), and the deepest node
    whose cell holds the whole box, at ``depth``.

    The box is sent down both sides of each hyperplane within ``margin`` of it: the law is
    proven when every leaf it reaches (at most ``max_leaves``) has one law, the same, or it
    reaches one leaf only and lies inside one of its candidates by more than ``margin``.
    ``stack`` (≥ tree depth + 2,) is scratch.
    """
    n_inner = M.shape[0] - 1
    node, depth = 0, 0
    while node < n_inner:  # the common path
        if _box_excess(M[node], c[node], -1.0, centre, half) < -margin:
            node = child[node, 1]
        elif _box_excess(M[node], c[node], 1.0, centre, half) < -margin:
            node = child[node, 0]
        else:
            break
        depth += 1
    if node >= n_inner:
        j = node - n_inner
        if leaf_law[j] >= 0:
            return leaf_law[j], node, depth
        for e in range(leaf_candidates.shape[1]):
            r = leaf_candidates[j, e]
            if r < 0:
                break
            inside = True
            for i in range(A_pad.shape[1]):
                if _box_excess(A_pad[r, i], b_pad[r, i], 1.0, centre, half) > -margin:
                    inside = False
                    break
            if inside:
                return law_ids[r], node, depth
        return -2, node, depth
    found, reached = -2, 0
    stack[0] = node
    top = 1
    while top > 0:
        top -= 1
        at = stack[top]
        if at >= n_inner:
            j = at - n_inner
            reached += 1
            if leaf_law[j] < 0 or (found >= 0 and leaf_law[j] != found) or reached > max_leaves:
                return -2, node, depth
            found = leaf_law[j]
            continue
        if _box_excess(M[at], c[at], 1.0, centre, half) > -margin:
            stack[top] = child[at, 1]
            top += 1
        if _box_excess(M[at], c[at], -1.0, centre, half) > -margin:
            stack[top] = child[at, 0]
            top += 1
    return found, node, depth


@numba.njit(cache=True)
def law_grid(lo, step, shape, M, c, child, tree_depth, D, d, leaf_law, leaf_candidates, A_pad, b_pad, law_ids,
             margin, max_leaves, cell_law, cell_node, cell_depth, cell_row_ptr):
    """The cells of a uniform grid over the box from ``lo`` (Bayat, Johansen & Jalali 2011),
    each with what every state in it shares, proven on the box (a box lies in a halfspace
    when its farthest corner does, :func:`_box_excess`).

    - The domain's rows that cross the box (within ``margin``): the others hold, by more
      than ``margin``, on all of it.  ``cell_law = -1``: a row holds nowhere on the box, by
      more than ``margin``: the cell lies outside the domain.
    - ``cell_law ≥ 0``: the law of every state of the cell that lies in the domain
      (:func:`_box_law`); ``-2`` where it is not proven.
    - ``cell_node``, ``cell_depth``: the deepest node whose cell holds the box, by more
      than ``margin`` on each hyperplane of its path, and its depth.  Every state of the
      cell passes those hyperplanes the same way, farther than the lookup's ``reach ≤
      margin``: its descent starts there.

    A state of a cell that decides is inside its region by more than the lookup's ``tol ≤
    margin`` unless it is that near a crossing row (then the lookup takes the exact test), so
    the tree's exact path would give it the same law.

    Parameters
    ----------
    lo, step : ndarray, shape (nx,)
        The grid's lowest corner and cell widths.
    shape : ndarray of int64, shape (nx,)
        Cells per axis; cell ``(i_0, …)`` has row-major index ``(i_0 shape_1 + i_1) …``.
    M, c, child
        The tree as :func:`_descend` takes it, of depth ``tree_depth``.
    D : ndarray, shape (m, nx)
    d : ndarray, shape (m,)
        The domain's unit rows.
    leaf_law, leaf_candidates, A_pad, b_pad, law_ids
        As :func:`tree_evaluate` takes them.
    margin : float
    max_leaves : int
        Leaves a box straddling hyperplanes may reach for its law to be proven.
    cell_law, cell_node, cell_depth : ndarray of int32, shape (n_cells,)
    cell_row_ptr : ndarray of int32, shape (n_cells + 1,)
        Written.

    Returns
    -------
    cell_rows : ndarray of int32, shape (cell_row_ptr[-1],)
        The rows of ``D`` that cross each cell.
    """
    nx = lo.shape[0]
    centre, half = np.empty(nx), 0.5 * step
    stack = np.empty(tree_depth + 2, dtype=np.int64)
    cell_rows = np.empty(max(16, cell_law.shape[0]), dtype=np.int32)
    cell_row_ptr[0] = 0
    for cell in range(cell_law.shape[0]):
        rest = cell
        for k in range(nx - 1, -1, -1):
            centre[k] = lo[k] + (rest % shape[k] + 0.5) * step[k]
            rest //= shape[k]
        e, outside = cell_row_ptr[cell], False
        for i in range(D.shape[0]):
            if _box_excess(D[i], d[i], 1.0, centre, half) <= -margin:
                continue  # the row holds on the whole box
            if _box_excess(D[i], d[i], -1.0, centre, half) < -margin:
                outside = True  # it holds nowhere on the box
                break
            if e == cell_rows.shape[0]:
                grown = np.empty(2 * e, dtype=np.int32)
                grown[:e] = cell_rows
                cell_rows = grown
            cell_rows[e] = i
            e += 1
        if outside:
            e = cell_row_ptr[cell]
            cell_law[cell], cell_node[cell], cell_depth[cell] = -1, 0, 0
        else:
            cell_law[cell], cell_node[cell], cell_depth[cell] = _box_law(
                M, c, child, leaf_law, leaf_candidates, A_pad, b_pad, law_ids, centre, half, margin, max_leaves,
                stack)
        cell_row_ptr[cell + 1] = e
    return cell_rows[:cell_row_ptr[-1]]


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
