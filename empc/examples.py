"""Named example problems with known answers."""

import numpy as np

from .mpc import LinearMPC
from .polytope import Polytope

__all__ = ["double_integrator", "triple_integrator", "coupled_masses"]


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


def coupled_masses(N=5):
    """Two masses coupled by a spring (4 states, 1 force input on the first mass), Euler dt = 0.2.

    Positions ``|p_i| ≤ 2``, velocities ``|v_i| ≤ 3``, ``|u| ≤ 1``, ``Q = I``, ``R = 1``.
    """
    dt, k = 0.2, 1.0
    Ac = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-2 * k, k, 0, 0], [k, -2 * k, 0, 0]], dtype=float)
    A = np.eye(4) + dt * Ac
    B = dt * np.array([[0.0], [0.0], [1.0], [0.0]])
    X = Polytope.from_box([-2, -2, -3, -3], [2, 2, 3, 3])
    U = Polytope.from_box([-1.0], [1.0])
    return LinearMPC(A, B, np.eye(4), np.array([[1.0]]), N=N, X=X, U=U)
