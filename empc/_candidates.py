"""Testing candidate active sets: what the search learns from one candidate (worker side).

:func:`evaluate_packed` runs on the driver or on a worker process; it needs only the
:class:`~empc._mpldp.MPLDP`, the mpQP and a list of candidates, and returns their outcomes and
their regions as arrays (:class:`PackedOutcomes`, a
:class:`~empc._critical_region.RegionBatch`), which :func:`with_regions` turns into one
:class:`Outcome` each (:func:`evaluate` does both).  The
compiled batch (:func:`empc._candidate.evaluate_batch`) decides nearly every candidate with no
DAQP call, and gives each full-dimensional one its Chebyshev ball; one it cannot certify costs
a DAQP Chebyshev LP (and cddlib's certified LP near zero radius).  A full-dimensional set also
needs its minimal representation, which both the output region and the face-restricted moves
need: for most, one compiled call for the batch (:func:`_walked_regions`, the rays and walk of
:mod:`empc._facets`), and one more for their moves (:func:`_walked_moves`); for the rest
:meth:`Workspace._region` (:func:`_irredundant`: the walk in up to 8-D, Qhull's dual hull
where the walk fails, ``daqp.minrep`` about the centre in more dimensions).
"""

import enum
import itertools
from typing import NamedTuple

import numpy as np

from . import _daqp, _facets
from ._candidate import OK as OK_STATUS
from ._candidate import (
    CONSTANT_INFEASIBLE,
    DEPENDENT,
    FREE,
    KIND_DEPENDENT,
    KIND_INFEASIBLE,
    KIND_REGION,
    KIND_THIN,
    ROW_IDENTICAL,
    candidate_rows,
    dependent_moves,
    evaluate_batch,
    region_moves,
    thin_moves,
    walk_rows,
)
from ._critical_region import MERGE_TOL, RANK_TOL, is_independent, reaches, region_batch
from ._hrep import chebyshev_ball, minimal_rows
from .exceptions import SolverError

#: A candidate whose Chebyshev LP is at least this far from feasible (in θ) is a dead end.
#: Generous on purpose: a lower-dimensional set must be searched through, and rounding can make
#: its radius slightly negative; a set judged feasible wrongly costs time only.
FEASIBILITY_TOL = 1e-7
#: DAQP's Chebyshev radius is trusted beyond this; closer to zero (DAQP's primal tolerance is
#: 1e-6) cddlib's certified LP decides whether the set is empty, thin or full-dimensional.
LP_TRUST = 1e-5
#: Smallest eigenvalue of ``K_BB`` for a basis ``B`` to count as a part of a dependent set's region.
WELL_CONDITIONED = 1e-6
#: An LICQ-violating set with more bases than this is represented by one basis's part.
MAX_BASES = 256
#: Regions thinner than this (in θ) get their minimal rows from Qhull, not from DAQP's minrep.
MINREP_TRUST = 1e-5
#: The minimal rows of a region are found in ``φ = (θ - c) / σ`` about its certified centre
#: ``c``, with ``σ`` its certified radius but at most this.  DAQP decides redundancy to an
#: absolute tolerance (1e-6): in ``θ`` it dropped facets of thin slabs, and a facet of a
#: coupled_masses(N=8) region (radius 4e-5) that cut 7e-7 deep, so that the region overlapped
#: its neighbour.  In ``φ`` the region holds a ball of radius ≥ 1 and the tolerance is at most
#: 1e-9 in ``θ``, below the thinness bound; minimal rows are the same in any affine coordinates.
MINREP_SCALE = 1e-3
#: The walk's tolerance (relative, :func:`empc._facets.minimal_rows`): a row that cuts no
#: vertex deeper than this is redundant; in ``θ``, where the problem's box has half-width ≈ 1,
#: about 1e-9 or less deep, below the thinness bound.
WALK_TOL = 1e-9
#: Largest dimension in which the walk decides (:func:`_irredundant`): above it, DAQP's
#: minrep.  Up to 4-D the walk is the faster; in 5 to 8 dimensions it is the exact one: DAQP's
#: minrep missed a facet (the λ row of mpQP row 32, cutting 1.9e-6 deep) of the region
#: (0, 10, 15, 32, 33, 38) of random_mpc(0, nx=6, N=3) about its Chebyshev centre, which then
#: overlapped its neighbour; the walk there costs 2.60 → 2.97 s for the whole problem (process
#: time, best of 3).  For slivers Qhull's dual hull and its LPs, the walk's fallback, cost 34 ms
#: a sliver of that problem against the walk's 0.29 ms.
WALK_MAX_DIM = 8
#: Bases the walk may visit per region before DAQP decides its minimal rows.
WALK_BASES = 1024
#: Largest radius of the Chebyshev LP (θ lies in a box of half-width ≈ 1).
T_MAX = 4.0


class Kind(enum.Enum):
    """What a candidate active set turned out to be."""

    DEPENDENT = "dependent"  # violates LICQ: only the circuit's constraints are dropped
    INFEASIBLE = "infeasible"  # optimal nowhere: a dead end
    THIN = "thin"  # optimal on a set too thin to output (lower-dimensional): searched through
    REGION = "region"  # a full-dimensional critical region


class RegionRows(NamedTuple):
    """A full-dimensional critical set in ``θ``: its minimal rows and Chebyshev ball.

    ``row_ids[i] < m`` is the λ row (if active) or μ row of mpLDP row ``row_ids[i]``; otherwise
    row ``row_ids[i] - m`` of the parameter rows.  ``identical`` lists the inactive rows whose
    slack is identically zero on the set (weakly active everywhere on it).
    """

    A: np.ndarray
    b: np.ndarray
    row_ids: np.ndarray
    centre: np.ndarray
    radius: float
    identical: tuple


class Outcome(NamedTuple):
    """The verdict on one candidate and the moves it allows (constraints to add or drop).

    A full-dimensional candidate also carries its :class:`~empc.Region` and the key under
    which it is output once: the set of constraints active on the whole region (the
    candidate and the rows identically weakly active with it).
    """

    kind: Kind
    adds: tuple
    drops: tuple
    region: object = None
    key: tuple = None
    by_daqp: bool = False  # the compiled test could not certify it: DAQP decided
    swaps: tuple = ()  # pairs (j, q): add j and drop q (a full-dimensional region's dependent adds)


INFEASIBLE = Outcome(Kind.INFEASIBLE, (), (), None)


def _irredundant(A, b, theta, radius, walk=True):
    """The irredundant rows (bool, shape (p,)) of ``{θ : A θ ≤ b}`` (unit rows), about a point
    ``theta`` whose ball of ``radius`` lies inside every row (``walk=False``: the walk about
    ``theta`` has failed already).

    In 2 to :data:`WALK_MAX_DIM` dimensions the compiled walk
    (:func:`empc._facets.minimal_rows`) decides wherever its self-checks pass.  Where they
    fail, and for a sliver (``radius`` < :data:`MINREP_TRUST`) above them, Qhull's dual hull
    with certified LPs decides; a wider set in more dimensions gets DAQP's minrep, about
    ``theta`` scaled by :data:`MINREP_SCALE`.  Measured (process time, best of 3 in one
    process, one core loaded by another job): on coupled_masses(N=8), 37 µs a region against
    DAQP's 78, the rows of DAQP wherever DAQP's are minimal (DAQP kept rows an LP proves
    redundant, by up to 0.035, in 99 of 4,925 regions), 47 regions left to another method (a
    basis too ill-conditioned); on its 580 slivers the rows of Qhull, 36 left to Qhull.  In 6-D
    the walk cost 240 µs a region against DAQP's 112 (random_mpc(0, nx=6, N=3), 99 vertices a
    region), but DAQP's rows are not always minimal there (:data:`WALK_MAX_DIM`).
    """
    facet = _walked(A, b, theta) if walk else None
    if facet is not None:
        return facet
    return _unwalked(A, b, theta, radius, radius < MINREP_TRUST or 2 <= A.shape[1] <= WALK_MAX_DIM)


def _unwalked(A, b, theta, radius, by_qhull):
    """:func:`_irredundant` where the walk did not decide: Qhull's dual hull and certified LPs
    if ``by_qhull`` (a sliver, or a region the walk could not certify, mostly for a basis of
    two facets 1e-6 apart in angle: DAQP's tolerance had dropped such a facet, cutting 1.1e-6
    deep, of a region of degenerate fuzz seed 900, so that it overlapped its neighbour with
    another law), else DAQP's minrep."""
    if by_qhull:
        try:
            return np.isin(np.arange(len(b)), minimal_rows(A, b, ball=(theta, radius)))
        except SolverError:  # HiGHS gave up on one of its LPs (a 6-state problem): DAQP's rows
            pass
    slack = b - A @ theta
    return ~_daqp.redundant_rows(A, slack / min(float(np.min(slack)), MINREP_SCALE))


def _walked(A, b, theta):
    """The compiled walk's irredundant rows (bool, shape (p,)) about ``theta``, strictly inside
    every row; None where the walk is not tried (above :data:`WALK_MAX_DIM` dimensions) or
    fails a self-check."""
    if not 2 <= A.shape[1] <= WALK_MAX_DIM or len(b) <= A.shape[1]:
        return None
    facet = np.empty(len(b), dtype=bool)
    status = _facets.minimal_rows(A, b - A @ theta, WALK_TOL, WALK_BASES, facet, np.empty((WALK_BASES, A.shape[1])),
                                  np.zeros(1, dtype=np.int64))
    return facet if status == _facets.OK else None


def _radius_at(A_lp, b_lp, theta):
    """The ball around ``theta`` that the unit rows ``A_lp[:, :-1] θ ≤ b_lp`` certify: its
    smallest slack."""
    return float(np.min(b_lp - A_lp[:, :-1] @ theta))


class Workspace:
    """Buffers for testing candidates of one mpLDP, reused from candidate to candidate."""

    def __init__(self, problem, mpqp, region_radius, exhaustive):
        self.problem, self.mpqp = problem, mpqp
        self.region_radius = region_radius
        self.exhaustive = exhaustive
        m, p, nt = problem.m, len(problem.theta_b), problem.ntheta
        self.A_lp = np.zeros((m + p, nt + 1))
        self.b_lp = np.zeros(m + p)
        self.A_lp[m:, :nt] = problem.theta_A
        self.A_lp[m:, nt] = 1.0
        self.b_lp[m:] = problem.theta_b
        self.flags = np.zeros(m, dtype=np.int8)
        self.alpha = np.zeros(m)
        self.is_active = np.zeros(m, dtype=bool)
        self.moves = np.zeros(m, dtype=np.int64)
        self.everything = tuple(range(m))
        self.no_vertices = np.zeros((0, nt))

    def _rows(self, active):
        """Run the kernel on ``active``: its status, the dependency's pivot, and the index array."""
        P = self.problem
        idx = np.array(active, dtype=np.int64)
        self.is_active[idx] = True
        try:
            status, pivot = candidate_rows(P.K, P.M, P.D, P.d_scale, P.nz, idx, self.is_active, self.A_lp, self.b_lp,
                                           self.flags, self.alpha)
        finally:
            self.is_active[idx] = False
        return status, pivot, idx

    def test(self, active):
        """The :class:`Outcome` of one candidate (a sorted tuple of mpLDP rows), decided by DAQP.

        The reference path: :func:`evaluate` uses the compiled test and comes here only where
        that test could not certify its answer.
        """
        P = self.problem
        status, pivot, idx = self._rows(active)
        if status == DEPENDENT:
            return self._dependent(active, pivot, self.alpha)
        if status == CONSTANT_INFEASIBLE:
            return INFEASIBLE
        live = np.flatnonzero(self.b_lp < FREE)
        A, b = self.A_lp[live, :-1], self.b_lp[live]
        theta, t = _daqp.chebyshev_lp(self.A_lp, self.b_lp, P.lo, P.hi, T_MAX)
        if t is None or abs(t) < LP_TRUST:
            # DAQP cycled, or its answer is within its tolerance of thin: cddlib's certified LP
            theta, t = chebyshev_ball(*self._with_box(A, b))
            if theta is None:  # empty; searched through if only by rounding
                relaxed, _ = chebyshev_ball(*self._with_box(A, b + FEASIBILITY_TOL))
                return INFEASIBLE if relaxed is None else self._thin(active, self.flags)
        if t < -FEASIBILITY_TOL:
            return INFEASIBLE
        if t <= self.region_radius:
            return self._thin(active, self.flags)
        return self._region(active, idx)

    def _dependent(self, active, pivot, alpha):
        n = dependent_moves(np.array(active, dtype=np.int64), pivot, alpha, self.exhaustive, self.moves)
        return Outcome(Kind.DEPENDENT, (), tuple(self.moves[:n].tolist()), None)

    def _region(self, active, idx, hint=None, radius=np.nan, walked=False):
        """The full-dimensional critical set of ``active`` (kernel rows in the buffers);
        ``hint`` is a point of it certified by the compiled test, if any, and the centre of
        its Chebyshev ball where ``radius`` is not NaN (``walked``: the walk about it has
        failed already, :func:`_walked_regions`)."""
        P = self.problem
        flags = self.flags
        live = np.flatnonzero(self.b_lp < FREE)
        A_live, b = self.A_lp[live], self.b_lp[live]
        A = A_live[:, :-1]
        if not np.isnan(radius):
            theta, t = hint, radius
        else:
            theta, t = _daqp.chebyshev_lp(A_live, b, P.lo, P.hi, T_MAX)
        # The radius the centre certifies (unit rows): DAQP's t can exceed it by DAQP's
        # tolerance and cddlib's float LP by its rounding, and the region is stored with this
        # ball.  Where DAQP's leaves it short of the thinness bound, cddlib's certified LP
        # gives the ball; where that does not clear the bound either, the set is thin.
        certified = -np.inf if t is None else _radius_at(A_live, b, theta)
        if certified <= self.region_radius:
            theta, t = chebyshev_ball(*self._with_box(A, b))
            if theta is None and hint is not None:  # cddlib lost it to rounding: the certified point
                theta, t = hint, _radius_at(A_live, b, hint)
            if theta is None:
                return self._thin(active, flags)
            certified = _radius_at(A_live, b, theta)
        if certified <= self.region_radius:
            return self._thin(active, flags)
        t = min(float(t), certified)
        if t < MINREP_TRUST:
            # a sliver: scaled to its width, its long sides lie 1e5 widths or more away, too
            # far for DAQP's tolerance (on coupled_masses(N=8) it left a 2.8e-8 sliver
            # unbounded).  The walk decides about the certified centre; where it cannot,
            # Qhull's dual hull, ten times dearer, about the compiled Chebyshev centre (about
            # cddlib's ball where there is none, or where it is off centre).
            facet = None if walked else _walked(A, b, theta)
            if facet is None and not t >= 0.5 * radius:  # Qhull wants a well-centred point: cddlib's ball
                ball = chebyshev_ball(*self._with_box(A, b))
                if ball[0] is not None and ball[1] > self.region_radius:
                    theta, t = ball
            if facet is None:  # about the compiled Chebyshev centre, or cddlib's
                facet = _unwalked(A, b, theta, t, True)
            keep = live[facet]
            Ak, bk = self.A_lp[keep], self.b_lp[keep]
            certified = _radius_at(Ak, bk, theta)  # on the rows kept, about the centre used
            if certified <= self.region_radius:
                return self._thin(active, flags)
            t = min(float(t), certified)
        else:
            keep = live[_irredundant(A, b, theta, t, walk=not walked)]
            Ak, bk = self.A_lp[keep], self.b_lp[keep]
        identical = tuple(j for j in np.flatnonzero(flags == ROW_IDENTICAL).tolist() if j not in active)
        rows = RegionRows(Ak[:, :-1], bk, keep, theta, t, identical)
        if identical:
            T = sorted(set(active).union(identical))
            if not is_independent(P, T):
                rows = self._union_of_bases(T, rows)
                self._rows(active)  # the buffers again hold this candidate's rows
        region = (active, rows)  # built with the chunk's other regions (evaluate)
        key = tuple(sorted(set(active).union(identical))) if identical else active
        return self._region_outcome(active, idx, keep, self.A_lp, self.b_lp, region, key)

    def _region_outcome(self, active, idx, keep, A_lp, b_lp, region, key):
        """The :class:`Outcome` of a full-dimensional candidate whose region has the facet rows
        ``keep`` (the candidate's kernel rows ``A_lp``, ``b_lp``): its moves are the drops of
        its λ facets, the adds of its μ facets and the swaps of those adds that make the set
        dependent, from the batch's kernel (:func:`_walked_moves`) for this one region, without
        vertices (so its swaps are not filtered), all moves if exhaustive."""
        P = self.problem
        if self.exhaustive:
            return Outcome(Kind.REGION, self._all_adds(active), active, region, key)
        one = Walked({}, np.zeros(1, dtype=np.int64), np.asarray(keep, dtype=np.int64),
                     np.array([0, len(keep)], dtype=np.int64), np.zeros((1, P.ntheta)), self.no_vertices,
                     np.zeros(2, dtype=np.int64))
        adds, drops, swaps = _walked_moves(P, one, idx, np.array([0, len(idx)], dtype=np.int64), A_lp[None, :P.m],
                                           b_lp[None, :P.m])[0]
        return Outcome(Kind.REGION, adds, drops, region, key, swaps=swaps)

    def _union_of_bases(self, T, rows):
        """The region where the dependent set ``T`` is active: the union of its bases' parts.

        Every basis ``B ⊆ T`` (``rank T`` independent rows) whose multipliers are non-negative
        somewhere covers a part ``{λ_B ≥ 0, μ_j ≥ 0 (j ∉ T)}``; by Carathéodory's theorem the
        parts cover the region, which is convex, and each facet of it lies on a facet of a
        part.  So the region is the intersection of the parts' facet rows that hold on every
        part.  With more than ``MAX_BASES`` bases, ``rows`` (one part) stands for the region.
        """
        P = self.problem
        rank = int(np.sum(np.linalg.eigvalsh(P.K[np.ix_(T, T)]) > RANK_TOL))
        bases = list(itertools.islice(itertools.combinations(T, rank), MAX_BASES + 1))
        if len(bases) > MAX_BASES:
            return rows
        parts = []
        for B in bases:
            # a nearly dependent basis has multipliers of rounding noise: not a part
            if np.linalg.eigvalsh(P.K[np.ix_(B, B)])[0] < WELL_CONDITIONED:
                continue
            status, _, _ = self._rows(B)
            if status != OK_STATUS:
                continue
            # the rows of T outside B are identically zero on the part (not live), unless
            # rounding makes them only nearly dependent: then they bound the part too
            live = np.flatnonzero(self.b_lp < FREE)
            A, b = self.A_lp[live, :-1], self.b_lp[live]
            theta, t = _daqp.chebyshev_lp(self.A_lp[live], b, P.lo, P.hi, T_MAX)
            if t is None or abs(t) < LP_TRUST:
                theta, t = chebyshev_ball(*self._with_box(A, b))
            if theta is None or t <= self.region_radius or np.min(b - A @ theta) <= 0:
                continue
            # a sliver's rows as in _region
            keep = _irredundant(A, b, theta, t)
            parts.append((A[keep], b[keep], live[keep]))
        if not parts:
            return rows
        A = np.vstack([a for a, _, _ in parts])
        b = np.concatenate([b_ for _, b_, _ in parts])
        ids = np.concatenate([i for _, _, i in parts])
        valid = np.ones(len(b), dtype=bool)
        for PA, Pb, _ in parts:
            valid &= reaches(A, b, PA, Pb) <= MERGE_TOL * (1.0 + np.abs(b))
        A, b, ids = A[valid], b[valid], ids[valid]
        keep = ~_daqp.redundant_rows(A, b)
        A, b, ids = A[keep], b[keep], ids[keep]
        theta, t = chebyshev_ball(*self._with_box(A, b))
        if theta is None:
            return rows
        return RegionRows(A, b, ids, theta, float(t), rows.identical)

    def _with_box(self, A, b):
        n = self.problem.ntheta
        return np.vstack([A, np.eye(n), -np.eye(n)]), np.concatenate([b, self.problem.hi, -self.problem.lo])

    def _thin(self, active, flags):
        """A lower-dimensional critical set (kernel rows in the buffers, no point of it known):
        every drop, and the adds of every row that is not constant (:func:`thin_moves`)."""
        n_adds, n_drops = thin_moves(np.array(active, dtype=np.int64), self.problem.nz, flags, self.A_lp,
                                     self.b_lp, np.zeros(self.problem.ntheta), False, self.exhaustive, self.moves)
        moves = self.moves[:n_adds + n_drops].tolist()
        return Outcome(Kind.THIN, tuple(moves[:n_adds]), tuple(moves[n_adds:]), None)

    def _all_adds(self, active):
        return tuple(j for j in self.everything if j not in active) if len(active) <= self.problem.nz else ()


class Walked(NamedTuple):
    """The regions that the batch walk decided alone (:func:`_walked_regions`): their rows by
    candidate index, and for their moves (:func:`_walked_moves`) their candidates, facet rows
    (region ``i``'s are ``facet_ids[facet_ptr[i]:facet_ptr[i + 1]]``), Chebyshev centres and
    vertices about them (``V[v_ptr[i]:v_ptr[i + 1]]``), in θ."""

    rows: dict
    cands: np.ndarray  # (k,)
    facet_ids: np.ndarray  # (facet rows,)
    facet_ptr: np.ndarray  # (k + 1,)
    centres: np.ndarray  # (k, nθ)
    V: np.ndarray  # (vertices, nθ)
    v_ptr: np.ndarray  # (k + 1,)


def _walked_regions(P, candidates, chosen, live_A, live_b, flags, thetas, radii, region_radius):
    """The full-dimensional candidates ``chosen`` (indices into ``candidates``, with the
    outputs of :func:`~empc._candidate.evaluate_batch`) that the walk decides alone, as
    :class:`Walked`: their minimal rows and vertices from one compiled call
    (:func:`empc._facets.minimal_rows_batch`) about their compiled Chebyshev centres.

    They are what :meth:`Workspace._region` would make of them, without its Python per
    region: each has a Chebyshev ball (not NaN) whose certified radius clears the thinness
    bound, no row identically weakly active, at most :data:`WALK_MAX_DIM` parameters, and a
    walk that passed its self-checks.  The rest go through :meth:`Workspace._region`, with
    the set of those whose walk failed (returned second), which it does not walk again.
    """
    nt, m, p = P.ntheta, P.m, len(P.theta_b)
    nothing = Walked({}, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64),
                     np.zeros((0, nt)), np.zeros((0, nt)), np.zeros(1, dtype=np.int64))
    chosen = chosen[~np.isnan(radii[chosen])]
    if not 2 <= nt <= WALK_MAX_DIM or not len(chosen):
        return nothing, set()
    # each candidate's live rows, then the parameter rows (as in Workspace.A_lp)
    n = len(chosen)
    walk, certified = np.zeros(n, dtype=bool), np.zeros(n)
    A_rows, b_rows = np.empty((n * (m + p), nt)), np.empty(n * (m + p))
    ids, row_ptr = np.empty(n * (m + p), dtype=np.int64), np.zeros(n + 1, dtype=np.int64)
    k = walk_rows(live_A, live_b, chosen, P.theta_A, P.theta_b, thetas, region_radius, walk, certified, A_rows, b_rows,
                  ids, row_ptr)
    if not k:
        return nothing, set()
    chosen, radius, row_ptr = chosen[walk], np.minimum(radii[chosen], certified)[walk], row_ptr[:k + 1]
    A_rows, b_rows, ids = A_rows[:row_ptr[k]], b_rows[:row_ptr[k]], ids[:row_ptr[k]]
    facet = np.zeros(len(b_rows), dtype=bool)
    status = np.zeros(k, dtype=np.int64)
    centres = thetas[chosen]
    v_ptr = np.zeros(k + 1, dtype=np.int64)
    V = _facets.minimal_rows_batch(A_rows, b_rows, row_ptr, centres, WALK_TOL, WALK_BASES, facet, status, v_ptr)
    A_rows, b_rows, ids = A_rows[facet], b_rows[facet], ids[facet]
    kept = np.zeros(k + 1, dtype=np.int64)
    np.cumsum(np.add.reduceat(facet, row_ptr[:-1]), out=kept[1:])
    good = status == _facets.OK
    failed = set(chosen[~good].tolist())
    for i in np.flatnonzero(good & np.any(flags[chosen] == ROW_IDENTICAL, axis=1)).tolist():
        c = chosen[i]  # a row identically weakly active on the region: Workspace._region
        good[i] = set(np.flatnonzero(flags[c] == ROW_IDENTICAL).tolist()) <= set(candidates[c])
    take = np.flatnonzero(good)
    cands, radius, kept_list = chosen.tolist(), radius.tolist(), kept.tolist()
    rows = {cands[i]: RegionRows(A_rows[kept_list[i]:kept_list[i + 1]], b_rows[kept_list[i]:kept_list[i + 1]],
                                 ids[kept_list[i]:kept_list[i + 1]], centres[i], radius[i], ())
            for i in take.tolist()}
    facet_ptr, taken_v_ptr = np.zeros(len(take) + 1, dtype=np.int64), np.zeros(len(take) + 1, dtype=np.int64)
    np.cumsum(np.diff(kept)[take], out=facet_ptr[1:])
    np.cumsum(np.diff(v_ptr)[take], out=taken_v_ptr[1:])
    return Walked(rows, chosen[take], ids[np.repeat(good, np.diff(kept))], facet_ptr, centres[take],
                  V[:v_ptr[-1]][np.repeat(good, np.diff(v_ptr))], taken_v_ptr), failed


def _walked_move_arrays(P, walked, flat, ptr, live_A, live_b):
    """The moves of each region of ``walked``, in its order, from one compiled call
    (:func:`~empc._candidate.region_moves`; ``flat``, ``ptr``: the batch's active sets,
    ``live_A``, ``live_b``: its kernel rows): ``(adds, add_ptr, drops, drop_ptr, swaps,
    swap_ptr)``, region ``i``'s adds ``adds[add_ptr[i]:add_ptr[i + 1]]``, its swaps rows
    ``(j, q)`` of ``swaps``, shape (·, 2)."""
    k, n_rows = len(walked.cands), len(walked.facet_ids)
    drops, adds = np.empty(n_rows, dtype=np.int64), np.empty(n_rows, dtype=np.int64)
    swaps = np.empty((n_rows * (P.nz + 1), 2), dtype=np.int64)
    drop_ptr, add_ptr, swap_ptr = (np.zeros(k + 1, dtype=np.int64) for _ in range(3))
    region_moves(P.K, P.M, P.D, P.nz, flat, ptr, walked.cands, walked.facet_ids, walked.facet_ptr, live_A, live_b,
                 walked.centres, walked.V, walked.v_ptr, drops, drop_ptr, adds, add_ptr, swaps, swap_ptr)
    return adds[:add_ptr[-1]], add_ptr, drops[:drop_ptr[-1]], drop_ptr, swaps[:swap_ptr[-1]], swap_ptr


def _walked_moves(P, walked, flat, ptr, live_A, live_b):
    """The moves ``(adds, drops, swaps)`` (tuples) of each region of ``walked``, by candidate
    index (:func:`_walked_move_arrays`)."""
    adds, add_ptr, drops, drop_ptr, swaps, swap_ptr = _walked_move_arrays(P, walked, flat, ptr, live_A, live_b)
    drops, adds, swaps = drops.tolist(), adds.tolist(), list(map(tuple, swaps.tolist()))
    drop_ptr, add_ptr, swap_ptr = drop_ptr.tolist(), add_ptr.tolist(), swap_ptr.tolist()
    return {c: (tuple(adds[add_ptr[i]:add_ptr[i + 1]]), tuple(drops[drop_ptr[i]:drop_ptr[i + 1]]),
                tuple(swaps[swap_ptr[i]:swap_ptr[i + 1]]))
            for i, c in enumerate(walked.cands.tolist())}


#: The kinds of :class:`Kind`, by their codes in :class:`PackedOutcomes`.
KINDS = tuple(Kind)
_CODE = {kind: code for code, kind in enumerate(KINDS)}


class PackedOutcomes(NamedTuple):
    """The :class:`Outcome` of each of a batch's ``n`` candidates as arrays, without their
    regions: what a worker sends back with the batch's
    :class:`~empc._critical_region.RegionBatch`, and :func:`with_regions` turns into
    outcomes.  On coupled_masses(N=10), pickling its 15,142 outcomes as objects took 27 ms
    and loading them 24 ms.

    Candidate ``c`` is of kind ``KINDS[kinds[c]]``; its adds are
    ``adds[add_ptr[c]:add_ptr[c + 1]]``, its drops and swaps (rows ``(j, q)``) likewise.
    ``keys`` maps a full-dimensional candidate to its key where that is not the candidate.
    """

    kinds: np.ndarray  # (n,) int8
    by_daqp: np.ndarray  # (n,) bool
    adds: np.ndarray  # (·,) int64
    add_ptr: np.ndarray  # (n + 1,)
    drops: np.ndarray  # (·,) int64
    drop_ptr: np.ndarray  # (n + 1,)
    swaps: np.ndarray  # (·, 2) int64
    swap_ptr: np.ndarray  # (n + 1,)
    keys: dict


def _segments(n, parts, width=()):
    """One flat array of ``n`` candidates' segments, and its pointers, shape (n + 1,), from
    ``parts``: ``(cands, counts, values)``, ``values`` the segments (rows of shape ``width``)
    of the distinct candidates ``cands``, ascending, one after another."""
    counts = np.zeros(n, dtype=np.int64)
    for cands, c, _ in parts:
        counts[cands] = c
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    flat = np.zeros((int(ptr[-1]), *width), dtype=np.int64)
    for cands, c, values in parts:
        if len(values):  # entry t of values is entry t - (its segment's start in values) of its segment
            flat[np.arange(len(values)) + np.repeat(ptr[cands] - (np.cumsum(c) - c), c)] = \
                np.reshape(values, (-1, *width))
    return flat, ptr


def evaluate(problem, mpqp, candidates, region_radius, exhaustive):
    """:class:`Outcome` of each candidate in ``candidates`` (a list of sorted tuples), in order,
    with its :class:`~empc.Region` where it is full-dimensional (:func:`evaluate_packed`)."""
    packed, batch = evaluate_packed(problem, mpqp, candidates, region_radius, exhaustive)
    return with_regions(packed, batch.regions(problem.row_sources, mpqp.nu), candidates)


def with_regions(packed, regions, candidates):
    """The :class:`Outcome` of each of ``candidates`` from ``packed``
    (:class:`PackedOutcomes`), with the regions of the full-dimensional ones (in order)."""
    regions = iter(regions)
    adds, drops = packed.adds.tolist(), packed.drops.tolist()
    swaps = list(map(tuple, packed.swaps.tolist()))
    a, d, w = packed.add_ptr.tolist(), packed.drop_ptr.tolist(), packed.swap_ptr.tolist()
    keys, region_kind = packed.keys, Kind.REGION
    out = []
    for c, (kind, by_daqp) in enumerate(zip(packed.kinds.tolist(), packed.by_daqp.tolist())):
        kind = KINDS[kind]
        if kind is Kind.INFEASIBLE and not by_daqp and a[c] == a[c + 1] and d[c] == d[c + 1]:
            out.append(INFEASIBLE)  # a dead end, most candidates: one shared outcome
            continue
        region, key = (next(regions), keys.get(c, candidates[c])) if kind is region_kind else (None, None)
        out.append(Outcome(kind, tuple(adds[a[c]:a[c + 1]]), tuple(drops[d[c]:d[c + 1]]), region, key, by_daqp,
                           tuple(swaps[w[c]:w[c + 1]])))
    return out


def evaluate_packed(problem, mpqp, candidates, region_radius, exhaustive):
    """The outcomes of the candidates in ``candidates`` (a list of sorted tuples), in order, as
    :class:`PackedOutcomes`, and the regions of the full-dimensional ones, in order, as a
    :class:`~empc._critical_region.RegionBatch`: what a worker sends back.

    The compiled batch (:func:`empc._candidate.evaluate_batch`) decides every candidate whose
    least-distance tests it can certify; the rest go through DAQP (:meth:`Workspace.test`).
    """
    ws = Workspace(problem, mpqp, region_radius, exhaustive)
    P = problem
    n, m, nt = len(candidates), P.m, P.ntheta
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum([len(a) for a in candidates], out=ptr[1:])
    flat = np.fromiter(itertools.chain.from_iterable(candidates), dtype=np.int64, count=int(ptr[-1]))
    kinds = np.empty(n, dtype=np.int8)
    flags = np.empty((n, m), dtype=np.int8)
    thetas = np.zeros((n, nt))
    radii = np.full(n, np.nan)
    moves = np.zeros((n, m), dtype=np.int64)
    n_adds = np.zeros(n, dtype=np.int64)
    n_drops = np.zeros(n, dtype=np.int64)
    live_A = np.zeros((n, m, nt + 1))
    live_b = np.zeros((n, m))
    evaluate_batch(P.K, P.M, P.D, P.d_scale, P.nz, P.theta_A, P.theta_b, P.lo, P.hi, region_radius, FEASIBILITY_TOL,
                   T_MAX, exhaustive, flat, ptr, kinds, flags, thetas, radii, moves, n_adds, n_drops, live_A, live_b)
    walked, failed = _walked_regions(P, candidates, np.flatnonzero(kinds == KIND_REGION), live_A, live_b, flags,
                                     thetas, radii, region_radius)
    adds, drops, swaps = [], [], []  # (candidates, counts, values) of each source of moves
    codes = np.full(n, _CODE[Kind.INFEASIBLE], dtype=np.int8)
    by_daqp = np.zeros(n, dtype=bool)
    # dead ends, lower-dimensional and dependent sets: the compiled batch's moves
    codes[kinds == KIND_DEPENDENT], codes[kinds == KIND_THIN] = _CODE[Kind.DEPENDENT], _CODE[Kind.THIN]
    moved = np.flatnonzero((kinds == KIND_DEPENDENT) | (kinds == KIND_THIN))
    column = np.arange(m)
    adds.append((moved, n_adds[moved], moves[moved][column < n_adds[moved, None]]))
    drops.append((moved, n_drops[moved], moves[moved][(column >= n_adds[moved, None])
                                                      & (column < (n_adds + n_drops)[moved, None])]))
    found = {}  # candidate index -> the region's (active, rows), or its region
    if not exhaustive and len(walked.cands):  # regions the batch walk decided, with their moves
        w_adds, w_add_ptr, w_drops, w_drop_ptr, w_swaps, w_swap_ptr = _walked_move_arrays(P, walked, flat, ptr,
                                                                                           live_A, live_b)
        codes[walked.cands] = _CODE[Kind.REGION]
        adds.append((walked.cands, np.diff(w_add_ptr), w_adds))
        drops.append((walked.cands, np.diff(w_drop_ptr), w_drops))
        swaps.append((walked.cands, np.diff(w_swap_ptr), w_swaps))
        found.update((c, (candidates[c], walked.rows[c])) for c in walked.cands.tolist())
    keys, rest, rest_adds, rest_drops, rest_swaps = {}, [], [], [], []
    for c in np.flatnonzero((kinds != KIND_INFEASIBLE) & (codes == _CODE[Kind.INFEASIBLE])).tolist():
        active = candidates[c]  # what the batch did not decide alone, one by one
        if c in walked.rows:  # an exhaustive search: every move
            rows = walked.rows[c]
            outcome = ws._region_outcome(active, np.array(active, dtype=np.int64), rows.row_ids, live_A[c],
                                         live_b[c], (active, rows), active)
        elif kinds[c] == KIND_REGION:
            ws.A_lp[:m], ws.b_lp[:m], ws.flags[:] = live_A[c], live_b[c], flags[c]
            outcome = ws._region(active, np.array(active, dtype=np.int64), thetas[c], radii[c], c in failed)
        else:
            outcome = ws.test(active)._replace(by_daqp=True)
        codes[c], by_daqp[c] = _CODE[outcome.kind], outcome.by_daqp
        if outcome.kind is Kind.REGION:
            found[c] = outcome.region
            if outcome.key != active:
                keys[c] = outcome.key
        rest.append(c)
        rest_adds.append(outcome.adds)
        rest_drops.append(outcome.drops)
        rest_swaps.append(outcome.swaps)
    rest = np.array(rest, dtype=np.int64)
    for parts, of_rest in ((adds, rest_adds), (drops, rest_drops), (swaps, rest_swaps)):
        parts.append((rest, np.array([len(x) for x in of_rest], dtype=np.int64),
                      np.array([v for x in of_rest for v in x], dtype=np.int64)))
    adds, add_ptr = _segments(n, adds)
    drops, drop_ptr = _segments(n, drops)
    swaps, swap_ptr = _segments(n, swaps, (2,))
    packed = PackedOutcomes(codes, by_daqp, adds, add_ptr, drops, drop_ptr, swaps, swap_ptr, keys)
    return packed, region_batch(P, mpqp, [found[c] for c in sorted(found)])
