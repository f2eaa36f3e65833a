"""Fewer regions, same law: merging regions that share a law, and clipping saturated ones.

Both reductions return an ordinary :class:`~empc.Partition` on the same set, whose
:meth:`~empc.Partition.evaluate` and :meth:`~empc.Partition.jacobian` agree with the
original's at every state (up to which region wins a tie on a shared boundary), with fewer
regions:

* :func:`merged` unites neighbours that share the input law ``u = K x + k`` wherever their
  union is convex, greedily, as MPT3's ``simplify`` does;
* :func:`clipped` removes regions where an input is saturated (constant at a bound of the input
  box) into a neighbour whose law, clipped to the box, gives theirs, as ParametricDAQP's
  clipping does; evaluation then clips.

Each region of the result is one polytope: a merged region is exactly the union of its
members, so :meth:`~empc.Partition.locate` finds every state it found before, with no new
lookup structure.  Only the input law is kept
(:attr:`~empc.PartitionKind.INPUT_LAW`, :attr:`~empc.PartitionKind.CLIPPED`): the rest of
``z*``, the multipliers and the value function are not unique on a merged region, so they
are NaN (``Z``, ``z0`` past ``nu``; ``P``, ``q``, ``r``) or absent (an empty active set, no
rows in ``L``, ``l``), and :meth:`~empc.Partition.value` refuses.

Notes
-----
The union of two polytopes ``P`` and ``Q`` is convex iff it equals their *envelope*, the
polytope of the rows of ``P`` that hold on ``Q`` and the rows of ``Q`` that hold on ``P``
(A. Bemporad, K. Fukuda, F. D. Torrisi, "Convexity recognition of the union of polyhedra",
*Computational Geometry* 18(3), 2001, Thm. 3).  A point of the envelope outside ``P ∪ Q``
violates a row ``i`` of ``P`` and a row ``j`` of ``Q`` that the envelope lacks, so
``env ∖ (P ∪ Q)`` is empty iff, for every such pair, the LP
``max t  s.t.  x ∈ env,  a_iᵀx ≥ b_i + t,  c_jᵀx ≥ d_j + t`` has ``t ≤ tol`` (unit rows: ``t``
is a distance).  A row holds on a polytope iff it holds at its vertices, so the envelope
itself needs no LP.  The greedy order is MPT3's (``PolyUnion/merge.m``, one trial) with the
random permutations replaced by region order: each region in turn absorbs the neighbours of
its law whose union with it is convex, growing until none is left, and passes repeat until
one merges nothing.

ParametricDAQP (D. Arnström, D. Axehill, ``build_tree(sol; clipping=true)``) drops every
region with a constant law and lets its search tree send those states to a leaf's law, then
clamps; the tree does not prove that the clamped law is the dropped one.  Here a saturated
region ``R`` goes into a neighbour ``N`` only where it provably is: for each input ``i``,
either ``R``'s ``u_i`` is the constant ``ub_i`` (``lb_i``) and ``N``'s law is at least
``ub_i`` (at most ``lb_i``) at every vertex of ``R``, hence on all of it, or both laws agree
at every vertex, hence on all of ``R``; and ``N ∪ R`` must be convex.  A saturated region
that no neighbour takes (no convex union) stays, with the law of a neighbour that reproduces
it in the same sense where there is one: its own law is then gone, and a search tree over the
laws need not separate the two.
"""

import numpy as np

from . import _daqp
from ._validation import as_positive, read_only_view, readonly
from .exceptions import ArgumentError, InvalidValueError
from .mpqp import LabelKind
from .partition import Partition, PartitionKind, Region
from .polytope import Polytope, chebyshev_ball, minimal_rows
from .solvers import solve_lp

__all__ = ["merged", "clipped", "input_bounds"]

#: Two rows are opposite (a shared facet) to this distance: only a filter for the candidate
#: neighbours (the envelope's LPs decide), so it is loose.
NEIGHBOUR_TOL = 1e-6


def input_bounds(mpqp):
    """The input box ``lb ≤ u ≤ ub`` of an MPC's mpQP: its rows of ``U`` at step 0.

    They are the rows of ``G z ≤ w + S x`` labelled ``(LabelKind.INPUT, step 0)``, which
    :meth:`LinearMPC.to_mpqp` labels; each must bound one input alone, ``a u_i ≤ w`` with no
    ``x`` term (``U`` is a box).

    Parameters
    ----------
    mpqp : MPQP

    Returns
    -------
    lb, ub : ndarray, shape (nu,)
        Read-only; ``-inf`` / ``inf`` where no row bounds that side of an input.

    Raises
    ------
    InvalidValueError
        If the mpQP has no such row (an mpQP built directly labels its rows ``ROW``), or one
        of them couples inputs or involves ``x`` (``U`` is not a box: clipping each input to
        an interval would not be the projection onto it).
    """
    rows = [i for i, lab in enumerate(mpqp.labels) if lab.kind is LabelKind.INPUT and lab.step == 0]
    if not rows:
        raise InvalidValueError("clipping needs the box bounds of the inputs, but the mpQP has no rows labelled "
                                "(LabelKind.INPUT, step 0), the rows of an MPC's U (an MPQP built directly "
                                "labels its rows ROW)")
    lb, ub = np.full(mpqp.nu, -np.inf), np.full(mpqp.nu, np.inf)
    for i in rows:
        g, s = mpqp.G[i], mpqp.S[i]
        nonzero = np.flatnonzero(g)
        if len(nonzero) != 1 or nonzero[0] >= mpqp.nu or np.any(s):
            raise InvalidValueError(f"clipping needs a box U, but its row {mpqp.labels[i].row} does not bound "
                                    "one input alone")
        j, a = nonzero[0], g[nonzero[0]]
        if a > 0:
            ub[j] = min(ub[j], mpqp.w[i] / a)
        else:
            lb[j] = max(lb[j], mpqp.w[i] / a)
    return read_only_view(lb), read_only_view(ub)


def _input_laws(part):
    """Each region's input law ``u = K x + k``: gains (R, nu, nx) and offsets (R, nu)."""
    if not part.regions:
        return None, None
    return np.array([r.K for r in part.regions]), np.array([r.k for r in part.regions])


class _Piece:
    """A region being grown: unit rows ``A x ≤ b`` (m, nx), (m,), the sources of each row, the
    vertices of its members (their hull is the piece), the original regions it holds, and the
    index of its law (a region of the original partition whose law it evaluates)."""

    __slots__ = ("A", "b", "sources", "points", "members", "law")

    def __init__(self, A, b, sources, points, members, law):
        self.A, self.b, self.sources, self.points, self.members, self.law = A, b, sources, points, members, law


def _pieces(part):
    """One piece per region, its law the representative region of its law id."""
    first = np.unique(part.law_ids, return_index=True)[1] if part.regions else []
    return [_Piece(r.polytope.A, r.polytope.b, list(r.facet_sources), V, [i], int(first[part.law_ids[i]]))
            for i, (r, V) in enumerate(zip(part.regions, part._vertices))]


def _check(part, tol):
    if not isinstance(part, Partition):
        raise ArgumentError(f"part must be a Partition, got {type(part).__name__}")
    return as_positive(tol, "tol")


def merged(part, *, tol=1e-9):
    """The partition with neighbouring regions of one input law merged where their union is convex.

    Regions share a law when :attr:`Partition.law_ids` says so (``[K | k]`` equal to ``1e-9``
    relative); the merged region carries the law the original partition evaluates there
    (its law's representative), so :meth:`~Partition.evaluate` gives the same numbers.  On a
    ``CLIPPED`` partition the stored (unclipped) laws are compared and the result is clipped
    as well.  A partition stopped by a limit is merged all the same: it then covers, as
    before, only part of the feasible set, and keeps its status.

    Parameters
    ----------
    part : Partition
    tol : float
        Distance, relative to ``max(1, |x|)`` over the two regions' vertices, within which a
        row counts as holding on a region, and the largest depth of ``env ∖ (P ∪ Q)`` that
        still counts as empty.

    Returns
    -------
    Partition
        Of kind ``INPUT_LAW`` (``CLIPPED`` if ``part`` was), its regions in the order of their
        first member, with the same status, mpQP and feasible set.

    Raises
    ------
    ArgumentError
        If ``part`` is not a Partition or ``tol`` not a real number.
    InvalidValueError
        If ``tol`` is not positive and finite.

    Notes
    -----
    Greedy pairwise merging by the envelope test (Bemporad, Fukuda & Torrisi 2001); see the
    module's notes for the order and the LPs.
    """
    tol = _check(part, tol)
    pieces, _ = _greedy(_pieces(part), lambda P, Q: P.law == Q.law, lambda i, js: part.law_ids[js] == part.law_ids[i],
                        tol)
    kind = PartitionKind.CLIPPED if part.kind is PartitionKind.CLIPPED else PartitionKind.INPUT_LAW
    return _reduced(part, pieces, kind, part.input_bounds)


def _greedy(pieces, absorbs, linked, tol):
    """MPT3's greedy loop, repeated until a pass merges nothing.

    Each piece in turn takes every neighbour it may (``absorbs(piece, other)``, the union
    keeping the piece's law) or that may take it (the union taking the neighbour's law) and
    whose union with it is convex, until none is left.  Returns the pieces and their
    candidate neighbours (see :func:`_neighbours`, which gets ``linked``).
    """
    neighbours = _neighbours(pieces, linked)
    while True:
        taken = np.zeros(len(pieces), dtype=bool)
        grown, owner = [], np.arange(len(pieces))
        for k in range(len(pieces)):
            if taken[k]:
                continue
            taken[k] = True
            piece, near = pieces[k], set(neighbours[k])
            changed = True
            while changed:
                changed = False
                for j in sorted(near):
                    if taken[j]:
                        continue
                    law = piece.law if absorbs(piece, pieces[j]) else pieces[j].law if absorbs(pieces[j], piece) \
                        else None
                    union = None if law is None else _convex_union(piece, pieces[j], law, tol)
                    if union is not None:
                        piece, taken[j], changed = union, True, True
                        near |= neighbours[j]
                        owner[j] = len(grown)
            owner[k] = len(grown)
            grown.append((piece, near))
        if len(grown) == len(pieces):
            return pieces, neighbours
        pieces = [p for p, _ in grown]
        neighbours = [{int(owner[j]) for j in near} - {i} for i, (_, near) in enumerate(grown)]


def clipped(part, *, tol=1e-9):
    r"""The partition with saturated regions taken into neighbours whose law, clipped, is theirs.

    A region is *saturated* when some input ``u_i`` is constant at a bound of the input box
    :func:`input_bounds` on all of it.  It is merged into a neighbouring region ``N`` whose
    union with it is convex when ``N``'s law, clipped to the box, equals its own on all of it
    (see the module's notes for the proof by vertices); the union keeps ``N``'s law.  Regions
    of one law are merged as :func:`merged` does, in the same greedy loop.  Evaluation of the
    result returns

    .. math::

        u(x) = \operatorname{clip}(K x + k,\ lb,\ ub)

    with ``lb``, ``ub`` the input box: the bounds of the MPC's ``U`` at step 0, ``-inf`` /
    ``inf`` where an input has no bound on that side; the rows of the Jacobian of the
    clipped inputs are zero.  A saturated region that no neighbour can take stays, and takes
    the law of a neighbour that reproduces it, clipped, where there is one (fewer laws).

    Parameters
    ----------
    part : Partition
    tol : float
        As for :func:`merged`; also the tolerance, relative to ``max(1, |u|)``, of the law
        comparisons at the vertices.

    Returns
    -------
    Partition
        Of kind ``CLIPPED`` with :attr:`Partition.input_bounds` set, its regions in the order
        of their first member.

    Raises
    ------
    InvalidValueError
        If the problem has no input box (:func:`input_bounds`), or ``tol`` is not positive
        and finite.
    ArgumentError
        If ``part`` is not a Partition or ``tol`` not a real number.
    """
    tol = _check(part, tol)
    lb, ub = input_bounds(part.mpqp) if part.input_bounds is None else part.input_bounds
    gains, offsets = _input_laws(part)

    def absorbs(P, Q):
        """``clip(u_P) = clip(u_Q)`` on ``Q``, with ``u_Q`` saturated where the laws differ."""
        if P.law == Q.law:
            return True
        at_ub, at_lb = _saturated(Q, gains, offsets, lb, ub, tol, both=True)
        if not (at_ub | at_lb).any():
            return False
        f = Q.points @ gains[P.law].T + offsets[P.law]
        g = Q.points @ gains[Q.law].T + offsets[Q.law]
        s = tol * np.maximum(1.0, np.maximum(np.abs(f), np.abs(g)).max(axis=0))
        high, low = np.all(f >= ub - s, axis=0), np.all(f <= lb + s, axis=0)
        same = np.all(np.abs(f - g) <= s, axis=0)
        return bool(np.all(np.where(at_ub, high, np.where(at_lb, low, same))))

    # Only a saturated region may take another law; a region that is not keeps its own, so
    # two such regions of different laws never merge.
    pieces = _pieces(part)
    saturated = np.array([_saturated(p, gains, offsets, lb, ub, tol).any() for p in pieces], dtype=bool)
    ids = part.law_ids
    pieces, neighbours = _greedy(pieces, absorbs, lambda i, js: (ids[js] == ids[i]) | saturated[i] | saturated[js],
                                 tol)
    # A saturated region left (no convex union) still takes a neighbour's law where that law,
    # clipped, is its own: its law is then gone, and a search tree need not separate the two.
    for piece, near in zip(pieces, neighbours):
        for j in sorted(near):
            if pieces[j].law != piece.law and absorbs(pieces[j], piece):
                piece.law = pieces[j].law
                break
    return _reduced(part, pieces, PartitionKind.CLIPPED, (lb, ub))


def _saturated(piece, gains, offsets, lb, ub, tol, both=False):
    """Inputs (nu,) whose law is the constant ``ub_i`` (``at_ub``) or ``lb_i`` (``at_lb``) on the
    piece, to ``tol`` relative to ``max(1, |u|)``; their union, or both with ``both``."""
    g = piece.points @ gains[piece.law].T + offsets[piece.law]
    s = tol * np.maximum(1.0, np.abs(g).max(axis=0))
    at_ub, at_lb = np.all(np.abs(g - ub) <= s, axis=0), np.all(np.abs(g - lb) <= s, axis=0)
    return (at_ub, at_lb) if both else at_ub | at_lb


def _neighbours(pieces, linked):
    """For each piece, the others that may share a facet with it and may merge (sets of indices).

    Two pieces are candidates when ``linked(i, js)`` (a bool mask over the indices ``js``)
    allows them, their bounding boxes touch, and a row of one is opposite a row of the other
    (``a ≈ -c``, ``b ≈ -d``), both to :data:`NEIGHBOUR_TOL`.
    """
    n = len(pieces)
    out = [set() for _ in range(n)]
    if n < 2:
        return out
    lo = np.array([p.points.min(axis=0) for p in pieces])
    hi = np.array([p.points.max(axis=0) for p in pieces])
    m = max(len(p.b) for p in pieces)
    A = np.zeros((n, m, lo.shape[1]))  # pad rows are zero: never opposite to a unit row
    b = np.zeros((n, m))
    for i, p in enumerate(pieces):
        A[i, :len(p.b)], b[i, :len(p.b)] = p.A, p.b
    slack = NEIGHBOUR_TOL * max(1.0, float(np.abs(hi).max()), float(np.abs(lo).max()))
    for i in range(n - 1):
        j = np.arange(i + 1, n)
        j = j[linked(i, j)]
        j = j[np.all((lo[j] <= hi[i] + slack) & (hi[j] >= lo[i] - slack), axis=1)]
        if not len(j):
            continue
        p = pieces[i]
        dots = A[j] @ p.A.T  # (candidates, rows of j, rows of i)
        opposite = (dots <= -1.0 + NEIGHBOUR_TOL) & (np.abs(b[j][:, :, None] + p.b) <= slack)
        for k in j[opposite.any(axis=(1, 2))]:
            out[i].add(int(k))
            out[int(k)].add(i)
    return out


def _convex_union(P, Q, law, tol):
    """The piece ``P ∪ Q`` (its rows: their envelope) when that union is convex, else None.

    ``tol`` is a distance relative to ``max(1, |x|)`` over the pieces' vertices.
    """
    points = np.vstack([P.points, Q.points])
    lo, hi = points.min(axis=0), points.max(axis=0)
    tol = tol * max(1.0, float(np.abs(points).max()))
    keep_p = np.all(Q.points @ P.A.T - P.b <= tol, axis=0)
    keep_q = np.all(P.points @ Q.A.T - Q.b <= tol, axis=0)
    env_A = np.vstack([P.A[keep_p], Q.A[keep_q]])
    env_b = np.concatenate([P.b[keep_p], Q.b[keep_q]])
    # env ∖ (P ∪ Q) lies in P ∪ Q's bounding box when it is not empty (it then holds a segment
    # between P and Q), so the LPs may be bounded by that box
    for i in np.flatnonzero(~keep_p):
        for j in np.flatnonzero(~keep_q):
            if _deepest(env_A, env_b, P.A[i], P.b[i], Q.A[j], Q.b[j], lo, hi) > tol:
                return None
    sources = [P.sources[i] for i in np.flatnonzero(keep_p)] + [Q.sources[j] for j in np.flatnonzero(keep_q)]
    env_A, env_b, sources = _without_duplicates(env_A, env_b, sources, tol)
    return _Piece(env_A, env_b, sources, points, P.members + Q.members, law)


def _deepest(A, b, a, alpha, c, gamma, lo, hi):
    """``max t  s.t.  A x ≤ b,  aᵀx ≥ α + t,  cᵀx ≥ γ + t,  lo ≤ x ≤ hi``: DAQP, or cdd if it fails."""
    nx = len(lo)
    top = float(np.linalg.norm(hi - lo)) + 1.0  # t cannot exceed the box's diameter
    A_lp = np.zeros((len(b) + 2 + 2 * nx + 1, nx + 1))
    A_lp[:len(b), :nx] = A
    A_lp[len(b), :nx], A_lp[len(b) + 1, :nx] = -a, -c
    A_lp[len(b):len(b) + 2, nx] = 1.0
    box = slice(len(b) + 2, len(b) + 2 + 2 * nx)
    A_lp[box, :nx] = np.vstack([np.eye(nx), -np.eye(nx)])
    A_lp[-1, nx] = 1.0
    b_lp = np.concatenate([b, [-alpha, -gamma], hi, -lo, [top]])
    cost = np.zeros(nx + 1)
    cost[nx] = -1.0
    value = _daqp.lp_min(cost, A_lp, b_lp)
    if value is None:
        res = solve_lp(cost, A_lp, b_lp)
        value = res.fun if res.optimal else np.inf  # infeasible: env ∖ (P ∪ Q) has no such part
    return -value


def _without_duplicates(A, b, sources, tol):
    """Rows that are one hyperplane (both pieces' boundary) kept once, with the sources of all."""
    same = (np.abs(A[:, None, :] - A[None, :, :]).max(axis=2) <= tol) & (np.abs(b[:, None] - b[None, :]) <= tol)
    first = np.argmax(same, axis=1)  # the first row of each one's hyperplane
    keep = np.flatnonzero(first == np.arange(len(b)))
    merged_sources = [tuple(dict.fromkeys(s for i in np.flatnonzero(first == j) for s in sources[i])) for j in keep]
    return A[keep], b[keep], merged_sources


def _reduced(part, pieces, kind, bounds):
    """The :class:`Partition` of ``pieces`` (in the order of their first member), input laws only."""
    q = part.mpqp
    gains, offsets = _input_laws(part)
    regions = []
    for piece in sorted(pieces, key=lambda p: min(p.members)):
        first = part.regions[piece.members[0]]
        if len(piece.members) == 1:  # untouched
            polytope, sources, centre, radius = first.polytope, first.facet_sources, first.interior_point, first.radius
        else:
            keep = minimal_rows(piece.A, piece.b)
            polytope = Polytope(piece.A[keep], piece.b[keep])
            sources = tuple(piece.sources[i] for i in keep)
            centre, radius = chebyshev_ball(polytope.A, polytope.b)
        Z = np.full((q.nz, q.nx), np.nan)
        z0 = np.full(q.nz, np.nan)
        Z[:q.nu], z0[:q.nu] = gains[piece.law], offsets[piece.law]
        regions.append(Region(polytope=polytope, active_set=(), Z=readonly(Z), z0=readonly(z0),
                              L=readonly(np.zeros((0, q.nx))), l=readonly(np.zeros(0)),
                              P=readonly(np.full((q.nx, q.nx), np.nan)), q=readonly(np.full(q.nx, np.nan)),
                              r=float("nan"), interior_point=readonly(centre), radius=float(radius),
                              facet_sources=tuple(sources), degenerate=False, nu=q.nu))
    if bounds is not None:
        bounds = (readonly(bounds[0]), readonly(bounds[1]))
    return Partition(tuple(regions), q, part.status, dict(part.stats), part.feasible_set, kind=kind,
                     input_bounds=bounds)
