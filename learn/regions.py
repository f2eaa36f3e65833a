"""Exact linear regions of ReLU nets, their affine pieces, and the comparison with a partition.

A ReLU net is piecewise affine: on the set of inputs where every neuron keeps its sign (an
*activation region*, a convex polytope) it is the affine map ``x ↦ W x + c`` of that
activation pattern.  Two exact engines list the regions inside a polytope domain:

* ``"traversal"`` (any input dimension): start at an interior point, and from each region
  cross each facet that a neuron's hyperplane forms (one small LP for the facet's centre) into
  the neighbour; a hash set of patterns marks visited regions.  In general position the
  neighbour across a neuron's facet is unique (deeper neurons keep their sign on a facet's
  relative interior), so the walk reaches every region.
* ``"planar"`` (2-D inputs): split the domain polygon layer by layer by each neuron's line
  (exact convex-polygon clipping, no LPs), the fast route for plots and the paper's example.

Both return the same :class:`NetRegions`, whose regions are checked in the tests to agree.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

import empc
from empc.exceptions import ArgumentError, DimensionError, InfeasibleError, InvalidValueError
from empc.geometry import as_polytope, chebyshev_ball, facet_ball, hull_volume, minimal_rows, vertices
from empc.lookup import StackedHalfspaces
from empc.validation import KeepsArraysReadOnly, as_points, as_positive, read_only_view

from .models import check_finite, relu_layers

__all__ = ["ActivationRegion", "NetRegions", "PartitionComparison", "linear_regions", "compare_with_partition",
           "ENGINES"]


@dataclass(frozen=True, eq=False)
class ActivationRegion(KeepsArraysReadOnly):
    """One activation region of a net inside the domain.

    Attributes
    ----------
    pattern : ndarray of bool, shape (n_neurons,)
        Which hidden neurons are active (layer by layer).
    polytope : empc.Polytope
        The region (its closure), minimal H-representation.
    W : ndarray, shape (nu, nx)
    c : ndarray, shape (nu,)
        The net equals ``W x + c`` on the region.
    point : ndarray, shape (nx,)
        An interior point.
    """

    pattern: np.ndarray
    polytope: empc.Polytope
    W: np.ndarray
    c: np.ndarray
    point: np.ndarray
    _vertices: np.ndarray | None = field(default=None, repr=False)

    @cached_property
    def vertices(self):
        """Vertices, shape (k, nx) (counter-clockwise in 2-D)."""
        return self.polytope.vertices() if self._vertices is None else self._vertices

    @cached_property
    def volume(self):
        """Volume (area in 2-D, by the shoelace formula)."""
        if self.polytope.dim == 2:
            return _shoelace(self.vertices)
        return self.polytope.volume()

    @cached_property
    def bounds(self):
        """Bounding box ``(lo, hi)`` from the vertices."""
        V = self.vertices
        return read_only_view(V.min(axis=0)), read_only_view(V.max(axis=0))


def _shoelace(V):
    x, y = V[:, 0], V[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _polygon_halfspaces(V):
    """``(A, b)`` of a convex ccw polygon: one row per edge, unit outward normals."""
    E = np.roll(V, -1, axis=0) - V
    N = np.column_stack([E[:, 1], -E[:, 0]])
    length = np.linalg.norm(N, axis=1)
    keep = length > 0
    N = N[keep] / length[keep, None]
    return N, np.einsum("ij,ij->i", N, V[keep])


def _clip_polygon(V, A, b, tol):
    """The convex polygon ``V`` (ccw) intersected with ``{A x ≤ b}`` (Sutherland–Hodgman)."""
    for a, beta in zip(A, b):
        if len(V) == 0:
            break
        f = V @ a - beta
        if np.all(f <= tol):
            continue
        V, _ = _split_polygon(V, f, tol)
        if len(V) < 3:
            return np.zeros((0, 2))
    return V


def _weights(net):
    """``[(W, b), …]`` float64 numpy copies of the net's layers."""
    return [(lin.weight.detach().cpu().double().numpy().copy(), lin.bias.detach().cpu().double().numpy().copy())
            for lin in relu_layers(net)]


def _pattern_at(layers, x):
    """Activation patterns (N, n_neurons) of the points ``x`` (N, nx)."""
    h, bits = x, []
    for W, b in layers[:-1]:
        h = h @ W.T + b
        bits.append(h > 0)
        h = np.maximum(h, 0.0)
    return np.concatenate(bits, axis=1) if bits else np.zeros((len(x), 0), dtype=bool)


def _maps(layers, pattern):
    """Pre-activation maps of every hidden neuron and the output map, for one pattern.

    Returns
    -------
    A : ndarray, shape (n_neurons, nx)
    a : ndarray, shape (n_neurons,)
        Neuron ``i``'s pre-activation is ``A[i] x + a[i]`` on the pattern's region.
    W, c : the output map ``W x + c``.
    """
    nx = layers[0][0].shape[1]
    M, m = np.eye(nx), np.zeros(nx)
    A_rows, a_rows, start = [], [], 0
    for W, b in layers[:-1]:
        A, a = W @ M, W @ m + b
        A_rows.append(A)
        a_rows.append(a)
        d = pattern[start: start + len(b)]
        start += len(b)
        M, m = A * d[:, None], a * d
    W, b = layers[-1]
    A = np.vstack(A_rows) if A_rows else np.zeros((0, nx))
    a = np.concatenate(a_rows) if a_rows else np.zeros(0)
    return A, a, W @ M, W @ m + b


def _region_halfspaces(layers, pattern, domain):
    """H-representation of a pattern's region in the domain; neuron rows first.

    Returns ``(H, h, neuron_of_row)`` where ``neuron_of_row[i]`` is the neuron of row ``i``
    or -1 for a domain row.  Neurons whose pre-activation is constant on the region (a dead
    or saturated unit) give no row.
    """
    A, a, _, _ = _maps(layers, pattern)
    H = np.where(pattern, -1.0, 1.0)[:, None] * A   # active: -A x ≤ a;  inactive: A x ≤ -a
    h = np.where(pattern, a, -a)
    live = np.linalg.norm(A, axis=1) > 1e-12 * max(1.0, np.abs(A).max(initial=0.0))
    rows = np.flatnonzero(live)
    return (np.vstack([H[rows], domain.A]), np.concatenate([h[rows], domain.b]),
            np.concatenate([rows, np.full(domain.n_constraints, -1)]))


@dataclass(frozen=True, eq=False)
class NetRegions(KeepsArraysReadOnly):
    """The activation regions of a net in a domain, with their adjacency.

    Attributes
    ----------
    regions : list of ActivationRegion
    domain : empc.Polytope
    adjacency : ndarray of int, shape (n_pairs, 2)
        Pairs of regions that share a facet (each pair once, ``i < j``).
    engine : str
    """

    regions: list
    domain: empc.Polytope
    adjacency: np.ndarray
    engine: str

    def __len__(self):
        return len(self.regions)

    @property
    def n_regions(self):
        """Number of activation regions."""
        return len(self.regions)

    def pieces(self, tol=1e-9):
        """Affine pieces: adjacent regions whose maps agree within ``tol`` merged (union-find).

        Parameters
        ----------
        tol : float
            Two adjacent regions share a map when every entry of their ``W`` and ``c``
            differs by at most ``tol · max(1, max |W|, max |c|)`` (of the first region).

        Returns
        -------
        ndarray of int, shape (n_regions,)
            Piece label of each region, ``0 … n_pieces-1``.
        """
        parent = np.arange(len(self.regions))

        def find(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for i, j in self.adjacency:
            Ri, Rj = self.regions[i], self.regions[j]
            scale = max(1.0, np.abs(Ri.W).max(), np.abs(Ri.c).max())
            if np.abs(Ri.W - Rj.W).max() <= tol * scale and np.abs(Ri.c - Rj.c).max() <= tol * scale:
                parent[find(i)] = find(j)
        roots = np.array([find(i) for i in range(len(self.regions))])
        return np.unique(roots, return_inverse=True)[1]

    def n_pieces(self, tol=1e-9):
        """Number of affine pieces (see :meth:`pieces`)."""
        return int(self.pieces(tol).max()) + 1 if self.regions else 0

    def volumes(self):
        """Volume of each region, shape (n_regions,)."""
        return np.array([r.volume for r in self.regions])

    @cached_property
    def _locator(self):
        """All regions' unit rows stacked, with their boxes (:class:`empc.lookup.StackedHalfspaces`)."""
        boxes = (np.array([r.bounds[0] for r in self.regions]), np.array([r.bounds[1] for r in self.regions]))
        return StackedHalfspaces.from_polytopes([r.polytope for r in self.regions], boxes)

    def locate(self, x, tol=1e-9):
        """Index of the region each point lies in; -1 outside the domain.

        A point on a boundary shared by several regions gets the region it is most inside
        (smallest worst row violation, ties to the lowest index), as in
        :meth:`empc.Partition.locate`.

        Parameters
        ----------
        x : array_like, shape (N, nx)
        tol : float
            Distance a point may lie outside a region and still count as inside.

        Returns
        -------
        ndarray of int, shape (N,)
        """
        x = as_points(x, self.domain.dim, "x", copy=False)
        tol = as_positive(tol, "tol", strict=False)
        if not self.regions:
            return np.full(len(x), -1, dtype=np.int64)
        return self._locator.locate(x, tol)


# ---------------------------------------------------------------------------- traversal engine
def _facet_probe(H, h, row, step, tol):
    """A point just beyond the centre of facet ``row`` of ``{H x ≤ h}``, or None if degenerate.

    The centre is the facet's Chebyshev centre within its hyperplane; the step stays inside
    the ball around it.  ``tol`` decides a facet of a 1-D region (a point).
    """
    others = np.delete(np.arange(len(h)), row)
    try:
        centre, radius = facet_ball(H[others], h[others], H[row], h[row], tol=tol)
    except InfeasibleError:
        return None
    if radius <= 0:
        return None
    return centre + min(step, 0.01 * radius) * (H[row] / np.linalg.norm(H[row]))


def _traverse(layers, domain, tol, max_regions):
    scale = float(np.max(np.ptp(domain.vertices(), axis=0))) if domain.dim <= 3 else 1.0
    step = 1e-7 * scale
    start = np.asarray(domain.chebyshev_ball()[0])
    first = tuple(_pattern_at(layers, start[None])[0])
    todo = [(first, start)]
    index, regions, pairs = {first: 0}, [], set()
    while todo:
        pattern, point = todo.pop()
        me = index[pattern]
        pat = np.array(pattern, dtype=bool)
        H, h, neuron = _region_halfspaces(layers, pat, domain)
        keep = minimal_rows(H, h, tol)
        H, h, neuron = H[keep], h[keep], neuron[keep]
        try:
            centre = chebyshev_ball(H, h)[0]
        except InfeasibleError:  # empty but for rounding: the point that led here stands in
            centre = point
        _, _, W, c = _maps(layers, pat)
        regions.append((me, ActivationRegion(pat, empc.Polytope(H, h), W, c, centre)))
        for row in np.flatnonzero(neuron >= 0):
            probe = _facet_probe(H, h, row, step, tol)
            if probe is None or not domain.contains(probe, 0.0):
                continue
            nb = tuple(_pattern_at(layers, probe[None])[0])
            if nb == pattern:
                continue
            if nb not in index:
                if len(index) >= max_regions:
                    raise empc.RegionLimitError(f"the net has more than max_regions = {max_regions} activation "
                                                f"regions in the domain: raise max_regions", max_regions)
                index[nb] = len(index)
                todo.append((nb, probe))
            pairs.add((min(me, index[nb]), max(me, index[nb])))
    regions.sort(key=lambda t: t[0])
    return [r for _, r in regions], pairs


# ---------------------------------------------------------------------------- planar engine
def _split_polygon(V, f, tol):
    """Split the convex polygon ``V`` (k, 2), ccw, by the sign of ``f`` (k,) (affine along edges)."""
    neg, pos = [], []
    k = len(V)
    for i in range(k):
        j = (i + 1) % k
        fi, fj = f[i], f[j]
        if fi <= tol:
            neg.append(V[i])
        if fi >= -tol:
            pos.append(V[i])
        if (fi < -tol and fj > tol) or (fi > tol and fj < -tol):
            t = fi / (fi - fj)
            p = V[i] + t * (V[j] - V[i])
            neg.append(p)
            pos.append(p)
    return np.array(neg), np.array(pos)


def _planar(layers, domain, tol):
    polys = [np.asarray(domain.vertices())]
    M = np.eye(2)[None]                      # (P, h_prev, 2): map of the previous layer's output
    m = np.zeros((1, 2))                     # (P, h_prev)
    for W, b in layers[:-1]:
        A = np.einsum("ij,pjk->pik", W, M)   # (P, h, 2) pre-activation maps
        a = m @ W.T + b                      # (P, h)
        active = np.zeros(A.shape[:2], dtype=bool)
        for j in range(len(b)):
            counts = np.array([len(V) for V in polys])
            owner = np.repeat(np.arange(len(polys)), counts)
            allV = np.concatenate(polys)
            vals = np.einsum("vk,vk->v", allV, A[owner, j]) + a[owner, j]
            norm = np.linalg.norm(A[:, j], axis=1)
            starts = np.r_[0, np.cumsum(counts)[:-1]]
            lo = np.minimum.reduceat(vals, starts)
            hi = np.maximum.reduceat(vals, starts)
            t = tol * np.maximum(norm, 1e-300)
            active[:, j] = hi > t
            split = np.flatnonzero((lo < -t) & (hi > t))
            if not len(split):
                continue
            for p in split:
                f = vals[starts[p]: starts[p] + counts[p]]
                neg, pos = _split_polygon(polys[p], f, t[p])
                polys[p] = neg                   # the negative side keeps the index,
                polys.append(pos)                # the positive side is appended
            active[split, j] = False
            grown = active[split].copy()
            grown[:, j] = True
            order = np.r_[np.arange(len(A)), split]
            A, a = A[order], a[order]
            active = np.vstack([active, grown])
        d = active.astype(float)
        M, m = A * d[:, :, None], a * d
    centroids = np.array([V.mean(axis=0) for V in polys])
    regions = []
    for V, centroid, pat in zip(polys, centroids, _pattern_at(layers, centroids)):
        _, _, Wo, co = _maps(layers, pat)
        regions.append(ActivationRegion(pat, empc.Polytope(*_polygon_halfspaces(V)), Wo, co, centroid, V))
    return regions


def _adjacency_by_probe(layers, regions, domain, step):
    """Pairs of regions sharing an edge: probe just across the midpoint of every edge.

    All probes go through the net in one batch; in general position the pattern found there
    is the neighbour's (see the module docstring).
    """
    index = {r.pattern.tobytes(): i for i, r in enumerate(regions)}
    probes, owners = [], []
    for i, r in enumerate(regions):
        V = r.vertices
        E = np.roll(V, -1, axis=0) - V
        length = np.linalg.norm(E, axis=1)
        keep = length > 0
        outward = np.column_stack([E[keep, 1], -E[keep, 0]]) / length[keep, None]   # ccw polygon
        probes.append(0.5 * (V + np.roll(V, -1, axis=0))[keep] + step * outward)
        owners.append(np.full(int(keep.sum()), i))
    P, own = np.vstack(probes), np.concatenate(owners)
    inside = domain.contains(P, 0.0)
    pairs = set()
    for i, pat in zip(own[inside], _pattern_at(layers, P[inside])):
        j = index.get(pat.tobytes())
        if j is not None and j != i:
            pairs.add((min(i, j), max(i, j)))
    return pairs


#: The engines by name.
ENGINES = ("traversal", "planar")


def linear_regions(net, domain, *, engine="auto", tol=1e-9, max_regions=1_000_000):
    """The exact activation regions of a ReLU net inside a polytope.

    Parameters
    ----------
    net : torch.nn.Sequential
        ``Linear, ReLU, …, Linear`` (e.g. :func:`learn.mlp` or a trained net).
    domain : empc.Polytope
        Bounded and full-dimensional, of the net's input dimension.
    engine : {"auto", "traversal", "planar"}
        ``"auto"`` is ``"planar"`` for 2-D inputs and ``"traversal"`` otherwise.
    tol : float
        Geometric tolerance (distance): thinner regions are not distinguished.
    max_regions : int
        Safety limit for the traversal.

    Returns
    -------
    NetRegions

    Raises
    ------
    empc.RegionLimitError
        If the traversal finds more than ``max_regions`` regions.

    Notes
    -----
    Region traversal as in Serra, Tjandraatmadja & Ramalingam, "Bounding and counting
    linear regions of deep neural networks", ICML 2018, and Hanin & Rolnick, "Deep ReLU
    networks have surprisingly few activation patterns", NeurIPS 2019 (their counting by
    traversal); polygon clipping: Sutherland & Hodgman, CACM 17 (1974).
    """
    check_finite(net)
    layers = _weights(net)
    nx = layers[0][0].shape[1]
    as_polytope(domain, "domain", nx)
    if not domain.is_bounded or not domain.is_full_dimensional():
        raise InvalidValueError("domain must be bounded and full-dimensional")
    if engine == "auto":
        engine = "planar" if nx == 2 else "traversal"
    if engine not in ENGINES:
        raise InvalidValueError(f"engine must be 'auto' or one of {ENGINES}, got {engine!r}")
    domain = domain.minimal()
    if engine == "planar":
        if nx != 2:
            raise DimensionError(f"the planar engine needs 2-D inputs, the net has {nx}")
        regions = _planar(layers, domain, tol)
        scale = float(np.max(np.ptp(domain.vertices(), axis=0)))
        pairs = _adjacency_by_probe(layers, regions, domain, 1e-7 * scale)
    else:
        regions, pairs = _traverse(layers, domain, tol, max_regions)
    adjacency = np.array(sorted(pairs), dtype=int).reshape(-1, 2)
    return NetRegions(regions, domain, adjacency, engine)


# ---------------------------------------------------------------------------- comparison
@dataclass(frozen=True, eq=False)
class PartitionComparison(KeepsArraysReadOnly):
    """A net against an explicit-MPC partition on their common refinement.

    Attributes
    ----------
    worst_case_error : float
        :math:`\\sup_x \\|\\mu(x) - u^*(x)\\|_2` over the refined domain (exact: the error is
        affine on each cell, so its norm peaks at a cell vertex).
    worst_case_point : ndarray, shape (nx,)
        Where it is attained.
    gradient_match_share : float
        Volume share of the domain where ``‖W − K‖_max ≤ grad_tol``.
    n_cells : int
        Cells of the common refinement.
    volume : float
        Total volume of the cells.
    n_regions, n_pieces, n_critical_regions, n_laws : int
        The counts side by side.
    """

    worst_case_error: float
    worst_case_point: np.ndarray
    gradient_match_share: float
    n_cells: int
    volume: float
    n_regions: int
    n_pieces: int
    n_critical_regions: int
    n_laws: int


def compare_with_partition(net_regions, partition, *, grad_tol=1e-6, tol=1e-9):
    """Common refinement of a net's regions with a partition, the exact worst-case error and
    the share of the domain where the gradients match.

    Parameters
    ----------
    net_regions : NetRegions
    partition : empc.Partition
    grad_tol : float
        Gradients match when every entry of ``W − K`` is within this.
    tol : float
        Cells thinner than this (Chebyshev radius) are dropped.

    Returns
    -------
    PartitionComparison

    Raises
    ------
    ArgumentError
        If the arguments are not a NetRegions and a Partition.
    DimensionError
        If their state dimensions differ.
    InvalidValueError
        If the partition is clipped (:meth:`empc.Partition.clipped`): its laws are not affine.
    """
    if not isinstance(net_regions, NetRegions):
        raise ArgumentError(f"net_regions must be learn.NetRegions (from linear_regions), got "
                            f"{type(net_regions).__name__}")
    if not isinstance(partition, empc.Partition):
        raise ArgumentError(f"partition must be an empc.Partition, got {type(partition).__name__}")
    if partition.nx != net_regions.domain.dim:
        raise DimensionError("the partition and the net have different state dimensions")
    if partition.kind is empc.PartitionKind.CLIPPED:
        # its regions' affine laws hold only clipped: the error of an affine piece against
        # them is not the error against the controller
        raise InvalidValueError("compare_with_partition needs affine laws: pass the partition before clipped()")
    planar = partition.nx == 2
    crit = [(r.polytope, r.K, r.k) for r in partition.regions]
    crit_V = [P.vertices() for P, _, _ in crit]
    boxes = [(V.min(axis=0), V.max(axis=0)) for V in crit_V]
    worst, worst_x, matched, total, cells = -np.inf, None, 0.0, 0.0, 0
    for R in net_regions.regions:
        lo, hi = R.bounds
        for (P, K, k), (plo, phi) in zip(crit, boxes):
            if np.any(plo > hi + tol) or np.any(phi < lo - tol):
                continue
            if planar:
                V = _clip_polygon(R.vertices, P.A, P.b, tol)
                vol = _shoelace(V) if len(V) >= 3 else 0.0
                if vol <= tol * max(1.0, R.volume):
                    continue
            else:
                # both are bounded: the cell's vertices need no boundedness LPs, and its
                # Chebyshev centre is the interior point Qhull needs
                A, b = np.vstack([R.polytope.A, P.A]), np.concatenate([R.polytope.b, P.b])
                try:
                    centre, radius = chebyshev_ball(A, b)
                except InfeasibleError:
                    continue
                if radius <= tol:
                    continue
                V = vertices(A, b, centre)
                vol = float(V.max() - V.min()) if V.shape[1] == 1 else hull_volume(V)
            err = np.linalg.norm(V @ (R.W - K).T + (R.c - k), axis=1)
            i = int(np.argmax(err))
            if err[i] > worst:
                worst, worst_x = float(err[i]), V[i].copy()
            total += vol
            cells += 1
            if np.abs(R.W - K).max() <= grad_tol:
                matched += vol
    return PartitionComparison(worst, worst_x, matched / total if total else float("nan"), cells, total,
                               net_regions.n_regions, net_regions.n_pieces(), len(partition.regions),
                               partition.n_laws)
