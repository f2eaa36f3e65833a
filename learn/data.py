"""Value-and-gradient datasets ``(x, u, u′)`` labelled by the explicit law or the online QP."""

from dataclasses import dataclass

import numpy as np

from empc import InfeasibleError, Partition
from empc.exceptions import ArgumentError
from empc.online import solve_online_batch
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


def label_by_online_qp(mpqp, x, *, active_tol=1e-7, executor=None, chunk_size=2000):
    """Label states by solving the online QP and differentiating its KKT system.

    This is the paper's route (cvxpylayers), for problems whose partition is too large to
    compute: each state's QP is solved by DAQP, and ``u′`` comes from the KKT system of its
    strongly active rows, once per distinct active set
    (:func:`empc.online.solve_online_batch`, which says which Jacobian a degenerate, LICQ-failing
    active set gets).  In a critical region's interior the labels equal those of
    :func:`label_by_lookup`.

    Parameters
    ----------
    mpqp : empc.MPQP
    x : array_like, shape (n, nx)
    active_tol : float
        Multipliers above this count as strongly active.
    executor : concurrent.futures.Executor, optional
        Solve chunks of ``chunk_size`` states on it; the labels are identical to the serial ones.
    chunk_size : int

    Returns
    -------
    Dataset

    Raises
    ------
    InfeasibleError
        If the QP is infeasible at any state, or a state lies outside ``mpqp.domain``.
    """
    sol = solve_online_batch(mpqp, x, active_tol=active_tol, executor=executor, chunk_size=chunk_size)
    return Dataset(as_points(x, mpqp.nx, "x", allow_single=False), sol.u, sol.du)
