"""Adapter to Qhull through :mod:`scipy.spatial` (the only importer of ``scipy.spatial``).

Qhull writes a halfspace, and a facet of a hull, as a row ``[a | c]`` meaning ``a·x + c ≤ 0``;
empc writes ``a·x ≤ b``.  This module decodes that layout (``b = -c``) both ways, and nothing
outside it knows it.  Every failure of Qhull (``QhullError``, and the ``ValueError`` scipy raises
on input Qhull cannot take) arrives as :class:`~empc.exceptions.SolverError`, or as
:class:`~empc.exceptions.InvalidValueError` where the points of a hull span a lower-dimensional set.

Notes
-----
C. B. Barber, D. P. Dobkin, H. Huhdanpaa, "The Quickhull algorithm for convex hulls", ACM
Trans. Math. Softw. 22(4), 1996.
"""

from typing import NamedTuple

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from .exceptions import InvalidValueError, SolverError

__all__ = ["HalfspaceHull", "Hull", "convex_hull", "halfspace_intersection"]

#: Points whose centred singular values fall below this (relative to the largest) span a
#: lower-dimensional set when Qhull fails on them: the failure is then the caller's input.
FLAT_TOL = 1e-9


class Hull(NamedTuple):
    """The convex hull of a point set.

    Attributes
    ----------
    A : ndarray, shape (nf, n)
    b : ndarray, shape (nf,)
        One row ``A[f] x ≤ b[f]`` (unit normal) per simplicial facet, so a facet that is not a
        simplex appears as several equal rows.
    volume : float
    """

    A: np.ndarray
    b: np.ndarray
    volume: float


class HalfspaceHull(NamedTuple):
    """The vertices of ``{A x ≤ b}`` and the hull of its dual points.

    Attributes
    ----------
    vertices : ndarray, shape (nv, n)
        One per dual facet; not finite where the set is unbounded.
    dual_points : ndarray, shape (m, n)
        Row ``i``'s dual point ``aᵢ / (bᵢ - aᵢᵀc)`` around the interior point ``c``.
    dual_A : ndarray, shape (nv, n)
    dual_b : ndarray, shape (nv,)
        The dual hull as ``dual_A p ≤ dual_b``.
    dual_facets : list of list of int
        For each vertex, the rows of ``A`` through it (the dual facet's points).
    """

    vertices: np.ndarray
    dual_points: np.ndarray
    dual_A: np.ndarray
    dual_b: np.ndarray
    dual_facets: list


def _is_flat(V):
    """Whether the points ``V`` (k, n) span less than ``n`` dimensions, to ``FLAT_TOL``."""
    if len(V) <= V.shape[1]:
        return True
    s = np.linalg.svd(V - V.mean(axis=0), compute_uv=False)
    return bool(s[-1] <= FLAT_TOL * s[0])


def convex_hull(V, name="V"):
    """The convex hull of the points ``V``, shape ``(k, n)`` with ``n ≥ 2``.

    Parameters
    ----------
    V : ndarray, shape (k, n)
        Finite points.
    name : str
        The argument's name in the error message.

    Returns
    -------
    Hull

    Raises
    ------
    InvalidValueError
        If Qhull fails and the points span a lower-dimensional set (their hull has no interior).
    SolverError
        If Qhull fails on a full-dimensional point set.
    """
    try:
        hull = ConvexHull(V)
    except (QhullError, ValueError) as exc:
        if _is_flat(V):
            raise InvalidValueError(f"{name} spans a lower-dimensional set; its hull is not full-dimensional") from exc
        raise SolverError(f"Qhull failed on the convex hull of {len(V)} points in {V.shape[1]}-D: {exc}") from exc
    E = hull.equations  # rows [a | c] of a·x + c ≤ 0
    n = V.shape[1]
    return Hull(E[:, :n], -E[:, n], float(hull.volume))


def halfspace_intersection(A, b, interior):
    """The vertices of ``{A x ≤ b}`` around a point strictly inside, and its dual hull.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    interior : ndarray, shape (n,)
        A point with ``A x < b``.

    Returns
    -------
    HalfspaceHull

    Raises
    ------
    SolverError
        If Qhull fails (the point is not clearly inside, the set is too thin, ...).
    """
    halfspaces = np.empty((len(b), A.shape[1] + 1))
    halfspaces[:, :-1], halfspaces[:, -1] = A, -b
    try:
        # an unbounded set has vertices at infinity: the division by zero is expected
        with np.errstate(divide="ignore", invalid="ignore"):
            hs = HalfspaceIntersection(halfspaces, interior)
    except (QhullError, ValueError) as exc:
        raise SolverError(f"Qhull failed on the intersection of {len(b)} halfspaces in {A.shape[1]}-D: {exc}") from exc
    E = hs.dual_equations  # rows [a | c] of a·p + c ≤ 0
    return HalfspaceHull(hs.intersections, hs.dual_points, E[:, :-1], -E[:, -1], hs.dual_facets)
