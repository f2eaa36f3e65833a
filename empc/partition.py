"""Critical regions and the piecewise-affine partition of an explicit solution."""

from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import NamedTuple

import numpy as np

from ._validation import as_points, as_positive
from .exceptions import InfeasibleError
from .polytope import Polytope

__all__ = ["Region", "Partition", "EnumerationStatus", "FacetSource"]


class FacetSource(NamedTuple):
    """Which condition a facet of a critical region comes from.

    Attributes
    ----------
    kind : str
        ``"primal"`` (constraint ``index`` becomes active across the facet), ``"dual"``
        (its multiplier reaches zero), ``"domain"`` (row ``index`` of the parameter domain),
        ``"parameter"`` (mpQP row ``index`` that involves only ``x``), or ``"degenerate"``
        (a facet of a projected dual cone of an LICQ-violating active set; ``index = -1``).
    index : int
        Row of the mpQP (``primal``, ``dual``, ``parameter``) or of the domain.
    """

    kind: str
    index: int


class EnumerationStatus(Enum):
    """How an explicit solve ended."""

    COMPLETE = "complete"
    REGION_LIMIT = "region_limit"
    TIME_LIMIT = "time_limit"


@dataclass(frozen=True, eq=False)
class Region:
    r"""A full-dimensional critical region with its affine laws.

    On the region, :math:`z^*(x) = Z x + z_0`, the applied input is
    :math:`u^*(x) = K x + k` (the first ``nu`` rows), the multipliers of the active
    constraints are :math:`\lambda(x) = L x + l`, and the value function is
    :math:`V(x) = \tfrac12 x^\top P x + q^\top x + r`.

    Attributes
    ----------
    polytope : Polytope
        Minimal H-representation, unit-normal rows.
    active_set : tuple of int
        Indices of the mpQP constraint rows active on the region (sorted).
    Z : ndarray, shape (nz, nx)
    z0 : ndarray, shape (nz,)
    L : ndarray, shape (n_active, nx)
    l : ndarray, shape (n_active,)
        Multiplier law; for a degenerate (LICQ-violating) active set the multipliers are not
        unique and this is the least-norm choice, which need not be non-negative.
    P : ndarray, shape (nx, nx)
    q : ndarray, shape (nx,)
    r : float
    interior_point : ndarray, shape (nx,)
        The Chebyshev center.
    radius : float
        The Chebyshev radius.
    facet_sources : tuple of FacetSource
        One per row of ``polytope``.
    degenerate : bool
        True when the active set violates LICQ.
    nu : int
    """

    polytope: Polytope
    active_set: tuple
    Z: np.ndarray
    z0: np.ndarray
    L: np.ndarray
    l: np.ndarray
    P: np.ndarray
    q: np.ndarray
    r: float
    interior_point: np.ndarray
    radius: float
    facet_sources: tuple
    degenerate: bool
    nu: int

    @property
    def K(self):
        """Gain of the input law, shape ``(nu, nx)``."""
        return self.Z[: self.nu]

    @property
    def k(self):
        """Offset of the input law, shape ``(nu,)``."""
        return self.z0[: self.nu]

    def value(self, X):
        """Value function at the rows of ``X`` (N, nx); returns shape ``(N,)``."""
        X = np.atleast_2d(X)
        return 0.5 * np.einsum("ni,ij,nj->n", X, self.P, X) + X @ self.q + self.r


@dataclass(frozen=True, eq=False)
class Partition:
    """The explicit solution of an mpQP: critical regions covering the feasible set.

    Attributes
    ----------
    regions : tuple of Region
    mpqp : MPQP
        The problem solved.
    status : EnumerationStatus
        ``COMPLETE`` unless a region or time limit stopped the enumeration.
    stats : dict
        Counters and timings of the enumeration (read-only by convention).
    """

    regions: tuple
    mpqp: object
    status: EnumerationStatus = EnumerationStatus.COMPLETE
    stats: dict = field(default_factory=dict)

    @property
    def nx(self):
        return self.mpqp.nx

    @property
    def nu(self):
        return self.mpqp.nu

    def __len__(self):
        return len(self.regions)

    @cached_property
    def law_ids(self):
        """Index of each region's input law among the distinct laws, shape ``(n_regions,)``.

        Two regions share a law when ``[K | k]`` agree to ``1e-9`` relative to their scale.
        """
        if not self.regions:
            return np.zeros(0, dtype=int)
        laws = np.array([np.concatenate([r.K.ravel(), r.k]) for r in self.regions])
        scale = max(1.0, np.abs(laws).max())
        keys = np.round(laws / (1e-9 * scale)).astype(np.int64)
        _, ids = np.unique(keys, axis=0, return_inverse=True)
        return ids.ravel()

    @property
    def n_laws(self):
        """Number of distinct affine laws ``u = K x + k`` among the regions."""
        return int(self.law_ids.max()) + 1 if self.regions else 0

    @cached_property
    def domain(self):
        """The feasible parameter set, as the convex hull of the regions' vertices.

        The union of the critical regions of a strictly convex mpQP is its (convex) feasible
        parameter set, so the hull equals the union.
        """
        V = np.vstack([r.polytope.vertices() for r in self.regions])
        return Polytope.from_vertices(V).minimal()

    @cached_property
    def _stacked(self):
        """All regions' rows stacked: ``A (M, nx)``, ``b (M,)``, and region offsets."""
        A = np.vstack([r.polytope.A for r in self.regions])
        b = np.concatenate([r.polytope.b for r in self.regions])
        counts = np.array([r.polytope.n_constraints for r in self.regions])
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        gains = np.stack([r.Z[: self.nu] for r in self.regions])
        offsets = np.stack([r.z0[: self.nu] for r in self.regions])
        return A, b, starts, gains, offsets

    def locate(self, points, *, tol=1e-9, strict=False):
        """Index of a region containing each point; -1 outside the feasible set.

        A point on a boundary shared by several regions gets the one whose worst row
        violation is smallest (ties: the lowest index); the law is continuous there.

        Parameters
        ----------
        points : array_like, shape (N, nx)
        tol : float
            Distance a point may lie outside a region and still be in it.
        strict : bool
            Raise :class:`InfeasibleError` instead of returning -1.

        Returns
        -------
        idx : ndarray of int, shape (N,)
        """
        X = as_points(points, self.nx)
        tol = as_positive(tol, "tol", strict=False)
        A, b, starts, _, _ = self._stacked
        out = np.empty(len(X), dtype=np.int64)
        chunk = max(1, 2**22 // max(1, len(b)))
        for s in range(0, len(X), chunk):
            viol = X[s:s + chunk] @ A.T - b
            worst = np.maximum.reduceat(viol, starts, axis=1)
            best = np.argmin(worst, axis=1)
            ok = worst[np.arange(len(best)), best] <= tol
            out[s:s + chunk] = np.where(ok, best, -1)
        if strict and np.any(out < 0):
            bad = np.flatnonzero(out < 0)
            raise InfeasibleError(f"{len(bad)} point(s) lie outside the feasible set, first at row {bad[0]}")
        return out

    def evaluate(self, points, **kwargs):
        """Explicit input law ``u*(x)``, shape ``(N, nu)``; NaN rows outside.

        Keyword arguments go to :meth:`locate`.
        """
        X = as_points(points, self.nx)
        idx = self.locate(X, **kwargs)
        _, _, _, gains, offsets = self._stacked
        safe = np.maximum(idx, 0)
        u = np.einsum("nij,nj->ni", gains[safe], X) + offsets[safe]
        u[idx < 0] = np.nan
        return u

    def jacobian(self, points, **kwargs):
        """Gradient ``∂u*/∂x`` (the region's ``K``), shape ``(N, nu, nx)``; NaN outside."""
        idx = self.locate(points, **kwargs)
        _, _, _, gains, _ = self._stacked
        K = gains[np.maximum(idx, 0)].copy()
        K[idx < 0] = np.nan
        return K

    def value(self, points, **kwargs):
        """Value function ``V*(x)``, shape ``(N,)``; NaN outside."""
        X = as_points(points, self.nx)
        idx = self.locate(X, **kwargs)
        V = np.full(len(X), np.nan)
        for j in np.unique(idx[idx >= 0]):
            sel = idx == j
            V[sel] = self.regions[j].value(X[sel])
        return V

    def __repr__(self):
        return f"Partition(n_regions={len(self.regions)}, n_laws={self.n_laws}, status={self.status.value})"
