"""Array-level kernels on H-representations ``{x : A x ≤ b}``: the geometry under :class:`~empc.Polytope`.

Every function here takes and returns plain arrays, so that the enumerators, the point locators
and :mod:`learn` share one copy of each primitive with :class:`~empc.Polytope`: the exact
rescaling of rows of extreme magnitude, the Chebyshev ball of a set and of a facet piece,
redundancy removal, Fourier–Motzkin elimination, vertex enumeration and the grouping of rows
equal to a quantum.  Qhull is reached through :mod:`empc._qhull` and cddlib through
:mod:`empc._cdd`.

The kernels trust their rows to be of moderate magnitude, as the enumerators' are (unit
normals); the public boundary (:class:`~empc.Polytope`, :mod:`empc.geometry`) passes its
rows through :func:`balanced` first: the squares of entries above about 1.3e154 overflow a
norm, those below about 1e-154 underflow, and LP solvers work to absolute tolerances.
"""

import numba
import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph

from . import _cdd, _daqp, _qhull
from .exceptions import InfeasibleError, SolverError
from .solvers import LPStatus, solve_lp

__all__ = ["DEFAULT_TOL", "balanced", "chebyshev_ball", "eliminate", "facet_ball", "fourier_motzkin", "hull_rows",
           "minimal_rows", "plane_table", "quantize", "quantized_unique", "row_hashes", "unit_rows", "vertices"]

#: Default tolerance, in units of distance (rows are normalized before it is applied).
DEFAULT_TOL = 1e-9
#: Entries of the point-facet distance matrix formed at once in the dual-hull test (32 MiB).
_DISTANCE_CHUNK = 2**22
#: :func:`balanced` rescales the rows whose largest entry lies outside ``[1/BALANCE, BALANCE]``.
BALANCE = 2.0**20
#: Largest Chebyshev radius the LP looks for; a larger one is reported as ``inf``.
_BIG_RADIUS = 1e9


def balanced(A, b):
    """``(A, b)`` with each row whose largest entry lies outside ``[2⁻²⁰, 2²⁰]`` scaled into ``[0.5, 1)``.

    The scale is a power of two, so the set ``{A x ≤ b}`` is unchanged bit for bit.  For the
    LPs and Qhull calls on a user's polytope: the LP solvers work to absolute tolerances, and
    without this cddlib took the rows of a box scaled by 1e-100 for no constraint, while a box
    scaled by 1e10 passed the optimality certificate with its maximizer as minimizer.  A tiny
    row whose right-hand side leaves the float range when scaled holds for every finite point
    (it becomes ``0·x ≤ 1``) or for none (``0·x ≤ -1``).  Inputs without such rows are returned
    as they are (the same arrays).

    Not for the enumerators' rows: a row of rounding noise (``≈ 1e-16·x ≤ ≈ 0``) would become a
    real cut.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)

    Returns
    -------
    A, b : ndarray, shapes (m, n) and (m,)
    """
    big = np.abs(A).max(axis=1, initial=0.0)
    off = (big > BALANCE) | ((big > 0) & (big < 1 / BALANCE))
    if not off.any():
        return A, b
    _, exponent = np.frexp(big[off])
    A, b = np.array(A, dtype=float), np.array(b, dtype=float)
    A[off] = np.ldexp(A[off], -exponent[:, None])
    with np.errstate(over="ignore"):
        b[off] = np.ldexp(b[off], -exponent)
    beyond = np.isinf(b)
    A[beyond] = 0.0
    b[beyond] = np.sign(b[beyond])
    return A, b


def unit_rows(A, b):
    """The rows of ``{A x ≤ b}`` scaled to unit normals, zero rows kept as zero.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
        Finite, of any magnitude (rows are :func:`balanced` first, so no norm overflows).

    Returns
    -------
    A_unit : ndarray, shape (m, n)
    b_unit : ndarray, shape (m,)
    nonzero : ndarray of bool, shape (m,)
        Rows with a nonzero normal.
    """
    A, b = balanced(A, b)
    norms = np.linalg.norm(A, axis=1)
    safe = np.where(norms > 0, norms, 1.0)
    return A / safe[:, None], b / safe, norms > 0


def quantize(rows, quantum):
    """Each entry of ``rows`` rounded to the nearest multiple of ``quantum``, in units of ``quantum``.

    Parameters
    ----------
    rows : ndarray, shape (m, d)
    quantum : float

    Returns
    -------
    ndarray of float, shape (m, d)
        Integer-valued keys.  They stay floats, so no entry overflows an integer type, and
        ``-0`` is the same key as ``+0`` (also in :meth:`numpy.ndarray.tobytes`).
    """
    return np.round(np.asarray(rows, dtype=float) / quantum) + 0.0  # + 0.0 turns -0.0 into 0.0


#: Odd 64-bit multipliers of :func:`row_hashes`, one a column (fixed: hashes are reproducible).
_HASH_MULTIPLIERS = np.random.default_rng(0x5EED).integers(0, 2**63, size=64, dtype=np.uint64) * np.uint64(2) + 1


def row_hashes(keys):
    """A 64-bit hash of each row of ``keys`` (m, d), integer-valued floats (:func:`quantize`).

    The hash is linear in the keys modulo 2⁶⁴: the hash of ``-k`` is ``-h(k)``.  Equal rows
    have equal hashes; a caller that needs equality checks the rows of equal hashes.  Returns
    None where an entry's size reaches 2⁶² (or an entry is NaN) or there are more than 64
    columns.
    """
    m, d = keys.shape
    if d > len(_HASH_MULTIPLIERS):
        return None
    hashes, exact = _hashes(np.ascontiguousarray(keys, dtype=float), _HASH_MULTIPLIERS[:d])
    return hashes if exact else None


@numba.njit(cache=True)
def _hashes(keys, multipliers):
    """:func:`row_hashes` in one pass, with no temporary arrays (0.5 ms against numpy's 4.9 ms
    on 122,086 rows of 5); False where an entry reaches 2⁶² in size or is NaN."""
    m, d = keys.shape
    out = np.empty(m, dtype=np.uint64)
    for i in range(m):
        h = np.uint64(0)
        for c in range(d):
            k = keys[i, c]
            if not abs(k) < 2.0**62:  # also NaN
                return out, False
            h += np.uint64(np.int64(k)) * multipliers[c]  # two's complement: wraps modulo 2⁶⁴
        out[i] = h
    return out, True


#: Fibonacci hashing's multiplier, 2⁶⁴ over the golden ratio: the slot of a hash is the top
#: bits of their product (Knuth, *TAOCP* vol. 3, §6.4).
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@numba.njit(cache=True)
def plane_table(keys, hashes):
    """Distinct rows of ``keys`` (m, d) and their mirrors through a hash table of ``hashes`` (m,).

    Returns ``first`` (m,), true on the first row of each distinct key; ``mirrored`` (m,),
    true on such a row whose negation ``0 - key`` is a row too; and whether every match of
    two hashes was a match of the keys (False: two keys share a hash, and the caller must
    sort instead).  Linear probing in a table of at least ``2m`` slots.
    """
    m, d = keys.shape
    bits = 1
    while (1 << bits) < 2 * m:
        bits += 1
    shift = np.uint64(64 - bits)
    mask = (1 << bits) - 1
    table = np.full(1 << bits, -1, dtype=np.int64)
    first = np.zeros(m, dtype=np.bool_)
    mirrored = np.zeros(m, dtype=np.bool_)
    for i in range(m):
        h = hashes[i]
        slot = np.int64((h * _GOLDEN) >> shift)
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = i
                first[i] = True
                break
            if hashes[j] == h:
                for c in range(d):
                    if keys[i, c] != keys[j, c]:
                        return first, mirrored, False
                break
            slot = (slot + 1) & mask
    for i in range(m):
        if not first[i]:
            continue
        h = np.uint64(0) - hashes[i]  # the hash is linear: the negated key's hash
        slot = np.int64((h * _GOLDEN) >> shift)
        while table[slot] >= 0:
            j = table[slot]
            if hashes[j] == h:
                for c in range(d):
                    if keys[j, c] != 0.0 - keys[i, c]:
                        return first, mirrored, False
                mirrored[i] = True
                break
            slot = (slot + 1) & mask
    return first, mirrored, True


def quantized_unique(rows, quantum, prefer=None):
    """Group the rows of ``rows`` that round to the same multiples of ``quantum``.

    Parameters
    ----------
    rows : ndarray, shape (m, d)
        Finite, with ``|rows| / quantum`` within the float range.
    quantum : float
        The bin width, in the units of ``rows``: each entry is rounded to the nearest multiple.
    prefer : ndarray, shape (m,), optional
        The representative of a group is its row with the smallest ``prefer`` (ties to the
        lowest index), e.g. the tightest right-hand side; by default its lowest index.

    Returns
    -------
    first : ndarray of int, shape (k,)
        The representative of each group, groups in the lexicographic order of their rounded
        rows (that of :func:`numpy.unique`, whose ``return_index`` this is without ``prefer``).
    inverse : ndarray of int, shape (m,)
        The group of each row.

    Notes
    -----
    Rows in one bin differ by less than ``quantum`` in every entry.  The converse fails: two
    rows closer than that, on either side of a bin boundary, fall into different groups.  Each
    caller documents its quantum and what such a split costs it.  The keys are those of
    :func:`quantize`.
    """
    keys = quantize(rows, quantum)
    keys = keys.reshape(len(keys), -1)
    # lexicographic and stable: in each group the preferred row, else the lowest index, is first
    order = np.lexsort(keys.T[::-1] if prefer is None else (prefer, *keys.T[::-1]))
    sorted_keys = keys[order]
    starts = np.ones(len(order), dtype=bool)
    starts[1:] = np.any(sorted_keys[1:] != sorted_keys[:-1], axis=1)
    inverse = np.empty(len(order), dtype=np.int64)
    inverse[order] = np.cumsum(starts) - 1
    return order[starts], inverse


def chebyshev_ball(A, b):
    """Chebyshev centre and radius of ``{A x ≤ b}``.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)

    Returns
    -------
    center : ndarray, shape (n,), or None
        ``None`` when the set is empty, or when the LP reports it unbounded.
    radius : float
        ``-inf`` when the set is empty; ``inf`` when the inscribed radius exceeds 1e9.

    Notes
    -----
    One LP: ``max r  s.t.  aᵢᵀc + r‖aᵢ‖ ≤ bᵢ`` (Boyd & Vandenberghe, *Convex Optimization*,
    §8.5.1).
    """
    m, n = A.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    # r ≥ -1 keeps the LP bounded below for empty-interior sets so the sign of r decides
    # emptiness; r ≤ big keeps it bounded for unbounded sets.
    A_lp = np.zeros((m + 2, n + 1))
    A_lp[:m, :n] = A
    A_lp[:m, n] = np.linalg.norm(A, axis=1)
    A_lp[m, n], A_lp[m + 1, n] = -1.0, 1.0
    b_lp = np.empty(m + 2)
    b_lp[:m] = b
    b_lp[m:] = 1.0, _BIG_RADIUS
    res = solve_lp(c, A_lp, b_lp)
    if res.status is LPStatus.INFEASIBLE:
        return None, -np.inf
    if res.status is LPStatus.UNBOUNDED:
        return None, np.inf
    r = -res.fun
    if r < 0:
        return None, -np.inf
    if r >= _BIG_RADIUS * (1 - 1e-9):
        return res.x[:n], np.inf
    return res.x[:n], r


def facet_ball(A, b, a, beta, origin=None, tol=0.0):
    """Chebyshev centre and radius of the facet piece ``{A x ≤ b, aᵀx = β}``, within its hyperplane.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
        The rows that bound the piece (not the facet's own row).
    a : ndarray, shape (n,)
        Normal of the hyperplane, nonzero (any length).
    beta : float
    origin : ndarray, shape (n,), optional
        A point near the piece: its projection onto the hyperplane is the origin of the
        hyperplane's coordinates, which keeps the LP's numbers small.  By default, the point of
        the hyperplane nearest to ``0``.
    tol : float
        Only for ``n = 1``, where the piece is a point: it is kept when every row holds to
        within ``tol`` in distance.

    Returns
    -------
    center : ndarray, shape (n,), or None
        ``None`` when the piece is empty.
    radius : float
        The largest ball of the hyperplane around ``center`` inside the piece: ``-inf`` when
        empty, ``inf`` when unbounded (and for ``n = 1``).

    Notes
    -----
    Solved in coordinates of the hyperplane, ``x = x₀ + N y`` with ``N`` an orthonormal basis of
    its tangent space: the Chebyshev LP of ``{A N y ≤ b - A x₀}``, with inequalities only.  The
    row norms ``‖Nᵀaᵢ‖`` are those of the rows projected onto the hyperplane.  An equality row
    ``aᵀx = β`` in the LP instead made cddlib miss the optimality certificate (so HiGHS, 15×
    slower, decided), as seen in the geometric walk.
    """
    a = np.asarray(a, dtype=float)
    norm = np.linalg.norm(a)
    a, beta = a / norm, beta / norm
    x0 = beta * a if origin is None else origin - (a @ origin - beta) * a
    if len(a) == 1:  # the piece is the point x0
        inside = np.all(A @ x0 - b <= tol * np.linalg.norm(A, axis=1))
        return (x0, np.inf) if inside else (None, -np.inf)
    N = scipy.linalg.null_space(a[None, :])
    y, r = chebyshev_ball(A @ N, b - A @ x0)
    if y is None:
        return None, -np.inf
    return x0 + N @ y, r


def twin_groups(R, tol):
    """Labels (k,) of the rows of ``R`` (k, n): rows chained by distances up to ``tol``
    (Euclidean) share one, every other row has its own."""
    i, j = _close_pairs(R, tol)
    graph = scipy.sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(len(R), len(R)))
    return scipy.sparse.csgraph.connected_components(graph, directed=False)[1]


def _close_pairs(R, tol):
    """The pairs ``(i, j)`` of rows of ``R`` (k, n) within ``tol`` (Euclidean) of each other,
    as two index arrays.

    The rows are sorted by their projection on a fixed unit direction, which moves two rows
    apart by no more than their distance: only rows that close in that order are compared,
    offset by offset, until no pair at an offset is close enough.
    """
    k, n = R.shape
    w = np.cos(np.arange(1.0, n + 1.0))
    p = R @ (w / np.linalg.norm(w))
    order = np.argsort(p, kind="stable")
    R, p = R[order], p[order]
    firsts, seconds = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    for d in range(1, k):
        pairs = np.flatnonzero(p[d:] - p[:-d] <= tol)
        if not len(pairs):
            break
        close = pairs[np.linalg.norm(R[pairs + d] - R[pairs], axis=1) <= tol]
        firsts.append(order[close])
        seconds.append(order[close + d])
    return np.concatenate(firsts), np.concatenate(seconds)


def minimal_rows(A, b, tol=DEFAULT_TOL, ball=None, with_vertices=False, facets=None, groups=None, executor=None):
    """Indices of the irredundant rows of ``{A x ≤ b}``.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    tol : float
        Row ``i`` is redundant when ``max aᵢᵀx`` over the remaining rows is at most
        ``bᵢ + tol‖aᵢ‖``.  Qhull (stage 2 below) decides rows to about machine precision,
        and ray shooting certifies facets however little they cut, so both are used only
        for ``tol`` up to the default; a larger ``tol`` tests every row with an LP.
    ball : tuple (center, radius), optional
        The Chebyshev ball, when the caller already has it.
    with_vertices : bool
        Also return the vertices and which kept row each lies on (the set must be bounded).
    facets : ndarray of bool, shape (m,), optional
        Rows the caller knows to be facets: where Qhull does not decide (stage 2), stage 3
        tests only the other rows.
    groups : ndarray of int, shape (m,), optional
        With ``facets``: labels of the rows to test in one sequence, such as near twins
        (:func:`twin_groups`), which can be redundant through each other.  Where Qhull does
        not decide, stage 3 then tests each group against all rows but those it dropped and
        takes the verdicts in as one sequence of LPs would, testing again a row whose proof
        used a row another group dropped: any labels give the rows of such a sequence, good
        ones with few rows tested again.
    executor : concurrent.futures.Executor, optional
        With ``groups``: the groups' LPs run there, begun before Qhull, whose answer is
        taken where it decides (the same rows as without an executor).

    Returns
    -------
    keep : ndarray of int, shape (k,)
        Sorted row indices; of duplicated rows only the first tightest is kept.
    V : ndarray, shape (nv, n)
        Only with ``with_vertices``: the vertices (a vertex where more than ``n`` facets meet
        may be listed more than once).
    incidence : ndarray of bool, shape (k, nv)
        Only with ``with_vertices``: ``incidence[f, v]`` when vertex ``v`` lies on row ``keep[f]``.

    Raises
    ------
    InfeasibleError
        If the set is empty.
    SolverError
        If an LP of stage 3 cannot be decided.

    Notes
    -----
    Stages, cheapest first: (1) zero rows and duplicates (after scaling to unit normals, equal
    to ``1e-11``: :func:`quantized_unique`) are dropped; (2) for ``tol`` up to the default,
    with an interior point, Qhull's convex hull of the dual points ``aᵢ / (bᵢ - aᵢᵀc)`` (Barber,
    Dobkin & Huhdanpaa 1996) decides every row whose dual point is clearly a hull vertex (a
    facet) or clearly inside (redundant); where Qhull is not used (n = 1, or it failed), rays
    shot from the Chebyshev center along each row's normal certify the rows whose hyperplane
    they hit first; (3) each row left undecided (e.g. a dual point within rounding of the
    hull's boundary) is tested with one LP, removing redundant rows as they are found
    (removing a redundant row does not change the set, so later tests may use the smaller
    system): DAQP's where it proves its verdict (:func:`_facet_by_daqp`), else cddlib's.  On
    the 1,086 rows of the 6-D feasible set of random_mpc(0, nx=6, N=3), where Qhull fails,
    that took 0.73 s against 3.08 s with cddlib alone.  See Fukuda, *Polyhedral
    computation*, §7 (redundancy removal).
    """
    n = A.shape[1]
    norms = np.linalg.norm(A, axis=1)
    nonzero = norms > 1e-14
    if np.any(b[~nonzero] < -tol):
        raise InfeasibleError("the polytope is empty (a zero row has negative right-hand side)")
    idx = np.flatnonzero(nonzero)
    if len(idx) == 0:
        return (idx, np.zeros((0, n)), np.zeros((0, 0), dtype=bool)) if with_vertices else idx
    An = A[idx] / norms[idx, None]
    bn = b[idx] / norms[idx]
    # (1) duplicates: same direction to 1e-11 (a split bin keeps both rows, one of them
    # redundant, which stage 2 or 3 removes), keep the smallest b
    first, _ = quantized_unique(An, 1e-11, prefer=bn)
    An, bn, idx = An[first], bn[first], idx[first]
    known = None if facets is None else np.asarray(facets, dtype=bool)[idx]

    center, radius = chebyshev_ball(An, bn) if ball is None else ball
    if center is None:
        raise InfeasibleError("the polytope is empty")
    exact = tol <= DEFAULT_TOL
    tries_hull = exact and n >= 2 and tol < radius < np.inf
    grouped = box = None
    if known is not None and groups is not None:  # the LPs if Qhull does not decide, begun
        box = _lp_box(An, bn) if np.any(~known) and np.isfinite(radius) else None
        grouped = _GroupedVerdicts(An, bn, ~known, np.asarray(groups)[idx], center, tol, box, executor)
    # (2) rows decided without an LP: ``alive`` may still be a facet, ``facet`` surely is
    hull = _dual_hull(An, bn, center) if tries_hull else None
    # Qhull, where it decides, decides all rows
    if hull is None and grouped is not None:
        alive, facet, undecided = grouped.result(), known, np.zeros(len(idx), dtype=bool)
    elif hull is None and known is not None:
        alive, facet, undecided = np.ones(len(idx), dtype=bool), known, ~known
    elif hull is not None:
        if grouped is not None:
            grouped.cancel()
        facet, undecided, V, incidence = hull
        alive = facet | undecided
    else:
        alive = np.ones(len(idx), dtype=bool)
        facet = _first_hits(An, bn, center) if exact and radius > tol and len(idx) > 1 else ~alive
        undecided = ~facet
    # (3) one LP per undecided row, on the rows still alive: DAQP's where it certifies its
    # verdict, cddlib's otherwise
    if box is None and np.any(undecided) and np.isfinite(radius):
        box = _lp_box(An, bn)
    rows = np.flatnonzero(undecided)
    alive[rows] = redundancy_verdicts(An, bn, alive, rows, center, tol, box)[0]
    order = np.argsort(idx[alive])
    keep = idx[alive][order]
    if not with_vertices:
        return keep
    if hull is None or np.any(alive & ~facet):
        # Qhull's incidence does not cover rows it found coplanar: recompute from the facets
        V = vertices(An[alive], bn[alive], center)
        scale = max(1.0, np.abs(V).max()) if len(V) else 1.0
        incidence = np.abs(An[alive] @ V.T - bn[alive, None]) <= 1e-9 * scale
    else:
        incidence = incidence[alive]
    return keep, V, incidence[order]


def redundancy_verdicts(An, bn, alive, rows, center, tol, box):
    """Stage 3 of :func:`minimal_rows`: whether each row ``rows[k]`` of ``{An x ≤ bn}`` (unit
    rows; those with ``alive`` false left out) is a facet, in order, each found redundant left
    out of the later LPs; DAQP's LP where it proves its verdict inside ``box`` (:func:`_lp_box`,
    or None), else cddlib's certified one (:func:`empc.solvers.solve_lp`).

    Returns the verdicts, bool (len(rows),), and for each row found redundant the rows whose
    multipliers prove it (int array), None for the others.  A module-level function, so that
    an executor can run it.
    """
    alive = alive.copy()
    verdicts = np.zeros(len(rows), dtype=bool)
    proofs = [None] * len(rows)
    for k, i in enumerate(rows):
        alive[i] = False
        others = np.flatnonzero(alive)
        # relaxing row i (b + 1) keeps the LP bounded when row i is a facet of a bounded set
        A_lp = np.vstack([An[others], An[i]])
        b_lp = np.concatenate([bn[others], [bn[i] + 1.0]])
        verdict, used = (None, None) if box is None else _facet_by_daqp(A_lp, b_lp, center, tol, box)
        if verdict is None:
            res = solve_lp(-An[i], A_lp, b_lp)
            verdict = not (res.optimal and -res.fun <= bn[i] + tol)
            if not verdict:  # without multipliers, every other row counts as used
                used = np.ones(len(others), dtype=bool) if res.multipliers is None else res.multipliers[:-1] > 0
        alive[i] = verdicts[k] = verdict
        if not verdict:
            proofs[k] = others[used]
    return verdicts, proofs


class _GroupedVerdicts:
    """The rows ``tested`` (bool, shape (m,)) of ``{An x ≤ bn}`` decided group by group
    (``groups``, shape (m,)) by :func:`redundancy_verdicts`, each group against all rows but
    those it dropped: at once on ``executor`` (in chunks of whole groups, two a worker, dealt
    out in turn), or when :meth:`result` is called; then taken in as one sequence of LPs
    would, the groups in order (:meth:`result`)."""

    def __init__(self, An, bn, tested, groups, center, tol, box, executor):
        self.An, self.bn, self.center, self.tol, self.box = An, bn, center, tol, box
        rows = np.flatnonzero(tested)
        # the groups in the order of their first row, the rows of each in order
        _, first, label = np.unique(groups[rows], return_index=True, return_inverse=True)
        rank = np.argsort(np.argsort(first))[label]
        self.rows = rows[np.argsort(rank, kind="stable")]
        sizes = np.bincount(rank).astype(np.int64)
        self.ends = np.cumsum(sizes)  # group g: rows[starts[g]:ends[g]]
        self.starts = self.ends - sizes
        self.futures = None
        if executor is not None and len(rows):
            from ._parallel import workers

            self.chunks = self._chunks(2 * workers(executor))
            everything = np.ones(len(bn), dtype=bool)
            self.futures = [executor.submit(_chunk_verdicts, An, bn, everything, self.rows, bounds, center, tol, box)
                            for bounds in self.chunks]
        else:
            self.chunks = self._chunks(1)

    def _chunks(self, n):
        """Up to ``n`` lists of ``(start, end)`` positions in ``rows``, whole groups, dealt out in turn."""
        return [list(zip(self.starts[c::n].tolist(), self.ends[c::n].tolist()))
                for c in range(min(n, len(self.starts)))]

    def result(self):
        """``alive`` (bool, shape (m,)): every row not tested, and the tested rows found facets.

        The groups' verdicts are taken in, group after group, as the verdicts of one sequence
        of LPs: a facet stays one when other rows go (its point beyond it stays), and a row
        goes where the rows its proof uses are still there.  Where they are not, the row is
        tested again against the rows left, and where that changes its verdict, so are the
        rest of its group (their LPs had assumed it).
        """
        An, bn = self.An, self.bn
        alive = np.ones(len(bn), dtype=bool)
        if self.futures is None:
            parts = [_chunk_verdicts(An, bn, alive, self.rows, c, self.center, self.tol, self.box) for c in self.chunks]
        else:
            parts = [f.result() for f in self.futures]
        by_start = {}
        for bounds, part in zip(self.chunks, parts):
            by_start.update(zip((a for a, _ in bounds), part))
        for a, e in zip(self.starts.tolist(), self.ends.tolist()):
            verdicts, proofs = by_start[a]
            changed = False
            for i, verdict, proof in zip(self.rows[a:e].tolist(), verdicts.tolist(), proofs):
                if not changed and (verdict or np.all(alive[proof])):
                    alive[i] = verdict
                    continue
                again = redundancy_verdicts(An, bn, alive, [i], self.center, self.tol, self.box)[0][0]
                changed |= again != verdict
                alive[i] = again
        return alive

    def cancel(self):
        for f in self.futures or ():
            f.cancel()


def _chunk_verdicts(An, bn, alive, rows, bounds, center, tol, box):
    """:func:`redundancy_verdicts` for each group ``rows[start:end]`` of ``bounds``, each from
    ``alive``: a list of their answers."""
    return [redundancy_verdicts(An, bn, alive, rows[a:e], center, tol, box) for a, e in bounds]


def _lp_box(An, bn):
    """Rows ``|x_k| ≤ R_k`` of a box about the bounded ``{An x ≤ bn}`` with room around it
    (:func:`empc._daqp.extent_bounds`), and ``R`` (n,); None where DAQP gives no extent."""
    R = _daqp.extent_bounds(An, bn)
    if R is None:
        return None
    n = An.shape[1]
    return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([R, R]), R


def _facet_by_daqp(A_lp, b_lp, center, tol, box):
    """Whether the last row of ``A_lp x ≤ b_lp`` (relaxed by 1) is a facet of the set of all
    rows, by DAQP's LP ``max a x`` with a proof, None where DAQP proves neither answer; and
    where redundant, which other rows its proof uses (bool, shape (p - 1,)), else None.

    The LP runs inside the box ``box`` about the set, which bounds DAQP's multipliers' residual.
    Without a tolerance the box changes no verdict: a point of the other rows beyond the row
    can be moved towards ``center`` until it lies just past the row, close to the set and so
    inside the box.  With ``tol`` it can only call redundant a row whose points beyond it lie
    within ``tol`` of it everywhere inside the box (a facet of almost no area whose beyond part
    widens only far away).  *Redundant* is proven by DAQP's
    multipliers (a weak-duality bound below ``b + tol``, :func:`empc._daqp.lp_solve_bound`);
    *a facet* by a point: DAQP's maximizer moved towards ``center`` until it satisfies every
    other row, still beyond the row by more than ``tol``.
    """
    A_box, b_box, R = box
    a, beta = A_lp[-1], b_lp[-1] - 1.0
    answer = _daqp.lp_solve_bound(-a, np.vstack([A_lp, A_box]), np.concatenate([b_lp, b_box]), R)
    if answer is None:
        return None, None
    x, _, bound, lam = answer
    if -bound <= beta + tol:
        return False, lam[:len(b_lp) - 1] > 0
    others_A, others_b = A_lp[:-1], b_lp[:-1]
    slack = others_b - others_A @ center  # > 0: the centre is strictly inside
    excess = np.maximum(others_A @ x - others_b, 0.0)
    shrink = float(np.max(excess / (excess + slack), initial=0.0))
    y = center + (1.0 - 2.0 * shrink) * (x - center) if shrink < 0.5 else None
    if y is not None and np.all(others_A @ y <= others_b) and a @ y > beta + tol:
        return True, None
    return None, None


def _dual_hull(An, bn, center):
    """Facets of the bounded ``{An x ≤ bn}`` from Qhull's hull of its dual points.

    Returns ``(facet, undecided, V, incidence)``: rows whose dual point is a hull vertex, rows
    within ``1e-9`` (relative) of the hull's boundary without being one, the vertices, shape
    ``(nv, n)``, and ``incidence[i, v]`` for facet rows ``i`` through vertex ``v``; ``None``
    when Qhull fails or the set is unbounded (the origin is then not inside the dual hull).
    """
    if not np.all(bn - An @ center > 0):
        return None  # the center must be strictly inside
    try:
        hs = _qhull.halfspace_intersection(An, bn, center)
    except SolverError:
        return None
    EA, Eb, P, V = hs.dual_A, hs.dual_b, hs.dual_points, hs.vertices
    if not (np.all(Eb > 0) and np.all(np.isfinite(V))):
        return None
    # each intersection is one dual facet; its points (hull vertices, never merely coplanar
    # points) are the primal rows through the vertex
    through = hs.dual_facets
    incidence = np.zeros((len(bn), len(through)), dtype=bool)
    incidence[np.concatenate(through), np.repeat(np.arange(len(through)), [len(r) for r in through])] = True
    facet = incidence.any(axis=1)
    # the largest signed distance of each other dual point to the hull's facets (≤ 0; = 0 on
    # the boundary), in chunks: in higher dimensions the hull can have 10⁴ facets and more
    others = np.flatnonzero(~facet)
    distance = np.empty(len(others))
    chunk = max(1, _DISTANCE_CHUNK // max(len(Eb), 1))
    for s in range(0, len(others), chunk):
        rows = others[s:s + chunk]
        distance[s:s + chunk] = (P[rows] @ EA.T - Eb).max(axis=1)
    undecided = np.zeros(len(bn), dtype=bool)
    undecided[others] = distance > -1e-9 * np.abs(P).max()
    return facet, undecided, V, incidence


def _first_hits(An, bn, center):
    """Rows certified as facets by rays from ``center`` along each row's normal (no LP)."""
    slack = bn - An @ center
    speed = An @ An.T  # speed[j, i] = aⱼ·aᵢ, the approach rate of hyperplane j along aᵢ
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(speed > 1e-12, slack[:, None] / speed, np.inf)
    t_sorted = np.sort(t, axis=0)
    first_hit = np.argmin(t, axis=0)
    unique = (t_sorted[1] - t_sorted[0]) > 1e-9 * np.maximum(1.0, np.abs(t_sorted[0]))
    facet = np.zeros(len(bn), dtype=bool)
    facet[first_hit[unique]] = True
    return facet


def fourier_motzkin(A, b, j, tol=DEFAULT_TOL):
    """Eliminate coordinate ``j`` from ``{A x ≤ b}``: the irredundant rows of the projection.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    j : int
        The coordinate to eliminate.
    tol : float
        Redundancy tolerance of :func:`minimal_rows`.

    Returns
    -------
    A_p : ndarray, shape (k, n - 1)
        Unit-normal rows.
    b_p : ndarray, shape (k,)

    Notes
    -----
    Every pair of a row with a positive and one with a negative coefficient of ``xⱼ`` is
    combined to cancel it (Ziegler, *Lectures on Polytopes*, §1.2).
    """
    col = A[:, j]
    pos, neg, zero = col > 1e-12, col < -1e-12, np.abs(col) <= 1e-12
    rows = [np.delete(A[zero], j, axis=1)]
    rhs = [b[zero]]
    if pos.any() and neg.any():
        # every pair (p, n): (aₚ/cₚ - aₙ/cₙ) x ≤ bₚ/cₚ - bₙ/cₙ  (cₙ < 0)
        Ap, bp = A[pos] / col[pos, None], b[pos] / col[pos]
        An, bn = A[neg] / -col[neg, None], b[neg] / -col[neg]
        comb = (Ap[:, None, :] + An[None, :, :]).reshape(-1, A.shape[1])
        rows.append(np.delete(comb, j, axis=1))
        rhs.append((bp[:, None] + bn[None, :]).ravel())
    A2, b2 = np.vstack(rows), np.concatenate(rhs)
    if not len(b2):
        return A2, b2
    keep = minimal_rows(A2, b2, tol)
    norms = np.linalg.norm(A2[keep], axis=1)
    return A2[keep] / norms[:, None], b2[keep] / norms


def eliminate(A, b, columns):
    """Project ``{A y ≤ b}`` onto the variables not in ``columns`` by block elimination.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    columns : sequence of int
        The variables to eliminate.

    Returns
    -------
    A_p : ndarray, shape (k, n - len(columns))
    b_p : ndarray, shape (k,)
        A possibly redundant H-representation of the projection.

    Raises
    ------
    SolverError
        If cddlib fails.

    Notes
    -----
    cddlib's block elimination (Fukuda & Prodon 1996), kept for the small multiplier cones of
    LICQ-violating active sets: on larger sets float cddlib returned projections measurably
    larger than the true one, so :meth:`Polytope.project` uses :func:`fourier_motzkin`.
    """
    return _cdd.eliminate(A, b, columns)


def vertices(A, b, interior=None):
    """Vertices of the bounded polytope ``{A x ≤ b}``.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    interior : ndarray, shape (n,), optional
        A point strictly inside (the Chebyshev center is computed when omitted).

    Returns
    -------
    ndarray, shape (nv, n)
        Empty when the set is.

    Raises
    ------
    SolverError
        If cddlib, the fallback, fails too.

    Notes
    -----
    Qhull's halfspace intersection (Barber, Dobkin & Huhdanpaa 1996, via scipy) on a
    full-dimensional set, which stays reliable on thin regions where float cddlib was seen
    to drop vertices; cddlib is used for sets with an empty interior, and where Qhull fails.
    For n = 1 the interval's ends are read off the rows.  Intersections that agree to
    ``1e-9`` of the set's size (:func:`quantized_unique`) are one vertex: Qhull lists a vertex
    once per simplicial dual facet, with rounding differences far below that; a split bin
    lists a vertex twice, which costs its users nothing but a repeated point.
    """
    n = A.shape[1]
    if n == 1:
        a = A[:, 0]
        with np.errstate(divide="ignore"):
            hi = np.min(np.where(a > 0, b / a, np.inf))
            lo = np.max(np.where(a < 0, b / a, -np.inf))
        return np.array([[lo], [hi]]) if lo <= hi else np.zeros((0, 1))
    radius = None
    if interior is None:
        interior, radius = chebyshev_ball(A, b)
        if interior is None:
            return np.zeros((0, n))
    if radius is not None and radius <= 1e-12 * max(1.0, np.abs(interior).max()):
        return _cdd.vertices(A, b)[0]
    try:
        pts = _qhull.halfspace_intersection(A, b, interior).vertices
    except SolverError:
        return _cdd.vertices(A, b)[0]
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    scale = max(1.0, np.abs(pts).max()) if len(pts) else 1.0
    first, _ = quantized_unique(pts, 1e-9 * scale)
    return pts[np.sort(first)]


def hull_rows(V, name="V"):
    """Irredundant rows ``A x ≤ b`` of the convex hull of the points ``V``, shape ``(k, n)``.

    Parameters
    ----------
    V : ndarray, shape (k, n)
        Finite points.
    name : str
        The argument's name in error messages.

    Returns
    -------
    A : ndarray, shape (f, n)
        Unit normals, one row per facet.
    b : ndarray, shape (f,)

    Raises
    ------
    InvalidValueError
        If the points span a lower-dimensional set.
    SolverError
        If Qhull fails otherwise.

    Notes
    -----
    Qhull rather than cddlib: float cddlib is unreliable on many near-duplicate points.  Qhull
    gives one row per simplicial facet, so the rows of a facet that is not a simplex agree to
    rounding; rows equal to ``1e-10`` (:func:`quantized_unique`) are kept once, in the order
    Qhull gave them.  A split bin keeps a facet twice, which is still the same set.
    """
    n = V.shape[1]
    if n == 1:
        return np.array([[1.0], [-1.0]]), np.array([V.max(), -V.min()])
    hull = _qhull.convex_hull(V, name)
    first, _ = quantized_unique(np.column_stack([hull.A, -hull.b]), 1e-10)
    first = np.sort(first)
    return hull.A[first], hull.b[first]
