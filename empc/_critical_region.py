"""From a full-dimensional critical set of the mpLDP to an output :class:`~empc.Region`.

Only output regions pay for this: their laws ``z(x)``, ``λ(x)`` and value function, their rows
in the physical parameter and the :class:`~empc.FacetSource` of each row, which follows from
the row's index (a λ row is a ``dual`` facet, a μ row ``primal``, a parameter row ``domain`` or
``parameter``).

Where the constraints active on a whole region depend linearly (LICQ fails on it), each of
their bases with non-negative multipliers covers a part of the region, and those parts overlap.
The candidate test (``Workspace._union_of_bases``) joins the parts of every basis of such a
set into its exact region, which is convex: the union of the bases' parts (Borrelli, Bemporad
& Morari 2017, §6.3.3, where it is the projection of the multiplier cone; joining the parts
by LPs avoids that projection, whose float arithmetic in cddlib loses thin regions, and the
convex hull of their vertices, which Qhull cannot always build in 8 dimensions).
"""

import itertools
from typing import NamedTuple

import numpy as np

from . import _daqp
from ._jit import kernel
from ._linalg import _cholesky, _cholesky_solve, _needs_qr, _qr, _qr_solve, same_hyperplane
from .partition import Region
from .polytope import Polytope
from .solvers import solve_lp

#: A part's row holds on another part when the LP's reach past it is below this (relative).
MERGE_TOL = 1e-8
#: Rank tolerance (relative singular value) of the identically active rows.
RANK_TOL = 1e-10


def is_independent(P, rows):
    """Whether the mpLDP rows ``rows`` (a list) are linearly independent."""
    if len(rows) > P.nz:
        return False
    K = P.K[np.ix_(rows, rows)]
    return bool(np.min(np.linalg.eigvalsh(K)) > RANK_TOL) if len(rows) else True


def _sources(P, active, row_ids):
    """The :class:`FacetSource` of each row (``RegionRows.row_ids``) of the set ``active``."""
    dual = np.zeros(P.m + len(P.theta_b), dtype=np.int64)
    dual[list(active)] = P.m  # a λ row is entry m + j of P.row_sources
    dual[P.m:] = P.m  # a parameter row j ≥ m is entry m + j
    table = P.row_sources
    return [table[i] for i in (row_ids + dual[row_ids]).tolist()]


def _merge_coinciding(A, b, first, sources):
    """Rows that are the same hyperplane (``first``, local indices) kept once, with the
    sources of all of them."""
    kept = np.flatnonzero(first == np.arange(len(b)))
    if len(kept) == len(b):
        return A, b, tuple(zip(sources))
    groups = {}
    for f, source in zip(first.tolist(), sources):
        groups.setdefault(f, []).append(source)
    return A[kept], b[kept], tuple(tuple(sorted(set(g))) if len(g) > 1 else tuple(g) for g in groups.values())


class RegionBatch(NamedTuple):
    """The regions of a batch of candidates as stacked arrays (:func:`region_batch`), which a
    worker process sends back in a fraction of the time that pickling :class:`Region`
    objects takes, and turns into them by :meth:`regions`.

    Region ``i`` has the rows ``row_ptr[i]:row_ptr[i + 1]`` of ``A``, ``b`` and ``sources``
    (indices into the mpLDP's ``row_sources``), and the active constraints
    ``entry_ptr[i]:entry_ptr[i + 1]`` of ``active_sets`` (mpQP rows, sorted), ``L`` and ``l``;
    ``Z``, ``z0``, ``Pv``, ``q``, ``r``, ``centres`` and ``radii`` have one entry a region.
    ``special`` maps the index of a region built apart (rows identically weakly active on
    it, or rows on one hyperplane merged) to its :class:`Region`; its entries in the arrays
    are unused.
    """

    row_ptr: np.ndarray  # (n + 1,)
    A: np.ndarray  # (rows, nx)
    b: np.ndarray  # (rows,)
    sources: np.ndarray  # (rows,)
    entry_ptr: np.ndarray  # (n + 1,)
    active_sets: np.ndarray  # (entries,)
    L: np.ndarray  # (entries, nx)
    l: np.ndarray  # (entries,)
    Z: np.ndarray  # (n, nz, nx)
    z0: np.ndarray  # (n, nz)
    Pv: np.ndarray  # (n, nx, nx)
    q: np.ndarray  # (n, nx)
    r: np.ndarray  # (n,)
    centres: np.ndarray  # (n, nx)
    radii: np.ndarray  # (n,)
    special: dict

    def regions(self, row_sources, nu):
        """The :class:`Region` objects, in order; their arrays are read-only views of the
        batch's (``row_sources``: the mpLDP's table of row sources, ``nu``: inputs)."""
        for arr in self[:-1]:
            arr.setflags(write=False)
        for region in self.special.values():  # read-only again where pickling copied them
            _read_only(region)
        sources = [(row_sources[i],) for i in self.sources.tolist()]
        starts, ends = self.row_ptr.tolist(), self.entry_ptr.tolist()
        active_sets, special = self.active_sets.tolist(), self.special
        A, b, L, l = self.A, self.b, self.L, self.l
        new = object.__new__
        out = []
        for i, (Z, z0, Pv, q, r, centre, radius) in enumerate(zip(
                self.Z, self.z0, self.Pv, self.q, self.r.tolist(), self.centres, self.radii.tolist())):
            if i in special:
                out.append(special[i])
                continue
            a, e = starts[i], starts[i + 1]
            j, k = ends[i], ends[i + 1]
            # Polytope.trusted and Region.trusted without their checks and flags: every field is
            # given, and every array is a row view of the batch's read-only arrays (N=10's 14,623
            # regions: 0.09-0.12 s through them, 0.07 s so)
            polytope = new(Polytope)
            polytope.__dict__.update(A=A[a:e], b=b[a:e])
            region = new(Region)
            region.__dict__.update(polytope=polytope, active_set=tuple(active_sets[j:k]), Z=Z, z0=z0, L=L[j:k],
                                   l=l[j:k], P=Pv, q=q, r=r, interior_point=centre, radius=radius,
                                   facet_sources=tuple(sources[a:e]), degenerate=False, nu=nu)
            out.append(region)
        return out


def stacked_rows(regions, blocks):
    """The rows of ``regions`` stacked in their order, from the batches they were made from.

    Parameters
    ----------
    regions : list of Region
    blocks : list of (RegionBatch, list of Region)
        Each batch with the regions :meth:`RegionBatch.regions` made of it, in the order made.

    Returns
    -------
    A : ndarray, shape (k, nx)
    b : ndarray, shape (k,)
    counts : ndarray of int, shape (len(regions),)
        The rows of each region.

    A batch's regions are slices of its arrays, so where ``regions`` are the batches'
    regions in order, less some (the search drops duplicates), each batch gives its rows in
    one gather (a batch with regions built apart, region by region): on
    coupled_masses(N=10), whose 14,623 regions have 122,086 rows, stacking them one region
    at a time took 31 ms, 5–10 ms so.  Other ``regions`` are stacked one by one.
    """
    kept = [region for _, made in blocks for region in made]
    if len(kept) == len(regions):
        keeps = [np.ones(len(made), dtype=bool) for _, made in blocks]
    else:
        taken = {id(region) for region in regions}
        keeps = [np.fromiter((id(region) in taken for region in made), dtype=bool, count=len(made))
                 for _, made in blocks]
        kept = [region for (_, made), keep in zip(blocks, keeps) for region in itertools.compress(made, keep)]
    if len(kept) != len(regions) or any(a is not b for a, b in zip(kept, regions)):
        A_parts, b_parts = [r.polytope.A for r in regions], [r.polytope.b for r in regions]
        counts = [np.array([len(r.polytope.b) for r in regions], dtype=np.int64)]
    else:
        A_parts, b_parts, counts = [], [], []
        for (batch, made), keep in zip(blocks, keeps):
            if not keep.any():
                continue
            if batch.special:  # regions built apart hold rows of their own
                mine = list(itertools.compress(made, keep))
                A_parts.extend(region.polytope.A for region in mine)
                b_parts.extend(region.polytope.b for region in mine)
                counts.append(np.array([len(region.polytope.b) for region in mine], dtype=np.int64))
                continue
            n_rows = np.diff(batch.row_ptr)
            rows = np.repeat(keep, n_rows)
            A_parts.append(batch.A[rows])
            b_parts.append(batch.b[rows])
            counts.append(n_rows[keep])
    nx = regions[0].polytope.A.shape[1] if regions else 0
    A = np.concatenate(A_parts) if A_parts else np.zeros((0, nx))
    b = np.concatenate(b_parts) if b_parts else np.zeros(0)
    return A, b, np.concatenate(counts) if counts else np.zeros(0, dtype=np.int64)


def _read_only(region):
    for arr in (region.polytope.A, region.polytope.b, region.Z, region.z0, region.L, region.l, region.P, region.q,
                region.interior_point):
        arr.setflags(write=False)


def region_batch(P, mpqp, items):
    """The :class:`RegionBatch` of the ``(active, rows)`` in ``items`` (``rows`` a
    ``RegionRows``).

    The laws of all of them come from one compiled call (:func:`region_laws`), and so do
    their coinciding rows (:func:`coinciding`).  A region whose active set is the set active
    on all of it (no identically weakly active rows) and whose rows are distinct hyperplanes,
    nearly every one, is stored as slices of the batch's arrays; the others are built apart
    by :func:`_region`.
    """
    n, nz, nx = len(items), mpqp.nz, mpqp.nx
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum([len(active) for active, _ in items], out=ptr[1:])
    flat = np.array([j for active, _ in items for j in active], dtype=np.int64)
    Z, z0 = np.zeros((n, nz, nx)), np.zeros((n, nz))
    L, l = np.zeros((len(flat), nx)), np.zeros(len(flat))
    Pv, q, r = np.zeros((n, nx, nx)), np.zeros((n, nx)), np.zeros(n)
    region_laws(P.K, P.M, P.Rx, P.Rc, P.HinvGT, P.LinvT, P.HinvF, P.Hinvc, mpqp.H, mpqp.F, mpqp.Y, mpqp.c, flat, ptr,
                Z, z0, L, l, Pv, q, r)
    row_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum([len(rows.b) for _, rows in items], out=row_ptr[1:])
    if n:
        A_all, b_all = P.to_x(np.vstack([rows.A for _, rows in items]), np.concatenate([rows.b for _, rows in items]))
        row_ids = np.concatenate([rows.row_ids for _, rows in items])
    else:
        A_all, b_all, row_ids = np.zeros((0, nx)), np.zeros(0), np.zeros(0, dtype=np.int64)
    first = coinciding(A_all, b_all, row_ptr)
    # the batch's rows, sources and multiplier laws at once: a λ row is a row of its region's
    # active set, a parameter row (index ≥ m) is entry m + j of P.row_sources
    owner = np.repeat(np.arange(n), np.diff(row_ptr))
    entry_owner = np.repeat(np.arange(n), np.diff(ptr))
    member = np.zeros((n, P.m + len(P.theta_b)), dtype=bool)
    member[entry_owner, flat] = True
    sources = row_ids + P.m * (member[owner, row_ids] | (row_ids >= P.m))
    order = np.lexsort((P.origin[flat], entry_owner))  # each region's rows by their mpQP row
    Lo, lo = (L / P.row_norm[flat, None])[order], (l / P.row_norm[flat])[order]
    centres = P.centre + P.s * np.array([rows.centre for _, rows in items]).reshape(n, nx)
    radii = P.s * np.array([rows.radius for _, rows in items], dtype=float)
    merged = np.add.reduceat(first != np.arange(len(first)), row_ptr[:-1]) if len(first) else np.zeros(n, int)
    special = {}
    apart = set(np.flatnonzero(merged).tolist()).union(i for i, (_, rows) in enumerate(items) if rows.identical)
    for i in sorted(apart):
        active, rows = items[i]
        a, e = row_ptr[i], row_ptr[i + 1]
        j, k = ptr[i], ptr[i + 1]
        special[i] = _region(P, mpqp, active, rows, A_all[a:e], b_all[a:e], first[a:e] - a, Z[i], z0[i], L[j:k],
                             l[j:k], Pv[i], q[i], float(r[i]))
    return RegionBatch(row_ptr, A_all, b_all, sources, ptr, P.origin[flat][order], Lo, lo, Z, z0, Pv, q, r, centres,
                       radii, special)


def _region(P, mpqp, active, rows, A, b, first, Z, z0, L, l, Pv, q, r):
    T = sorted(set(active).union(rows.identical)) if rows.identical else list(active)
    sources = _sources(P, set(T), rows.row_ids)  # λ rows are those of T's rows, μ rows the others
    centre, radius = P.centre + P.s * rows.centre, P.s * rows.radius
    # T is the set active on the whole region; it can depend linearly only if it grew
    degenerate = len(T) > len(active) and not is_independent(P, T)
    if degenerate:  # multipliers are not unique: the least-norm ones, of the mpQP's rows
        G = mpqp.G[P.origin[T]]
        pinv = np.linalg.pinv(G.T)
        Lo, lo = pinv @ -(mpqp.H @ Z + mpqp.F), pinv @ -(mpqp.H @ z0 + mpqp.c)
    elif len(T) == len(active):  # multipliers scaled back to the mpQP's rows
        Lo, lo = L / P.row_norm[T, None], l / P.row_norm[T]
    else:  # zero on the rows weakly active on the whole region
        pos = np.searchsorted(T, active)
        Lo = np.zeros((len(T), mpqp.nx))
        lo = np.zeros(len(T))
        Lo[pos], lo[pos] = L, l
        Lo /= P.row_norm[T, None]
        lo /= P.row_norm[T]
    A, b, facet_sources = _merge_coinciding(A, b, first, sources)
    origin = P.origin[T]
    order = np.argsort(origin, kind="stable")
    Lo, lo, centre = Lo[order], lo[order], np.asarray(centre, dtype=float)
    for arr in (Lo, lo, centre):
        arr.setflags(write=False)
    return Region(
        polytope=Polytope.trusted(A, b),
        active_set=tuple(origin[order].tolist()),
        Z=Z, z0=z0, L=Lo, l=lo, P=Pv, q=q, r=r, interior_point=centre, radius=float(radius),
        facet_sources=facet_sources, degenerate=degenerate, nu=mpqp.nu)


def reaches(A, b, PA, Pb):
    """``max aᵢᵀx - bᵢ`` over the polytope ``PA x ≤ Pb``, for each row of ``(A, b)``, shape (k,)."""
    out = np.empty(len(b))
    for i, (a, beta) in enumerate(zip(A, b)):
        top = _daqp.lp_min(-a, PA, Pb)
        if top is None:  # DAQP gave no answer: cddlib's certified LP
            res = solve_lp(-a, PA, Pb)
            top = res.fun if res.optimal else -np.inf
        out[i] = -top - beta
    return out


@kernel
def region_laws(K, M, Rx, Rc, HinvGT, LinvT, HinvF, Hinvc, H, F, Y, c, flat, ptr, Z, z0, L, l, Pv, q, r):
    """The laws of the output regions with active sets ``flat[ptr[i]:ptr[i + 1]]`` (independent).

    For a basis ``B`` the scaled multipliers are ``λ̃_B(x) = L̃ x + l̃`` with
    ``K_BB [L̃ l̃] = -[Rx_B Rc_B]``, the optimizer ``z(x) = Z x + z0`` with
    ``Z = -H⁻¹F - H⁻¹G̃_Bᵀ L̃`` and ``z0 = -H⁻¹c - H⁻¹G̃_Bᵀ l̃``, and the value function
    ``½xᵀPx + qᵀx + r`` of ``½zᵀHz + (Fx + c)ᵀz + ½xᵀYx``.

    Outputs: ``Z`` (n, nz, nx), ``z0`` (n, nz), ``L`` and ``l`` (rows ``ptr[i]:ptr[i + 1]``:
    one per entry of ``flat``), ``Pv`` (n, nx, nx), ``q`` (n, nx), ``r`` (n,).

    A nearly dependent basis (``LICQ_EIG``) has its laws formed from ``M`` (m, nz) by QR, as
    :func:`candidate_rows` forms its rows: ``H⁻¹G̃_Bᵀ L̃ = LinvT M_Bᵀ L̃``, with ``LinvT``
    (nz, nz) of :class:`empc._mpldp.MPLDP`.
    """
    nz, nx = HinvF.shape
    for i in range(ptr.shape[0] - 1):
        B = flat[ptr[i]:ptr[i + 1]]
        k = B.shape[0]
        # Cholesky of K_BB and two triangular solves for the k × (nx + 1) right-hand side
        C = np.zeros((k, k))
        _cholesky(K, B, C, 0.0, k)
        X = np.empty((k, nx + 1))
        for a in range(k):
            X[a, :nx] = Rx[B[a]]
            X[a, nx] = Rc[B[a]]
        from_m = _needs_qr(C)
        if from_m:
            Q, R = _qr(M, B)
            W = _qr_solve(Q, R, X)  # M_Bᵀ K_BB⁻¹ [Rx Rc]
        else:
            _cholesky_solve(C, X)
        for a in range(k):
            for col in range(nx):
                L[ptr[i] + a, col] = -X[a, col]
            l[ptr[i] + a] = -X[a, nx]
        for row in range(nz):
            for col in range(nx + 1):
                v = -HinvF[row, col] if col < nx else -Hinvc[row]
                if from_m:
                    for t in range(nz):
                        v += LinvT[row, t] * W[t, col]
                else:
                    for a in range(k):
                        v += HinvGT[row, B[a]] * X[a, col]
                if col < nx:
                    Z[i, row, col] = v
                else:
                    z0[i, row] = v
        # value function: P = ZᵀHZ + FᵀZ + ZᵀF + Y, q = ZᵀH z0 + Fᵀz0 + Zᵀc, r = ½z0ᵀHz0 + cᵀz0
        HZ = np.zeros((nz, nx + 1))  # H [Z z0]
        for row in range(nz):
            for col in range(nx + 1):
                v = 0.0
                for t in range(nz):
                    v += H[row, t] * (Z[i, t, col] if col < nx else z0[i, t])
                HZ[row, col] = v
        for a in range(nx):
            for b_ in range(nx + 1):
                v = Y[a, b_] if b_ < nx else 0.0
                for t in range(nz):
                    zb = Z[i, t, b_] if b_ < nx else z0[i, t]
                    v += Z[i, t, a] * HZ[t, b_] + F[t, a] * zb
                    if b_ < nx:
                        v += Z[i, t, a] * F[t, b_]
                    else:
                        v += Z[i, t, a] * c[t]
                if b_ < nx:
                    Pv[i, a, b_] = v
                else:
                    q[i, a] = v
        for a in range(nx):
            for b_ in range(a):
                Pv[i, a, b_] = Pv[i, b_, a] = 0.5 * (Pv[i, a, b_] + Pv[i, b_, a])
        v = 0.0
        for t in range(nz):
            v += z0[i, t] * (0.5 * HZ[t, nx] + c[t])
        r[i] = v


@kernel
def coinciding(A, b, ptr):
    """For each unit row ``a_i x ≤ b_i`` the first row of its block ``ptr[k]:ptr[k + 1]``
    that is the same hyperplane (:func:`empc._linalg.same_hyperplane`), shape (p,) (global
    indices; one call for many regions)."""
    p, n = A.shape
    first = np.arange(p)
    for k in range(ptr.shape[0] - 1):
        for i in range(ptr[k], ptr[k + 1]):
            for j in range(ptr[k], i):
                if first[j] != j:
                    continue
                if same_hyperplane(A, b, i, j, n):
                    first[i] = j
                    break
    return first
