"""The batched online QP (DAQP + KKT Jacobians) against the explicit law, serial against a pool."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import empc
from learn import label_by_lookup, label_by_online_qp


@pytest.fixture(scope="module")
def masses(example):
    """Coupled masses (N = 5) with 1,000 states drawn uniformly from its feasible set."""
    q, part = example("coupled_masses_N5")
    return q, part, empc.hit_and_run(part.domain, 1000, rng=np.random.default_rng(3), thin=10)


def test_online_labels_match_the_partition_on_coupled_masses(masses):
    q, part, X = masses
    online, lookup = label_by_online_qp(q, X), label_by_lookup(part, X)
    np.testing.assert_allclose(online.u, lookup.u, atol=1e-8, rtol=0)
    np.testing.assert_allclose(online.du, lookup.du, atol=1e-6, rtol=0)
    # the sample crosses many regions, so the grouping by active set is exercised
    assert len(np.unique(empc.solve_online_batch(q, X).active, axis=0)) > 10


def test_a_two_process_pool_gives_identical_labels(masses):
    q, _, X = masses
    serial = empc.solve_online_batch(q, X[:300])
    with ProcessPoolExecutor(2) as pool:
        pooled = empc.solve_online_batch(q, X[:300], executor=pool, chunk_size=70)
    for a, b in zip(serial, pooled):
        np.testing.assert_array_equal(a, b)


def test_a_duplicated_constraint_gets_the_gain_of_the_problem_without_it(di_partition):
    mpc, part = di_partition
    q = mpc.mpqp
    X = empc.hit_and_run(part.domain, 300, rng=np.random.default_rng(0), thin=5)
    base = empc.solve_online_batch(q, X)
    r = int(np.argmax(base.active.sum(axis=0)))  # the row active at the most states
    dup = empc.MPQP(q.H, q.F, np.vstack([q.G, q.G[r]]), np.append(q.w, q.w[r]), np.vstack([q.S, q.S[r]]),
                    c=q.c, domain=q.domain, nu=q.nu)
    sol = empc.solve_online_batch(dup, X)
    both = base.active[:, r]
    assert both.sum() > 10
    # LICQ fails wherever row r is active; the working set keeps one copy of it
    assert not np.any(sol.active[:, r] & sol.active[:, -1])
    assert np.array_equal(sol.active[:, r] | sol.active[:, -1], both)
    np.testing.assert_allclose(sol.du, base.du, atol=1e-12)
    np.testing.assert_allclose(sol.u, base.u, atol=1e-12)


def test_bad_arguments_are_typed_errors(di_partition):
    mpc, _ = di_partition
    q = mpc.mpqp
    with pytest.raises(empc.ArgumentError, match="mpqp"):
        empc.solve_online_batch("not an mpqp", np.zeros((1, 2)))
    with pytest.raises(empc.DimensionError, match="X"):
        empc.solve_online_batch(q, np.zeros((3, 3)))
    with pytest.raises(empc.ArgumentError, match="executor"):
        empc.solve_online_batch(q, np.zeros((1, 2)), executor=object())
    with pytest.raises(empc.InvalidValueError, match="chunk_size"):
        empc.solve_online_batch(q, np.zeros((1, 2)), chunk_size=0)
    with pytest.raises(empc.InfeasibleError, match=r"X\[1\]"):
        empc.solve_online_batch(q, np.array([[0.0, 0.0], [4.9, 4.9]]))
