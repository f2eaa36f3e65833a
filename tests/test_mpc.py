import numpy as np
import pytest

import empc
from empc import MPQP, ArgumentError, DimensionError, InfeasibleError, InvalidValueError, LinearMPC, Polytope


def test_condensed_cost_equals_simulated_cost():
    mpc = empc.examples.triple_integrator(N=4)
    q = mpc.to_mpqp()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x0 = rng.normal(size=3)
        z = rng.normal(size=q.nz)
        xs = [x0]
        for k in range(mpc.N):
            xs.append(mpc.A @ xs[-1] + mpc.B @ z[k:k + 1])
        states = np.array(xs)[None]
        cost = mpc.trajectory_cost(states, z.reshape(1, mpc.N, 1))[0]
        assert q.value(x0, z) == pytest.approx(cost, rel=1e-12)
        # constraints: G z ≤ w + S x  ⇔  the simulated trajectory is admissible
        ok_sim = (all(mpc.X.contains(x, 0.0) for x in xs[1:])
                  and all(mpc.U.contains(z[k:k + 1], 0.0) for k in range(mpc.N)))
        assert ok_sim == bool(np.all(q.G @ z <= q.w + q.S @ x0))


def test_labels_map_rows_back_to_the_mpc():
    mpc = empc.examples.double_integrator(N=3)
    q = mpc.to_mpqp()
    assert q.n_constraints == 3 * 2 + 3 * 4
    kinds = [lab.kind for lab in q.labels]
    assert kinds.count(empc.LabelKind.INPUT) == 6 and kinds.count(empc.LabelKind.STATE) == 12
    lab = q.labels[6 + 4 + 1]
    assert lab == (empc.LabelKind.STATE, 2, 1)


def test_online_solution_and_infeasible_state():
    mpc = empc.examples.double_integrator()
    u = mpc.solve_online([1.0, 0.5])
    assert u.shape == (1,)
    assert abs(u[0]) <= 2.0
    with pytest.raises(InfeasibleError):
        mpc.solve_online([5.0, 5.0])  # cannot be stopped before leaving X
    with pytest.raises(InfeasibleError):
        mpc.solve_online([9.0, 0.0])  # outside the domain X


def test_terminal_set_adds_rows():
    mpc = empc.examples.double_integrator()
    Xf = Polytope.from_box([-1, -1], [1, 1])
    m2 = LinearMPC(mpc.A, mpc.B, mpc.Q, mpc.R, N=3, X=mpc.X, U=mpc.U, terminal_set=Xf)
    q = m2.to_mpqp()
    assert q.n_constraints == mpc.to_mpqp().n_constraints + 4
    assert q.labels[-1].kind is empc.LabelKind.TERMINAL


A2, B2 = np.eye(2), np.ones((2, 1))
X2, U1 = Polytope.from_box([-1, -1], [1, 1]), Polytope.from_box([-1], [1])


@pytest.mark.parametrize(
    "kwargs, error",
    [
        (dict(A=np.ones((2, 3))), DimensionError),
        (dict(B=np.ones((3, 1))), DimensionError),
        (dict(Q=-np.eye(2)), InvalidValueError),
        (dict(Q=np.array([[1.0, 2.0], [0.0, 1.0]])), InvalidValueError),
        (dict(R=np.array([[0.0]])), InvalidValueError),
        (dict(R=np.array([[-1.0]])), InvalidValueError),
        (dict(N=0), InvalidValueError),
        (dict(N=2.5), ArgumentError),
        (dict(X=Polytope.from_box([-1], [1])), DimensionError),
        (dict(U="box"), ArgumentError),
        (dict(QN=np.eye(3)), DimensionError),
        (dict(A=np.array([[np.nan, 0], [0, 1]])), InvalidValueError),
        (dict(terminal_set=Polytope.from_box([-1, -1, -1], [1, 1, 1])), DimensionError),
    ],
)
def test_linear_mpc_bad_input(kwargs, error):
    args = dict(A=A2, B=B2, Q=np.eye(2), R=np.eye(1), N=2, X=X2, U=U1)
    args.update(kwargs)
    with pytest.raises(error):
        LinearMPC(**args)


@pytest.mark.parametrize(
    "kwargs, error",
    [
        (dict(H=np.array([[1.0, 0.0], [0.0, -1.0]])), InvalidValueError),
        (dict(H=np.array([[1.0, 1.0], [0.0, 1.0]])), InvalidValueError),
        (dict(F=np.ones((3, 2))), DimensionError),
        (dict(S=np.ones((2, 3))), DimensionError),
        (dict(w=np.ones(3)), DimensionError),
        (dict(c=np.ones(3)), DimensionError),
        (dict(nu=3), InvalidValueError),
        (dict(domain=Polytope.from_box([0], [1])), DimensionError),
        (dict(domain="box"), ArgumentError),
        (dict(labels=[("row", -1, 0)]), DimensionError),
    ],
)
def test_mpqp_bad_input(kwargs, error):
    args = dict(H=np.eye(2), F=np.ones((2, 2)), G=np.eye(2), w=np.ones(2), S=np.zeros((2, 2)))
    args.update(kwargs)
    with pytest.raises(error):
        MPQP(**args)


def test_bad_state_for_online_solve():
    q = empc.examples.double_integrator().to_mpqp()
    with pytest.raises(DimensionError):
        q.solve_at([1.0, 2.0, 3.0])
    with pytest.raises(InvalidValueError):
        q.solve_at([np.nan, 0.0])


# ------------------------------------------------------------------ LQR terminal cost and set
def _mpt3_double_integrator(**options):
    """MPT3's double integrator: A = [1 1; 0 1], B = [1; 0.5], |x| ≤ 5, |u| ≤ 1, Q = I, R = 1."""
    A, B = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[1.0], [0.5]])
    return empc.LinearMPC(A, B, np.eye(2), np.eye(1), 8, empc.Polytope.from_box([-5, -5], [5, 5]),
                          empc.Polytope.from_box([-1], [1]), **options)


def test_lqr_solves_the_riccati_equation_and_stabilizes():
    mpc = _mpt3_double_integrator()
    K, P = mpc.lqr
    A, B, Q, R = mpc.A, mpc.B, mpc.Q, mpc.R
    # the value iteration of the Riccati recursion, run to its fixed point, is an independent oracle
    Pk = Q.copy()
    for _ in range(2000):
        Pk = Q + A.T @ Pk @ A - A.T @ Pk @ B @ np.linalg.solve(R + B.T @ Pk @ B, B.T @ Pk @ A)
    np.testing.assert_allclose(P, Pk, rtol=1e-10)
    np.testing.assert_allclose(K, -np.linalg.solve(R + B.T @ Pk @ B, B.T @ Pk @ A), rtol=1e-10)
    assert np.max(np.abs(np.linalg.eigvals(A + B @ K))) < 1


def test_the_origins_region_has_the_lqr_gain_and_contains_o_infinity():
    # a known answer from control theory: with the LQR cost-to-go as terminal cost and O∞ as
    # terminal set, constrained MPC equals LQR on a region around the origin containing O∞
    mpc = _mpt3_double_integrator(QN="lqr", terminal_set="lqr")
    np.testing.assert_allclose(mpc.QN, mpc.lqr.P)
    o_inf = empc.max_positive_invariant_set(mpc.A + mpc.B @ mpc.lqr.K, mpc.X, K=mpc.lqr.K, U=mpc.U)
    assert mpc.terminal_set.contains(o_inf.vertices(), tol=1e-9).all()
    part = empc.solve_explicit(mpc.to_mpqp())
    assert len(part.regions) == 31  # MPT3 reports 31 regions for this problem
    origin = part.regions[int(part.locate(np.zeros(2))[0])]
    np.testing.assert_allclose(origin.K, mpc.lqr.K, atol=1e-12)
    np.testing.assert_allclose(origin.k, 0.0, atol=1e-12)
    assert origin.polytope.contains(o_inf.vertices(), tol=1e-9).all()


def test_lqr_options_are_checked():
    with pytest.raises(empc.InvalidValueError, match="QN must be an array, a Polytope or 'lqr'"):
        _mpt3_double_integrator(QN="dare")
    with pytest.raises(empc.InvalidValueError, match="terminal_set must be"):
        _mpt3_double_integrator(terminal_set="LQR")
    # an unstable mode that no input reaches: no stabilizing Riccati solution
    A, B = np.diag([2.0, 0.5]), np.array([[0.0], [1.0]])
    box = empc.Polytope.from_box([-1, -1], [1, 1])
    with pytest.raises(empc.InvalidValueError, match="no stabilizing solution"):
        empc.LinearMPC(A, B, np.eye(2), np.eye(1), 3, box, empc.Polytope.from_box([-1], [1]), QN="lqr")
