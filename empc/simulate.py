"""Closed-loop simulation, the paper's normalized cost J, constraint checks, safety projection."""

from dataclasses import dataclass

import numpy as np

from ._validation import KeepsArraysReadOnly, as_count, as_points, as_positive, as_system
from .exceptions import DimensionError, InfeasibleError
from .polytope import as_polytope
from .solvers import LPStatus, solve_qp

__all__ = ["Trajectories", "simulate", "normalized_cost", "SafetyProjection"]


@dataclass(frozen=True, eq=False)
class Trajectories(KeepsArraysReadOnly):
    """Closed-loop trajectories of a batch of initial states.

    Attributes
    ----------
    states : ndarray, shape (T, steps + 1, nx)
        ``x_0 … x_steps``.
    inputs : ndarray, shape (T, steps, nu)
        ``u_0 … u_{steps-1}``.
    """

    states: np.ndarray
    inputs: np.ndarray

    def violations(self, X, U, tol=1e-9):
        """Constraint violations along each trajectory.

        Parameters
        ----------
        X, U : Polytope
            State constraints (checked on ``x_1 … x_steps``, as in the MPC) and input
            constraints (on every input).
        tol : float
            Allowed excess, in distance.

        Returns
        -------
        state_violations, input_violations : ndarray of int, shape (T,)
            Number of violating steps per trajectory (a NaN input or state counts as one).
        """
        T, S1, nx = self.states.shape
        xs = self.states[:, 1:].reshape(-1, nx)
        us = self.inputs.reshape(-1, self.inputs.shape[2])
        bad_x = ~X.contains(np.nan_to_num(xs, nan=np.inf), tol) | np.isnan(xs).any(axis=1)
        bad_u = ~U.contains(np.nan_to_num(us, nan=np.inf), tol) | np.isnan(us).any(axis=1)
        return bad_x.reshape(T, -1).sum(axis=1), bad_u.reshape(T, -1).sum(axis=1)


def simulate(A, B, policy, x0, steps):
    """Simulate ``x⁺ = A x + B policy(x)`` from a batch of initial states.

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, nu)
    policy : callable
        Maps states (T, nx) to inputs (T, nu) (a batch at a time, e.g. ``Partition.evaluate``
        or a trained net).
    x0 : array_like, shape (T, nx)
    steps : int

    Returns
    -------
    Trajectories
    """
    A, B = as_system(A, B)
    x = as_points(x0, A.shape[0], "x0").copy()
    steps = as_count(steps, "steps", minimum=1)
    T, nx = x.shape
    states = np.empty((T, steps + 1, nx))
    inputs = np.empty((T, steps, B.shape[1]))
    states[:, 0] = x
    for k in range(steps):
        u = np.asarray(policy(x), dtype=float).reshape(T, -1)
        if u.shape[1] != B.shape[1]:
            raise DimensionError(f"policy returned inputs of shape {u.shape}, expected ({T}, {B.shape[1]})")
        inputs[:, k] = u
        x = x @ A.T + u @ B.T
        states[:, k + 1] = x
    return Trajectories(states, inputs)


def normalized_cost(mpc, traj):
    r"""The paper's normalized control cost of each trajectory.

    .. math::

        J = \frac{x_N^\top Q_N x_N + \sum_{k<N} x_k^\top Q x_k + u_k^\top R u_k}{x_0^\top x_0}

    Parameters
    ----------
    mpc : LinearMPC
        Supplies ``Q``, ``R`` and ``QN``; the trajectory length plays the role of ``N``.
    traj : Trajectories

    Returns
    -------
    ndarray, shape (T,)

    Raises
    ------
    DimensionError
        If some trajectory starts at the origin (``J`` is undefined there).

    Notes
    -----
    Winqvist, Venkitaraman & Wahlberg, Section 6.
    """
    x0 = traj.states[:, 0]
    norm2 = np.einsum("ti,ti->t", x0, x0)
    if np.any(norm2 == 0):
        raise DimensionError("J is undefined for a trajectory starting at the origin")
    return mpc.trajectory_cost(traj.states, traj.inputs) / norm2


class SafetyProjection:
    r"""Project inputs onto those that keep the next state in a safe set.

    .. math::

        \Pi(x, \hat u) = \arg\min_u \|u - \hat u\|^2
        \quad\text{s.t.}\quad u \in \mathcal U,\ A x + B u \in \mathcal C

    With :math:`\mathcal C` control invariant (e.g. C∞) the projected policy never leaves it.
    For a scalar input the feasible inputs form an interval and the projection is a clip,
    computed exactly for the whole batch; otherwise one small QP per state.

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, nu)
    safe_set : Polytope, dimension nx
    U : Polytope, dimension nu
    tol : float
        Slack (in the rows' units) below which an empty interval still counts as a point.

    Notes
    -----
    The projection idea of Chen et al., "Approximating explicit model predictive control
    using constrained neural networks", ACC 2018, which the paper cites but does not use.
    """

    def __init__(self, A, B, safe_set, U, *, tol=1e-9):
        self.A, self.B = as_system(A, B)
        self.safe_set = as_polytope(safe_set, "safe_set", self.A.shape[0])
        self.U = as_polytope(U, "U", self.B.shape[1])
        self.tol = as_positive(tol, "tol", strict=False)
        # Rows in u for a given x: [C_A B; U_A] u <= [C_b - C_A A x; U_b]
        self._G = np.vstack([safe_set.A @ self.B, U.A])

    def _rhs(self, X):
        return np.hstack([self.safe_set.b - X @ (self.safe_set.A @ self.A).T,
                          np.broadcast_to(self.U.b, (len(X), self.U.n_constraints))])

    def __call__(self, x, u_hat):
        """Projected inputs, shape (T, nu), for states ``x`` (T, nx) and proposals ``u_hat`` (T, nu).

        Raises
        ------
        InfeasibleError
            If no admissible input keeps some state's successor in the safe set (that state
            lies outside the safe set's predecessor set).
        """
        X = as_points(x, self.A.shape[0], "x")
        Uh = np.asarray(u_hat, dtype=float).reshape(len(X), -1)
        if Uh.shape[1] != self.B.shape[1]:
            raise DimensionError(f"u_hat must have shape ({len(X)}, {self.B.shape[1]}), got {Uh.shape}")
        h = self._rhs(X)
        if self.B.shape[1] == 1:
            g = self._G[:, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = h / g
            hi = np.min(np.where(g > 0, bound, np.inf), axis=1)
            lo = np.max(np.where(g < 0, bound, -np.inf), axis=1)
            slack_ok = np.all((g != 0) | (h >= -self.tol), axis=1)
            bad = (lo > hi + self.tol) | ~slack_ok
            if bad.any():
                i = np.flatnonzero(bad)[0]
                raise InfeasibleError(f"no admissible input keeps x[{i}] = {X[i]} in the safe set")
            return np.clip(Uh, lo[:, None], np.maximum(lo, hi)[:, None])
        out = np.empty_like(Uh)
        I = np.eye(Uh.shape[1])
        for i in range(len(X)):
            res = solve_qp(2 * I, -2 * Uh[i], self._G, h[i])
            if res.status is LPStatus.INFEASIBLE:
                raise InfeasibleError(f"no admissible input keeps x[{i}] = {X[i]} in the safe set")
            out[i] = res.z
        return out
