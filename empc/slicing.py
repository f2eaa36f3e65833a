"""Sections of a partition at fixed states: its regions in the plane (or space) of the others.

What :meth:`Partition.slice` returns, and how: for pictures of controllers with more than two
states (:mod:`empc.plotting`), and for tests that measure them.  Each region's section is the
exact polytope :meth:`Polytope.slice` gives; sections without interior (a region the plane
misses or only touches) are left out.
"""

from typing import NamedTuple

import numpy as np

from ._validation import as_fixed, as_points, as_positive
from .exceptions import InvalidValueError

__all__ = ["PartitionSlice", "partition_slice"]


class PartitionSlice(NamedTuple):
    """The regions of a partition cut by the plane ``x[i] = v`` for each ``i: v`` of ``fixed``.

    Attributes
    ----------
    free : tuple of int
        The free states, increasing (0-based): coordinate ``j`` of the section is state
        ``free[j]``.
    point : ndarray, shape (nx,)
        The fixed values at their indices, 0 at the free ones.
    regions : ndarray of int, shape (n,)
        Indices into ``Partition.regions`` of the regions whose section has an interior,
        increasing.
    polytopes : tuple of Polytope
        Their sections, each of dimension ``len(free)``.
    domain : Polytope
        The section of the partition's domain (:attr:`Partition.domain`).
    """

    free: tuple
    point: np.ndarray
    regions: np.ndarray
    polytopes: tuple
    domain: object

    @property
    def fixed(self):
        """The fixed states and their values, ``{index: value}``."""
        return {i: float(self.point[i]) for i in range(len(self.point)) if i not in self.free}

    def lift(self, Y):
        """The full states of points of the section.

        Parameters
        ----------
        Y : array_like, shape (N, len(free))

        Returns
        -------
        ndarray, shape (N, nx)
        """
        Y = as_points(Y, len(self.free), "Y")
        X = np.tile(self.point, (len(Y), 1))
        X[:, list(self.free)] = Y
        return X


def partition_slice(partition, fixed, tol=1e-9):
    """The section of ``partition`` at the states ``fixed`` (see :meth:`Partition.slice`).

    Parameters
    ----------
    partition : Partition
    fixed : dict of int to float
        0-based state indices and their values; at least one state stays free.
    tol : float
        A section counts as having an interior when it holds a ball of radius above ``tol``.

    Returns
    -------
    PartitionSlice

    Raises
    ------
    InvalidValueError
        If the section of the domain has no interior (the plane misses the feasible set, or
        only touches it).
    ArgumentError, DimensionError
        On a bad ``fixed`` (see :func:`empc._validation.as_fixed`).
    """
    index, value, free = as_fixed(fixed, partition.nx)
    tol = as_positive(tol, "tol", strict=False)
    plane = dict(zip(index.tolist(), value.tolist()))
    domain = partition.domain.slice(plane, tol)
    if not domain.is_full_dimensional(tol):
        raise InvalidValueError(f"fixed={plane}: the slice misses the partition's domain (its section there "
                                f"has no interior); fix values inside the feasible set")
    keep, polytopes = [], []
    for i, (region, V) in enumerate(zip(partition.regions, partition._vertices)):
        # the vertices' box is a cheap test for the regions the plane cannot cut (one LP saved
        # each); a region without vertices (too thin for Qhull and cddlib) gets the LP
        if V is not None and len(V):
            margin = tol * max(1.0, float(np.abs(V).max()))
            lo, hi = V[:, index].min(axis=0), V[:, index].max(axis=0)
            if np.any(value < lo - margin) or np.any(value > hi + margin):
                continue
        section = region.polytope.slice(plane, tol)
        if section.is_full_dimensional(tol):
            keep.append(i)
            polytopes.append(section)
    point = np.zeros(partition.nx)
    point[index] = value
    point.setflags(write=False)
    return PartitionSlice(tuple(free.tolist()), point, np.array(keep, dtype=int), tuple(polytopes), domain)
