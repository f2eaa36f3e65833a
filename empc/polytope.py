"""Convex polyhedra in H-representation ``{x : A x ≤ b}`` (immutable value type)."""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _cdd
from ._validation import KeepsArraysReadOnly, as_matrix, as_points, as_positive, as_vector, readonly
from .exceptions import ArgumentError, DimensionError, InfeasibleError, InvalidValueError, UnboundedError
from .solvers import LPStatus, solve_lp

__all__ = ["Polytope"]

#: Default tolerance, in units of distance (rows are normalized before it is applied).
DEFAULT_TOL = 1e-9
#: Entries of the point-facet distance matrix formed at once in the dual-hull test (32 MiB).
_DISTANCE_CHUNK = 2**22


@dataclass(frozen=True, eq=False)
class Polytope(KeepsArraysReadOnly):
    """A convex polyhedron ``{x ∈ ℝⁿ : A x ≤ b}``.

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)

    Notes
    -----
    The arrays are copied, validated (finite, matching shapes) and made read-only; every
    operation returns a new object.  Most operations accept unbounded polyhedra; those that
    need a bounded set (:meth:`vertices`, :meth:`volume`) raise :class:`UnboundedError`.
    A polytope with no rows (``m = 0``) is the whole space.
    """

    A: np.ndarray
    b: np.ndarray

    def __post_init__(self):
        A = as_matrix(self.A, "A", allow_empty_rows=True)
        b = as_vector(self.b, "b", size=A.shape[0])
        if A.shape[1] == 0:
            raise DimensionError("A must have at least one column (the dimension)")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_box(cls, lb, ub):
        """The box ``{x : lb ≤ x ≤ ub}``.

        Parameters
        ----------
        lb, ub : array_like, shape (n,)
            Finite bounds with ``lb < ub`` componentwise.

        Raises
        ------
        DimensionError
            On mismatched shapes.
        InvalidValueError
            On non-finite bounds or ``lb ≥ ub``.
        """
        lb = as_vector(lb, "lb")
        ub = as_vector(ub, "ub", size=len(lb))
        if np.any(lb >= ub):
            raise InvalidValueError(f"lb must be strictly below ub componentwise, got lb={lb}, ub={ub}")
        n = len(lb)
        return cls(np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([ub, -lb]))

    @classmethod
    def from_vertices(cls, V):
        """The convex hull of the points ``V``, shape ``(k, n)``.

        Raises
        ------
        InvalidValueError
            If the hull is not full-dimensional (an H-representation with equalities is not
            representable by this class).
        """
        V = as_matrix(V, "V")
        n = V.shape[1]
        if n == 1:
            return cls(np.array([[1.0], [-1.0]]), np.array([V.max(), -V.min()]))
        from scipy.spatial import ConvexHull, QhullError

        try:
            # Qhull rather than cddlib: float cddlib is unreliable on many near-duplicate points
            eq = ConvexHull(V).equations  # rows [a | -b] of a·x ≤ b, one per simplicial facet
        except QhullError as exc:
            raise InvalidValueError("V spans a lower-dimensional set; its hull is not full-dimensional") from exc
        keys = np.round(eq / 1e-10).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        eq = eq[np.sort(first)]
        return cls(eq[:, :n], -eq[:, n])

    # ------------------------------------------------------------------ basic facts
    @property
    def dim(self):
        """Dimension ``n`` of the ambient space."""
        return self.A.shape[1]

    @property
    def n_constraints(self):
        """Number of rows ``m`` of the H-representation."""
        return self.A.shape[0]

    @cached_property
    def _unit(self):
        """Rows scaled to unit normal: ``(A / ‖aᵢ‖, b / ‖aᵢ‖)``; zero rows kept as zero."""
        norms = np.linalg.norm(self.A, axis=1)
        safe = np.where(norms > 0, norms, 1.0)
        return self.A / safe[:, None], self.b / safe, norms > 0

    def contains(self, X, tol=DEFAULT_TOL):
        """Test which points lie in the polytope.

        Parameters
        ----------
        X : array_like, shape (N, n) or (n,)
        tol : float
            A point is inside when ``aᵢᵀx - bᵢ ≤ tol · ‖aᵢ‖`` for every row, i.e. it is at
            most ``tol`` (in distance) outside each halfspace.

        Returns
        -------
        inside : ndarray of bool, shape (N,) (or a bool for a single point)
        """
        single = np.ndim(X) == 1
        X = as_points(X, self.dim, "X")
        tol = as_positive(tol, "tol", strict=False)
        An, bn, nonzero = self._unit
        if len(bn) == 0:
            inside = np.ones(len(X), dtype=bool)
        else:
            # zero rows (0 ≤ b) hold everywhere or nowhere
            const_ok = np.all(bn[~nonzero] >= -tol)
            inside = np.all(X @ An[nonzero].T - bn[nonzero] <= tol, axis=1) & const_ok
        return bool(inside[0]) if single else inside

    def chebyshev_ball(self):
        """Center and radius of the largest ball inside the polytope.

        Returns
        -------
        center : ndarray, shape (n,)
        radius : float
            ``0`` (up to rounding) for a lower-dimensional set.

        Raises
        ------
        InfeasibleError
            If the polytope is empty.
        UnboundedError
            If it contains balls of any radius.

        Notes
        -----
        One LP: ``max r  s.t.  aᵢᵀc + r‖aᵢ‖ ≤ bᵢ`` (Boyd & Vandenberghe, *Convex Optimization*, §8.5.1).
        """
        center, radius = chebyshev_ball(self.A, self.b)
        if center is None:
            raise InfeasibleError("the polytope is empty")
        if not np.isfinite(radius):
            raise UnboundedError("the polytope contains arbitrarily large balls")
        return center, radius

    def is_empty(self, tol=DEFAULT_TOL):
        """True when no point satisfies every row to within ``tol``."""
        A, b = self.A, self.b
        norms = np.linalg.norm(A, axis=1)
        res = solve_lp(np.zeros(self.dim), A, b + tol * np.maximum(norms, 1.0))
        return res.status is LPStatus.INFEASIBLE

    def is_full_dimensional(self, tol=DEFAULT_TOL):
        """True when the polytope contains a ball of radius larger than ``tol``."""
        center, radius = chebyshev_ball(self.A, self.b)
        return center is not None and radius > tol

    @cached_property
    def is_bounded(self):
        """True when the (non-empty) polyhedron contains no ray.

        An empty polyhedron counts as bounded.  The recession cone ``{d : A d ≤ 0}`` is trivial
        exactly when ``max ±dⱼ`` over it with ``|d|∞ ≤ 1`` is zero for every coordinate.
        """
        n = self.dim
        box = np.vstack([np.eye(n), -np.eye(n)])
        A = np.vstack([self.A, box])
        b = np.concatenate([np.zeros(self.n_constraints), np.ones(2 * n)])
        for j in range(n):
            for sign in (1.0, -1.0):
                c = np.zeros(n)
                c[j] = -sign
                res = solve_lp(c, A, b)
                if res.optimal and -res.fun > 1e-9:
                    return False
        return True

    def bounding_box(self):
        """Tightest axis-aligned box ``(lb, ub)`` around the polytope, by ``2n`` LPs.

        Raises
        ------
        InfeasibleError, UnboundedError
        """
        n = self.dim
        lb, ub = np.empty(n), np.empty(n)
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1.0
            for sign, out in ((1.0, lb), (-1.0, ub)):
                res = solve_lp(sign * e, self.A, self.b)
                if res.status is LPStatus.INFEASIBLE:
                    raise InfeasibleError("the polytope is empty")
                if res.status is LPStatus.UNBOUNDED:
                    raise UnboundedError(f"the polytope is unbounded along coordinate {j}")
                out[j] = sign * res.fun
        return lb, ub

    # ------------------------------------------------------------------ representations
    @cached_property
    def _minimal_rows(self):
        return minimal_rows(self.A, self.b)

    def minimal(self, tol=DEFAULT_TOL):
        """The same set with every redundant row removed, rows scaled to unit normals.

        Parameters
        ----------
        tol : float
            A row is dropped when the other rows already imply it to within ``tol``.

        Raises
        ------
        InfeasibleError
            If the polytope is empty (it has no meaningful minimal representation).
        """
        keep = self._minimal_rows if tol == DEFAULT_TOL else minimal_rows(self.A, self.b, tol)
        An, bn, _ = self._unit
        return Polytope(An[keep], bn[keep])

    def vertices(self):
        """Vertices, shape ``(nv, n)``; counter-clockwise in 2-D.

        Raises
        ------
        UnboundedError
            If the polyhedron is unbounded.
        """
        if not self.is_bounded:
            raise UnboundedError("an unbounded polyhedron has no vertex representation")
        V = vertices(self.A, self.b)
        if self.dim == 2 and len(V) > 2:
            c = V.mean(axis=0)
            V = V[np.argsort(np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0]))]
        return readonly(V)

    def volume(self):
        """Lebesgue measure (length, area, volume, ...); 0 for a lower-dimensional set.

        Computed from the vertices (scipy's Qhull), so meant for low dimension (n ≲ 6).

        Raises
        ------
        UnboundedError
        """
        if not self.is_bounded:
            raise UnboundedError("an unbounded polyhedron has infinite volume")
        if not self.is_full_dimensional():
            return 0.0
        V = self.vertices()
        if self.dim == 1:
            return float(V.max() - V.min())
        from scipy.spatial import ConvexHull

        return float(ConvexHull(V).volume)

    # ------------------------------------------------------------------ operations
    def intersect(self, other):
        """The intersection with another polytope of the same dimension (rows stacked)."""
        if not isinstance(other, Polytope):
            raise ArgumentError(f"other must be a Polytope, got {type(other).__name__}")
        if other.dim != self.dim:
            raise DimensionError(f"other has dimension {other.dim}, expected {self.dim}")
        return Polytope(np.vstack([self.A, other.A]), np.concatenate([self.b, other.b]))

    def project(self, dims):
        """Orthogonal projection onto the coordinates ``dims`` (in that order).

        Parameters
        ----------
        dims : sequence of int
            Distinct coordinate indices to keep.

        Returns
        -------
        Polytope
            In minimal representation.

        Notes
        -----
        Fourier–Motzkin elimination one coordinate at a time with LP-based redundancy
        removal after each step (Ziegler, *Lectures on Polytopes*, §1.2).  cddlib's block
        elimination was tried first and rejected: in floating point it returned sets
        measurably larger than the true projection.
        """
        dims = [int(d) for d in dims]
        if len(set(dims)) != len(dims) or not dims or min(dims) < 0 or max(dims) >= self.dim:
            raise InvalidValueError(f"dims must be distinct indices in [0, {self.dim}), got {dims}")
        drop = [j for j in range(self.dim) if j not in dims]
        if not drop:
            return Polytope(self.A[:, dims], self.b)
        A, b = self.minimal().A, self.minimal().b
        for j in sorted(drop, reverse=True):
            A, b = _fourier_motzkin(A, b, j)
            if not len(b):
                break
        kept = [j for j in range(self.dim) if j not in drop]
        order = [kept.index(d) for d in dims]
        return Polytope(A[:, order], b).minimal()

    def affine_preimage(self, M, t=None):
        """``{y : M y + t ∈ P}``: the rows become ``(A M) y ≤ b - A t``.

        Parameters
        ----------
        M : array_like, shape (n, k)
        t : array_like, shape (n,), optional
        """
        M = as_matrix(M, "M", rows=self.dim)
        t = np.zeros(self.dim) if t is None else as_vector(t, "t", size=self.dim)
        return Polytope(self.A @ M, self.b - self.A @ t)

    def equals(self, other, tol=1e-7):
        """True when both polytopes are the same set (each contains the other's vertices)."""
        return bool(np.all(self.contains(other.vertices(), tol)) and np.all(other.contains(self.vertices(), tol)))

    def __repr__(self):
        return f"Polytope(dim={self.dim}, n_constraints={self.n_constraints})"


def as_polytope(P, name, dim=None, allow_none=False):
    """Check that ``P`` is a :class:`Polytope` (of dimension ``dim`` if given) and return it.

    Raises
    ------
    ArgumentError
        If ``P`` is not a Polytope, naming the argument ``name``.
    DimensionError
        If it has another dimension, naming the argument ``name``.
    """
    if P is None and allow_none:
        return None
    if not isinstance(P, Polytope):
        raise ArgumentError(f"{name} must be a Polytope, got {type(P).__name__}")
    if dim is not None and P.dim != dim:
        raise DimensionError(f"{name} has dimension {P.dim}, expected {dim}")
    return P


def chebyshev_ball(A, b):
    """Chebyshev center and radius of ``{A x ≤ b}`` (array-level helper).

    Returns ``(None, -inf)`` when the set is empty and ``(center, inf)`` when the inscribed
    radius is unbounded.
    """
    m, n = A.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    # r ≥ -1 keeps the LP bounded below for empty-interior sets so the sign of r decides
    # emptiness; r ≤ big keeps it bounded for unbounded sets.
    big = 1e9
    A_lp = np.zeros((m + 2, n + 1))
    A_lp[:m, :n] = A
    A_lp[:m, n] = np.linalg.norm(A, axis=1)
    A_lp[m, n], A_lp[m + 1, n] = -1.0, 1.0
    b_lp = np.empty(m + 2)
    b_lp[:m] = b
    b_lp[m:] = 1.0, big
    res = solve_lp(c, A_lp, b_lp)
    if res.status is LPStatus.INFEASIBLE:
        return None, -np.inf
    if res.status is LPStatus.UNBOUNDED:
        return None, np.inf
    r = -res.fun
    if r < 0:
        return None, -np.inf
    if r >= big * (1 - 1e-9):
        return res.x[:n], np.inf
    return res.x[:n], r


def minimal_rows(A, b, tol=DEFAULT_TOL, ball=None, with_vertices=False):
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

    Notes
    -----
    Stages, cheapest first: (1) zero rows and exact duplicates (after scaling to unit
    normals) are dropped; (2) for ``tol`` up to the default, with an interior point,
    Qhull's convex hull of the dual points ``aᵢ / (bᵢ - aᵢᵀc)`` (Barber, Dobkin & Huhdanpaa
    1996) decides every row whose dual point is clearly a hull vertex (a facet) or clearly
    inside (redundant); where Qhull is not used (n = 1, or it failed), rays shot from the
    Chebyshev center along each row's normal certify the rows whose hyperplane they hit
    first; (3) each row left undecided (e.g. a dual point within rounding of the hull's
    boundary) is tested with one LP, removing redundant rows as they are found
    (removing a redundant row does not change the set, so later tests may use the smaller
    system).  See Fukuda, *Polyhedral computation*, §7 (redundancy removal).
    """
    m, n = A.shape
    norms = np.linalg.norm(A, axis=1)
    nonzero = norms > 1e-14
    if np.any(b[~nonzero] < -tol):
        raise InfeasibleError("the polytope is empty (a zero row has negative right-hand side)")
    idx = np.flatnonzero(nonzero)
    if len(idx) == 0:
        return (idx, np.zeros((0, n)), np.zeros((0, 0), dtype=bool)) if with_vertices else idx
    An = A[idx] / norms[idx, None]
    bn = b[idx] / norms[idx]
    # (1) duplicates: same direction (compared on one set of quantized keys, so sorting and
    # comparing agree), keep the smallest b
    key = np.round(An / 1e-11).astype(np.int64)
    order = np.lexsort((bn, *key.T[::-1]))
    An, bn, idx, key = An[order], bn[order], idx[order], key[order]
    first = np.ones(len(idx), dtype=bool)
    first[1:] = np.any(key[1:] != key[:-1], axis=1)
    An, bn, idx = An[first], bn[first], idx[first]

    center, radius = chebyshev_ball(An, bn) if ball is None else ball
    if center is None:
        raise InfeasibleError("the polytope is empty")
    # (2) rows decided without an LP: ``alive`` may still be a facet, ``facet`` surely is
    exact = tol <= DEFAULT_TOL
    hull = _dual_hull(An, bn, center) if exact and n >= 2 and tol < radius < np.inf else None
    if hull is not None:
        facet, undecided, V, incidence = hull
        alive = facet | undecided
    else:
        alive = np.ones(len(idx), dtype=bool)
        facet = _first_hits(An, bn, center) if exact and radius > tol and len(idx) > 1 else ~alive
        undecided = ~facet
    # (3) one LP per undecided row, on the rows still alive
    for i in np.flatnonzero(undecided):
        alive[i] = False
        rows = np.flatnonzero(alive)
        # relaxing row i (b + 1) keeps the LP bounded when row i is a facet of a bounded set
        A_lp = np.vstack([An[rows], An[i]])
        b_lp = np.concatenate([bn[rows], [bn[i] + 1.0]])
        res = solve_lp(-An[i], A_lp, b_lp)
        if not (res.optimal and -res.fun <= bn[i] + tol):
            alive[i] = True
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


def _dual_hull(An, bn, center):
    """Facets of the bounded ``{An x ≤ bn}`` from Qhull's hull of its dual points.

    Returns ``(facet, undecided, V, incidence)``: rows whose dual point is a hull vertex, rows
    within ``1e-9`` (relative) of the hull's boundary without being one, the vertices, shape
    ``(nv, n)``, and ``incidence[i, v]`` for facet rows ``i`` through vertex ``v``; ``None``
    when Qhull fails or the set is unbounded (the origin is then not inside the dual hull).
    """
    from scipy.spatial import HalfspaceIntersection, QhullError

    if not np.all(bn - An @ center > 0):
        return None  # the center must be strictly inside
    try:
        with np.errstate(divide="ignore", invalid="ignore"):  # unbounded: vertices at infinity
            hs = HalfspaceIntersection(np.hstack([An, -bn[:, None]]), center)
    except (QhullError, ValueError):
        return None
    E, P, V = hs.dual_equations, hs.dual_points, hs.intersections
    if not (np.all(E[:, -1] < 0) and np.all(np.isfinite(V))):
        return None
    # each intersection is one dual facet; its points (hull vertices, never merely coplanar
    # points) are the primal rows through the vertex
    rows = list(hs.dual_facets)
    incidence = np.zeros((len(bn), len(rows)), dtype=bool)
    incidence[np.concatenate(rows), np.repeat(np.arange(len(rows)), [len(r) for r in rows])] = True
    facet = incidence.any(axis=1)
    # the largest signed distance of each other dual point to the hull's facets (≤ 0; = 0 on
    # the boundary), in chunks: in higher dimensions the hull can have 10⁴ facets and more
    others = np.flatnonzero(~facet)
    distance = np.empty(len(others))
    chunk = max(1, _DISTANCE_CHUNK // max(len(E), 1))
    for s in range(0, len(others), chunk):
        rows = others[s:s + chunk]
        distance[s:s + chunk] = (P[rows] @ E[:, :-1].T + E[:, -1]).max(axis=1)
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


def _fourier_motzkin(A, b, j, tol=DEFAULT_TOL):
    """Eliminate coordinate ``j`` from ``{A x ≤ b}``; returns the irredundant projection rows."""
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


def vertices(A, b, interior=None):
    """Vertices of the bounded polytope ``{A x ≤ b}``, shape ``(nv, n)``.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    interior : ndarray, shape (n,), optional
        A point strictly inside (the Chebyshev center is computed when omitted).

    Notes
    -----
    Qhull's halfspace intersection (Barber, Dobkin & Huhdanpaa 1996, via scipy) on a
    full-dimensional set, which stays reliable on thin regions where float cddlib was seen
    to drop vertices; cddlib is used for sets with an empty interior and for n = 1 is not
    needed (the interval's ends are read off the rows).
    """
    m, n = A.shape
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
    from scipy.spatial import HalfspaceIntersection, QhullError

    try:
        pts = HalfspaceIntersection(np.hstack([A, -b[:, None]]), interior).intersections
    except QhullError:
        return _cdd.vertices(A, b)[0]
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    scale = max(1.0, np.abs(pts).max()) if len(pts) else 1.0
    _, first = np.unique(np.round(pts / (1e-9 * scale)), axis=0, return_index=True)
    return pts[np.sort(first)]
