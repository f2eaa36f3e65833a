"""Multiparametric quadratic programs and their online (pointwise) solution."""

from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import NamedTuple

import numpy as np

from ._validation import KeepsArraysReadOnly, as_count, as_matrix, as_points, as_vector, readonly
from .exceptions import ArgumentError, DimensionError, InfeasibleError, InvalidValueError
from .polytope import Polytope
from .solvers import LPStatus, solve_qp

__all__ = ["MPQP", "ConstraintLabel", "LabelKind", "QPSolution"]


class LabelKind(str, Enum):
    """What a row of ``G z ≤ w + S x`` constrains (the ``kind`` of a :class:`ConstraintLabel`).

    The members are ``str`` valued, so ``label.kind == "terminal"`` keeps working for code
    written against the plain strings of earlier versions.
    """

    ROW = "row"  #: a row of an mpQP built directly
    INPUT = "input"  #: a row of ``U`` at step ``k``
    STATE = "state"  #: a row of ``X`` at step ``k``
    TERMINAL = "terminal"  #: a row of the terminal set


class ConstraintLabel(NamedTuple):
    """Where a row of ``G z ≤ w + S x`` comes from in the original problem.

    Attributes
    ----------
    kind : LabelKind
        ``INPUT``, ``STATE``, ``TERMINAL``, or ``ROW`` for an mpQP built directly.
    step : int
        Prediction step ``k`` of the constrained quantity (``u_k`` or ``x_k``); -1 if none.
    row : int
        Row of the constraint set's H-representation (``U``, ``X`` or the terminal set).
    """

    kind: LabelKind
    step: int
    row: int


def _as_label(lab):
    """A :class:`ConstraintLabel` from a 3-sequence ``(kind, step, row)``, its kind a LabelKind."""
    try:
        kind, step, row = lab
    except (TypeError, ValueError):
        raise DimensionError(f"labels: each entry must be (kind, step, row), got {lab!r}") from None
    try:
        return ConstraintLabel(LabelKind(kind), step, row)
    except ValueError:
        raise InvalidValueError(f"labels: kind must be one of {[k.value for k in LabelKind]}, got {kind!r}") from None


class QPSolution(NamedTuple):
    """The online solution of an mpQP at one parameter.

    Attributes
    ----------
    z : ndarray, shape (nz,)
        Minimizer.
    u : ndarray, shape (nu,)
        Its first ``nu`` entries (the applied input in MPC).
    multipliers : ndarray, shape (m,)
        Multipliers of ``G z ≤ w + S x``.
    value : float
        Optimal value ``½zᵀHz + (Fx + c)ᵀz + ½xᵀYx``.
    """

    z: np.ndarray
    u: np.ndarray
    multipliers: np.ndarray
    value: float


@dataclass(frozen=True, eq=False)
class MPQP(KeepsArraysReadOnly):
    r"""A multiparametric QP in the parameter ``x ∈ ℝⁿˣ``.

    .. math::

        V(x) = \min_z \; \tfrac12 z^\top H z + (F x + c)^\top z + \tfrac12 x^\top Y x
        \quad \text{s.t.} \quad G z \le w + S x, \qquad x \in \text{domain}

    Parameters
    ----------
    H : array_like, shape (nz, nz)
        Symmetric positive definite (so the optimizer ``z*(x)`` is unique and continuous).
    F : array_like, shape (nz, nx)
    G : array_like, shape (m, nz)
    w : array_like, shape (m,)
    S : array_like, shape (m, nx)
    c : array_like, shape (nz,), optional
        Defaults to zero.
    domain : Polytope, optional
        Parameter set of interest (dimension ``nx``); required for explicit solution when
        the feasible parameter set is unbounded.
    nu : int, optional
        The "input" is ``z[:nu]``; defaults to ``nz``.
    Y : array_like, shape (nx, nx), optional
        Parameter-only quadratic term of the value function; defaults to zero.
    labels : sequence of ConstraintLabel, optional
        Origin of each constraint row (``LinearMPC.to_mpqp`` fills it); a ``kind`` may be
        given as a :class:`LabelKind` or its value (``"input"``, ...).

    Raises
    ------
    DimensionError
        On inconsistent shapes, or a label that is not ``(kind, step, row)``.
    InvalidValueError
        On non-finite entries, a non-symmetric or non-positive-definite ``H``, ``nu``
        outside ``[1, nz]``, or a label of an unknown kind.
    ArgumentError
        On a non-numeric array or a ``domain`` that is not a Polytope.
    """

    H: np.ndarray
    F: np.ndarray
    G: np.ndarray
    w: np.ndarray
    S: np.ndarray
    c: np.ndarray | None = None
    domain: Polytope | None = None
    nu: int | None = None
    Y: np.ndarray | None = None
    labels: tuple = field(default=None)

    def __post_init__(self):
        H = as_matrix(self.H, "H")
        nz = H.shape[0]
        H = as_matrix(H, "H", rows=nz, cols=nz)
        if not np.allclose(H, H.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(H).max())):
            raise InvalidValueError("H must be symmetric")
        if np.linalg.eigvalsh(H).min() <= 1e-12 * max(1.0, np.abs(H).max()):
            raise InvalidValueError("H must be positive definite (strictly convex QP)")
        F = as_matrix(self.F, "F", rows=nz)
        nx = F.shape[1]
        G = as_matrix(self.G, "G", cols=nz)
        m = G.shape[0]
        w = as_vector(self.w, "w", size=m)
        S = as_matrix(self.S, "S", rows=m, cols=nx)
        c = np.zeros(nz) if self.c is None else self.c
        c = as_vector(c, "c", size=nz)
        Y = np.zeros((nx, nx)) if self.Y is None else self.Y
        Y = as_matrix(Y, "Y", rows=nx, cols=nx)
        nu = nz if self.nu is None else as_count(self.nu, "nu", minimum=1)
        if nu > nz:
            raise InvalidValueError(f"nu must be at most nz={nz}, got {nu}")
        if self.domain is not None:
            if not isinstance(self.domain, Polytope):
                raise ArgumentError(f"domain must be a Polytope, got {type(self.domain).__name__}")
            if self.domain.dim != nx:
                raise DimensionError(f"domain has dimension {self.domain.dim}, expected nx={nx}")
        labels = self.labels
        if labels is None:
            labels = tuple(ConstraintLabel(LabelKind.ROW, -1, i) for i in range(m))
        else:
            labels = tuple(_as_label(lab) for lab in labels)
            if len(labels) != m:
                raise DimensionError(f"labels must have one entry per constraint row ({m}), got {len(labels)}")
        for name, val in dict(H=H, F=F, G=G, w=w, S=S, c=c, Y=Y, nu=nu, labels=labels).items():
            object.__setattr__(self, name, val)

    @property
    def nz(self):
        """Number of decision variables."""
        return self.H.shape[0]

    @property
    def nx(self):
        """Number of parameters."""
        return self.F.shape[1]

    @property
    def n_constraints(self):
        """Number of rows ``m`` of ``G z ≤ w + S x``."""
        return self.G.shape[0]

    @cached_property
    def feasible_set_lifted(self):
        """The polyhedron ``{(z, x) : G z - S x ≤ w, x ∈ domain}`` in ℝⁿᶻ⁺ⁿˣ."""
        A = np.hstack([self.G, -self.S])
        b = self.w
        if self.domain is not None:
            A = np.vstack([A, np.hstack([np.zeros((self.domain.n_constraints, self.nz)), self.domain.A])])
            b = np.concatenate([b, self.domain.b])
        return Polytope(A, b)

    def feasible_set(self):
        """The feasible parameter set ``{x ∈ domain : ∃z, G z ≤ w + S x}`` (a projection).

        Returns
        -------
        Polytope
            In minimal representation, by Fourier–Motzkin elimination of ``z``
            (:meth:`Polytope.project`).  Its cost grows fast with ``nz``: 5 s for a 6-state
            problem with ``nz = 4``, two minutes for ``nz = 6``.  After :func:`solve_explicit`,
            ``Partition.domain`` holds the same set at no extra cost.
        """
        return self.feasible_set_lifted.project(range(self.nz, self.nz + self.nx))

    def value(self, x, z):
        """Objective ``½zᵀHz + (Fx + c)ᵀz + ½xᵀYx`` at one ``x`` (nx,) and ``z`` (nz,)."""
        return float(0.5 * z @ self.H @ z + (self.F @ x + self.c) @ z + 0.5 * x @ self.Y @ x)

    def solve_at(self, x, *, tol=1e-10, domain_tol=1e-9):
        """Solve the QP at the parameter ``x`` with Clarabel (the online reference).

        Parameters
        ----------
        x : array_like, shape (nx,)
        tol : float
            Clarabel's gap and feasibility tolerance.
        domain_tol : float
            How far (in distance) ``x`` may lie outside ``domain``.

        Returns
        -------
        QPSolution

        Raises
        ------
        InfeasibleError
            If ``x`` lies outside ``domain`` or the QP at ``x`` has no feasible point.
        """
        x = as_vector(x, "x", size=self.nx)
        if self.domain is not None and not self.domain.contains(x, domain_tol):
            raise InfeasibleError(f"x = {x} lies outside the mpQP's parameter domain")
        res = solve_qp(self.H, self.F @ x + self.c, self.G, self.w + self.S @ x, tol=tol)
        if res.status is LPStatus.INFEASIBLE:
            raise InfeasibleError(f"the QP is infeasible at x = {x}")
        z = readonly(res.z)
        return QPSolution(z, z[: self.nu], readonly(res.multipliers), self.value(x, res.z))

    def jacobian_at(self, x, *, tol=1e-10, active_tol=1e-7):
        r"""Sensitivity ``∂u*/∂x`` at one parameter from the KKT conditions of the online QP.

        With :math:`\mathcal A` the strongly active rows (multiplier above ``active_tol``),
        differentiating the KKT system gives

        .. math::

            \begin{bmatrix} H & G_{\mathcal A}^\top \\ G_{\mathcal A} & 0 \end{bmatrix}
            \begin{bmatrix} \partial z/\partial x \\ \partial\lambda_{\mathcal A}/\partial x \end{bmatrix}
            = \begin{bmatrix} -F \\ S_{\mathcal A} \end{bmatrix},

        solved in the least-squares sense so that dependent active rows (LICQ failing) still
        give the unique ``∂z/∂x``.  This is the derivative cvxpylayers returns; it is exact in
        the interior of a critical region and undefined on a boundary where a constraint is
        weakly active.

        Parameters
        ----------
        x : array_like, shape (nx,)
        tol : float
            Passed to :meth:`solve_at`.
        active_tol : float
            Multipliers above this count as strongly active.

        Returns
        -------
        ndarray, shape (nu, nx)

        Raises
        ------
        InfeasibleError
            As :meth:`solve_at`.

        Notes
        -----
        Fiacco, *Introduction to Sensitivity and Stability Analysis in Nonlinear Programming*
        (1983), Thm. 3.2.2; Amos & Kolter, "OptNet", ICML 2017.
        """
        sol = self.solve_at(x, tol=tol)
        act = np.flatnonzero(sol.multipliers > active_tol)
        na = len(act)
        KKT = np.zeros((self.nz + na, self.nz + na))
        KKT[: self.nz, : self.nz] = self.H
        KKT[: self.nz, self.nz:] = self.G[act].T
        KKT[self.nz:, : self.nz] = self.G[act]
        rhs = np.vstack([-self.F, self.S[act]])
        dz = np.linalg.lstsq(KKT, rhs, rcond=None)[0][: self.nz]
        return readonly(dz[: self.nu])

    def solve_many(self, X, *, tol=1e-10):
        """Optimal ``u`` at each row of ``X`` (N, nx) by the online QP; NaN rows where infeasible.

        A loop over :meth:`solve_at`: this is the slow reference, not a fast path.

        Parameters
        ----------
        X : array_like, shape (N, nx)
        tol : float
            Passed to :meth:`solve_at`.

        Returns
        -------
        U : ndarray, shape (N, nu)
        """
        X = as_points(X, self.nx, "X")
        out = np.full((len(X), self.nu), np.nan)
        for i, x in enumerate(X):
            try:
                out[i] = self.solve_at(x, tol=tol).u
            except InfeasibleError:
                pass
        return out

    def __repr__(self):
        return f"MPQP(nz={self.nz}, nx={self.nx}, n_constraints={self.n_constraints}, nu={self.nu})"
