"""Closed-loop simulation, the normalized cost J, violation counts and the safety projection."""

import numpy as np
import pytest

import empc
from empc.simulate import SafetyProjection, Trajectories, normalized_cost, simulate


@pytest.fixture(scope="module")
def di(di_partition):
    mpc, part = di_partition
    return mpc, part, empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)


def test_simulation_follows_the_dynamics_and_the_online_mpc(di):
    mpc, part, C = di
    x0 = empc.hit_and_run(C, 20, rng=np.random.default_rng(0))
    traj = simulate(mpc.A, mpc.B, part.evaluate, x0, 3)
    assert traj.states.shape == (20, 4, 2) and traj.inputs.shape == (20, 3, 1)
    for t in range(20):
        x = x0[t]
        for k in range(3):
            u = mpc.solve_online(x)
            np.testing.assert_allclose(traj.inputs[t, k], u, atol=1e-6)
            x = mpc.A @ x + mpc.B @ u
            np.testing.assert_allclose(traj.states[t, k + 1], x, atol=1e-5)
    sv, iv = traj.violations(mpc.X, mpc.U)
    assert sv.sum() == 0 and iv.sum() == 0


def test_normalized_cost_by_hand(di):
    mpc, _, _ = di
    states = np.array([[[1.0, 2.0], [3.0, 2.0], [5.0, 2.0], [7.0, 2.0]]])
    inputs = np.zeros((1, 3, 1)) + 0.5
    J = normalized_cost(mpc, Trajectories(states, inputs))
    expected = (1 + 4 + 9 + 4 + 25 + 4 + 49 + 4 + 3 * 10 * 0.25) / 5
    assert J[0] == pytest.approx(expected)
    sv, iv = Trajectories(states, inputs).violations(mpc.X, mpc.U)
    assert sv[0] == 1 and iv[0] == 0      # x_3 = (7, 2) leaves |x| ≤ 5
    with pytest.raises(empc.InvalidValueError, match="origin"):
        normalized_cost(mpc, Trajectories(np.zeros((1, 4, 2)), inputs))


def test_projection_keeps_the_state_in_c_inf_and_is_the_nearest_safe_input(di):
    mpc, _, C = di
    proj = SafetyProjection(mpc.A, mpc.B, C, mpc.U)
    rng = np.random.default_rng(1)
    x = empc.hit_and_run(C, 500, rng=rng)
    u_hat = rng.uniform(-4, 4, size=(500, 1))
    u = proj(x, u_hat)
    assert np.all(np.abs(u) <= 2 + 1e-9)
    assert np.all(C.contains(x @ mpc.A.T + u @ mpc.B.T, 1e-9))
    # nearest: a proposal that is already safe is kept, and the QP route gives the same answer
    safe = C.contains(x @ mpc.A.T + u_hat @ mpc.B.T, 0.0) & (np.abs(u_hat[:, 0]) <= 2)
    np.testing.assert_array_equal(u[safe], u_hat[safe])
    from empc.solvers import solve_qp
    for i in range(0, 500, 50):
        res = solve_qp(2 * np.eye(1), -2 * u_hat[i], proj._G, proj._rhs(x[i:i + 1])[0])
        np.testing.assert_allclose(u[i], res.z, atol=1e-7)


def test_projection_with_several_inputs_is_a_qp():
    # x⁺ = x + u with a box safe set and box inputs: the projection is a coordinatewise clip
    A, B = np.eye(2), np.eye(2)
    box = empc.Polytope.from_box([-1, -1], [1, 1])
    proj = SafetyProjection(A, B, box, empc.Polytope.from_box([-0.5, -0.5], [0.5, 0.5]))
    x = np.array([[0.8, -0.2], [0.0, 0.0]])
    u = proj(x, np.array([[0.6, -0.7], [0.1, 0.2]]))
    np.testing.assert_allclose(u, [[0.2, -0.5], [0.1, 0.2]], atol=1e-7)


@pytest.fixture(scope="module")
def two_inputs():
    """coupled masses with two forces and the LQR's O∞ as safe set (its rows couple u_1 and u_2)."""
    mpc = empc.examples.coupled_masses(N=5, n_inputs=2)
    K = mpc.lqr.K
    O = empc.max_positive_invariant_set(mpc.A + mpc.B @ K, mpc.X, K=K, U=mpc.U)
    return mpc, O


def test_projection_with_two_inputs_is_the_qp_an_independent_solver_finds(two_inputs):
    from empc.solvers import solve_qp

    mpc, O = two_inputs
    proj = SafetyProjection(mpc.A, mpc.B, O, mpc.U)
    rng = np.random.default_rng(2)
    x = empc.hit_and_run(O, 300, rng=rng, thin=3)
    u_hat = rng.uniform(-3, 3, size=(300, 2))
    u = proj(x, u_hat)
    assert np.all(mpc.U.contains(u, 1e-9)) and np.all(O.contains(x @ mpc.A.T + u @ mpc.B.T, 1e-9))
    moved = 0
    for i in range(300):
        res = solve_qp(2 * np.eye(2), -2 * u_hat[i], proj._G, proj._rhs(x[i:i + 1])[0])
        np.testing.assert_allclose(u[i], res.z, atol=1e-7)
        moved += not np.allclose(u[i], u_hat[i])
    assert moved > 100  # most proposals were unsafe: the test is about the projection
    safe = mpc.U.contains(u_hat, 0.0) & O.contains(x @ mpc.A.T + u_hat @ mpc.B.T, 0.0)
    assert safe.sum() > 5
    np.testing.assert_array_equal(u[safe], u_hat[safe])


def test_projection_with_two_inputs_refuses_nan_and_unsafe_states(two_inputs):
    mpc, O = two_inputs
    proj = SafetyProjection(mpc.A, mpc.B, O, mpc.U)
    x = np.array([[0.1, 0.0, 0.0, 0.0], [0.0, 0.2, 0.0, 0.0]])
    with pytest.raises(empc.InvalidValueError):
        proj(x, np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(empc.InvalidValueError):
        proj(np.array([[np.nan, 0, 0, 0], [0, 0, 0, 0]]), np.zeros((2, 2)))
    with pytest.raises(empc.InfeasibleError, match=r"x\[1\]"):
        proj(np.array([[0.1, 0, 0, 0], [2.0, -2.0, 3.0, -3.0]]), np.zeros((2, 2)))


def test_projection_with_two_inputs_allows_infeasibility_up_to_tol():
    # x⁺ = x + u, |x⁺| ≤ 1, |u| ≤ 0.5: from x_1 = 1.5 + δ the only candidate is u_1 = -0.5, δ off
    proj = SafetyProjection(np.eye(2), np.eye(2), empc.Polytope.from_box([-1, -1], [1, 1]),
                            empc.Polytope.from_box([-0.5, -0.5], [0.5, 0.5]), tol=1e-9)
    u = proj(np.array([[1.5 + 5e-10, 0.2]]), np.array([[0.3, 0.4]]))
    np.testing.assert_allclose(u, [[-0.5, 0.4]], atol=1e-9)
    with pytest.raises(empc.InfeasibleError):
        proj(np.array([[1.5 + 1e-6, 0.2]]), np.array([[0.3, 0.4]]))


def test_projection_with_rows_free_of_u_checks_them_at_x():
    # the third state is not actuated: its safe-set rows hold or fail whatever the input
    B = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    safe = empc.Polytope.from_box([-1, -1, -1], [1, 1, 1])
    proj = SafetyProjection(np.eye(3), B, safe, empc.Polytope.from_box([-0.5, -0.5], [0.5, 0.5]))
    np.testing.assert_allclose(proj(np.array([[0.9, 0.0, 0.5]]), np.array([[0.3, 0.1]])), [[0.1, 0.1]], atol=1e-12)
    with pytest.raises(empc.InfeasibleError):
        proj(np.array([[0.0, 0.0, 1.5]]), np.zeros((1, 2)))


def test_projection_reports_states_with_no_safe_input(di):
    mpc, _, C = di
    proj = SafetyProjection(mpc.A, mpc.B, C, mpc.U)
    with pytest.raises(empc.InfeasibleError, match="safe set"):
        proj(np.array([[5.0, 5.0]]), np.zeros((1, 1)))
    with pytest.raises(empc.DimensionError, match="safe_set"):
        SafetyProjection(mpc.A, mpc.B, mpc.U, mpc.U)
