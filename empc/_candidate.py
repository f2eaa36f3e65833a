"""The compiled test of candidate active sets of the mpLDP (numba): the kernel, the moves from
each kind of candidate, and the batch loop over candidates.

Part of one call chain of cached kernels (:mod:`empc._jit`): the linear algebra is
:mod:`empc._linalg`'s, the certified feasibility tests are :mod:`empc._feasibility`'s.

For an active set ``A`` of the mpLDP (:mod:`empc._mpldp`) the multipliers and slacks are affine
in ``θ``:

.. math::

    \\lambda_A(θ) = -K_{AA}^{-1} d_A(θ), \\qquad
    \\mu_I(θ) = d_I(θ) - K_{IA} K_{AA}^{-1} d_A(θ),

and ``A`` is optimal exactly on ``{θ : λ_A(θ) ≥ 0, μ_I(θ) ≥ 0}``.  :func:`candidate_rows`
factors ``K_AA`` (Cholesky without pivoting: a pivot below ``_linalg.LICQ_TOL`` means row ``p`` lies in
the span of the earlier ones, and the dependency's coefficients come from the same factor),
then writes the ``m`` rows ``a θ + t ≤ b`` (unit ``a``) of the Chebyshev LP of the set: the λ
row of each active constraint, the μ row of each inactive one.

Each set is tested by certified least-distance problems (:func:`empc._feasibility.feasible`),
shrunk by the thinness bound and relaxed by the feasibility tolerance.  Where neither test is
certain, the candidate's Chebyshev LP (:func:`empc._feasibility.chebyshev_centre`, a primal
active-set method) decides with its multipliers as the Farkas certificate (:func:`_lp_verdict`);
only where that fails too does the caller ask DAQP.
On coupled_masses(N=10) the least-distance tests left 414 of 49,202 candidates uncertain
(near-degenerate sets with a Chebyshev radius within 1e-5 of zero), and the LP decided all
of them: the search then took 36,455 candidates, since a thin set with a point of it adds
only the rows that touch it there (:func:`thin_moves`).

Notes
-----
Arnström & Axehill, CDC 2024 (arXiv 2404.05511), §IV; ParametricDAQP.jl ``isoptimal``.
"""

import numpy as np

from ._feasibility import FEASIBLE, INFEASIBLE, PRIMAL_TOL, chebyshev_centre, farkas, feasible
from ._jit import kernel
from ._linalg import _cholesky_solve, _licq, _qr_solve, same_hyperplane

#: A vertex of a region lies on its facet when the facet's unit row holds there to this
#: (relative): the walk's vertices solve their rows to rounding, and a vertex counted on the
#: facet wrongly only makes the swap filter of :func:`region_swaps` prune less.
FACET_VERTEX_TOL = 1e-7
#: A swap is dropped only where another row's ratio is below its own by this (relative to the
#: ratios' size) at every vertex of the facet (:func:`region_swaps`).
RATIO_MARGIN = 1e-9
#: A row of the set whose coefficients are this small relative to the terms that formed it is
#: constant: ``0 ≤ b``.  With ``|b|`` as small too, the constraint is identically weakly active.
ZERO_TOL = 1e-10
#: Right-hand side written for a row that constrains nothing (DAQP's infinity).
FREE = 1e30

# statuses
OK, DEPENDENT, CONSTANT_INFEASIBLE = 0, 1, 2
# row flags
ROW_LIVE, ROW_CONSTANT, ROW_IDENTICAL = 0, 1, 2


@kernel
def _multiplier_laws(K, M, D, nz, active, C, alpha):
    """The LICQ screen of ``active`` (:func:`empc._linalg._licq`, into ``C`` and ``alpha``)
    and, where it is independent, ``X = K_AA⁻¹ D_A`` (k, nθ + 1): ``λ_A(θ) = -X [θ; 1]``.

    Returns ``(pivot, from_m, X, W, inv2)``: ``pivot ≥ 0`` for a dependent set (``X`` and
    ``W`` then empty); ``W = M_Aᵀ X`` where the factor came from ``M`` (a nearly dependent
    set, ``from_m``), else empty; ``inv2`` as from :func:`empc._linalg._licq`.
    """
    nt = D.shape[1] - 1
    k = active.shape[0]
    pivot, from_m, Q, R, inv2 = _licq(K, M, nz, active, C, alpha)
    if pivot >= 0:
        return pivot, from_m, np.empty((0, nt + 1)), np.empty((0, nt + 1)), inv2
    X = np.empty((k, nt + 1))
    for i in range(k):
        X[i, :] = D[active[i]]
    if from_m:
        W = _qr_solve(Q, R, X)  # X = K_AA⁻¹ D_A, W = M_Aᵀ X
    else:
        _cholesky_solve(C, X)  # X = K_AA⁻¹ D_A by two triangular solves, (k, nθ + 1)
        W = np.zeros((0, nt + 1))
    return pivot, from_m, X, W, inv2


@kernel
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
    pivot, from_m, X, W, inv2 = _multiplier_laws(K, M, D, nz, active, C, alpha)
    if pivot >= 0:
        return DEPENDENT, pivot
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


# verdicts of evaluate_batch
KIND_DEPENDENT, KIND_INFEASIBLE, KIND_THIN, KIND_REGION, KIND_UNCERTAIN = 0, 1, 2, 3, 4
#: Coefficients of a linear dependency below this (relative) are not part of the circuit.
CIRCUIT_TOL = 1e-9
#: A circuit coefficient of the entering row's sign below this (relative) still counts as
#: opposite (:func:`region_swaps`): rounding cannot prune a swap.
SWAP_SIGN_TOL = 1e-7
#: A row touches a thin critical set when its slack at a point of the set is below this (in θ).
THIN_TOUCH = 1e-6


@kernel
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


@kernel
def _multipliers_at(K, M, D, nz, active, V, lam):
    """``λ_A(θ) = -K_AA⁻¹ D_A [θ; 1]`` of the independent set ``active`` at each row of ``V``
    (nv, nθ), into ``lam`` (k, nv): the multipliers whose rows :func:`candidate_rows` writes,
    from the same factor (:func:`_multiplier_laws`).  Returns False where ``active`` is
    dependent."""
    k, nt = active.shape[0], D.shape[1] - 1
    pivot, _, X, _, _ = _multiplier_laws(K, M, D, nz, active, np.zeros((k, k)), np.zeros(k))
    if pivot >= 0:
        return False
    for i in range(k):
        for w in range(V.shape[0]):
            v = X[i, nt]
            for c in range(nt):
                v += X[i, c] * V[w, c]
            lam[i, w] = -v
    return True


@kernel
def _beaten_on_facet(ratio, e, n_rows, on_facet, margin):
    """Whether another of the first ``n_rows`` rows of ``ratio`` (rows, nv) is below row ``e``
    by more than ``margin`` at every vertex ``w`` with ``on_facet[w]``."""
    for f in range(n_rows):
        if f == e:
            continue
        beaten = True
        for w in range(on_facet.shape[0]):
            if on_facet[w] and not ratio[f, w] < ratio[e, w] - margin:
                beaten = False
                break
        if beaten:
            return True
    return False


@kernel
def region_swaps(K, M, D, nz, active, adds, A_lp, b_lp, is_facet, V, out_adds, out_swaps):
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

    With the region's vertices ``V`` (nv, nθ; none: no filter), a swap is dropped where it
    cannot leave anywhere on the facet: where another row ``p`` of the circuit, of the same
    sign, has ``λ_p / |β_p| < λ_q / |β_q|`` at every vertex of the facet (by more than
    :data:`RATIO_MARGIN`), the difference of the two affine ratios is negative on the whole
    facet, so ``q`` is never the first to reach zero there and its swap does not border the
    region.  (Testing where ``q`` itself is smallest, vertex by vertex, would not be exact: it
    can be smallest only inside the facet.)

    Writes the adds whose set is independent to ``out_adds`` and the swaps ``(j, q)`` to
    ``out_swaps`` (shape (≥ n, 2)); returns their numbers.
    """
    nt = A_lp.shape[1] - 1
    k = active.shape[0]
    T = np.empty(k + 1, dtype=np.int64)
    C = np.zeros((k + 1, k + 1))
    alpha = np.zeros(k + 1)
    nv = V.shape[0]
    lam = np.empty((k, nv))
    if nv > 0 and not _multipliers_at(K, M, D, nz, active, V, lam):
        nv = 0
    on_facet = np.empty(nv, dtype=np.bool_)
    leaving = np.empty(k + 1, dtype=np.int64)  # positions in T of the swaps' rows
    ratio = np.empty((k + 1, nv))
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
        n_leaving = 0
        for q in range(pivot + 1):
            bq = 1.0 if q == pivot else -alpha[q]
            # a coefficient of the sign of β_j only by rounding still leaves: SWAP_SIGN_TOL
            if q == pj or abs(bq) <= CIRCUIT_TOL * top:
                continue
            if is_facet[T[q]] and same_hyperplane(A_lp, b_lp, j, T[q], nt):
                out_swaps[n_swaps, 0] = j  # its λ row is the facet's hyperplane: it leaves
                out_swaps[n_swaps, 1] = T[q]
                n_swaps += 1
            elif bq * np.sign(bj) < SWAP_SIGN_TOL * top:
                leaving[n_leaving] = q
                n_leaving += 1
        # the vertices on the facet μ_j = 0, and there λ_q / |β_q| of each row that may leave
        n_on = 0
        for w in range(nv):
            s = b_lp[j]
            for c in range(nt):
                s -= A_lp[j, c] * V[w, c]
            on_facet[w] = abs(s) <= FACET_VERTEX_TOL * max(1.0, abs(b_lp[j]))
            n_on += on_facet[w]
        filtered = n_leaving > 1 and n_on >= nt
        size = 0.0
        if filtered:
            for e in range(n_leaving):
                q = leaving[e]
                bq = 1.0 if q == pivot else -alpha[q]
                row = q if q < pj else q - 1  # its position in A
                for w in range(nv):
                    ratio[e, w] = lam[row, w] / abs(bq)
                    if on_facet[w]:
                        size = max(size, abs(ratio[e, w]))
        margin = RATIO_MARGIN * (1.0 + size)
        for e in range(n_leaving):
            if not (filtered and _beaten_on_facet(ratio, e, n_leaving, on_facet, margin)):
                out_swaps[n_swaps, 0] = j
                out_swaps[n_swaps, 1] = T[leaving[e]]
                n_swaps += 1
    return n_adds, n_swaps


@kernel
def walk_rows(live_A, live_b, chosen, theta_A, theta_b, thetas, region_radius, walk, certified, A_rows, b_rows, ids,
              row_ptr):
    """The rows that the batch walk needs, gathered: of each full-dimensional candidate
    ``chosen[i]`` (kernel rows ``live_A[c]``, ``live_b[c]``; a row with ``b ≥ FREE`` is not
    live), its live rows and then the parameter rows (``theta_A``, ``theta_b``).

    ``certified[i]`` is the smallest slack of those rows at its Chebyshev centre
    ``thetas[c]``, and the candidate is walked (``walk[i]``) where that clears
    ``region_radius`` and it has more rows than parameters.  The walked candidates' rows are
    written in order to ``A_rows`` (≥ len(chosen) × (m + p), nθ), ``b_rows`` and ``ids`` (its
    index: ``j`` for kernel row ``j``, ``m + j`` for parameter row ``j``); ``row_ptr`` (≥ k + 1)
    gets where each starts.  Returns the number ``k`` walked.  (In numpy, the copies of the
    batch's rows, their mask and the slacks cost a tenth of coupled_masses(N=10)'s batches.)
    """
    m = live_b.shape[1]
    p = theta_b.shape[0]
    nt = theta_A.shape[1]
    k = 0
    r = 0
    for i in range(chosen.shape[0]):
        c = chosen[i]
        smallest = np.inf
        start = r
        for j in range(m + p):
            if j < m:
                if live_b[c, j] >= FREE:
                    continue
                s = live_b[c, j]
                for d in range(nt):
                    A_rows[r, d] = live_A[c, j, d]
                    s -= live_A[c, j, d] * thetas[c, d]
                b_rows[r] = live_b[c, j]
            else:
                s = theta_b[j - m]
                for d in range(nt):
                    A_rows[r, d] = theta_A[j - m, d]
                    s -= theta_A[j - m, d] * thetas[c, d]
                b_rows[r] = theta_b[j - m]
            ids[r] = j
            r += 1
            smallest = min(smallest, s)
        certified[i] = smallest
        walk[i] = smallest > region_radius and r - start > nt
        if walk[i]:
            row_ptr[k] = start
            k += 1
        else:
            r = start
    row_ptr[k] = r
    return k


@kernel
def region_moves(K, M, D, nz, flat, ptr, cands, facet_ids, facet_ptr, live_A, live_b, centres, V, v_ptr,
                 out_drops, drop_ptr, out_adds, add_ptr, out_swaps, swap_ptr):
    """The moves of a batch's full-dimensional regions, in one call: region ``i`` is candidate
    ``cands[i]`` (active set ``flat[ptr[c]:ptr[c + 1]]``, kernel rows ``live_A[c]``,
    ``live_b[c]``), with the facet rows ``facet_ids[facet_ptr[i]:facet_ptr[i + 1]]`` (a row
    ``≥ m`` is a parameter row) and the vertices ``centres[i] + V[v_ptr[i]:v_ptr[i + 1]]``.

    Its drops are its λ facets, its adds and swaps those of :func:`region_swaps` from its μ
    facets (none where ``nz`` rows are active: every add would be dependent), each in the
    order of its facet rows.  Writes them to ``out_drops``, ``out_adds`` (≥ the facet rows)
    and ``out_swaps`` (≥ (nz + 1) × the facet rows, 2), region ``i``'s from
    ``drop_ptr[i]``, ``add_ptr[i]`` and ``swap_ptr[i]`` to the next entry (each (n + 1,)).
    A call per region cost 10-20 µs more in Python than the moves themselves.
    """
    m = live_b.shape[1]
    is_active = np.zeros(m, dtype=np.bool_)
    is_facet = np.zeros(m, dtype=np.bool_)
    adds = np.empty(m, dtype=np.int64)
    n_drops = 0
    n_adds = 0
    n_swaps = 0
    for i in range(cands.shape[0]):
        c = cands[i]
        active = flat[ptr[c]:ptr[c + 1]]
        for a in active:
            is_active[a] = True
        n_candidates = 0
        for f in range(facet_ptr[i], facet_ptr[i + 1]):
            row = facet_ids[f]
            if row >= m:
                continue
            if is_active[row]:
                out_drops[n_drops] = row
                n_drops += 1
            else:
                adds[n_candidates] = row
                n_candidates += 1
        for a in active:
            is_active[a] = False
        drop_ptr[i + 1] = n_drops
        if active.shape[0] <= nz:
            for f in range(facet_ptr[i], facet_ptr[i + 1]):
                if facet_ids[f] < m:
                    is_facet[facet_ids[f]] = True
            vertices = V[v_ptr[i]:v_ptr[i + 1]] + centres[i]
            a_i, s_i = region_swaps(K, M, D, nz, active, adds[:n_candidates], live_A[c], live_b[c], is_facet,
                                    vertices, out_adds[n_adds:], out_swaps[n_swaps:])
            n_adds += a_i
            n_swaps += s_i
            for f in range(facet_ptr[i], facet_ptr[i + 1]):
                if facet_ids[f] < m:
                    is_facet[facet_ids[f]] = False
        add_ptr[i + 1] = n_adds
        swap_ptr[i + 1] = n_swaps


@kernel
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


@kernel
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


@kernel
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


@kernel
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
