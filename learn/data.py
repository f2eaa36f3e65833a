"""Value-and-gradient datasets ``(x, u, u′)`` labelled by the explicit law or the online QP."""

from dataclasses import dataclass

import numpy as np

from empc import InfeasibleError, Partition
from empc.exceptions import ArgumentError
from empc.validation import KeepsArraysReadOnly, as_array, as_matrix, as_points, readonly

__all__ = ["Dataset", "label_by_lookup", "label_by_online_qp"]


@dataclass(frozen=True, eq=False)
class Dataset(KeepsArraysReadOnly):
    """States with the optimal inputs and their gradients (read-only arrays).

    Attributes
    ----------
    x : ndarray, shape (n, nx)
        States.
    u : ndarray, shape (n, nu)
        Optimal first inputs :math:`u^*(x)`.
    du : ndarray, shape (n, nu, nx)
        Their Jacobians :math:`\\partial u^*/\\partial x` (the region's gain ``K``).
    """

    x: np.ndarray
    u: np.ndarray
    du: np.ndarray

    def __post_init__(self):
        x = as_matrix(self.x, "x")
        n, nx = x.shape
        u = as_matrix(self.u, "u", rows=n)
        du = as_array(self.du, "du", (n, u.shape[1], nx))
        for name, arr in (("x", x), ("u", u), ("du", du)):
            object.__setattr__(self, name, readonly(arr))

    def __len__(self):
        return len(self.x)

    @property
    def nx(self):
        return self.x.shape[1]

    @property
    def nu(self):
        return self.u.shape[1]

    def subset(self, index):
        """The dataset restricted to ``index`` (an integer array or a slice)."""
        return Dataset(self.x[index], self.u[index], self.du[index])


def label_by_lookup(partition, x, *, tol=1e-9):
    """Label states with the explicit law: ``u = K x + k`` and ``u′ = K`` of their region.

    Parameters
    ----------
    partition : empc.Partition
    x : array_like, shape (n, nx)
    tol : float
        Point-location tolerance.

    Returns
    -------
    Dataset

    Raises
    ------
    InfeasibleError
        If any state lies outside the partition's feasible set (nothing is dropped silently).
    """
    if not isinstance(partition, Partition):
        raise ArgumentError(f"partition must be an empc.Partition, got {type(partition).__name__}")
    x = as_points(x, partition.nx, "x", allow_single=False)
    u, du = partition.evaluate_and_jacobian(x, tol=tol)
    outside = np.flatnonzero(np.isnan(u[:, 0]))
    if len(outside):
        raise InfeasibleError(f"{len(outside)} states lie outside the feasible set, first x[{outside[0]}] = "
                              f"{x[outside[0]]}")
    return Dataset(x, u, du)


def label_by_online_qp(mpqp, x, *, tol=1e-10, active_tol=1e-7):
    """Label states by solving the online QP and differentiating its KKT system.

    This is the paper's route (cvxpylayers); it is a loop over states and much slower than
    :func:`label_by_lookup`, which it cross-checks.

    Parameters
    ----------
    mpqp : empc.MPQP
    x : array_like, shape (n, nx)
    tol, active_tol : float
        See :meth:`empc.MPQP.jacobian_at`.

    Returns
    -------
    Dataset

    Raises
    ------
    InfeasibleError
        If the QP is infeasible at any state.
    """
    x = as_points(x, mpqp.nx, "x", allow_single=False)
    u = np.array([mpqp.solve_at(xi, tol=tol).u for xi in x]).reshape(len(x), mpqp.nu)
    du = np.array([mpqp.jacobian_at(xi, tol=tol, active_tol=active_tol) for xi in x]).reshape(len(x), mpqp.nu, mpqp.nx)
    return Dataset(x, u, du)
