"""Value-and-gradient datasets ``(x, u, u′)`` labelled by the explicit law or the online QP."""

from dataclasses import dataclass

import numpy as np

from empc import InfeasibleError, Partition, PartitionKind
from empc.exceptions import ArgumentError, InvalidValueError
from empc.online import solve_online_batch
from empc.validation import KeepsArraysReadOnly, as_array, as_matrix, as_points, readonly

__all__ = ["Dataset", "OUTPUTS", "label_by_lookup", "label_by_online_qp"]

#: What :func:`label_by_lookup` labels a state with: the first input ``u_0`` (the paper's
#: choice), or the whole optimal sequence ``u_0 … u_{N-1}`` (the paper's future work).
OUTPUTS = ("first", "sequence")


@dataclass(frozen=True, eq=False)
class Dataset(KeepsArraysReadOnly):
    """States with the optimal inputs and their gradients (read-only arrays).

    Attributes
    ----------
    x : ndarray, shape (n, nx)
        States.
    u : ndarray, shape (n, nu)
        Optimal first inputs :math:`u^*(x)`, or with ``outputs="sequence"`` the whole
        optimal input sequence (then ``nu`` is ``N·nu`` of the MPC).
    du : ndarray, shape (n, nu, nx)
        Their Jacobians :math:`\\partial u^*/\\partial x` (the region's gain ``K``, or its
        whole ``Z``).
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


def label_by_lookup(partition, x, *, outputs="first", tol=1e-9):
    """Label states with the explicit law: ``u = K x + k`` and ``u′ = K`` of their region.

    Parameters
    ----------
    partition : empc.Partition
    x : array_like, shape (n, nx)
    outputs : {"first", "sequence"}
        ``"first"``: the applied input, ``u`` of shape (n, nu).  ``"sequence"``: the whole
        optimizer ``z* = Z x + z0`` of each state's region, ``u`` of shape (n, nz) and ``du``
        of shape (n, nz, nx).  For the condensed MPC of :meth:`empc.LinearMPC.to_mpqp`,
        ``z = [u_0; …; u_{N-1}]`` holds inputs only, so ``nz = N·nu`` and the first ``nu``
        columns are the ``"first"`` labels.
    tol : float
        Point-location tolerance.

    Returns
    -------
    Dataset

    Raises
    ------
    InfeasibleError
        If any state lies outside the partition's feasible set (nothing is dropped silently).
    InvalidValueError
        If ``outputs`` is not one of :data:`OUTPUTS`, or it is ``"sequence"`` and the
        partition holds the input law only (:meth:`empc.Partition.merged` or ``clipped``: the
        rest of ``z*`` is not stored there).
    """
    if not isinstance(partition, Partition):
        raise ArgumentError(f"partition must be an empc.Partition, got {type(partition).__name__}")
    if outputs not in OUTPUTS:
        raise InvalidValueError(f"outputs must be one of {OUTPUTS}, got {outputs!r}")
    x = as_points(x, partition.nx, "x", allow_single=False)
    if outputs == "first":
        u, du = partition.evaluate_and_jacobian(x, tol=tol)
        outside = np.flatnonzero(np.isnan(u[:, 0]))
    else:
        if partition.kind is not PartitionKind.OPTIMIZER:
            raise InvalidValueError(f"outputs='sequence' needs the optimizer law on every region; this partition "
                                    f"is {partition.kind.value!r} (merged or clipped): label with the partition "
                                    f"before merging")
        idx = partition.locate(x, tol=tol)
        outside = np.flatnonzero(idx < 0)
        if not len(outside):
            Z = np.stack([r.Z for r in partition.regions])      # (R, nz, nx)
            z0 = np.stack([r.z0 for r in partition.regions])    # (R, nz)
            du = Z[idx]
            u = np.einsum("nij,nj->ni", du, x) + z0[idx]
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
