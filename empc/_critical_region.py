"""From a full-dimensional critical set of the mpLDP to an output :class:`~empc.Region`.

Only output regions pay for this: their laws ``z(x)``, ``λ(x)`` and value function, their rows
in the physical parameter and the :class:`~empc.FacetSource` of each row, which follows from
the row's index (a λ row is a ``dual`` facet, a μ row ``primal``, a parameter row ``domain`` or
``parameter``).  An active set that is identically weakly active together with rows that
depend linearly on it (LICQ fails on the whole region) gets the exact region of the whole
identically active set, the projection of its multiplier cone (Borrelli, Bemporad & Morari
2017, §6.3.3), so that no two regions overlap.
"""

import numpy as np

from . import _cdd, _daqp
from ._validation import readonly
from .partition import FacetSource, Region
from .polytope import Polytope, chebyshev_ball

#: Two unit rows ``a x ≤ b`` are the same hyperplane when they agree to this much.
SAME_ROW_TOL = 1e-9
#: Rank tolerance (relative singular value) of the identically active rows.
RANK_TOL = 1e-10


def _laws(P, mpqp, basis):
    """``Z, z0`` and the scaled multipliers ``λ̃_B(x) = L̃ x + l̃`` of an independent ``basis``."""
    B = np.asarray(basis, dtype=np.int64)
    if len(B):
        sol = np.linalg.solve(P.K[np.ix_(B, B)], np.column_stack([P.Rx[B], P.Rc[B]]))
        L, l = -sol[:, :-1], -sol[:, -1]
        HG = P.HinvGT[:, B]
        return -P.HinvF - HG @ L, -P.Hinvc - HG @ l, L, l
    nx = P.Rx.shape[1]
    return -P.HinvF, -P.Hinvc, np.zeros((0, nx)), np.zeros(0)


def _is_independent(P, rows):
    if len(rows) > P.nz:
        return False
    K = P.K[np.ix_(rows, rows)]
    return bool(np.min(np.linalg.eigvalsh(K)) > RANK_TOL) if len(rows) else True


def _multiplier_cone(P, mpqp, T, Z, z0):
    """``{x : ∃λ ≥ 0, G_Tᵀλ = -(H z(x) + F x + c)}`` as rows ``(DA, Db)`` (cddlib projection)."""
    G = mpqp.G[P.origin[T]]
    E, e = -(mpqp.H @ Z + mpqp.F), -(mpqp.H @ z0 + mpqp.c)
    k, nx = len(T), mpqp.nx
    Ay = np.vstack([np.hstack([np.zeros((k, nx)), -np.eye(k)]), np.hstack([-E, G.T]), np.hstack([E, -G.T])])
    by = np.concatenate([np.zeros(k), e, -e])
    return _cdd.eliminate(Ay, by, range(nx, nx + k))


def _sources(P, active, row_ids):
    m = P.m
    out = []
    for j in row_ids:
        if j >= m:
            out.append(P.theta_source[j - m])
        else:
            out.append(FacetSource("dual" if j in active else "primal", int(P.origin[j])))
    return out


def _merge_coinciding(A, b, sources):
    """Rows that are the same hyperplane kept once, with the sources of all of them."""
    same = (A @ A.T > 1.0 - SAME_ROW_TOL) & (np.abs(b[:, None] - b[None, :]) < SAME_ROW_TOL * np.maximum(1.0, np.abs(b)))
    first = np.argmax(same, axis=1)  # the first row of each group of coinciding rows
    kept = np.flatnonzero(first == np.arange(len(b)))
    if len(kept) == len(b):
        return A, b, tuple((s,) for s in sources)
    groups = {int(k): set() for k in kept}
    for i, f in enumerate(first):
        groups[int(f)].add(sources[i])
    return A[kept], b[kept], tuple(tuple(sorted(groups[int(k)])) for k in kept)


def build_region(P, mpqp, active, rows):
    """The :class:`Region` of critical set ``rows`` (a ``RegionRows``) of active set ``active``."""
    T = sorted(set(active).union(rows.identical)) if rows.identical else list(active)
    Z, z0, L, l = _laws(P, mpqp, active)
    A, b = P.to_x(rows.A, rows.b)
    sources = _sources(P, set(active), rows.row_ids)
    centre, radius = P.centre + P.s * rows.centre, P.s * rows.radius
    # T is the set active on the whole region; it can depend linearly only if it grew
    degenerate = len(T) > len(active) and not _is_independent(P, T)
    if degenerate:
        DA, Db = _multiplier_cone(P, mpqp, T, Z, z0)
        primal = [i for i, j in enumerate(rows.row_ids) if j >= P.m or j not in T]
        A = np.vstack([A[primal], DA])
        b = np.concatenate([b[primal], Db])
        sources = [sources[i] for i in primal] + [FacetSource("degenerate", -1)] * len(Db)
        norms = np.linalg.norm(A, axis=1)
        ok = norms > 0
        A, b, sources = A[ok] / norms[ok, None], b[ok] / norms[ok], [s for s, o in zip(sources, ok) if o]
        keep = ~_daqp.redundant_rows(A, b)
        A, b, sources = A[keep], b[keep], [s for s, k_ in zip(sources, keep) if k_]
        G = mpqp.G[P.origin[T]]
        pinv = np.linalg.pinv(G.T)
        Lo, lo = pinv @ -(mpqp.H @ Z + mpqp.F), pinv @ -(mpqp.H @ z0 + mpqp.c)
        centre, radius = chebyshev_ball(A, b)  # the union of the bases' regions: a larger ball
    else:
        # multipliers of T (zero on the weakly active rows), scaled back to the mpQP's rows
        pos = np.searchsorted(T, active)
        Lo = np.zeros((len(T), mpqp.nx))
        lo = np.zeros(len(T))
        Lo[pos], lo[pos] = L, l
        Lo /= P.row_norm[T, None]
        lo /= P.row_norm[T]
    A, b, facet_sources = _merge_coinciding(A, b, sources)
    order = np.argsort(P.origin[T], kind="stable")
    F, Y, c, H = mpqp.F, mpqp.Y, mpqp.c, mpqp.H
    HZ = H @ Z
    Pv = Z.T @ HZ + F.T @ Z + Z.T @ F + Y
    return Region(
        polytope=Polytope(A, b),
        active_set=tuple(int(P.origin[T[i]]) for i in order),
        Z=readonly(Z), z0=readonly(z0), L=readonly(Lo[order]), l=readonly(lo[order]),
        P=readonly(0.5 * (Pv + Pv.T)), q=readonly(HZ.T @ z0 + F.T @ z0 + Z.T @ c),
        r=float(0.5 * z0 @ H @ z0 + c @ z0),
        interior_point=readonly(np.asarray(centre, dtype=float)), radius=float(radius),
        facet_sources=facet_sources, degenerate=degenerate, nu=mpqp.nu)
