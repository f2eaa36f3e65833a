"""Seeded generators of degenerate mpQPs for fuzzing :func:`empc.solve_explicit`.

Each generator is a pure function of its seed (rule 8 of the design guide: the randomness
comes from ``np.random.default_rng`` seeded here, nothing global), so a failing seed can be
rebuilt and debugged on its own::

    q = degenerate_mpqp(123)
    degenerate_row_kinds(123)        # which pattern each constraint row comes from

The problems are small and strictly convex, and feasible by construction with a
full-dimensional feasible parameter set: every row is built from a point ``z0`` that is
strictly feasible at a reference parameter (the recipe of ParametricDAQP's
``generate_mpQP``: rows ``[A; -A]`` with right-hand sides from a feasible point).  The
degenerate rows are then derived from those base rows so that none can empty the interior.
"""

import numpy as np

from empc import MPQP, EmpcError, Polytope

__all__ = [
    "PATTERNS",
    "degenerate_mpqp",
    "degenerate_row_kinds",
    "classic_weakly_active_mpqp",
    "small_feasible_set_mpqp",
]

#: The degenerate row patterns that :func:`degenerate_mpqp` mixes, with what each one
#: stresses in an enumerator.
PATTERNS = {
    "sum": "row i + row j (G, w and S summed): active exactly where both are, so LICQ fails there",
    "duplicate": "an exact copy of a row: two identical hyperplanes, LICQ fails wherever it is active",
    "scaled": "3 × a row (G, w, S): the same halfspace written differently",
    "parallel": "same G and S as a row, different w: one of the pair is redundant (looser or tighter)",
    "zero_param": "G_i = 0: a pure parameter constraint 0 ≤ w_i + S_i x that cuts the domain",
    "zero_trivial": "G_i = 0 and S_i = 0 with w_i > 0: a row that constrains nothing",
    "weak_free": "rows through the unconstrained optimizer z_u(x): slack ≡ 0 and λ ≡ 0 on its region",
    "weak_face": "a row through the optimizer of a one-row active set {k}: weakly active on that region",
}


def _spd(rng, n):
    """A well-conditioned symmetric positive definite (n, n) matrix."""
    M = rng.standard_normal((n, n))
    return M @ M.T / n + np.eye(n)


def _active_sets(q, X, tol=1e-7):
    """Active sets (tuples of rows, slack below ``tol``) of the online QP at the rows of ``X``."""
    out = []
    for x in X:
        try:
            z = q.solve_at(x).z
        except EmpcError:  # infeasible there (Clarabel may also stall near the edge)
            continue
        slack = q.w + q.S @ x - q.G @ z
        out.append(tuple(np.flatnonzero(slack < tol * (1 + np.abs(q.w)))))
    return out


def _halfspace_directions(rng, nz, k):
    """``k`` random directions (k, nz) in one open halfspace ``{g : gᵀd > 0}``.

    Rows ``gᵀz ≤ gᵀz_u`` through one point with such normals leave a full-dimensional cone
    of feasible ``z`` (normals that positively span ℝⁿᶻ would pin ``z`` to the point).
    """
    d = rng.standard_normal(nz)
    d /= np.linalg.norm(d)
    g = rng.standard_normal((k, nz))
    g -= np.outer(g @ d, d)  # the component orthogonal to d, then a firm push along d
    return g + rng.uniform(0.5, 1.5, size=(k, 1)) * d


def _build_degenerate(seed):
    """The mpQP of :func:`degenerate_mpqp` and the pattern name of each of its rows."""
    rng = np.random.default_rng([20240611, seed])
    nz = int(rng.integers(1, 5))
    nx = int(rng.integers(2, 4))
    H = _spd(rng, nz)
    F = rng.standard_normal((nz, nx))
    z0 = 0.5 * rng.standard_normal(nz)
    # the unconstrained optimizer z_u(x) = -H⁻¹(F x + c) passes through z0 at x = 0, where
    # every base row holds strictly: the unconstrained region is full-dimensional
    c = -H @ z0
    half = rng.uniform(0.5, 2.0, size=nx)
    domain = Polytope.from_box(-half, half)

    # base rows: [A; -A] pairs (plus one lone row when the count is odd) with slack at (z0, 0)
    m0 = int(rng.integers(4, 13))
    A = rng.standard_normal((m0 // 2, nz))
    G = np.vstack([A, -A] + ([rng.standard_normal((1, nz))] if m0 % 2 else []))
    slack = rng.uniform(0.2, 1.0, size=m0)
    w = G @ z0 + slack
    S = rng.standard_normal((m0, nx))
    rows = [(G[i], w[i], S[i], "base") for i in range(m0)]
    base = MPQP(H, F, G, w, S, c=c, domain=domain)

    # which base rows the online solution uses: degenerate rows are aimed at them, so that
    # the LICQ failures and weak activity happen inside the domain, not somewhere unseen
    X = rng.uniform(-half, half, size=(12, nx))
    seen = [s for s in _active_sets(base, X) if s]
    pairs = [s[:2] for s in seen if len(s) >= 2]
    singles = sorted({s[0] for s in seen if len(s) == 1})

    chosen = [p for p in PATTERNS if rng.random() < 0.6]
    while len(chosen) < 3:
        extra = str(rng.choice(list(PATTERNS)))
        if extra not in chosen:
            chosen.append(extra)

    def base_row():
        return int(rng.integers(m0))

    for pattern in chosen:
        if pattern == "sum":
            # (a row plus its [A; -A] mirror gives G = 0: the implied "slab not empty" row)
            for _ in range(int(rng.integers(1, 3))):
                i, j = pairs[int(rng.integers(len(pairs)))] if pairs else rng.choice(m0, 2, replace=False)
                rows.append((G[i] + G[j], w[i] + w[j], S[i] + S[j], "sum"))
        elif pattern == "duplicate":
            for _ in range(int(rng.integers(1, 3))):
                i = base_row()
                rows.append((G[i], w[i], S[i], "duplicate"))
        elif pattern == "scaled":
            i = base_row()
            rows.append((3 * G[i], 3 * w[i], 3 * S[i], "scaled"))
        elif pattern == "parallel":
            # one looser copy (redundant) and one tighter (within the slack: z0 stays feasible)
            i, j = base_row(), base_row()
            rows.append((G[i], w[i] + rng.uniform(0.05, 0.5), S[i], "parallel"))
            rows.append((G[j], w[j] - rng.uniform(0.1, 0.5) * slack[j], S[j], "parallel"))
        elif pattern == "zero_param":
            for _ in range(int(rng.integers(1, 3))):
                s = rng.standard_normal(nx)
                # 0 ≤ w_i + S_i x holds at x = 0 and cuts the box (|S_i x| reaches |S_i|·half)
                rows.append((np.zeros(nz), rng.uniform(0.2, 0.8) * np.abs(s) @ half, s, "zero_param"))
        elif pattern == "zero_trivial":
            rows.append((np.zeros(nz), rng.uniform(0.1, 1.0), np.zeros(nx), "zero_trivial"))
        elif pattern == "weak_free":
            # gᵀz ≤ gᵀz_u(x) = gᵀz0 - gᵀH⁻¹F x: tight wherever no constraint is strongly active
            Hinv_F = np.linalg.solve(H, F)
            g = _halfspace_directions(rng, nz, int(rng.integers(2, 4)))
            if len(g) >= 2 and rng.random() < 0.5:
                g = np.vstack([g, g[0] + g[1]])  # also the sum of two (the classic z1+z2 row)
            for gi in g:
                rows.append((gi, gi @ z0, -gi @ Hinv_F, "weak_free"))
        elif pattern == "weak_face" and singles:
            # z_k(x): the minimizer with base row k held at equality.  A row gᵀz ≤ gᵀz_k(x)
            # is tight on the region of {k} with multiplier 0; g leans on G_k (gᵀH⁻¹G_kᵀ > 0)
            # so that z0, on the feasible side of row k's plane, is strictly feasible for it.
            k = singles[int(rng.integers(len(singles)))]
            Hinv = np.linalg.inv(H)
            gk, hk = G[k], Hinv @ G[k]
            denom = gk @ hk
            # z_k(x) = z_u(x) + t(x) H⁻¹G_kᵀ with t(x) = (w_k + S_k x - G_k z_u(x)) / denom
            Zu, zu = -Hinv @ F, z0
            Zk = Zu + np.outer(hk, S[k] - gk @ Zu) / denom
            zk = zu + hk * (w[k] - gk @ zu) / denom
            tilt = 0.5 * np.linalg.norm(gk) * rng.standard_normal(nz)
            g = gk + np.copysign(1.0, tilt @ hk) * tilt  # gᵀH⁻¹G_kᵀ ≥ G_k H⁻¹G_kᵀ > 0
            rows.append((g, g @ zk, g @ Zk, "weak_face"))

    order = rng.permutation(len(rows))  # derived rows anywhere, not always last
    G = np.array([rows[i][0] for i in order], dtype=float).reshape(len(rows), nz)
    w = np.array([rows[i][1] for i in order], dtype=float)
    S = np.array([rows[i][2] for i in order], dtype=float).reshape(len(rows), nx)
    kinds = tuple(rows[i][3] for i in order)
    return MPQP(H, F, G, w, S, c=c, domain=domain), kinds


def degenerate_mpqp(seed):
    """A small strictly convex mpQP whose rows mix the degenerate :data:`PATTERNS`.

    ``nz`` is 1–4, ``nx`` 2–3, the domain a box around the origin, and there are 4–12 base
    rows (``[A; -A]`` pairs with right-hand sides from a strictly feasible ``z0`` at
    ``x = 0``).  At least three patterns are added on top, each picked with probability 0.6.
    ``sum``, ``weak_face`` aim at rows that the online solution actually uses at random
    parameters, so the LICQ failures and weakly active rows fall inside the domain.

    Parameters
    ----------
    seed : int

    Returns
    -------
    MPQP
        Feasible with a full-dimensional feasible parameter set (it contains a neighbourhood
        of ``x = 0``, where ``z0`` is strictly feasible for the base rows and the unconstrained
        optimizer).
    """
    return _build_degenerate(seed)[0]


def degenerate_row_kinds(seed):
    """The pattern each row of ``degenerate_mpqp(seed)`` comes from (``"base"`` or a key of
    :data:`PATTERNS`), a tuple with one entry per row."""
    return _build_degenerate(seed)[1]


def classic_weakly_active_mpqp():
    r"""The textbook case of rows weakly active on a whole region.

    .. math::

        \min_z \tfrac12 \|z\|^2 - x^\top z \quad \text{s.t.} \quad
        z_1 \le x_1, \; -z_2 \le -x_2, \; z_1 + z_2 \le x_1 + x_2, \qquad x \in [-1, 1]^2

    The optimizer is ``z = x`` everywhere: all three rows hold with slack 0 and multiplier
    0 on the whole box, which is one critical region with the law ``u = x``.  Every
    active set ``A ⊆ {0, 1, 2}`` has that same region and law; exactly one may be output.
    """
    G = np.array([[1.0, 0.0], [0.0, -1.0], [1.0, 1.0]])
    S = np.array([[1.0, 0.0], [0.0, -1.0], [1.0, 1.0]])
    return MPQP(np.eye(2), -np.eye(2), G, np.zeros(3), S, domain=Polytope.from_box([-1, -1], [1, 1]))


def small_feasible_set_mpqp(seed):
    """An mpQP in 5–8 parameters whose feasible set is a small, off-centre part of the box.

    The shape on which the old walk raised ``InfeasibleError`` ("could not find a
    full-dimensional critical region near the interior point") although the feasible set had
    an interior.  ``nz`` is 1–3 and there are 18–46 rows around a centre ``x_c`` with every
    coordinate ±0.3–0.6 in the domain ``[-1, 1]ⁿˣ``: 4–16 rows in ``z`` (``[A; -A]`` slabs
    that close as ``x`` leaves ``x_c``), the rest pure parameter rows (``G_i = 0``) cutting a
    cap of log-uniform size 0.02–0.6 around ``x_c`` (half of the time with one slab 10–150×
    thinner), so that even its bounding box is typically under 5 % of the box.  Each of a
    sum of two z-rows, a duplicate z-row and two rows through the unconstrained optimizer
    (weakly active on its region) replaces a parameter row with probability 1/2.

    Parameters
    ----------
    seed : int

    Returns
    -------
    MPQP
        Feasible with a full-dimensional feasible parameter set around ``x_c``: there ``z0``
        (the unconstrained optimizer) satisfies every row strictly but those through the
        unconstrained optimizer, which a small step from ``z0`` satisfies strictly too.
    """
    rng = np.random.default_rng([20240612, seed])
    nx = int(rng.integers(5, 9))
    nz = int(rng.integers(1, 4))
    m = int(rng.integers(18, 47))
    H = _spd(rng, nz)
    F = rng.standard_normal((nz, nx))
    z0 = 0.5 * rng.standard_normal(nz)
    xc = rng.choice([-1.0, 1.0], size=nx) * rng.uniform(0.3, 0.6, size=nx)
    c = -H @ z0 - F @ xc  # z_u(x_c) = z0
    # the size of the set around x_c, log-uniform: from a sliver-thin cap to a fair share
    size = np.exp(rng.uniform(np.log(0.02), np.log(0.6)))

    # 4–16 rows in z (twice that makes thousands of regions in 8-D), the rest parameter rows
    n_zrows = int(rng.integers(4, 17))
    n_param = m - n_zrows
    n_pair = n_zrows // 2
    n_lone = n_zrows - 2 * n_pair
    A = rng.standard_normal((n_pair, nz))
    Gz = np.vstack([A, -A, rng.standard_normal((n_lone, nz))])
    Sz = rng.standard_normal((len(Gz), nx))
    wz = Gz @ z0 - Sz @ xc + size * rng.uniform(1.0, 3.0, size=len(Gz))
    # parameter rows aᵀ(x - x_c) ≤ r, i.e. 0 ≤ (r + aᵀx_c) - aᵀx
    a = rng.standard_normal((n_param, nx))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    r = size * rng.uniform(0.5, 1.5, size=n_param)
    if rng.random() < 0.5:  # thin-ish: the first two parameter rows a slab 10–150× narrower
        a[1] = -a[0]
        r[:2] = size * rng.uniform(0.01, 0.05)
    G = np.vstack([Gz, np.zeros((n_param, nz))])
    w = np.concatenate([wz, r + a @ xc])
    S = np.vstack([Sz, -a])
    # some of the degenerate patterns of degenerate_mpqp, in place of the last parameter rows
    # (m unchanged): a sum of two z-rows, a duplicate, and rows through z_u(x)
    extra = []
    if rng.random() < 0.5:
        i, j = rng.choice(n_zrows, 2, replace=False)
        extra.append((G[i] + G[j], w[i] + w[j], S[i] + S[j]))
    if rng.random() < 0.5:
        i = int(rng.integers(n_zrows))
        extra.append((G[i], w[i], S[i]))
    if rng.random() < 0.5:
        Zu = -np.linalg.solve(H, F)  # z_u(x) = z0 + Zu (x - x_c)
        for g in _halfspace_directions(rng, nz, 2):
            extra.append((g, g @ (z0 - Zu @ xc), g @ Zu))
    for k, (g, wk, sk) in enumerate(extra):
        G[m - 1 - k], w[m - 1 - k], S[m - 1 - k] = g, wk, sk
    order = rng.permutation(m)
    return MPQP(H, F, G[order], w[order], S[order], c=c, domain=Polytope.from_box(-np.ones(nx), np.ones(nx)))
