"""Batch point location in a polytopic partition: stacked halfspaces and a binary search tree.

Both structures answer, for a batch of points ``X`` of shape ``(N, nx)``, the index of a region
containing each point (``-1`` outside every region).  A point on a boundary shared by several
regions gets the candidate region in which it is *most interior* (smallest worst row
violation; ties go to the lowest region index), so both methods return the same region
except on exact ties.  The law is continuous there, so ``u`` agrees either way; the gradient
is that region's ``K``.

The scan and the tree answer through the compiled loops over states of :mod:`empc._locate`
(numba, one core, no per-state Python); :class:`RegionStack` works in chunks of points with
numpy, so its memory stays bounded for any batch size.

The stacked layout (each region's rows padded to a common count) and the rule that picks the
region a point is most inside are shared by :class:`StackedHalfspaces` (a partition's scan),
:class:`BinarySearchTree` (the exact test in its leaves), :class:`RegionStack` (the regions a
walk has found so far) and :meth:`learn.regions.NetRegions.locate`.
"""

import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _locate, _tree_build, _vertices
from ._hrep import quantized_unique, unit_rows, vertices
from ._validation import KeepsArraysReadOnly, as_count
from .exceptions import SolverError

__all__ = ["StackedHalfspaces", "BinarySearchTree", "LawGrid", "CellIndex", "RegionStack", "LOCATORS"]

#: No bound on the tree's build (nodes, work).
_BIG = 2**62
#: A vertex this close to a row of the domain (relative to the domain's size) lies on it, for
#: the rows a leaf of the tree tests: a row kept needlessly costs time, one dropped an answer.
DOMAIN_TOUCH_TOL = 1e-7
#: Bases the compiled vertex walk visits per region before it leaves the region to Qhull.
MAX_BASES = 20_000
#: The walk serves partitions in at most this many dimensions, Qhull the others: up to 8 the
#: walk's first ``evaluate`` was faster on the measured partitions (random_mpc 5- to 8-D, the
#: 5- to 8-D fuzz problems), in 10-D no faster (regions past ``MAX_BASES`` cost the walk, then
#: Qhull).  (It was 4 while a first lookup in 6 and 8 dimensions did not end: issue 15.)
MAX_WALK_DIM = 8
#: A row is through a vertex within this fraction of the region's size, and the walk's
#: degenerate vertices that close are one (Qhull's are merged at the same, :func:`vertices`).
VERTEX_TOL = 1e-9
#: Row violations formed at once by :class:`RegionStack` (32 MiB).
CHUNK_ENTRIES = 2**22
#: Cells of the grids in front of the tree (:class:`LawGrid`, 16 bytes a cell and its crossing
#: rows: 4-6 MiB on the benchmark partitions) and the scan (:class:`CellIndex`), in at most
#: ``GRID_MAX_DIM`` dimensions: in 6-D a grid has 8 cells per axis, and the cell index of the
#: 4,514-region 6-state partition took 12 s to build.  A grid is built by the first lookup of
#: at least ``GRID_MIN_STATES`` states.  Its build (0.04-0.11 s for the law grid on the
#: benchmark partitions, 0.6-1.0 s for the cell index of the 14,623 regions of coupled_masses N=10)
#: can cost more than that call saves, once: a call of 10⁶ states, or the calls that follow,
#: repay it (``benchmarks/RESULTS.md``).
GRID_CELLS = 2**18
GRID_MAX_DIM = 4
GRID_MIN_STATES = 2**16
#: Leaves a grid cell that straddles hyperplanes of the tree may reach for its law to be proven.
GRID_MAX_LEAVES = 64
#: A grid cell decides what lies farther than this inside (relative to the size of the grid's
#: box); lookups with a larger ``tol + side_tol`` do not use the grid.
GRID_MARGIN = 1e-7


def _padded(rows):
    """Rows ``[(A, b), …]`` of R sets padded to a common count: A (R, m, nx), b (R, m).

    A set's pad rows repeat its last row, so that the largest violation over the padded rows
    is exactly the set's own (a pad row ``0·x ≤ 1`` would cap it at -1).
    """
    m = max(len(b) for _, b in rows)
    nx = rows[0][0].shape[1]
    A_pad = np.zeros((len(rows), m, nx))
    b_pad = np.ones((len(rows), m))
    for i, (A, b) in enumerate(rows):
        k = len(b)
        A_pad[i, :k], b_pad[i, :k] = A, b
        if 0 < k < m:
            A_pad[i, k:], b_pad[i, k:] = A[-1], b[-1]
    return A_pad, b_pad


def _region_rows(regions):
    return [(r.polytope.A, r.polytope.b) for r in regions]


def _most_inside(worst, cand, tol):
    """Per point, the candidate with the smallest worst violation, if it is at most ``tol``.

    ``worst`` (N, c) are the candidates' largest row violations, ``cand`` (N, c) their region
    indices, or None when candidate ``j`` is region ``j``; ties go to the first candidate.
    Returns (N,) region indices, -1 for none.
    """
    best = np.argmin(worst, axis=1)
    rows = np.arange(len(worst))
    chosen = best if cand is None else cand[rows, best]
    return np.where(worst[rows, best] <= tol, chosen, -1)


@dataclass(frozen=True, eq=False)
class StackedHalfspaces(KeepsArraysReadOnly):
    """All regions' halfspaces in one matrix, with a bounding-box prefilter.

    For a chunk of points, the boxes of all regions are tested at once; the halfspaces are
    then evaluated only for the (point, region) pairs that pass, padded to the largest
    number of candidate regions per point in the chunk.

    Attributes
    ----------
    lb, ub : ndarray, shape (R, nx)
        Bounding boxes of the regions (from their vertices; ``∓inf`` for no prefilter).
    A_pad : ndarray, shape (R, m_max, nx)
    b_pad : ndarray, shape (R, m_max)
        Each region's rows, padded by repeating its last row.
    """

    lb: np.ndarray
    ub: np.ndarray
    A_pad: np.ndarray
    b_pad: np.ndarray

    @classmethod
    def build(cls, regions, region_vertices):
        """The scan of a partition's ``regions`` (unit-normal rows) with their vertices.

        Parameters
        ----------
        regions : sequence of Region
        region_vertices : sequence of ndarray (nv_r, nx) or None
            The vertices of each region, for its bounding box (none where None or empty).

        Returns
        -------
        StackedHalfspaces
        """
        nx = regions[0].polytope.dim
        known = [V is not None and len(V) > 0 for V in region_vertices]
        lb = np.array([V.min(axis=0) if k else np.full(nx, -np.inf) for V, k in zip(region_vertices, known)])
        ub = np.array([V.max(axis=0) if k else np.full(nx, np.inf) for V, k in zip(region_vertices, known)])
        A_pad, b_pad = _padded(_region_rows(regions))
        return cls(lb, ub, A_pad, b_pad)

    @classmethod
    def from_polytopes(cls, polytopes, boxes=None):
        """The scan of any polytopes of one dimension, their rows scaled to unit normals.

        Parameters
        ----------
        polytopes : sequence of Polytope
            At least one.
        boxes : (ndarray (R, nx), ndarray (R, nx)), optional
            Lower and upper corners of boxes around the polytopes; without them every polytope
            is a candidate for every point.

        Returns
        -------
        StackedHalfspaces
        """
        rows = [unit_rows(P.A, P.b)[:2] for P in polytopes]
        if boxes is None:
            n = polytopes[0].dim
            boxes = np.full((len(rows), n), -np.inf), np.full((len(rows), n), np.inf)
        return cls(np.asarray(boxes[0], dtype=float), np.asarray(boxes[1], dtype=float), *_padded(rows))

    @property
    def nbytes(self):
        """Bytes held by the arrays."""
        return self.lb.nbytes + self.ub.nbytes + self.A_pad.nbytes + self.b_pad.nbytes

    def locate(self, X, tol):
        """The region each point is most inside, among those whose box it is in (to ``tol``).

        Parameters
        ----------
        X : ndarray, shape (N, nx)
        tol : float
            Distance a point may lie outside a region's rows (and box) and still count as in it.

        Returns
        -------
        ndarray of int, shape (N,)
            Region indices, -1 where no region contains the point.
        """
        out = np.empty(len(X), dtype=np.int64)
        _locate.scan_locate(X, self.lb, self.ub, self.A_pad, self.b_pad, float(tol), out)
        return out


@dataclass(frozen=True, eq=False)
class BinarySearchTree(KeepsArraysReadOnly):
    """Binary search tree over the partition's distinct hyperplanes (Tøndel et al. 2003).

    Each inner node holds a hyperplane ``hᵀx ≤ β`` (left) / ``> β`` (right).  A node is split
    until its candidate regions share one affine law (or no hyperplane separates them
    further); a leaf keeps its candidate regions so the final, exact test (and the outside
    check) touches only those.

    Attributes
    ----------
    h : ndarray, shape (n_nodes, nx)
    beta : ndarray, shape (n_nodes,)
    children : ndarray of int, shape (n_nodes, 2)
        ``-1 - leaf`` encodes a leaf.
    leaf_candidates : ndarray of int, shape (n_leaves, c_max)
        Region indices, ``-1`` padded.
    depth : int
    leaf_law : ndarray of int, shape (n_leaves,)
        The law shared by all of a leaf's candidates, or -1 where they differ.
    side_tol : float
        A region with every vertex within ``side_tol`` of a hyperplane's side is sent to that
        side only: a state nearer a hyperplane on its path than ``side_tol`` plus the lookup's
        ``tol`` is tested against the candidates of both sides.

    Notes
    -----
    P. Tøndel, T. A. Johansen, A. Bemporad, "Evaluation of piecewise affine control via binary
    search tree", Automatica 39(5), 2003.  A region is sent to the side of a hyperplane that
    contains all its vertices, to both sides when the hyperplane cuts it; candidates are
    therefore a superset of the regions meeting a node's cell, and the exact leaf test keeps
    the answer exact.  Hyperplanes are chosen greedily to minimize the larger child
    (:func:`empc._tree_build.greedy_tree`).
    """

    h: np.ndarray
    beta: np.ndarray
    children: np.ndarray
    leaf_candidates: np.ndarray
    depth: int
    A_pad: np.ndarray
    b_pad: np.ndarray
    leaf_law: np.ndarray
    side_tol: float = 1e-9

    @classmethod
    def build(cls, regions, region_vertices, law_ids, tol=1e-9, max_nodes=None, max_work=None, deadline=None):
        """The tree of ``regions``, or None when it would need more than ``max_nodes`` inner
        nodes, read more than ``max_work`` entries of its table of region sides, or pass
        ``deadline`` while it fills that table (the build stops there).

        Parameters
        ----------
        regions : sequence of Region
        region_vertices : sequence of ndarray (nv_r, nx) or None
            Each region's vertices; None where they are unknown (the region then counts as cut
            by every hyperplane, so it is a candidate in every leaf it may meet: slower, exact).
        law_ids : ndarray of int, shape (R,)
        tol : float
            A vertex within ``tol`` of a hyperplane counts as on either side.
        max_nodes : int, optional
        max_work : int, optional
            Entries of the table (hyperplanes × regions) the greedy split may read, a bound on
            its time that does not depend on the machine's load (about 10⁹ a second).
        deadline : float, optional
            A :func:`time.perf_counter` reading.

        Returns
        -------
        BinarySearchTree or None
        """
        A_pad, b_pad = _padded(_region_rows(regions))
        # distinct hyperplanes, sign-normalized so that h and -h are one; quantum 1e-9 (rows
        # are unit normals, β in the units of x): a hyperplane split over two bins is kept
        # twice, which costs the greedy split one redundant candidate, never a wrong answer
        H, B = distinct_hyperplanes(regions)
        # side[k, r]: -1 region r entirely in hᵀx ≤ β, +1 entirely ≥, 0 cut
        side = np.zeros((len(B), len(regions)), dtype=np.int8)
        for r, V in enumerate(region_vertices):
            if V is None or not len(V):
                continue
            d = V @ H.T - B
            side[np.all(d <= tol, axis=0), r] = -1
            side[np.all(d >= -tol, axis=0), r] = 1
            if deadline is not None and r % 256 == 0 and time.perf_counter() > deadline:
                return None
        if deadline is not None and time.perf_counter() > deadline:
            return None
        node_k, children, leaves, max_depth, ok = _tree_build.greedy_tree(
            side, np.asarray(law_ids, dtype=np.int64), _BIG if max_nodes is None else int(max_nodes),
            _BIG if max_work is None else int(max_work))
        if not ok:
            return None
        nodes_h, nodes_b = H[node_k], B[node_k]
        # leaves are never empty: a split leaves each child at least one candidate
        counts = np.array([len(c) for c in leaves])
        starts = np.cumsum(counts) - counts
        flat = np.concatenate(list(leaves))
        leaf_candidates = np.full((len(leaves), counts.max()), -1, dtype=np.int64)
        leaf_rows = np.repeat(np.arange(len(leaves)), counts)
        leaf_candidates[leaf_rows, np.arange(len(flat)) - np.repeat(starts, counts)] = flat
        laws = np.asarray(law_ids)[flat]
        one_law = np.logical_and.reduceat(laws == np.repeat(laws[starts], counts), starts)
        leaf_law = np.where(one_law, laws[starts], -1).astype(np.int64)
        nx = regions[0].polytope.dim
        root_h = np.array(nodes_h).reshape(-1, nx)
        if not len(nodes_h):  # a single leaf: a dummy root that sends everything left to it
            root_h, nodes_b, children = np.zeros((1, nx)), [1.0], [[-1, -1]]
        return cls(root_h, np.array(nodes_b, dtype=float), np.array(children, dtype=np.int64),
                   leaf_candidates, max_depth, A_pad, b_pad, leaf_law, float(tol))

    @property
    def nbytes(self):
        return sum(a.nbytes for a in (self.h, self.beta, self.children, self.leaf_candidates, self.A_pad, self.b_pad))

    def locate(self, X, tol):
        """The region each point is most inside among its leaf's candidates (to ``tol``; among
        the candidates of every leaf within ``tol + side_tol`` for a point that near a
        hyperplane on its path).

        Parameters
        ----------
        X : ndarray, shape (N, nx)
        tol : float

        Returns
        -------
        ndarray of int, shape (N,)
            Region indices, -1 where no candidate contains the point.
        """
        M, c, child = self._descent_tables
        out = np.empty(len(X), dtype=np.int64)
        _locate.tree_locate(X, M, c, child, max(self.depth, 1), self.leaf_candidates, self.A_pad,
                            self.b_pad, float(tol), float(tol) + self.side_tol, out)
        return out

    @cached_property
    def _descent_tables(self):
        """Unit node hyperplanes ``M`` (n + 1, nx), ``c`` (n + 1,) with a last row that reads
        ``+inf``, and a child table (n + leaves, 2) in which node ``n + j`` is leaf ``j``,
        absorbing: every point takes ``depth`` steps (a single-leaf tree still one, through its
        dummy root), with no branch on its path (:func:`empc._locate._descend`)."""
        norms = np.linalg.norm(self.h, axis=1)
        norms[norms == 0] = 1.0
        n = len(self.h)
        child = np.where(self.children >= 0, self.children, n + (-1 - self.children))
        absorbing = np.repeat(np.arange(n, n + len(self.leaf_law))[:, None], 2, axis=1)
        M = np.vstack([self.h / norms[:, None], np.zeros((1, self.h.shape[1]))])
        return M, np.append(self.beta / norms, -np.inf), np.ascontiguousarray(np.vstack([child, absorbing]))

    def domain_rows(self, D, d, regions, region_vertices):
        """The rows a state of each leaf is tested against for the feasible set ``D x ≤ d``
        (unit rows) where the leaf decides its law (:meth:`evaluate_laws`).

        - A leaf with one candidate: that region's rows, where they are fewer than the
          domain rows it would test otherwise.  A state of the leaf's cell lies in the domain exactly when it lies in
          the region, the only one that can meet the cell.
        - Another leaf whose cell holds a vertex or the centre of a candidate (a point of the
          domain): the domain's rows on which a candidate has a vertex
          (:func:`empc._tree_build.leaf_domain_rows` gives the argument).
        - Any other leaf: every row of the domain.

        Parameters
        ----------
        D : ndarray, shape (m, nx)
        d : ndarray, shape (m,)
        regions : sequence of Region
        region_vertices : sequence of ndarray (nv_r, nx) or None

        Returns
        -------
        A : ndarray, shape (m + total region rows, nx)
        b : ndarray, shape (m + total region rows,)
            The domain's rows, then every region's (unit rows).
        row_ptr : ndarray of int64, shape (n_leaves + 1,)
        rows : ndarray of int64, shape (row_ptr[-1],)
            Leaf ``j`` tests the rows ``rows[row_ptr[j]:row_ptr[j + 1]]`` of ``(A, b)``.
        """
        touch = DOMAIN_TOUCH_TOL * (1.0 + np.max(np.abs(d), initial=0.0))
        touched = np.ones((len(regions), len(d)), dtype=bool)
        points = []
        for r, (region, V) in enumerate(zip(regions, region_vertices)):
            if V is not None and len(V):
                touched[r] = np.any(d - V @ D.T <= touch, axis=0)
                points.append(np.vstack([V, region.interior_point]))
            else:  # unknown vertices: every row, and its centre alone can witness the cell
                points.append(region.interior_point[None, :])
        ptr = np.zeros(len(points) + 1, dtype=np.int64)
        np.cumsum([len(p) for p in points], out=ptr[1:])
        norms = np.linalg.norm(self.h, axis=1)
        norms[norms == 0] = 1.0
        n_rows = np.array([r.polytope.n_constraints for r in regions], dtype=np.int64)
        first_row = len(d) + np.cumsum(n_rows) - n_rows
        row_ptr, rows = _tree_build.leaf_domain_rows(self.h / norms[:, None], self.beta / norms, self.children,
                                                 self.leaf_candidates, np.vstack(points), ptr, touched, 0.0,
                                                 first_row, n_rows)
        A = np.vstack([D] + [r.polytope.A for r in regions])
        b = np.concatenate([d] + [r.polytope.b for r in regions])
        return A, b, row_ptr, rows

    def evaluate_laws(self, X, tol, domain, law_ids, gains, offsets, u, J, grid=None):
        """Law index per point (-1 outside), skipping the region test where the leaf decides,
        with the law's ``u`` and gain written in the same pass.

        Exact for a *complete* partition with its exact feasible set ``domain`` (rows of unit
        norm): the union of the regions is then ``domain``, so a point of ``domain`` in a leaf's
        cell lies in one of the leaf's candidates, and where they all share one law that is
        the point's law.  Points within ``tol + side_tol`` of a hyperplane on their search path
        (tested among the candidates of both sides), or in a leaf with several laws, take the
        exact region test, so on boundaries the answer is the one :meth:`locate` gives.

        Parameters
        ----------
        X : ndarray, shape (N, nx)
        tol : float
        domain : tuple
            The rows each leaf tests for the feasible set, as :meth:`domain_rows` returns them.
        law_ids : ndarray of int, shape (n_regions,)
        gains : ndarray, shape (n_laws, nu, nx)
        offsets : ndarray, shape (n_laws, nu)
        u : ndarray, shape (N, nu) or (0, nu)
            Written with ``gains x + offsets`` (NaN outside) unless it has no rows.
        J : ndarray, shape (N, nu, nx) or (0, nu, nx)
            Written with the gains (NaN outside) unless it has no rows.
        grid : LawGrid, optional
            Cells that decide the law, or where the descent starts, for the points in them;
            unused where ``tol + side_tol`` exceeds its margin.

        Returns
        -------
        ndarray of int, shape (N,)
        """
        M, c, child = self._descent_tables
        law = np.empty(len(X), dtype=np.int64)
        reach = float(tol) + self.side_tol
        if grid is None or reach > grid.margin:
            grid = LawGrid.empty(X.shape[1])
        _locate.tree_evaluate(X, M, c, child, max(self.depth, 1), self.leaf_candidates, self.A_pad,
                              self.b_pad, float(tol), reach,
                              np.ascontiguousarray(domain[0], dtype=float),
                              np.ascontiguousarray(domain[1], dtype=float), domain[2], domain[3], self.leaf_law,
                              np.asarray(law_ids, dtype=np.int64), gains, offsets, grid.lo, grid.inv_step,
                              grid.shape, grid.law, grid.node, grid.depth, grid.row_ptr, grid.rows, law, u, J,
                              len(u) > 0, len(J) > 0)
        return law


@dataclass(frozen=True, eq=False)
class LawGrid(KeepsArraysReadOnly):
    """A uniform grid over the feasible set's bounding box in front of a search tree.

    Each cell holds the feasible set's rows that cross it, and either the law of every state
    in it that lies in the feasible set, or the tree node where the descent of its states
    starts.  A state's cell is found with ``nx`` multiply-adds, so a state of a cell that
    decides its law costs no descent, only its crossing rows (none inside the set), and every
    other state a shorter descent and fewer rows than its leaf's.  Each cell's claims are
    proven on the whole box by more than ``margin`` (:func:`empc._locate.law_grid`), so they
    hold for every state the cell holds, with rounding far below the margin.

    Attributes
    ----------
    lo, step, inv_step : ndarray, shape (nx,)
        The box's lowest corner, the cell widths and their inverses.
    shape : ndarray of int64, shape (nx,)
        Cells per axis (all zero: a grid with no cells).
    law : ndarray of int32, shape (n_cells,)
        The cell's law, -1 where the cell lies outside the feasible set, -2 where no law is
        proven.
    node, depth : ndarray of int32, shape (n_cells,)
        The node where the cell's descent starts, and its depth.
    row_ptr : ndarray of int32, shape (n_cells + 1,)
    rows : ndarray of int32, shape (row_ptr[-1],)
        Cell ``j``'s crossing rows are ``rows[row_ptr[j]:row_ptr[j + 1]]`` of the feasible set's.
    margin : float

    Notes
    -----
    F. Bayat, T. A. Johansen, A. A. Jalali, "Using hash tables to manage the time-storage
    complexity in a point location problem: application to explicit model predictive control",
    Automatica 47(3), 2011: a grid whose cells list what they meet, in front of the exact test.
    """

    lo: np.ndarray
    step: np.ndarray
    inv_step: np.ndarray
    shape: np.ndarray
    law: np.ndarray
    node: np.ndarray
    depth: np.ndarray
    row_ptr: np.ndarray
    rows: np.ndarray
    margin: float

    @classmethod
    def empty(cls, nx):
        """A grid with no cells: every state descends from the root."""
        zeros, none = np.zeros(nx), np.zeros(0, dtype=np.int32)
        return cls(zeros, zeros, zeros, np.zeros(nx, dtype=np.int64), none, none, none,
                   np.zeros(1, dtype=np.int32), none, 0.0)

    @classmethod
    def build(cls, tree, D, d, law_ids, lb, ub, cells=None):
        """The grid of about ``cells`` (default ``GRID_CELLS``) cells over the box ``[lb, ub]``,
        as many per axis.

        Parameters
        ----------
        tree : BinarySearchTree
        D : ndarray, shape (m, nx)
        d : ndarray, shape (m,)
            The feasible set's unit rows.
        law_ids : ndarray of int, shape (n_regions,)
        lb, ub : ndarray, shape (nx,)
            The box, ``lb < ub``.
        cells : int, optional

        Returns
        -------
        LawGrid
        """
        lb, ub, shape, step, margin = _grid_axes(lb, ub, cells)
        n_cells = int(np.prod(shape))
        law, node, depth = (np.empty(n_cells, dtype=np.int32) for _ in range(3))
        row_ptr = np.empty(n_cells + 1, dtype=np.int32)
        M, c, child = tree._descent_tables
        rows = _locate.law_grid(lb, step, shape, M, c, child, max(tree.depth, 1),
                                np.ascontiguousarray(D, dtype=float), np.ascontiguousarray(d, dtype=float),
                                tree.leaf_law, tree.leaf_candidates, tree.A_pad, tree.b_pad,
                                np.asarray(law_ids, dtype=np.int64), margin, GRID_MAX_LEAVES, law, node, depth,
                                row_ptr)
        return cls(lb, step, 1.0 / step, shape, law, node, depth, row_ptr, rows, float(margin))

    @property
    def nbytes(self):
        return sum(a.nbytes for a in (self.law, self.node, self.depth, self.row_ptr, self.rows))

    @property
    def decided(self):
        """The fraction of cells whose law (or outside) is proven."""
        return float(np.mean(self.law >= -1)) if len(self.law) else 0.0


@dataclass(frozen=True, eq=False)
class CellIndex(KeepsArraysReadOnly):
    """A uniform grid in front of a :class:`StackedHalfspaces` scan: each cell lists the
    regions that may meet it, so a state is tested against its cell's list, not against
    every region's box (Bayat, Johansen & Jalali 2011; :func:`empc._locate.cell_candidates`).

    The answers are the full scan's, for any ``tol`` up to ``margin``: a cell lists every
    region whose rows hold, to ``margin``, at one of its points, in increasing order.

    Attributes
    ----------
    lo, step, inv_step : ndarray, shape (nx,)
        The grid's lowest corner, the cell widths and their inverses.
    shape : ndarray of int64, shape (nx,)
        Cells per axis.
    ptr : ndarray of int64, shape (n_cells + 1,)
    regions : ndarray of int32, shape (ptr[-1],)
        Cell ``j`` lists ``regions[ptr[j]:ptr[j + 1]]``.
    margin : float
    """

    lo: np.ndarray
    step: np.ndarray
    inv_step: np.ndarray
    shape: np.ndarray
    ptr: np.ndarray
    regions: np.ndarray
    margin: float

    @classmethod
    def build(cls, scan, lb, ub, cells=None):
        """The index of ``scan`` on a grid of about ``cells`` (default ``GRID_CELLS``) cells
        over the box ``[lb, ub]``, as many per axis.

        Parameters
        ----------
        scan : StackedHalfspaces
        lb, ub : ndarray, shape (nx,)
            The box, ``lb < ub``.
        cells : int, optional

        Returns
        -------
        CellIndex
        """
        lb, ub, shape, step, margin = _grid_axes(lb, ub, cells)
        ptr, regions = _locate.cell_candidates(lb, step, shape, scan.lb, scan.ub, scan.A_pad, scan.b_pad, margin)
        return cls(lb, step, 1.0 / step, shape, ptr, regions, margin)

    @property
    def nbytes(self):
        return self.ptr.nbytes + self.regions.nbytes

    def locate(self, scan, X, tol):
        """:meth:`StackedHalfspaces.locate` through the index (``tol ≤ margin``).

        Parameters
        ----------
        scan : StackedHalfspaces
            The scan the index was built from.
        X : ndarray, shape (N, nx)
        tol : float

        Returns
        -------
        ndarray of int, shape (N,)
        """
        out = np.empty(len(X), dtype=np.int64)
        _locate.cell_scan_locate(np.ascontiguousarray(X, dtype=float), self.lo, self.inv_step, self.shape,
                                 self.ptr, self.regions, scan.lb, scan.ub, scan.A_pad, scan.b_pad, float(tol), out)
        return out


def _grid_axes(lb, ub, cells):
    """``(lb, ub, shape, step, margin)`` of a grid of about ``cells`` (default ``GRID_CELLS``)
    cells over ``[lb, ub]``, as many per axis, and its margin (``GRID_MARGIN`` relative to
    the box's size)."""
    lb, ub = np.asarray(lb, dtype=float), np.asarray(ub, dtype=float)
    nx = len(lb)
    per_axis = max(1, int(np.floor((GRID_CELLS if cells is None else cells) ** (1.0 / nx) + 1e-9)))
    shape = np.full(nx, per_axis, dtype=np.int64)
    margin = GRID_MARGIN * (1.0 + np.max(np.abs(np.concatenate([lb, ub]))))
    return lb, ub, shape, (ub - lb) / shape, float(margin)


class RegionStack:
    """The stacked rows of a growing list of regions, for a walk that locates points among the
    regions it has found so far (a mutable builder; :class:`StackedHalfspaces` is the frozen scan).

    Every region is a candidate for every point (no box prefilter), so the answer is the region
    the point is most inside over all regions, exactly.  The rows are held row-slot major,
    ``(m_max, capacity, dim)``, so that the largest violation per region is an elementwise
    maximum over ``m_max`` long vectors; appending costs amortized ``O(m dim)``, as the arrays
    double when full.

    Parameters
    ----------
    dim : int
        The dimension of the regions.
    """

    def __init__(self, dim):
        self.count = 0
        self._A = np.zeros((1, 8, dim))
        self._b = np.ones((1, 8))

    def append(self, A, b):
        """Add the region ``{A x ≤ b}``; its index is the count before.

        Parameters
        ----------
        A : ndarray, shape (m, dim)
            At least one row.
        b : ndarray, shape (m,)
        """
        k = len(b)
        width, cap, dim = self._A.shape
        if self.count == cap or k > width:
            new_cap, new_width = 2 * cap if self.count == cap else cap, max(width, k)
            A_new, b_new = np.zeros((new_width, new_cap, dim)), np.ones((new_width, new_cap))
            A_new[:width, :cap], b_new[:width, :cap] = self._A, self._b
            A_new[width:, :cap], b_new[width:, :cap] = self._A[-1], self._b[-1]  # pads repeat a row
            self._A, self._b = A_new, b_new
        i = self.count
        self._A[:k, i], self._b[:k, i] = A, b
        self._A[k:, i], self._b[k:, i] = A[-1], b[-1]
        self.count += 1

    def locate(self, X, tol):
        """The region each point is most inside (ties to the lowest index), if within ``tol``.

        Parameters
        ----------
        X : ndarray, shape (N, dim)
        tol : float
            Largest row violation that still counts as inside.

        Returns
        -------
        ndarray of int, shape (N,)
            Region indices, -1 where none contains the point.
        """
        out = np.full(len(X), -1, dtype=np.int64)
        if not self.count:
            return out
        width, cap, dim = self._A.shape
        flat = self._A.reshape(width * cap, dim)  # a view: one matrix-vector product per point
        b = self._b.reshape(width * cap, 1)
        chunk = max(1, CHUNK_ENTRIES // b.size)
        for s in range(0, len(X), chunk):
            x = X[s:s + chunk]
            # the unused slots beyond ``count`` are computed too (at most as many) and dropped
            worst = (flat @ x.T - b).reshape(width, cap, len(x)).max(axis=0)[:self.count].T
            out[s:s + chunk] = _most_inside(worst, None, tol)
        return out


#: Registry of point-location methods (the ``method`` argument of ``Partition.locate``).
LOCATORS = {"scan": StackedHalfspaces, "tree": BinarySearchTree}


def distinct_hyperplanes(regions):
    """The regions' distinct hyperplanes, sign-normalized (``h`` and ``-h`` are one, the first
    nonzero entry positive), equal to ``1e-9``: ``H`` (k, nx), ``B`` (k,)."""
    H = np.vstack([r.polytope.A for r in regions])
    B = np.concatenate([r.polytope.b for r in regions])
    lead = np.argmax(np.abs(H) > 1e-12, axis=1)
    sign = np.sign(H[np.arange(len(H)), lead])
    H, B = H * sign[:, None], B * sign
    first, _ = quantized_unique(np.hstack([H, B[:, None]]), 1e-9)
    return H[first], B[first]


def _walked_vertices(regions, max_bases):
    """The compiled walk's vertices of each region (:func:`empc._vertices.region_vertices`):
    a list of (nv_r, nx) arrays, None where the walk failed its self-checks or was not tried
    (nx = 1)."""
    out = [None] * len(regions)
    if not regions or not 2 <= regions[0].polytope.A.shape[1] <= MAX_WALK_DIM:
        return out
    nx = regions[0].polytope.A.shape[1]
    A = np.concatenate([r.polytope.A for r in regions])
    b = np.concatenate([r.polytope.b for r in regions])
    row_ptr = np.zeros(len(regions) + 1, dtype=np.int64)
    np.cumsum([len(r.polytope.b) for r in regions], out=row_ptr[1:])
    interior = np.array([r.interior_point for r in regions], dtype=float).reshape(len(regions), nx)
    V = np.empty((4 * (nx + 1) * len(regions), nx))
    ptr = np.zeros(len(regions) + 1, dtype=np.int64)
    status = np.zeros(len(regions), dtype=np.int64)
    start = 0
    while start < len(regions):
        start = _vertices.region_vertices(A, b, row_ptr, interior, VERTEX_TOL, max_bases, start, V, ptr, status)
        if start < len(regions):
            # the buffer filled up at region `start`: grow it so that this region fits whatever
            # its count (a region has at most max_bases vertices, one a basis), so every call
            # passes the region it stopped at and the loop ends after len(regions) + 1 calls at most.
            # (Growing only when start > 0 never grew it for a first region of more vertices than
            # it held, and the loop called the walk on that region for ever: issue 15.)
            V = np.concatenate([V, np.empty((max(len(V), ptr[start] + max_bases - len(V)), nx))])
    V.flags.writeable = False  # the regions' arrays are views of it
    for r in np.flatnonzero(status == _vertices.OK):
        out[r] = V[ptr[r]:ptr[r + 1]]
    return out


def region_vertices(regions, max_bases=None):
    """Vertices of each region: the compiled pivoting walk, Qhull (then cddlib) where it fails.

    Parameters
    ----------
    regions : sequence of Region
        Bounded, with an interior point each, all in the same dimension ``nx``.
    max_bases : int, optional
        Bases the walk may visit per region before it leaves the region to Qhull (default
        ``MAX_BASES``); at least 1.

    Returns
    -------
    list of ndarray (nv_r, nx) or None
        None for a region whose vertices none could compute: the walk failed a self-check
        (:mod:`empc._vertices`), and Qhull and cddlib failed from its interior point and from
        a fresh Chebyshev centre (a thin region, its point within rounding of a facet).  Its
        users then treat it as unbounded by a box (the scan) or cut by every hyperplane (the
        tree), which costs time, never an answer.  The walk's arrays are read-only.

    Raises
    ------
    ArgumentError, InvalidValueError
        If ``max_bases`` is not an integer of at least 1.

    Notes
    -----
    The walk (Balinski 1961; :mod:`empc._vertices`) visits each region's feasible bases: about
    11 µs a region in 4-D and 105 µs in 6-D on the benchmark partitions, where Qhull's halfspace
    intersection, called once a region, cost about 64 µs and 190 µs in the same run.  A region fails it where
    its self-checks fail (too few vertices, a row through fewer than ``nx`` of them, an
    ill-conditioned basis, too many bases, more than 64 rows); Qhull answers those (Barber,
    Dobkin & Huhdanpaa 1996).
    """
    out = _walked_vertices(regions, MAX_BASES if max_bases is None else as_count(max_bases, "max_bases", 1))
    for i, r in enumerate(regions):
        if out[i] is not None:
            continue
        try:
            out[i] = vertices(r.polytope.A, r.polytope.b, r.interior_point)
        except SolverError:
            try:  # from the set's own Chebyshev centre, which may lie deeper than the point kept
                out[i] = vertices(r.polytope.A, r.polytope.b)
            except SolverError:
                out[i] = None
    return out
