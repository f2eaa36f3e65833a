"""Horizon-wide labels and nets: the whole input sequence, its Jacobian, training and the policy."""

import numpy as np
import pytest

import empc
from empc.exceptions import DimensionError, InvalidValueError
from empc.simulate import simulate
from learn import TrainConfig, first_input_policy, label_by_lookup, train_ensemble, train_reference


@pytest.fixture(scope="module")
def interior_states(di_partition):
    """States of C∞ at least 1e-3 inside their region (finite differences stay on one piece)."""
    mpc, part = di_partition
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    x = empc.uniform_rejection(C, 200, rng=np.random.default_rng(4))
    idx = part.locate(x)
    depth = np.array([np.min(part.regions[r].polytope.b - part.regions[r].polytope.A @ xi) for r, xi in zip(idx, x)])
    return x[depth > 1e-3]


def test_sequence_labels_have_the_horizon_shape_and_start_with_the_first_input(di_partition, interior_states):
    mpc, part = di_partition
    x = interior_states
    first = label_by_lookup(part, x)
    seq = label_by_lookup(part, x, outputs="sequence")
    assert seq.u.shape == (len(x), mpc.N * mpc.nu) and seq.du.shape == (len(x), mpc.N * mpc.nu, mpc.nx)
    np.testing.assert_allclose(seq.u[:, : mpc.nu], first.u, atol=1e-12)
    np.testing.assert_allclose(seq.du[:, : mpc.nu], first.du, atol=1e-12)
    # the later inputs are not copies of the first: the labels carry new information
    assert np.abs(seq.u[:, 1:] - seq.u[:, :1]).max() > 0.1


def test_sequence_labels_match_the_online_qp_and_its_finite_differences(di_partition, interior_states):
    mpc, part = di_partition
    x = interior_states[:40]
    assert len(x) == 40
    seq = label_by_lookup(part, x, outputs="sequence")
    h = 1e-6
    for xi, u, du in zip(x, seq.u, seq.du):
        np.testing.assert_allclose(u, mpc.mpqp.solve_at(xi).z, atol=1e-7)
        fd = np.column_stack([(mpc.mpqp.solve_at(xi + h * e).z - mpc.mpqp.solve_at(xi - h * e).z) / (2 * h)
                              for e in np.eye(mpc.nx)])
        np.testing.assert_allclose(du, fd, atol=1e-5)


def test_sequence_labels_with_two_inputs_are_ordered_by_step():
    """coupled masses with two inputs: z = [u_0; u_1; …], each block of nu = 2."""
    mpc = empc.examples.coupled_masses(N=2, n_inputs=2)
    part = empc.solve_explicit(mpc.mpqp)
    x = part.regions[0].interior_point[None]
    seq = label_by_lookup(part, x, outputs="sequence")
    assert seq.u.shape == (1, 4) and seq.du.shape == (1, 4, mpc.nx)
    z = mpc.mpqp.solve_at(x[0]).z
    np.testing.assert_allclose(seq.u[0], z, atol=1e-7)
    np.testing.assert_allclose(seq.u[0, :2], mpc.solve_online(x[0]), atol=1e-7)


def test_sequence_labels_refuse_what_they_cannot_give(di_partition):
    _, part = di_partition
    x = part.regions[0].interior_point[None]
    with pytest.raises(InvalidValueError, match="outputs"):
        label_by_lookup(part, x, outputs="all")
    with pytest.raises(InvalidValueError, match="merged or clipped"):
        label_by_lookup(part.merged(), x, outputs="sequence")
    with pytest.raises(empc.InfeasibleError):
        label_by_lookup(part, np.array([[0.0, 0.0], [50.0, 50.0]]), outputs="sequence")


def test_horizon_nets_train_as_the_plain_loop_and_act_by_their_first_input(di_partition, interior_states):
    mpc, part = di_partition
    data = label_by_lookup(part, interior_states[:20], outputs="sequence")
    config = TrainConfig(hidden=(8, 8), max_epochs=30)
    nets = train_ensemble([data, data], [0.0, 1.0], [3, 4], config)
    assert nets.widths == (2, 8, 8, 3)
    for i, gamma in enumerate((0.0, 1.0)):
        plain = train_reference(data, gamma, 3 + i, config)
        for (W, b), (W1, b1) in zip(nets.params[i], plain.params[0]):
            np.testing.assert_allclose(W, W1, atol=1e-10)
            np.testing.assert_allclose(b, b1, atol=1e-10)
    policy = first_input_policy(nets, 1, mpc.nu)
    x = interior_states[20:25]
    np.testing.assert_array_equal(policy(x), nets.predict(1, x)[:, :1])
    traj = simulate(mpc.A, mpc.B, policy, x, 3)
    assert traj.inputs.shape == (5, 3, 1) and np.all(np.isfinite(traj.states))
    with pytest.raises(DimensionError, match="divide"):
        first_input_policy(nets, 0, 2)
    with pytest.raises(InvalidValueError, match="below the number of nets"):
        first_input_policy(nets, 2, 1)
