"""Value-and-gradient datasets: lookup labels against the online QP, KKT sensitivities and FD."""

import numpy as np
import pytest

import empc
from learn import Dataset, label_by_lookup, label_by_online_qp


@pytest.fixture(scope="module")
def states(di_partition):
    mpc, part = di_partition
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    return empc.hit_and_run(C, 300, rng=np.random.default_rng(0), thin=5)


def interior(part, x, margin=1e-4):
    """States whose region contains a ball of radius ``margin`` (no kink within FD reach)."""
    idx = part.locate(x)
    keep = [i for i, r in enumerate(idx) if r >= 0 and np.min(part.regions[r].polytope.b
                                                                 - part.regions[r].polytope.A @ x[i]) > margin * 10]
    return x[keep]


def test_lookup_dataset_matches_online_qp_and_finite_differences(di_partition, states):
    mpc, part = di_partition
    data = label_by_lookup(part, states)
    assert data.x.shape == (300, 2) and data.u.shape == (300, 1) and data.du.shape == (300, 1, 2)
    online = label_by_online_qp(mpc.mpqp, states)
    np.testing.assert_allclose(data.u, online.u, atol=1e-6)
    x = interior(part, states)
    assert len(x) > 250
    inner = label_by_lookup(part, x)
    np.testing.assert_allclose(inner.du, label_by_online_qp(mpc.mpqp, x).du, atol=1e-6)
    h = 1e-5
    fd = np.stack([(mpc.mpqp.solve_many(x + h * e) - mpc.mpqp.solve_many(x - h * e)) / (2 * h)
                   for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(inner.du, fd, atol=1e-4)


def test_lookup_refuses_states_outside(di_partition):
    _, part = di_partition
    with pytest.raises(empc.InfeasibleError, match="outside"):
        label_by_lookup(part, np.array([[0.0, 0.0], [5.0, 5.0]]))


def test_dataset_validates_and_is_read_only():
    d = Dataset(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros((3, 1, 2)))
    assert len(d) == 3 and d.nx == 2 and d.nu == 1 and len(d.subset(slice(0, 2))) == 2
    with pytest.raises(ValueError):
        d.u[0, 0] = 1.0
    with pytest.raises(empc.DimensionError, match="du"):
        Dataset(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros((3, 2, 1)))
    with pytest.raises(empc.DimensionError, match="u"):
        Dataset(np.zeros((3, 2)), np.zeros((2, 1)), np.zeros((3, 1, 2)))
    with pytest.raises(empc.InvalidValueError, match="x"):
        Dataset(np.full((3, 2), np.nan), np.zeros((3, 1)), np.zeros((3, 1, 2)))
