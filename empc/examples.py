"""Named example problems with known answers."""

import numpy as np

from .exceptions import InvalidValueError
from .mpc import LinearMPC
from .polytope import Polytope

__all__ = ["double_integrator", "triple_integrator", "coupled_masses", "random_mpc"]


def double_integrator(N=3, R=10.0):
    """The paper's double integrator (Winqvist et al., eq. (9)-(11); Borrelli et al. Ex. 11.1).

    ``A = [[1, 1], [0, 1]]``, ``B = [0, 1]ᵀ``, ``|x_i| ≤ 5``, ``|u| ≤ 2``, ``Q = Q_N = I``,
    ``R = 10`` and horizon ``N = 3`` by default.

    Returns
    -------
    LinearMPC
    """
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    B = np.array([[0.0], [1.0]])
    X = Polytope.from_box([-5.0, -5.0], [5.0, 5.0])
    U = Polytope.from_box([-2.0], [2.0])
    return LinearMPC(A, B, np.eye(2), np.array([[R]]), N=N, X=X, U=U)


def triple_integrator(N=5):
    """A 3-state chain of integrators (sampling time 0.5), ``|x_i| ≤ 4``, ``|u| ≤ 1``."""
    dt = 0.5
    A = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([[dt**3 / 6], [dt**2 / 2], [dt]])
    X = Polytope.from_box(-4.0 * np.ones(3), 4.0 * np.ones(3))
    U = Polytope.from_box([-1.0], [1.0])
    return LinearMPC(A, B, np.eye(3), np.array([[1.0]]), N=N, X=X, U=U)


def coupled_masses(N=5, n_inputs=1):
    r"""Two masses coupled by a spring (4 states), Euler discretization with ``dt = 0.2``.

    The state is ``x = (p_1, p_2, v_1, v_2)`` (positions, velocities), the spring constant
    ``k = 1``.  Input 1 is a force on the first mass; with ``n_inputs=2`` a second force acts
    on the second mass:

    .. math::

        A = I + dt \begin{bmatrix} 0 & 0 & 1 & 0 \\ 0 & 0 & 0 & 1 \\ -2k & k & 0 & 0 \\
        k & -2k & 0 & 0 \end{bmatrix}, \qquad
        B = dt \begin{bmatrix} 0 & 0 \\ 0 & 0 \\ 1 & 0 \\ 0 & 1 \end{bmatrix}

    (only the first column of ``B`` for one input).  Positions ``|p_i| ≤ 2``, velocities
    ``|v_i| ≤ 3``, each input ``|u_i| ≤ 1``, ``Q = Q_N = I``, ``R = I``.

    Parameters
    ----------
    N : int
        Horizon.
    n_inputs : {1, 2}
        Number of force inputs.  The default, one force on the first mass, is the benchmark
        problem of ``benchmarks/bench_enumerator.py`` (469 regions at ``N = 5``).

    Returns
    -------
    LinearMPC
        With ``A`` of shape ``(4, 4)`` and ``B`` of shape ``(4, n_inputs)``.

    Raises
    ------
    InvalidValueError
        If ``n_inputs`` is not 1 or 2.
    """
    if isinstance(n_inputs, (bool, np.bool_)) or n_inputs not in (1, 2):
        raise InvalidValueError(f"n_inputs must be 1 or 2, got {n_inputs!r}")
    dt, k = 0.2, 1.0
    Ac = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-2 * k, k, 0, 0], [k, -2 * k, 0, 0]], dtype=float)
    A = np.eye(4) + dt * Ac
    B = dt * np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])[:, :n_inputs]
    X = Polytope.from_box([-2, -2, -3, -3], [2, 2, 3, 3])
    U = Polytope.from_box(-np.ones(n_inputs), np.ones(n_inputs))
    return LinearMPC(A, B, np.eye(4), np.eye(n_inputs), N=N, X=X, U=U)


def random_mpc(seed, nx=2, N=None):
    """Random stable-ish MPC problems used by the tests and benchmarks.

    With ``rng = np.random.default_rng(seed)``, drawn in this order: the number of inputs
    ``nu`` in {1, 2}; ``A`` with normal entries, scaled to a spectral radius uniform in
    [0.6, 1.4]; ``B`` of shape ``(nx, nu)``, normal; ``Q = M Mᵀ + 0.1 I`` with ``M`` normal;
    ``R = diag(uniform(0.1, 2.0))``; state bounds ``|x_i| ≤ uniform(2, 6)``, input bounds
    ``|u_i| ≤ uniform(0.5, 2)``; and, unless given, the horizon ``N`` in {2, 3}.  The same
    seed gives the same problem (the draws match ``tests/test_explicit.py``).

    Parameters
    ----------
    seed : int or numpy.random.SeedSequence
        Seed of the generator.
    nx : int
        Number of states.
    N : int, optional
        Horizon; drawn from {2, 3} when ``None`` (the draw is made only then).

    Returns
    -------
    LinearMPC
        With ``A`` of shape ``(nx, nx)`` and ``B`` of shape ``(nx, nu)``.

    Examples
    --------
    The 6-state problem of ``benchmarks/RESULTS.md`` (4,514 regions):

    >>> q = random_mpc(0, nx=6, N=3).to_mpqp()  # doctest: +SKIP
    """
    rng = np.random.default_rng(seed)
    nu = int(rng.integers(1, 3))
    A = rng.normal(size=(nx, nx))
    A *= rng.uniform(0.6, 1.4) / max(abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(nx, nu))
    M = rng.normal(size=(nx, nx))
    Q = M @ M.T + 0.1 * np.eye(nx)
    R = np.diag(rng.uniform(0.1, 2.0, size=nu))
    xb = rng.uniform(2.0, 6.0, size=nx)
    ub = rng.uniform(0.5, 2.0, size=nu)
    N = int(rng.integers(2, 4)) if N is None else N
    return LinearMPC(A, B, Q, R, N=N, X=Polytope.from_box(-xb, xb), U=Polytope.from_box(-ub, ub))
