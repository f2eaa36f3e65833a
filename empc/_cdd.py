"""Adapter to pycddlib (the only importer of ``cdd``).

cddlib stores an H-representation ``{x : A x ≤ b}`` as rows ``[b | -A]`` (meaning
``b - A x ≥ 0``) and a V-representation as rows ``[1 | v]`` for vertices and ``[0 | r]`` for
rays.  Nothing outside this module knows that layout.

We use the float build (``pycddlib-standalone``): exact GMP arithmetic would need the system
cddlib and GMP.  Float cddlib was seen to err on thin or degenerate input, so its LP optima
are trusted only with a primal-dual certificate (``solvers.solve_lp``), vertices come from
Qhull with cddlib as the fallback for sets without interior, and block elimination is used
only for the small multiplier cones of LICQ-violating active sets.

Notes
-----
Fukuda & Prodon, "Double description method revisited", 1996 (cddlib).
"""

import cdd
import numpy as np

from .exceptions import SolverError

_INEQ = cdd.RepType.INEQUALITY
_GEN = cdd.RepType.GENERATOR


def _h_matrix(A, b, A_eq=None, b_eq=None):
    rows = [np.hstack([b[:, None], -A])]
    if A_eq is not None and len(b_eq):
        rows.append(np.hstack([b_eq[:, None], -A_eq]))
    arr = np.vstack(rows)
    mat = cdd.matrix_from_array(arr, rep_type=_INEQ)
    if A_eq is not None and len(b_eq):
        mat.lin_set = set(range(len(b), len(b) + len(b_eq)))
    return mat


def solve_lp(c, A, b, A_eq=None, b_eq=None):
    """Minimize ``cᵀx`` over ``{A x ≤ b, A_eq x = b_eq}`` with cddlib's dual simplex.

    Returns ``(x, fun, y)`` when cddlib reports an optimum, with ``y ≥ 0`` the multipliers
    of the rows (inequalities first, then each equality as the pair ``±``), else ``None``
    (the caller decides infeasible versus unbounded with another solver: cddlib's structural
    statuses conflate the two).
    """
    rows = [np.hstack([b[:, None], -A])]
    if A_eq is not None and len(b_eq):
        rows += [np.hstack([b_eq[:, None], -A_eq]), np.hstack([-b_eq[:, None], A_eq])]
    rows.append(np.hstack([[0.0], c])[None, :])
    lp = cdd.linprog_from_array(np.vstack(rows), obj_type=cdd.LPObjType.MIN)
    try:
        cdd.linprog_solve(lp, cdd.LPSolverType.DUAL_SIMPLEX)
    except RuntimeError:  # cddlib numerical trouble: let the caller fall back
        return None
    if lp.status != cdd.LPStatusType.OPTIMAL:
        return None
    y = np.zeros(sum(len(r) for r in rows[:-1]))
    for i, v in lp.dual_solution:
        y[i] = -v  # cddlib reports the multipliers of ``b - A x ≥ 0`` with a negative sign
    return np.array(lp.primal_solution, dtype=float), float(lp.obj_value), y


def vertices(A, b):
    """Vertices of the bounded polyhedron ``{A x ≤ b}``.

    Returns
    -------
    V : ndarray, shape (nv, n)
        The vertices (an empty ``(0, n)`` array for an empty set).
    bounded : bool
        False if the polyhedron has rays or lines.
    """
    n = A.shape[1]
    try:
        poly = cdd.polyhedron_from_matrix(_h_matrix(A, b))
        gen = cdd.copy_generators(poly)
    except RuntimeError as exc:
        raise SolverError(f"cddlib failed to enumerate vertices: {exc}") from exc
    arr = np.array(gen.array, dtype=float).reshape(-1, n + 1)
    if len(gen.lin_set):
        return arr[arr[:, 0] == 1, 1:], False
    is_vertex = arr[:, 0] != 0
    V = arr[is_vertex, 1:] / arr[is_vertex, :1]
    return V, bool(np.all(is_vertex))


def eliminate(A, b, columns):
    """Project ``{A y ≤ b}`` onto the variables *not* listed in ``columns``.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    columns : sequence of int
        0-based indices of the variables to eliminate.

    Returns
    -------
    A_p : ndarray, shape (mp, n - len(columns))
    b_p : ndarray, shape (mp,)
        A (possibly redundant) H-representation of the projection.

    Notes
    -----
    Uses cddlib's block elimination (generators of the dual cone), which is far more robust
    than repeated Fourier-Motzkin steps.
    """
    keep = A.shape[1] - len(columns)
    mat = _h_matrix(A, b)
    try:
        out = cdd.block_elimination(mat, {int(c) + 1 for c in columns})
    except RuntimeError as exc:
        raise SolverError(f"cddlib failed to project a polyhedron: {exc}") from exc
    arr = np.array(out.array, dtype=float).reshape(-1, keep + 1)
    return -arr[:, 1:], arr[:, 0]
