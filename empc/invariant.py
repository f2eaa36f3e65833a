"""Invariant sets of constrained linear systems: Pre sets, C∞, O∞ and the N-step feasible set."""

import numpy as np

from ._validation import as_count, as_matrix, as_positive, as_system
from .exceptions import ArgumentError, ConvergenceError
from .polytope import Polytope, as_polytope
from .solvers import solve_lp

__all__ = [
    "pre_set",
    "max_control_invariant_set",
    "max_positive_invariant_set",
    "n_step_feasible_set",
    "is_subset",
]


def pre_set(A, B, target, U):
    r"""The one-step backward reachable set (predecessor set) of ``target``.

    .. math::

        \operatorname{Pre}(\Omega) = \{x : \exists u \in \mathcal U,\ A x + B u \in \Omega\}

    computed exactly as the projection onto ``x`` of the polytope in ``(x, u)``.

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, nu)
    target : Polytope, dimension nx
    U : Polytope, dimension nu

    Returns
    -------
    Polytope
        In minimal representation.

    Notes
    -----
    Borrelli, Bemporad & Morari, *Predictive Control for Linear and Hybrid Systems* (2017),
    Section 10.1, eq. (10.6).  The projection is Fourier–Motzkin elimination of ``u`` with LP
    redundancy removal (:meth:`Polytope.project`).
    """
    A, B = as_system(A, B)
    nx, nu = B.shape
    target = as_polytope(target, "target", nx)
    U = as_polytope(U, "U", nu)
    lifted = Polytope(
        np.vstack([np.hstack([target.A @ A, target.A @ B]), np.hstack([np.zeros((U.n_constraints, nx)), U.A])]),
        np.concatenate([target.b, U.b]),
    )
    return lifted.project(range(nx))


def is_subset(P, Q, tol=1e-9):
    """True when the polytope ``P`` lies inside ``Q`` (one LP per row of ``Q``).

    Parameters
    ----------
    P, Q : Polytope
        Of the same dimension; ``P`` must be bounded in the directions of ``Q``'s rows.
    tol : float
        Slack allowed on each row of ``Q``, relative to the row's norm.
    """
    as_polytope(Q, "Q", P.dim)
    norms = np.linalg.norm(Q.A, axis=1)
    for a, b, s in zip(Q.A, Q.b, norms):
        res = solve_lp(-a, P.A, P.b)
        if not res.optimal or -res.fun > b + tol * max(s, 1.0):
            return False
    return True


def _fixed_point(step, start, max_iter, tol, what):
    """Iterate ``Ω ← step(Ω)`` (a shrinking map) until ``Ω ⊆ step(Ω)`` up to ``tol``."""
    omega = start.minimal()
    for _ in range(max_iter):
        nxt = step(omega).intersect(omega).minimal()
        if is_subset(omega, nxt, tol):
            return nxt
        omega = nxt
    raise ConvergenceError(f"{what} did not converge within max_iter = {max_iter} iterations", iterate=omega)


def max_control_invariant_set(A, B, X, U, *, max_iter=100, tol=1e-9):
    r"""The maximal control invariant set :math:`\mathcal C_\infty` of ``x⁺ = A x + B u``.

    The largest set :math:`\mathcal C \subseteq \mathcal X` from which some input in
    :math:`\mathcal U` keeps the next state in :math:`\mathcal C`, as the fixed point of

    .. math::

        \Omega_0 = \mathcal X, \qquad \Omega_{k+1} = \operatorname{Pre}(\Omega_k) \cap \Omega_k .

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, nu)
    X : Polytope, dimension nx
        State constraints.
    U : Polytope, dimension nu
        Input constraints.
    max_iter : int
        Iteration limit.
    tol : float
        The iteration stops when :math:`\Omega_k \subseteq \Omega_{k+1}` holds to within
        ``tol`` on every row (the reverse inclusion holds by construction).

    Returns
    -------
    Polytope
        In minimal representation.

    Raises
    ------
    ConvergenceError
        If the iteration has not converged after ``max_iter`` steps; ``error.iterate`` holds
        the last :math:`\Omega_k` (an outer approximation of :math:`\mathcal C_\infty`).
    DimensionError
        On mismatched dimensions.

    Notes
    -----
    Borrelli, Bemporad & Morari, *Predictive Control for Linear and Hybrid Systems* (2017),
    Algorithm 10.2, with redundancy removal at every step.
    """
    A, B = as_system(A, B)
    X = as_polytope(X, "X", A.shape[0])
    U = as_polytope(U, "U", B.shape[1])
    max_iter = as_count(max_iter, "max_iter", minimum=1)
    tol = as_positive(tol, "tol")
    return _fixed_point(lambda om: pre_set(A, B, om, U), X, max_iter, tol, "the C∞ iteration")


def max_positive_invariant_set(A_cl, X, *, K=None, U=None, max_iter=100, tol=1e-9):
    r"""The maximal positive invariant set :math:`\mathcal O_\infty` of ``x⁺ = A_cl x``.

    The largest set in the constraint set from which the autonomous closed loop never leaves
    it.  For a state feedback ``u = K x`` pass ``A_cl = A + B K`` together with ``K`` and
    ``U``: the constraint set is then :math:`\mathcal X \cap \{x : K x \in \mathcal U\}`.

    .. math::

        \Omega_0 = \mathcal X, \qquad \Omega_{k+1} = \{x \in \Omega_k : A_{cl} x \in \Omega_k\}

    Parameters
    ----------
    A_cl : array_like, shape (nx, nx)
    X : Polytope, dimension nx
    K : array_like, shape (nu, nx), optional
    U : Polytope, dimension nu, optional
        Given together with ``K`` or not at all.
    max_iter : int
    tol : float
        As in :func:`max_control_invariant_set`.

    Returns
    -------
    Polytope

    Raises
    ------
    ConvergenceError
        Within ``max_iter`` steps (``error.iterate`` holds the last iterate); this happens for
        instance when ``A_cl`` is not stable and the constraint set is unbounded.

    Notes
    -----
    Gilbert & Tan, "Linear systems with state and control constraints: the theory and
    application of maximal output admissible sets", IEEE TAC 36 (1991); Borrelli, Bemporad &
    Morari (2017), Algorithm 10.1.
    """
    A_cl = as_matrix(A_cl, "A_cl")
    nx = A_cl.shape[0]
    A_cl = as_matrix(A_cl, "A_cl", rows=nx, cols=nx)
    X = as_polytope(X, "X", nx)
    if (K is None) != (U is None):
        raise ArgumentError("K and U must be given together")
    if K is not None:
        K = as_matrix(K, "K", cols=nx)
        X = X.intersect(as_polytope(U, "U", K.shape[0]).affine_preimage(K))
    max_iter = as_count(max_iter, "max_iter", minimum=1)
    tol = as_positive(tol, "tol")
    return _fixed_point(lambda om: om.affine_preimage(A_cl), X, max_iter, tol, "the O∞ iteration")


def n_step_feasible_set(mpc):
    """The states from which an MPC problem is feasible: its mpQP's feasible parameter set.

    Parameters
    ----------
    mpc : LinearMPC or MPQP

    Returns
    -------
    Polytope
        :math:`\\{x \\in \\text{domain} : \\exists z,\\ G z \\le w + S x\\}`, a projection.
    """
    mpqp = getattr(mpc, "mpqp", mpc)
    if not hasattr(mpqp, "feasible_set"):
        raise ArgumentError(f"mpc must be a LinearMPC or an MPQP, got {type(mpc).__name__}")
    return mpqp.feasible_set()
