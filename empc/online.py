"""The online QP at a batch of parameters: minimizers by DAQP and exact KKT Jacobians.

The fast counterpart of :meth:`MPQP.solve_at` and :meth:`MPQP.jacobian_at` (Clarabel, one
state at a time): each state's QP is solved by the dual active-set solver DAQP, which returns
its active set exactly, and the Jacobian is computed once per distinct active set rather than
once per state.
"""

from typing import NamedTuple

import numpy as np

from . import _daqp
from ._validation import as_count, as_points, as_positive, readonly
from .exceptions import ArgumentError, InfeasibleError
from .mpqp import MPQP

__all__ = ["OnlineSolutions", "solve_online_batch"]


class OnlineSolutions(NamedTuple):
    """Minimizers and their sensitivities at a batch of ``n`` parameters (read-only arrays).

    Attributes
    ----------
    z : ndarray, shape (n, nz)
        Minimizers.
    u : ndarray, shape (n, nu)
        Their first ``nu`` entries.
    du : ndarray, shape (n, nu, nx)
        :math:`\\partial u^*/\\partial x`.
    active : ndarray of bool, shape (n, m)
        The strongly active rows (multiplier above ``active_tol``) the Jacobian was built on.
    """

    z: np.ndarray
    u: np.ndarray
    du: np.ndarray
    active: np.ndarray


def _solve_chunk(mpqp, X):
    """Minimizers (k, nz) and multipliers (k, m) at the rows of ``X`` (k, nx); NaN rows if infeasible.

    A module-level function, so that an executor can pickle it with its arguments.
    """
    Z = np.full((len(X), mpqp.nz), np.nan)
    L = np.full((len(X), mpqp.n_constraints), np.nan)
    F_all = X @ mpqp.F.T + mpqp.c
    b_all = mpqp.w + X @ mpqp.S.T
    for i in range(len(X)):
        sol = _daqp.qp(mpqp.H, F_all[i], mpqp.G, b_all[i])
        if sol is not None:
            Z[i], L[i] = sol
    return Z, L


def _kkt_jacobian(mpqp, rows):
    """``∂z/∂x`` (nz, nx) of the law of the active set ``rows``, by least squares on the KKT system."""
    na, nz = len(rows), mpqp.nz
    KKT = np.zeros((nz + na, nz + na))
    KKT[:nz, :nz] = mpqp.H
    KKT[:nz, nz:] = mpqp.G[rows].T
    KKT[nz:, :nz] = mpqp.G[rows]
    rhs = np.vstack([-mpqp.F, mpqp.S[rows]])
    return np.linalg.lstsq(KKT, rhs, rcond=None)[0][:nz]


def solve_online_batch(mpqp, X, *, active_tol=1e-7, domain_tol=1e-9, executor=None, chunk_size=2000):
    r"""Solve the mpQP at each row of ``X`` with DAQP and differentiate its KKT system.

    With :math:`\mathcal A` the strongly active rows at ``x`` (multiplier above ``active_tol``),

    .. math::

        \begin{bmatrix} H & G_{\mathcal A}^\top \\ G_{\mathcal A} & 0 \end{bmatrix}
        \begin{bmatrix} \partial z/\partial x \\ \partial\lambda_{\mathcal A}/\partial x \end{bmatrix}
        = \begin{bmatrix} -F \\ S_{\mathcal A} \end{bmatrix},

    solved once per distinct :math:`\mathcal A` in the batch.  In the interior of a critical
    region this is the gain ``Z`` of the explicit law ``z = Z x + z0``; on a boundary where a
    constraint is weakly active it is the gain of the region whose active set is
    :math:`\mathcal A`.

    **Degenerate active sets.**  Where more rows are active at ``x`` than are linearly
    independent (LICQ fails, e.g. a duplicated constraint), DAQP still ends on a linearly
    independent working set (a dual active-set method adds a row only if it is independent of
    the set), and :math:`\mathcal A` is that subset.  The Jacobian returned is the gain of
    that subset's law: for a duplicated row (or any row implied by the others) the exact gain
    of the region, the same as for the problem without it; at a point where several
    critical regions meet, the gain of one of them (which one depends on DAQP's pivoting).
    The KKT system is solved by least squares, so a working set that is independent only up
    to rounding still gives the minimum-norm solution, whose ``∂z/∂x`` part is unique (the
    KKT matrix's null space is :math:`\{(0, \nu) : G_{\mathcal A}^\top \nu = 0\}`).

    Parameters
    ----------
    mpqp : MPQP
    X : array_like, shape (n, nx)
    active_tol : float
        Multipliers above this count as strongly active.
    domain_tol : float
        How far (in distance) a state may lie outside ``mpqp.domain``.
    executor : concurrent.futures.Executor, optional
        Solve chunks of ``chunk_size`` states in parallel on it (e.g. a
        ``ProcessPoolExecutor``).  The results are identical to the serial ones: each state's
        QP is solved on its own, and the Jacobians are computed here afterwards.
    chunk_size : int
        States per task given to ``executor``.

    Returns
    -------
    OnlineSolutions

    Raises
    ------
    InfeasibleError
        If some state lies outside ``domain`` or its QP is infeasible (the first is named).
    SolverError
        If DAQP stops without an answer on some state.
    ArgumentError
        If ``mpqp`` is not an MPQP or ``executor`` has no ``submit``.

    Notes
    -----
    Arnström, Bemporad & Axehill, "A dual active-set solver for embedded quadratic programming
    using recursive LDLᵀ updates", IEEE TAC 67 (2022); Fiacco, *Introduction to Sensitivity and
    Stability Analysis in Nonlinear Programming* (1983), Thm. 3.2.2.
    """
    if not isinstance(mpqp, MPQP):
        raise ArgumentError(f"mpqp must be an empc.MPQP, got {type(mpqp).__name__}")
    X = as_points(X, mpqp.nx, "X", allow_single=False)
    active_tol = as_positive(active_tol, "active_tol", strict=False)
    domain_tol = as_positive(domain_tol, "domain_tol", strict=False)
    chunk_size = as_count(chunk_size, "chunk_size", minimum=1)
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ArgumentError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if mpqp.domain is not None:
        outside = np.flatnonzero(~mpqp.domain.contains(X, domain_tol))
        if len(outside):
            raise InfeasibleError(f"{len(outside)} states lie outside the mpQP's parameter domain, first "
                                  f"X[{outside[0]}] = {X[outside[0]]}")
    chunks = [X[i:i + chunk_size] for i in range(0, len(X), chunk_size)]
    if executor is None:
        parts = [_solve_chunk(mpqp, c) for c in chunks]
    else:
        parts = [f.result() for f in [executor.submit(_solve_chunk, mpqp, c) for c in chunks]]
    Z = np.concatenate([p[0] for p in parts])
    L = np.concatenate([p[1] for p in parts])
    infeasible = np.flatnonzero(np.isnan(Z[:, 0]))
    if len(infeasible):
        raise InfeasibleError(f"the QP is infeasible at {len(infeasible)} states, first X[{infeasible[0]}] = "
                              f"{X[infeasible[0]]}")
    active = L > active_tol
    keys, group = np.unique(active, axis=0, return_inverse=True)
    dz = np.empty((len(keys), mpqp.nz, mpqp.nx))
    for g, key in enumerate(keys):
        dz[g] = _kkt_jacobian(mpqp, np.flatnonzero(key))
    du = dz[group.reshape(-1), : mpqp.nu]
    active.setflags(write=False)  # bool: readonly() would make it float
    return OnlineSolutions(readonly(Z), readonly(Z[:, : mpqp.nu]), readonly(du), active)
