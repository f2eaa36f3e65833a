"""Random and deterministic point sets on polytopes: hit-and-run walks, rejection, grids.

Every stochastic function takes an injected ``rng`` (:class:`numpy.random.Generator`).
"""

import numpy as np

from ._validation import as_count, as_points, as_positive
from .exceptions import ArgumentError, InvalidValueError, SamplingError, UnboundedError
from .polytope import as_polytope

__all__ = ["hit_and_run", "paper_hit_and_run", "uniform_rejection", "grid", "SamplingError"]


def _check(P, rng):
    as_polytope(P, "P")
    if not isinstance(rng, np.random.Generator):
        raise ArgumentError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not P.is_bounded:
        raise UnboundedError("P must be bounded to be sampled")
    if not P.is_full_dimensional():
        raise InvalidValueError("P must be full-dimensional to be sampled")


def _start(P, x0, tol):
    """The chain's first point: ``x0`` if given (and inside ``P``), else the Chebyshev centre."""
    if x0 is None:
        return np.array(P.chebyshev_ball()[0])
    x0 = as_points(x0, P.dim, "x0")[0]
    if not P.contains(x0, tol):
        raise InvalidValueError(f"x0 = {x0} lies outside P")
    return x0.copy()


def _directions(rng, n, dim):
    """``n`` directions uniform on the unit sphere in ℝᵈⁱᵐ (normalized Gaussians)."""
    D = rng.standard_normal((n, dim))
    return D / np.linalg.norm(D, axis=1, keepdims=True)


def _walk(P, n, rng, x0, burn_in, thin, full_chord, tol):
    """Shared hit-and-run loop; ``full_chord`` selects the uniform walk or the paper's one."""
    _check(P, rng)
    n = as_count(n, "n", minimum=1)
    burn_in = as_count(burn_in, "burn_in")
    thin = as_count(thin, "thin", minimum=1)
    A, b = P.A, P.b
    x = _start(P, x0, tol)
    steps = burn_in + n * thin
    D = _directions(rng, steps, P.dim)
    AD = D @ A.T                     # (steps, m): how fast each row's slack shrinks along d
    U = rng.random(steps)
    slack = b - A @ x
    out = np.empty((n, P.dim))
    kept = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(steps):
            ad = AD[i]
            ratio = np.maximum(slack, 0.0) / ad
            hi = np.min(ratio[ad > 0], initial=np.inf)
            if full_chord:
                lo = np.max(ratio[ad < 0], initial=-np.inf)
                lam = lo + U[i] * (hi - lo)
            else:
                lam = U[i] * hi
            x = x + lam * D[i]
            slack = slack - lam * ad
            j = i - burn_in
            if j >= 0 and j % thin == thin - 1:
                out[kept] = x
                kept += 1
    return out


def hit_and_run(P, n, *, rng, x0=None, burn_in=100, thin=1, tol=1e-9):
    """Uniform samples from a bounded polytope by the hit-and-run Markov chain.

    Each step draws a direction ``d`` uniformly on the unit sphere and moves to a point drawn
    uniformly on the **whole chord** ``{x + λ d} ∩ P`` through the current point ``x``.  This
    chain has the uniform distribution on ``P`` as its stationary law.

    Parameters
    ----------
    P : Polytope
        Bounded and full-dimensional.
    n : int
        Number of samples returned.
    rng : numpy.random.Generator
    x0 : array_like, shape (nx,), optional
        Starting point in ``P``; defaults to the Chebyshev centre.
    burn_in : int
        Steps discarded before the first sample.
    thin : int
        Keep every ``thin``-th step after the burn-in (``thin = 1`` keeps all).
    tol : float
        How far ``x0`` may lie outside ``P``.

    Returns
    -------
    ndarray, shape (n, nx)
        Correlated samples; ``thin`` and ``burn_in`` control the correlation.

    Raises
    ------
    UnboundedError, InvalidValueError
        If ``P`` is unbounded or not full-dimensional, or ``x0`` lies outside it.

    Notes
    -----
    Smith, "Efficient Monte Carlo procedures for generating points uniformly distributed over
    bounded regions", Operations Research 32 (1984); Lovász, "Hit-and-run mixes fast",
    Math. Programming 86 (1999).
    """
    return _walk(P, n, rng, x0, burn_in, thin, True, tol)


def paper_hit_and_run(P, n, *, rng, x0=None, burn_in=0, thin=1, tol=1e-9):
    """The one-sided hit-and-run walk of the paper's Algorithm 1 (kept for reproduction).

    Each step draws a unit direction ``d`` and moves by ``λ ~ U[0, λ_max)``, where ``λ_max``
    is the distance to the boundary **in the forward direction only**.

    .. warning::

       This walk is *not* uniform.  On an interval its stationary density is the arcsine
       law :math:`1/(\\pi\\sqrt{t(1-t)})`, which piles mass up near the boundary; on the
       paper's C∞ it places visibly less mass in the inner half-scaled set than its area
       share (``tests/test_sampling.py`` measures this).  Use :func:`hit_and_run` for
       uniform samples.

    Parameters
    ----------
    P : Polytope
        Bounded and full-dimensional.
    n : int
        Number of samples returned.
    rng : numpy.random.Generator
    x0 : array_like, shape (nx,), optional
        Starting point in ``P``; defaults to the Chebyshev centre.
    burn_in : int
        Steps discarded before the first sample: 0 by default, so the first sample is the
        first step after ``x0``, as in the paper (which adds the start itself to its set too).
    thin : int
        Keep every ``thin``-th step after the burn-in (``thin = 1`` keeps all).
    tol : float
        How far ``x0`` may lie outside ``P``.

    Returns
    -------
    ndarray, shape (n, nx)

    Notes
    -----
    Winqvist, Venkitaraman & Wahlberg, "Learning models of model predictive controllers using
    gradient data", Algorithm 1.
    """
    return _walk(P, n, rng, x0, burn_in, thin, False, tol)


def uniform_rejection(P, n, *, rng, batch=None, max_draws=10_000_000):
    """Exact iid uniform samples from ``P`` by rejection from its bounding box.

    Meant for low dimension, where the polytope fills a fair share of its bounding box.

    Parameters
    ----------
    P : Polytope
        Bounded and full-dimensional.
    n : int
    rng : numpy.random.Generator
    batch : int, optional
        Proposals drawn per round; defaults to ``max(1000, 2 n)``.
    max_draws : int
        Total proposals allowed before giving up.

    Returns
    -------
    ndarray, shape (n, nx)

    Raises
    ------
    SamplingError
        If fewer than ``n`` proposals were accepted within ``max_draws``.
    """
    _check(P, rng)
    n = as_count(n, "n", minimum=1)
    batch = max(1000, 2 * n) if batch is None else as_count(batch, "batch", minimum=1)
    max_draws = as_count(max_draws, "max_draws", minimum=1)
    lo, hi = P.bounding_box()
    accepted, drawn, total = [], 0, 0
    while total < n:
        if drawn >= max_draws:
            raise SamplingError(f"only {total} of {n} points accepted in {drawn} proposals "
                                f"(acceptance {total / drawn:.2e}); P fills too little of its bounding box")
        X = lo + (hi - lo) * rng.random((batch, P.dim))
        X = X[P.contains(X, 0.0)]
        accepted.append(X)
        total += len(X)
        drawn += batch
    return np.concatenate(accepted)[:n]


def grid(P, points_per_dim, *, tol=0.0):
    """The points of a regular grid over ``P``'s bounding box that lie in ``P``.

    Parameters
    ----------
    P : Polytope
        Bounded.
    points_per_dim : int
        Grid points along each axis (including both ends of the bounding box).
    tol : float
        Containment tolerance.

    Returns
    -------
    ndarray, shape (k, nx)
        Row-major order (the last coordinate varies fastest).
    """
    as_polytope(P, "P")
    if not P.is_bounded:
        raise UnboundedError("P must be bounded to be gridded")
    points_per_dim = as_count(points_per_dim, "points_per_dim", minimum=2)
    tol = as_positive(tol, "tol", strict=False)
    lo, hi = P.bounding_box()
    axes = [np.linspace(l, h, points_per_dim) for l, h in zip(lo, hi)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, P.dim)
    return X[P.contains(X, tol)]
