"""Convex polyhedra in H-representation ``{x : A x ≤ b}`` (immutable value type).

The array-level geometry behind the methods lives in :mod:`empc._hrep` (and Qhull's adapter,
:mod:`empc._qhull`); this module is the value type and its argument checks.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _qhull
from ._hrep import DEFAULT_TOL, balanced, chebyshev_ball, fourier_motzkin, hull_rows, minimal_rows, unit_rows, vertices
from ._validation import KeepsArraysReadOnly, as_fixed, as_matrix, as_points, as_positive, as_vector, readonly
from .exceptions import ArgumentError, DimensionError, InfeasibleError, InvalidValueError, UnboundedError
from .solvers import LPStatus, solve_lp

__all__ = ["PARALLEL_TOL", "Polytope", "as_polytope"]

#: :meth:`Polytope.slice` takes a unit row whose normal has a free part shorter than this for
#: constant on the section.
PARALLEL_TOL = 1e-12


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
    def trusted(cls, A, b):
        """The polytope of arrays that need no validation (finite float, ``A`` (m, n) with
        n ≥ 1, ``b`` (m,)), made read-only in place: for the enumerator, which builds
        thousands of regions from rows it computed itself."""
        P = object.__new__(cls)
        A = np.ascontiguousarray(A)
        A.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(P, "A", A)
        object.__setattr__(P, "b", b)
        return P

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
        SolverError
            If Qhull fails on a full-dimensional point set.
        """
        return cls(*hull_rows(as_matrix(V, "V"), "V"))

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
        return unit_rows(self.A, self.b)

    @cached_property
    def _rows(self):
        """``(A, b)`` as the LPs and Qhull see them: rows with huge entries rescaled exactly."""
        return balanced(self.A, self.b)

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
        center, radius = chebyshev_ball(*self._rows)
        if center is None:
            raise InfeasibleError("the polytope is empty")
        if not np.isfinite(radius):
            raise UnboundedError("the polytope contains arbitrarily large balls")
        return center, radius

    def is_empty(self, tol=DEFAULT_TOL):
        """True when no point satisfies every row to within ``tol``."""
        A, b = self._rows
        norms = np.linalg.norm(A, axis=1)
        res = solve_lp(np.zeros(self.dim), A, b + tol * np.maximum(norms, 1.0))
        return res.status is LPStatus.INFEASIBLE

    def is_full_dimensional(self, tol=DEFAULT_TOL):
        """True when the polytope contains a ball of radius larger than ``tol``."""
        center, radius = chebyshev_ball(*self._rows)
        return center is not None and radius > tol

    @cached_property
    def is_bounded(self):
        """True when the (non-empty) polyhedron contains no ray.

        An empty polyhedron counts as bounded.  The recession cone ``{d : A d ≤ 0}`` is trivial
        exactly when ``max ±dⱼ`` over it with ``|d|∞ ≤ 1`` is zero for every coordinate.
        """
        n = self.dim
        box = np.vstack([np.eye(n), -np.eye(n)])
        A = np.vstack([self._rows[0], box])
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
                res = solve_lp(sign * e, *self._rows)
                if res.status is LPStatus.INFEASIBLE:
                    raise InfeasibleError("the polytope is empty")
                if res.status is LPStatus.UNBOUNDED:
                    raise UnboundedError(f"the polytope is unbounded along coordinate {j}")
                out[j] = sign * res.fun
        return lb, ub

    # ------------------------------------------------------------------ representations
    @cached_property
    def _minimal_rows(self):
        return minimal_rows(*self._rows)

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
        keep = self._minimal_rows if tol == DEFAULT_TOL else minimal_rows(*self._rows, tol)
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
        V = vertices(*self._rows)
        if self.dim == 2 and len(V) > 2:
            c = V.mean(axis=0)
            V = V[np.argsort(np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0]))]
        return readonly(V)

    def volume(self):
        """Lebesgue measure (length, area, volume, ...); 0 for a lower-dimensional set.

        Computed from the vertices (Qhull's convex hull), so meant for low dimension (n ≲ 6).

        Raises
        ------
        UnboundedError
        SolverError
            If Qhull fails on the vertices.
        """
        if not self.is_bounded:
            raise UnboundedError("an unbounded polyhedron has infinite volume")
        if not self.is_full_dimensional():
            return 0.0
        V = self.vertices()
        if self.dim == 1:
            return float(V.max() - V.min())
        return _qhull.convex_hull(V, "the polytope's vertices").volume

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
            A, b = fourier_motzkin(A, b, j)
            if not len(b):
                break
        kept = [j for j in range(self.dim) if j not in drop]
        order = [kept.index(d) for d in dims]
        return Polytope(A[:, order], b).minimal()

    def slice(self, fixed, tol=DEFAULT_TOL):
        """The section at fixed coordinates, in the free ones: ``{y : x ∈ P}`` where
        ``x[free] = y`` and ``x[i] = v`` for each ``i: v`` of ``fixed``.

        Parameters
        ----------
        fixed : dict of int to float
            0-based coordinate indices and their values; at least one coordinate stays free.
        tol : float
            A row perpendicular to the free coordinates is constant on the section: it is
            dropped where it holds to within ``tol`` (in distance), else it is kept as
            ``0·y ≤ c`` with ``c < 0``, which makes the section empty.

        Returns
        -------
        Polytope
            Of dimension ``n - len(fixed)``, coordinate ``j`` being the ``j``-th free
            coordinate in increasing order; rows scaled to unit normals in ``x`` (so a row that
            cuts the section at a steep angle has a short normal in ``y``).  It may be empty or
            lower-dimensional: see :meth:`is_empty` and :meth:`is_full_dimensional`.

        Raises
        ------
        ArgumentError, InvalidValueError, DimensionError
            On a bad ``fixed`` (see :func:`empc._validation.as_fixed`), or a bad ``tol``.

        Notes
        -----
        Substitution of the fixed values, as :meth:`affine_preimage` with ``M`` the free
        columns of the identity.  A row counts as perpendicular when the free part of its unit
        normal is shorter than :data:`PARALLEL_TOL`: it then changes by less than that times
        the section's extent across it, and dividing by it would turn rounding into a cut.
        """
        index, value, free = as_fixed(fixed, self.dim)
        tol = as_positive(tol, "tol", strict=False)
        An, bn, _ = self._unit
        A, c = An[:, free], bn - An[:, index] @ value
        flat = np.linalg.norm(A, axis=1) < PARALLEL_TOL
        keep = ~flat | (c < -tol)  # a violated constant row keeps the section (correctly) empty
        A[flat] = 0.0
        return Polytope(A[keep], c[keep])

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

    Parameters
    ----------
    P : Polytope
    name : str
        The argument's name, for the error message.
    dim : int, optional
        The dimension ``P`` must have.
    allow_none : bool
        Accept (and return) ``None``.

    Returns
    -------
    Polytope or None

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
