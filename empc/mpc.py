"""Linear MPC with polytopic constraints, condensed to an mpQP."""

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.linalg

from ._validation import KeepsArraysReadOnly, as_count, as_matrix, read_only_view
from .exceptions import InvalidValueError
from .mpqp import MPQP, ConstraintLabel, LabelKind
from .polytope import Polytope, as_polytope

__all__ = ["LinearMPC", "LQR"]


def _check_psd(M, name, strict):
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise InvalidValueError(f"{name} must be symmetric")
    lo = np.linalg.eigvalsh(M).min()
    thresh = 1e-12 * max(1.0, np.abs(M).max())
    if (strict and lo <= thresh) or (not strict and lo < -thresh):
        raise InvalidValueError(f"{name} must be positive {'definite' if strict else 'semidefinite'}, "
                             f"smallest eigenvalue {lo:.3g}")


class LQR(NamedTuple):
    """The infinite-horizon LQR of ``(A, B, Q, R)``.

    Attributes
    ----------
    K : ndarray, shape (nu, nx)
        The gain of ``u = K x``.
    P : ndarray, shape (nx, nx)
        The stabilizing solution of the discrete algebraic Riccati equation: the cost-to-go
        ``xᵀPx`` of ``Σ xᵀQx + uᵀRu``.
    """

    K: np.ndarray
    P: np.ndarray


def _is_lqr(option, name):
    if isinstance(option, str):
        if option != "lqr":
            raise InvalidValueError(f"{name} must be an array, a Polytope or 'lqr', got {option!r}")
        return True
    return False


def _lqr(A, B, Q, R):
    """The LQR of ``(A, B, Q, R)`` from the stabilizing solution of the discrete Riccati equation."""
    try:
        P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InvalidValueError(f"the Riccati equation of (A, B, Q, R) has no stabilizing solution: {exc}") from exc
    P = 0.5 * (P + P.T)
    K = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    if not np.all(np.isfinite(P)) or np.max(np.abs(np.linalg.eigvals(A + B @ K))) >= 1.0:
        raise InvalidValueError("the Riccati equation of (A, B, Q, R) has no stabilizing solution")
    return LQR(read_only_view(K), read_only_view(P))


@dataclass(frozen=True, eq=False)
class LinearMPC(KeepsArraysReadOnly):
    r"""Finite-horizon linear MPC (the paper's problem, eq. (3)).

    .. math::

        \min_{u_0,\dots,u_{N-1}} \; x_N^\top Q_N x_N + \sum_{k=0}^{N-1} x_k^\top Q x_k + u_k^\top R u_k
        \quad\text{s.t.}\quad x_{k+1} = A x_k + B u_k,\; u_k \in \mathcal U\ (k<N),\;
        x_k \in \mathcal X\ (k = 1..N),\; x_N \in \mathcal X_f,\; x_0 = x

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, nu)
    Q : array_like, shape (nx, nx)
        Symmetric positive semidefinite.
    R : array_like, shape (nu, nu)
        Symmetric positive definite (a scalar is accepted when ``nu = 1``).
    N : int
        Horizon, at least 1.
    X : Polytope
        State constraint set, imposed on ``x_1 … x_N``.
    U : Polytope
        Input constraint set, imposed on ``u_0 … u_{N-1}``.
    QN : array_like, shape (nx, nx), or ``"lqr"``, optional
        Terminal weight, defaults to ``Q``.  ``"lqr"``: the solution ``P`` of the discrete
        algebraic Riccati equation of ``(A, B, Q, R)`` (:attr:`lqr`), the cost-to-go of the
        unconstrained infinite-horizon problem.
    terminal_set : Polytope or ``"lqr"``, optional
        Extra constraint ``x_N ∈ X_f``.  ``"lqr"``: the maximal positive invariant set
        :math:`\mathcal O_\infty` of the LQR closed loop ``x⁺ = (A + B K) x`` in
        ``X ∩ {x : K x ∈ U}`` (:func:`~empc.max_positive_invariant_set`).  With both options
        the MPC law is the LQR law ``u = K x`` on a region around the origin that contains
        :math:`\mathcal O_\infty` (Chmielewski & Manousiouthakis 1996; Borrelli, Bemporad &
        Morari 2017, §12.3).
    domain : Polytope, optional
        The states of interest ``x_0``; defaults to ``X`` (a state must be admissible to be
        controlled).  It becomes the mpQP's parameter domain.

    Raises
    ------
    DimensionError
        On mismatched dimensions or a set of the wrong dimension.
    InvalidValueError
        On non-finite entries, ``Q``/``QN`` not PSD, ``R`` not PD, ``N < 1``, an option
        string other than ``"lqr"``, or ``"lqr"`` for a system whose Riccati equation has no
        stabilizing solution.
    ConvergenceError
        If ``terminal_set="lqr"`` and the invariant set does not converge (see
        :func:`~empc.max_positive_invariant_set`).
    ArgumentError
        On a non-numeric matrix, a non-integer ``N`` or a set that is not a Polytope.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: int
    X: Polytope
    U: Polytope
    QN: np.ndarray | None = None
    terminal_set: Polytope | None = None
    domain: Polytope | None = None

    def __post_init__(self):
        A = as_matrix(self.A, "A")
        nx = A.shape[0]
        A = as_matrix(A, "A", rows=nx, cols=nx)
        B = as_matrix(self.B, "B", rows=nx)
        nu = B.shape[1]
        Q = as_matrix(self.Q, "Q", rows=nx, cols=nx)
        R = as_matrix(self.R, "R", rows=nu, cols=nu)
        _check_psd(Q, "Q", strict=False)
        _check_psd(R, "R", strict=True)
        N = as_count(self.N, "N", minimum=1)
        X = as_polytope(self.X, "X", nx)
        U = as_polytope(self.U, "U", nu)
        lqr = _lqr(A, B, Q, R) if _is_lqr(self.QN, "QN") or _is_lqr(self.terminal_set, "terminal_set") else None
        if lqr is not None:
            object.__setattr__(self, "lqr", lqr)  # the cached property, computed once
        QN = Q if self.QN is None else lqr.P if _is_lqr(self.QN, "QN") else as_matrix(self.QN, "QN", rows=nx, cols=nx)
        _check_psd(QN, "QN", strict=False)
        if _is_lqr(self.terminal_set, "terminal_set"):
            from .invariant import max_positive_invariant_set

            Xf = max_positive_invariant_set(A + B @ lqr.K, X, K=lqr.K, U=U)
        else:
            Xf = as_polytope(self.terminal_set, "terminal_set", nx, allow_none=True)
        dom = X if self.domain is None else as_polytope(self.domain, "domain", nx)
        for name, val in dict(A=A, B=B, Q=Q, R=R, QN=QN, N=N, X=X, U=U, terminal_set=Xf, domain=dom).items():
            object.__setattr__(self, name, val)

    @cached_property
    def lqr(self):
        """The infinite-horizon LQR of ``(A, B, Q, R)``: gain ``K`` (nu, nx) of ``u = K x`` and
        Riccati solution ``P`` (nx, nx), the cost ``xᵀPx`` of ``Σ xᵀQx + uᵀRu``.

        Raises
        ------
        InvalidValueError
            If the Riccati equation has no stabilizing solution (``(A, B)`` not stabilizable,
            or ``(A, Q)`` with an unobservable mode on the unit circle).
        """
        return _lqr(self.A, self.B, self.Q, self.R)

    @property
    def nx(self):
        return self.A.shape[0]

    @property
    def nu(self):
        return self.B.shape[1]

    @cached_property
    def prediction_matrices(self):
        r"""``(Φ, Γ)`` with ``[x_1; …; x_N] = Φ x_0 + Γ [u_0; …; u_{N-1}]``.

        Returns
        -------
        Phi : ndarray, shape (N·nx, nx)
        Gamma : ndarray, shape (N·nx, N·nu)
        """
        nx, nu, N = self.nx, self.nu, self.N
        Phi = np.zeros((N * nx, nx))
        Gamma = np.zeros((N * nx, N * nu))
        Ak = np.eye(nx)
        powers = []
        for k in range(N):
            powers.append(Ak)  # A^k
            Ak = self.A @ Ak
            Phi[k * nx:(k + 1) * nx] = Ak
        for k in range(N):  # block row k is x_{k+1}
            for j in range(k + 1):
                Gamma[k * nx:(k + 1) * nx, j * nu:(j + 1) * nu] = powers[k - j] @ self.B
        return read_only_view(Phi), read_only_view(Gamma)

    def to_mpqp(self):
        r"""Condense into the :class:`MPQP` ``min ½zᵀHz + xᵀFᵀz + ½xᵀYx  s.t.  Gz ≤ w + Sx``.

        ``z = [u_0; …; u_{N-1}]``, and the mpQP's value function equals the MPC objective
        (the factor 2 of the paper's cost is carried by ``H``, ``F`` and ``Y``).  Row labels say
        which constraint (input / state / terminal), step and set row each mpQP row is.

        Returns
        -------
        MPQP
        """
        nx, nu, N = self.nx, self.nu, self.N
        Phi, Gamma = self.prediction_matrices
        Qbar = np.kron(np.eye(N), self.Q)
        Qbar[-nx:, -nx:] = self.QN
        Rbar = np.kron(np.eye(N), self.R)
        H = 2.0 * (Gamma.T @ Qbar @ Gamma + Rbar)
        H = 0.5 * (H + H.T)
        F = 2.0 * Gamma.T @ Qbar @ Phi
        Y = 2.0 * (self.Q + Phi.T @ Qbar @ Phi)
        G_rows, w_rows, S_rows, labels = [], [], [], []
        for k in range(N):
            Gk = np.zeros((self.U.n_constraints, N * nu))
            Gk[:, k * nu:(k + 1) * nu] = self.U.A
            G_rows.append(Gk)
            w_rows.append(self.U.b)
            S_rows.append(np.zeros((self.U.n_constraints, nx)))
            labels += [ConstraintLabel(LabelKind.INPUT, k, i) for i in range(self.U.n_constraints)]
        sets = [(LabelKind.STATE, self.X, k) for k in range(1, N + 1)]
        if self.terminal_set is not None:
            sets.append((LabelKind.TERMINAL, self.terminal_set, N))
        for kind, P, k in sets:
            blk = slice((k - 1) * nx, k * nx)
            G_rows.append(P.A @ Gamma[blk])
            w_rows.append(P.b)
            S_rows.append(-P.A @ Phi[blk])
            labels += [ConstraintLabel(kind, k, i) for i in range(P.n_constraints)]
        return MPQP(H, F, np.vstack(G_rows), np.concatenate(w_rows), np.vstack(S_rows),
                    domain=self.domain, nu=nu, Y=0.5 * (Y + Y.T), labels=labels)

    @cached_property
    def mpqp(self):
        """The condensed :class:`MPQP` (cached :meth:`to_mpqp`)."""
        return self.to_mpqp()

    def solve_online(self, x, *, tol=1e-10):
        """First optimal input ``u_0*(x)`` from the online QP (Clarabel).

        Parameters
        ----------
        x : array_like, shape (nx,)
        tol : float
            Clarabel's gap and feasibility tolerance (see :meth:`MPQP.solve_at`).

        Returns
        -------
        u : ndarray, shape (nu,)

        Raises
        ------
        InfeasibleError
            If no input sequence satisfies the constraints from ``x``.
        """
        return self.mpqp.solve_at(x, tol=tol).u

    def trajectory_cost(self, states, inputs):
        r"""The MPC objective along trajectories.

        Parameters
        ----------
        states : ndarray, shape (T, N+1, nx)
            ``x_0 … x_N`` of ``T`` trajectories.
        inputs : ndarray, shape (T, N, nu)

        Returns
        -------
        cost : ndarray, shape (T,)
            :math:`x_N^\top Q_N x_N + \sum_{k<N} x_k^\top Q x_k + u_k^\top R u_k`.
        """
        xs, x_N = states[:, :-1], states[:, -1]
        return (np.einsum("tki,ij,tkj->t", xs, self.Q, xs)
                + np.einsum("ti,ij,tj->t", x_N, self.QN, x_N)
                + np.einsum("tki,ij,tkj->t", inputs, self.R, inputs))

    def __repr__(self):
        return f"LinearMPC(nx={self.nx}, nu={self.nu}, N={self.N})"
