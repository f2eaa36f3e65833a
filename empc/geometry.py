"""Array-level geometry of H-representations ``{x : A x ≤ b}``, for code built on empc.

A small public face over the kernels behind :class:`~empc.Polytope` (``empc._hrep``), for
callers that hold rows rather than polytopes, such as :mod:`learn.regions`.  Every function
checks its arguments (finite float arrays of matching shapes) and names the one that is wrong,
and rescales rows of extreme magnitude exactly (by powers of two) before an LP sees them.

Examples
--------
>>> import numpy as np
>>> from empc.geometry import chebyshev_ball, minimal_rows
>>> A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [1.0, 1.0]])
>>> b = np.array([1.0, 1.0, 1.0, 1.0, 5.0])
>>> minimal_rows(A, b).tolist()  # x + y ≤ 5 is implied by the box
[0, 1, 2, 3]
>>> center, radius = chebyshev_ball(A, b)
>>> round(radius, 9)
1.0
"""

from . import _hrep, _qhull
from ._validation import as_matrix, as_positive, as_vector
from .exceptions import DimensionError, InfeasibleError, InvalidValueError
from .polytope import as_polytope

__all__ = ["DEFAULT_TOL", "as_polytope", "chebyshev_ball", "facet_ball", "hull_volume", "minimal_rows", "vertices"]

#: Default redundancy tolerance of :func:`minimal_rows`, in units of distance.
DEFAULT_TOL = _hrep.DEFAULT_TOL


def _rows(A, b):
    A = as_matrix(A, "A", allow_empty_rows=True)
    if A.shape[1] == 0:
        raise DimensionError("A must have at least one column (the dimension)")
    return _hrep.balanced(A, as_vector(b, "b", size=A.shape[0]))


def chebyshev_ball(A, b):
    """Centre and radius of the largest ball inside ``{x : A x ≤ b}``.

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)

    Returns
    -------
    center : ndarray, shape (n,)
    radius : float
        ``0`` (up to rounding) for a set without interior; ``inf`` when the set holds balls of
        radius above 1e9 (it is then unbounded, or of that size).

    Raises
    ------
    DimensionError
        On mismatched shapes.
    InvalidValueError
        On non-finite entries.
    InfeasibleError
        If the set is empty.

    Notes
    -----
    One LP: ``max r  s.t.  aᵢᵀc + r‖aᵢ‖ ≤ bᵢ`` (Boyd & Vandenberghe, *Convex Optimization*,
    §8.5.1).
    """
    center, radius = _hrep.chebyshev_ball(*_rows(A, b))
    if center is None:
        raise InfeasibleError("the set {A x ≤ b} is empty")
    return center, float(radius)


def facet_ball(A, b, a, beta, origin=None, tol=0.0):
    """Centre and radius of the largest ball of the hyperplane ``aᵀx = β`` inside ``{A x ≤ b}``.

    The Chebyshev ball of a facet piece, measured within its hyperplane: a point of the piece's
    relative interior, and how far it is from the piece's other rows along the hyperplane.

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)
        The rows that bound the piece (not the facet's own row).
    a : array_like, shape (n,)
        Normal of the hyperplane, nonzero (any length).
    beta : float
    origin : array_like, shape (n,), optional
        A point near the piece (its projection onto the hyperplane anchors the LP's
        coordinates); by default the hyperplane's point nearest to ``0``.
    tol : float
        Only for ``n = 1``, where the piece is a point: it counts as non-empty when every row
        holds to within ``tol`` in distance.

    Returns
    -------
    center : ndarray, shape (n,)
    radius : float
        ``inf`` when the piece is unbounded within its hyperplane, and for ``n = 1``.

    Raises
    ------
    DimensionError
        On mismatched shapes.
    InvalidValueError
        On non-finite entries or ``a = 0``.
    InfeasibleError
        If the piece is empty.

    Notes
    -----
    Solved in coordinates of the hyperplane (an LP with inequalities only), see
    ``empc._hrep.facet_ball``.
    """
    A, b = _rows(A, b)
    n = A.shape[1]
    a = as_vector(a, "a", size=n)
    if not a.any():
        raise InvalidValueError("a must be a nonzero normal")
    beta = float(as_vector(beta, "beta", size=1)[0])
    origin = None if origin is None else as_vector(origin, "origin", size=n)
    tol = as_positive(tol, "tol", strict=False)
    center, radius = _hrep.facet_ball(A, b, a, beta, origin, tol)
    if center is None:
        raise InfeasibleError("the facet piece {A x ≤ b, aᵀx = β} is empty")
    return center, float(radius)


def minimal_rows(A, b, tol=DEFAULT_TOL):
    """Indices of the irredundant rows of ``{x : A x ≤ b}``.

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)
    tol : float
        Row ``i`` is redundant when the other rows imply ``aᵢᵀx ≤ bᵢ + tol‖aᵢ‖``.

    Returns
    -------
    keep : ndarray of int, shape (k,)
        Sorted; of duplicated rows only the first tightest is kept, and zero rows are dropped.

    Raises
    ------
    DimensionError
        On mismatched shapes.
    InvalidValueError
        On non-finite entries.
    InfeasibleError
        If the set is empty.
    SolverError
        If an LP cannot be decided.

    Notes
    -----
    Qhull's hull of the dual points decides most rows, one LP each the rest (Fukuda,
    *Polyhedral computation*, §7); see ``empc._hrep.minimal_rows``.
    """
    A, b = _rows(A, b)
    return _hrep.minimal_rows(A, b, as_positive(tol, "tol", strict=False))


def vertices(A, b, interior=None):
    """Vertices of the bounded polytope ``{x : A x ≤ b}``.

    What :meth:`empc.Polytope.vertices` computes, without its boundedness LPs: for callers
    that know the set is bounded (a cut of a bounded polytope) and may hold a point inside.

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)
        Rows of a bounded set (an unbounded one has no vertex representation: its rays are
        not returned).
    interior : array_like, shape (n,), optional
        A point strictly inside, e.g. the centre from :func:`chebyshev_ball`; computed when
        omitted.

    Returns
    -------
    ndarray, shape (nv, n)
        Empty when the set is.

    Raises
    ------
    DimensionError
        On mismatched shapes.
    InvalidValueError
        On non-finite entries.
    SolverError
        If Qhull and cddlib both fail.
    """
    A, b = _rows(A, b)
    if interior is not None:
        interior = as_vector(interior, "interior", size=A.shape[1])
    return _hrep.vertices(A, b, interior)


def hull_volume(V):
    """Volume of the convex hull of the points ``V`` (Qhull).

    Parameters
    ----------
    V : array_like, shape (k, n)
        Finite points, ``n ≥ 2``, spanning a full-dimensional hull.

    Returns
    -------
    float

    Raises
    ------
    DimensionError
        If ``V`` has fewer than two columns.
    InvalidValueError
        On non-finite entries, or points that span a lower-dimensional set.
    SolverError
        If Qhull fails on full-dimensional points.
    """
    V = as_matrix(V, "V")
    if V.shape[1] < 2:
        raise DimensionError(f"V must have at least two columns, got {V.shape[1]}")
    return _qhull.convex_hull(V, "V").volume
