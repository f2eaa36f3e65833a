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
        ok_sim = all(mpc.X.contains(x, 0.0) for x in xs[1:]) and all(mpc.U.contains(z[k:k + 1], 0.0) for k in range(mpc.N))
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
