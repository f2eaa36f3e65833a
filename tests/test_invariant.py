"""C∞, O∞ and Pre sets on problems with answers derived independently."""

import numpy as np
import pytest

import empc
from empc.invariant import (
    is_subset,
    max_positive_invariant_set,
    n_step_feasible_set,
    pre_set,
)
from empc.solvers import solve_lp

A_DI = np.array([[1.0, 1.0], [0.0, 1.0]])
B_DI = np.array([[0.0], [1.0]])
X_DI = empc.Polytope.from_box([-5, -5], [5, 5])
U_DI = empc.Polytope.from_box([-2], [2])


@pytest.fixture(scope="module")
def c_inf():
    return empc.max_control_invariant_set(A_DI, B_DI, X_DI, U_DI)


def braking_feasible(p, v, tol=1e-9):
    """Brute-force C∞ membership for the double integrator with |x| ≤ 5, |u| ≤ 2.

    Moving at speed v ≥ 0 the position keeps growing until the speed is zero; braking at
    full force, the speeds are v, v−2, v−4, ... and the last positive one is cancelled in one
    step, so the position peaks at p + Σ_j max(v − 2j, 0).  A state is viable iff that peak
    (and the mirror one for v < 0) stays within ±5 and the state itself is admissible.
    """
    j = np.arange(4)[:, None]
    reach_hi = p + np.maximum(v - 2 * j, 0).sum(axis=0)
    reach_lo = p - np.maximum(-v - 2 * j, 0).sum(axis=0)
    lim = 5 + tol
    return (np.abs(p) <= lim) & (np.abs(v) <= lim) & (reach_hi <= lim) & (reach_lo >= -lim)


def test_c_inf_matches_brute_force_on_a_grid(c_inf):
    g = np.linspace(-5, 5, 301)
    P, V = np.meshgrid(g, g)
    P, V = P.ravel(), V.ravel()
    truth = braking_feasible(P, V)  # the grid hits the boundary lines, so both sides use tol
    inside = c_inf.contains(np.column_stack([P, V]), 1e-9)
    assert np.array_equal(truth, inside)


def test_c_inf_vertices_and_area(c_inf):
    # Corners of the braking constraints p ≤ 5 − v, 7 − 2v, 11 − 3v (v ≥ 0) and their mirror.
    upper = [(5, 0), (3, 2), (-1, 4), (-4, 5), (-5, 5)]
    expected = np.array(upper + [(-p, -v) for p, v in upper])
    V = c_inf.vertices()
    assert len(V) == len(expected)
    for e in expected:
        assert np.min(np.linalg.norm(V - e, axis=1)) < 1e-9
    x, y = expected[np.argsort(np.arctan2(expected[:, 1], expected[:, 0]))].T
    shoelace = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
    assert c_inf.volume() == pytest.approx(shoelace, rel=1e-12)
    assert shoelace == pytest.approx(65.0)


def test_c_inf_is_invariant_vertex_by_vertex(c_inf):
    # For each vertex v: an input u ∈ U with A v + B u ∈ C∞ (one feasibility LP each).
    for v in c_inf.vertices():
        res = solve_lp(np.zeros(1), np.vstack([c_inf.A @ B_DI, U_DI.A]),
                       np.concatenate([c_inf.b - c_inf.A @ A_DI @ v, U_DI.b]))
        assert res.optimal


def test_c_inf_is_maximal(c_inf):
    assert pre_set(A_DI, B_DI, c_inf, U_DI).intersect(X_DI).minimal().equals(c_inf)


def test_c_inf_equals_the_long_horizon_feasible_set(c_inf):
    mpc = empc.LinearMPC(A_DI, B_DI, np.eye(2), 10.0, N=6, X=X_DI, U=U_DI)
    assert n_step_feasible_set(mpc).equals(c_inf, tol=1e-7)
    assert n_step_feasible_set(mpc.mpqp).equals(c_inf, tol=1e-7)


def test_non_convergence_reports_the_iterate():
    with pytest.raises(empc.ConvergenceError) as info:
        empc.max_control_invariant_set(A_DI, B_DI, X_DI, U_DI, max_iter=1)
    assert isinstance(info.value.iterate, empc.Polytope)
    assert is_subset(empc.max_control_invariant_set(A_DI, B_DI, X_DI, U_DI), info.value.iterate)


def test_positive_invariant_set_of_a_stable_feedback():
    K = np.array([[-0.5, -1.0]])
    A_cl = A_DI + B_DI @ K
    O = max_positive_invariant_set(A_cl, X_DI, K=K, U=U_DI)
    # invariant: every vertex maps inside and respects the input bound
    V = O.vertices()
    assert np.all(O.contains(V @ A_cl.T, 1e-9))
    assert np.all(np.abs(V @ K.T) <= 2 + 1e-9)
    # maximal: points just outside a facet leave the constraints within 50 steps
    for a, b in zip(O.A, O.b):
        x = O.chebyshev_ball()[0]
        x = x + (b - a @ x + 1e-3) * a / (a @ a)
        leaves = False
        for _ in range(50):
            if not (X_DI.contains(x, 0.0) and abs(K @ x)[0] <= 2):
                leaves = True
                break
            x = A_cl @ x
        assert leaves


def test_bad_arguments():
    with pytest.raises(empc.DimensionError, match="U"):
        empc.max_control_invariant_set(A_DI, B_DI, X_DI, X_DI)
    with pytest.raises(empc.DimensionError, match="B"):
        empc.max_control_invariant_set(A_DI, np.ones((3, 1)), X_DI, U_DI)
    with pytest.raises(empc.InvalidValueError, match="max_iter"):
        empc.max_control_invariant_set(A_DI, B_DI, X_DI, U_DI, max_iter=0)
    with pytest.raises(empc.ArgumentError, match="together"):
        max_positive_invariant_set(A_DI, X_DI, K=np.ones((1, 2)))
    with pytest.raises(empc.ArgumentError, match="mpc"):
        n_step_feasible_set(X_DI)
