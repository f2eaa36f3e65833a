"""Presolve of an mpQP into its least-distance form (mpLDP), for the combinatorial enumerator.

With ``H = RᵀR`` and ``u = R z + R⁻ᵀ(F x + c)`` the mpQP
``min ½zᵀHz + (Fx + c)ᵀz  s.t.  G z ≤ w + S x`` becomes

.. math::

    \\min_u \\tfrac12 \\|u\\|^2 \\quad \\text{s.t.} \\quad M u \\le d(x),
    \\qquad M = G R^{-1}, \\quad d(x) = (S + G H^{-1} F) x + w + G H^{-1} c,

whose multipliers on an active set ``A`` are ``λ_A = -K_AA⁻¹ d_A`` with the Gram matrix
``K = M Mᵀ = G H⁻¹ Gᵀ``.  Each row of ``M`` is scaled to unit norm (so ``K`` has a unit
diagonal), and the parameter is mapped to ``θ = (x - centre) / s`` with one scalar ``s``, so
that Chebyshev radii in ``θ`` are those in ``x`` divided by ``s``: the thinness test of the
combinatorial search is the geometric walk's.

Rows without ``z`` become parameter rows; rows with the same direction ``[M_i, D_i]`` are merged
(only the tightest can bind; exact duplicates keep their first mpQP row).

Notes
-----
D. Arnström, D. Axehill, "A High-Performant Multi-Parametric Quadratic Programming Solver",
CDC 2024 (arXiv 2404.05511), §III (ParametricDAQP.jl ``setup_mpp``).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from ._hrep import quantized_unique
from .exceptions import InfeasibleError, UnboundedError
from .partition import FacetKind, FacetSource
from .solvers import LPStatus, solve_lp

#: Rows whose z-part is this small relative to the whole row are parameter rows.
ZERO_ROW_TOL = 1e-12
#: Rows whose normalised directions and offsets agree to this much are the same row.
DUPLICATE_TOL = 1e-10
#: The θ box is the feasible set's bounding box grown by this fraction, so that its rows are
#: strictly redundant for every critical region (they only keep the search problems bounded).
BOX_MARGIN = 0.05


@dataclass(frozen=True, eq=False)
class MPLDP:
    """The mpLDP of an mpQP, in the normalised parameter ``θ = (x - centre) / s``.

    Attributes
    ----------
    M : ndarray, shape (m, nz)
        The unit rows of ``G R⁻¹``.
    K : ndarray, shape (m, m)
        Gram matrix ``M Mᵀ``.
    D : ndarray, shape (m, nθ + 1)
        ``d(θ) = D[:, :nθ] θ + D[:, nθ]``.
    origin : ndarray of int, shape (m,)
        mpQP row of each row.
    theta_A, theta_b : ndarray, shapes (p, nθ), (p,)
        Parameter rows ``theta_A θ ≤ theta_b`` (unit normals): the domain and the rows
        without ``z``; ``theta_source`` names each.
    lo, hi : ndarray, shape (nθ,)
        The box that bounds every search problem.
    centre, s
        ``x = centre + s θ``.
    Rx, Rc : ndarray, shapes (m, nx), (m,)
        ``d(x) = Rx x + Rc`` in the physical parameter (for the laws).
    HinvGT : ndarray, shape (nz, m)
        ``H⁻¹ G̃ᵀ`` for the scaled rows ``G̃``; ``z(x) = -H⁻¹(F x + c) - H⁻¹ G̃_Aᵀ λ̃_A(x)``.
    LinvT : ndarray, shape (nz, nz)
        ``L⁻ᵀ`` for the Cholesky factor ``H = L Lᵀ`` of the scaled objective, so that
        ``HinvGT = LinvT Mᵀ``
        (the laws of nearly dependent sets are formed from ``M``, not from ``K``).
    row_norm : ndarray, shape (m,)
        mpQP multipliers are ``λ̃ / row_norm`` (the factor each row was divided by, over the
        factor the objective was divided by).
    """

    M: np.ndarray
    K: np.ndarray
    D: np.ndarray
    origin: np.ndarray
    theta_A: np.ndarray
    theta_b: np.ndarray
    theta_source: tuple
    lo: np.ndarray
    hi: np.ndarray
    centre: np.ndarray
    s: float
    Rx: np.ndarray
    Rc: np.ndarray
    HinvGT: np.ndarray
    LinvT: np.ndarray
    HinvF: np.ndarray
    Hinvc: np.ndarray
    row_norm: np.ndarray
    nz: int

    @cached_property
    def row_sources(self):
        """The :class:`FacetSource` of each row a critical set can have, built once: entry
        ``j`` is mpLDP row ``j``'s μ row (primal), ``m + j`` its λ row (dual), and
        ``2m + i`` parameter row ``i``."""
        origin = self.origin.tolist()
        return (tuple(FacetSource(FacetKind.PRIMAL, o) for o in origin)
                + tuple(FacetSource(FacetKind.DUAL, o) for o in origin) + tuple(self.theta_source))

    @property
    def d_scale(self):
        """``max |D|`` (at least 1e-300): the scale below which a row of the set is zero."""
        return max(float(np.max(np.abs(self.D), initial=0.0)), 1e-300)

    @property
    def m(self):
        return len(self.origin)

    @property
    def ntheta(self):
        return self.D.shape[1] - 1

    def to_x(self, A, b):
        """Rows ``A θ ≤ b`` (unit normals) as rows ``A x ≤ b'`` of the physical parameter."""
        return A, self.s * b + A @ self.centre


def _z_rows(mpqp):
    """Split rows into z-rows (scaled) and parameter rows ``-S_i x ≤ w_i``."""
    G, w, S = mpqp.G, mpqp.w, mpqp.S
    size = np.linalg.norm(np.hstack([G, S]), axis=1)
    gnorm = np.linalg.norm(G, axis=1)
    constant = size == 0
    if np.any(w[constant] < 0):
        i = int(np.flatnonzero(constant & (w < 0))[0])
        raise InfeasibleError(f"constraint row {i} reads 0 ≤ w[{i}] = {w[i]:g}")
    param = ~constant & (gnorm <= ZERO_ROW_TOL * size)
    return np.flatnonzero(~constant & ~param), np.flatnonzero(param)


def _merge_parallel(M, D):
    """Indices of the rows to keep: among rows with equal ``[M_i, D_i[:-1]]``, the tightest.

    ``D`` is compared relative to its largest entry, whatever the units of the parameter.  A
    split bin keeps both rows of a pair, which only costs the search a redundant row.
    """
    d_scale = max(float(np.max(np.abs(D[:, :-1]), initial=0.0)), 1.0)
    first, _ = quantized_unique(np.hstack([M, D[:, :-1] / d_scale]), DUPLICATE_TOL, prefer=D[:, -1])
    return np.sort(first)


def _bounding_box(mpqp, G, w, S, PA, pb):
    """``lo ≤ x ≤ hi`` of the feasible parameter set: 2·nx LPs in ``(z, x)``."""
    nz, nx = mpqp.nz, mpqp.nx
    A = np.block([[G, -S], [np.zeros((len(pb), nz)), PA]])
    b = np.concatenate([w, pb])
    lo, hi = np.zeros(nx), np.zeros(nx)
    for j in range(nx):
        e = np.zeros(nz + nx)
        e[nz + j] = 1.0
        low, high = solve_lp(e, A, b), solve_lp(-e, A, b)
        for res in (low, high):
            if res.status is LPStatus.UNBOUNDED:
                raise UnboundedError("the feasible parameter set is unbounded: give the MPQP a bounded domain")
            if res.status is LPStatus.INFEASIBLE:
                raise InfeasibleError("the mpQP is infeasible for every parameter in its domain")
        lo[j], hi[j] = low.fun, -high.fun
    return lo, hi


def to_mpldp(mpqp):
    """Presolve ``mpqp`` (an :class:`~empc.MPQP`) into an :class:`MPLDP`.

    Raises
    ------
    InfeasibleError
        If a row reads ``0 ≤ w`` with ``w < 0`` or no parameter is feasible.
    UnboundedError
        If the feasible parameter set is unbounded.
    """
    zr, pr = _z_rows(mpqp)
    G, w, S = mpqp.G[zr], mpqp.w[zr], mpqp.S[zr]
    # A cost scaled by α scales the unit rows' right-hand sides by √α (Q = 1e300·I overflowed
    # the duplicate keys and gave a partition of the wrong area): the presolve works with the
    # objective divided by the power of two nearest max |H|, which is exact in floating point,
    # and only the multipliers change, by that factor (folded into ``row_norm``).
    alpha = 2.0 ** np.round(np.log2(np.max(np.abs(mpqp.H))))
    H, F, c = mpqp.H / alpha, mpqp.F / alpha, mpqp.c / alpha
    L = np.linalg.cholesky(H)
    # G L⁻ᵀ = G R⁻¹, by numpy's solve: scipy's solve_triangular took 8-12 ms here, against
    # 14 µs, on a loaded 2-core machine (scipy 1.x, OpenBLAS)
    M = np.linalg.solve(L, G.T).T
    norm = np.linalg.norm(M, axis=1)
    Hinv = scipy.linalg.cho_solve((L, True), np.eye(mpqp.nz))
    Hinv = 0.5 * (Hinv + Hinv.T)
    Gs = G / norm[:, None]
    HinvGT = Hinv @ Gs.T
    Rx = S / norm[:, None] + HinvGT.T @ F
    Rc = w / norm + HinvGT.T @ c

    PA, pb, src = [], [], []
    if mpqp.domain is not None:
        PA.append(mpqp.domain.A)
        pb.append(mpqp.domain.b)
        src += [FacetSource(FacetKind.DOMAIN, i) for i in range(mpqp.domain.n_constraints)]
    PA.append(-mpqp.S[pr])
    pb.append(mpqp.w[pr])
    src += [FacetSource(FacetKind.PARAMETER, int(i)) for i in pr]
    PA, pb = np.vstack(PA).reshape(-1, mpqp.nx), np.concatenate(pb)
    lo, hi = _bounding_box(mpqp, mpqp.G[zr], w, S, PA, pb)
    centre = (lo + hi) / 2
    s = max(float(np.max(hi - lo)) / 2, 1e-12)
    half = (hi - lo) / (2 * s) + BOX_MARGIN

    D = np.hstack([Rx * s, (Rx @ centre + Rc)[:, None]])
    keep = _merge_parallel(M / norm[:, None], D)
    Mk = M[keep] / norm[keep, None]
    K = Mk @ Mk.T
    K = 0.5 * (K + K.T)
    np.fill_diagonal(K, 1.0)
    tA = PA * s
    tb = pb - PA @ centre
    tn = np.linalg.norm(tA, axis=1)
    nonzero = tn > 0
    if np.any(tb[~nonzero] < 0):
        raise InfeasibleError("a parameter row of the mpQP reads 0 ≤ b with b < 0")
    tA, tb = tA[nonzero] / tn[nonzero, None], tb[nonzero] / tn[nonzero]
    src = tuple(s_ for s_, nz_ in zip(src, nonzero) if nz_)
    return MPLDP(M=Mk, K=K, D=D[keep], origin=zr[keep], theta_A=tA, theta_b=tb, theta_source=src, lo=-half, hi=half,
                 centre=centre, s=s, Rx=Rx[keep], Rc=Rc[keep], HinvGT=HinvGT[:, keep],
                 LinvT=np.linalg.solve(L.T, np.eye(mpqp.nz)), HinvF=Hinv @ F,
                 Hinvc=Hinv @ c, row_norm=norm[keep] / alpha, nz=mpqp.nz)
