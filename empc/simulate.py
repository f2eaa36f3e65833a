"""Closed-loop simulation, the paper's normalized cost J, constraint checks, safety projection."""

from dataclasses import dataclass

import numpy as np

from . import _daqp
from ._validation import KeepsArraysReadOnly, as_count, as_points, as_positive, as_real_array, as_system
from .exceptions import ArgumentError, DimensionError, InfeasibleError, InvalidValueError
from .mpc import LinearMPC
from .polytope import as_polytope

__all__ = ["Trajectories", "simulate", "normalized_cost", "SafetyProjection"]


@dataclass(frozen=True, eq=False)
class Trajectories(KeepsArraysReadOnly):
    """Closed-loop trajectories of a batch of initial states.

    Attributes
    ----------
    states : ndarray, shape (T, steps + 1, nx)
        ``x_0 … x_steps``.  NaN after a trajectory ended (see :func:`simulate`).
    inputs : ndarray, shape (T, steps, nu)
        ``u_0 … u_{steps-1}``.  NaN where the policy returned NaN and after.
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
            Number of violating steps per trajectory (a NaN or infinite input or state counts
            as one).
        """
        T, S1, nx = self.states.shape
        X = as_polytope(X, "X", nx)
        U = as_polytope(U, "U", self.inputs.shape[2])
        tol = as_positive(tol, "tol", strict=False)
        return (_outside(X, self.states[:, 1:].reshape(-1, nx), tol).reshape(T, S1 - 1).sum(axis=1),
                _outside(U, self.inputs.reshape(-1, U.dim), tol).reshape(T, S1 - 1).sum(axis=1))


def _outside(P, points, tol):
    """Which rows of ``points`` (n, d) lie outside ``P``; a row with NaN or inf always does."""
    finite = np.all(np.isfinite(points), axis=1)
    out = ~finite
    out[finite] = ~P.contains(points[finite], tol)
    return out


def simulate(A, B, policy, x0, steps):
    """Simulate ``x⁺ = A x + B policy(x)`` from a batch of initial states.

    A trajectory ends where the policy returns NaN (or inf) for it, as ``Partition.evaluate``
    does for a state outside its feasible set: every later state and input is NaN, and
    the policy is called only on the trajectories still running.  The other trajectories go
    on, and :meth:`Trajectories.violations` counts each NaN step as a violation.

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, nu)
    policy : callable
        Maps states (T', nx) to inputs (T', nu), a batch at a time (e.g. ``Partition.evaluate``
        or a trained net); ``T'`` is the number of trajectories still running.
    x0 : array_like, shape (T, nx)
    steps : int

    Returns
    -------
    Trajectories

    Raises
    ------
    ArgumentError
        If ``policy`` is not callable or returns something that is not a real array.
    DimensionError
        If ``policy`` returns an array of another shape than (T', nu) (a scalar included).
    """
    A, B = as_system(A, B)
    x = as_points(x0, A.shape[0], "x0")
    steps = as_count(steps, "steps", minimum=1)
    if not callable(policy):
        raise ArgumentError(f"policy must be callable, got {type(policy).__name__}")
    T, nx = x.shape
    nu = B.shape[1]
    states = np.full((T, steps + 1, nx), np.nan)
    inputs = np.full((T, steps, nu), np.nan)
    states[:, 0] = x
    running = np.arange(T)
    for k in range(steps):
        if not len(running):
            break
        xr = states[running, k]
        u = as_real_array(policy(xr), f"the policy's output at step {k}")
        if u.shape != (len(running), nu):
            raise DimensionError(f"policy must map states of shape {xr.shape} to inputs of shape "
                                 f"({len(running)}, {nu}), it returned shape {u.shape} at step {k}")
        inputs[running, k] = u
        states[running, k + 1] = xr @ A.T + u @ B.T
        # a NaN input (a state outside the policy's domain) ends the trajectory
        running = running[np.all(np.isfinite(states[running, k + 1]), axis=1)]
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
        NaN for a trajectory that ended early (see :func:`simulate`).

    Raises
    ------
    ArgumentError
        If ``mpc`` is not a :class:`~empc.LinearMPC` or ``traj`` not :class:`Trajectories`.
    InvalidValueError
        If some trajectory starts at the origin (``J`` is undefined there).

    Notes
    -----
    Winqvist, Venkitaraman & Wahlberg, Section 6.
    """
    if not isinstance(mpc, LinearMPC):
        raise ArgumentError(f"mpc must be a LinearMPC, got {type(mpc).__name__}")
    if not isinstance(traj, Trajectories):
        raise ArgumentError(f"traj must be Trajectories, got {type(traj).__name__}")
    x0 = traj.states[:, 0]
    norm2 = np.einsum("ti,ti->t", x0, x0)
    if np.any(norm2 == 0):
        raise InvalidValueError(f"J is undefined for a trajectory starting at the origin "
                                f"(trajectory {int(np.flatnonzero(norm2 == 0)[0])})")
    return mpc.trajectory_cost(traj.states, traj.inputs) / norm2


class SafetyProjection:
    r"""Project inputs onto those that keep the next state in a safe set.

    .. math::

        \Pi(x, \hat u) = \arg\min_u \|u - \hat u\|^2
        \quad\text{s.t.}\quad u \in \mathcal U,\ A x + B u \in \mathcal C

    With :math:`\mathcal C` control invariant (e.g. C∞) the projected policy never leaves it.
    For a scalar input the feasible inputs form an interval and the projection is a clip,
    computed exactly for the whole batch.  For several inputs it is the least-distance
    problem :math:`\min \tfrac12\|v\|^2` s.t. :math:`G v \le h(x) - G\hat u`,
    :math:`u = \hat u + v`, solved per state by the active-set solver DAQP (exact to
    rounding: its answer satisfies the KKT conditions on its final active set).

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, nu)
    safe_set : Polytope, dimension nx
    U : Polytope, dimension nu
    tol : float
        Slack (in the rows' units) below which an empty interval still counts as a point;
        with several inputs, a state whose constraints are infeasible by at most this much
        gets the projection onto the rows relaxed by ``tol``.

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
        InvalidValueError
            If ``x`` or ``u_hat`` contains NaN or inf (a NaN proposal has no nearest safe
            input; passing it through would call NaN safe).
        DimensionError
            If the shapes are not (T, nx) and (T, nu).
        """
        X = as_points(x, self.A.shape[0], "x")
        Uh = as_points(u_hat, self.B.shape[1], "u_hat")
        if len(Uh) != len(X):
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
        return self._project(X, Uh, h)

    def _project(self, X, Uh, h):
        """Several inputs: one least-distance QP per state on the unit rows of ``G``."""
        norm = np.linalg.norm(self._G, axis=1)
        # a row that does not involve u (to rounding) either holds at x or makes it hopeless
        live = norm > 1e-12 * norm.max()
        hopeless = np.any(h[:, ~live] < -self.tol, axis=1)
        G, h = self._G[live] / norm[live, None], h[:, live] / norm[live]
        slack = h - Uh @ G.T
        V = np.full_like(Uh, np.nan)
        V[~hopeless] = _daqp.least_distance_many(G, slack[~hopeless])
        near = np.flatnonzero(~hopeless & np.isnan(V[:, 0]))
        if len(near):  # infeasible by rounding only: allowed up to tol, as for a scalar input
            V[near] = _daqp.least_distance_many(G, slack[near] + self.tol / norm[live])
        bad = np.isnan(V[:, 0])
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InfeasibleError(f"no admissible input keeps x[{i}] = {X[i]} in the safe set")
        return Uh + V
