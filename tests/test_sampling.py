"""Samplers: uniformity by volume fractions, the paper's walk's bias, rejection and grids."""

import numpy as np
import pytest

import empc
from empc.sampling import SamplingError

N_SAMPLES = 20_000
# Thinning that makes kept states nearly independent, so the iid standard error applies
# (measured: on the elongated C∞ the spread over seeds at thin=10 is 1.2× the iid one).
THIN = {"box": 10, "simplex": 10, "c_inf": 30}


def scaled(P, s, centre):
    """``centre + s (P − centre)``: the set scaled by ``s`` about ``centre``."""
    return empc.Polytope(P.A, s * P.b + (1 - s) * P.A @ centre)


def box_2d():
    return empc.Polytope.from_box([0, 0], [1, 1])


def simplex_3d():
    return empc.Polytope(np.vstack([-np.eye(3), np.ones((1, 3))]), np.r_[0, 0, 0, 1.0])


def c_inf():
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    B = np.array([[0.0], [1.0]])
    return empc.max_control_invariant_set(A, B, empc.Polytope.from_box([-5, -5], [5, 5]),
                                          empc.Polytope.from_box([-2], [2]))


def known_subsets(name):
    """(set, [(subset, exact volume fraction), ...]) for the three test sets."""
    if name == "box":
        P = box_2d()
        return P, [(scaled(P, 0.5, np.full(2, 0.5)), 0.25), (empc.Polytope.from_box([0, 0], [0.2, 0.3]), 0.06)]
    if name == "simplex":
        P = simplex_3d()
        return P, [(scaled(P, 0.5, np.zeros(3)), 0.125), (scaled(P, 0.5, np.array([1.0, 0, 0])), 0.125),
                   (empc.Polytope.from_box([0, 0, 0], [0.2, 0.2, 0.2]), 0.008 * 6)]
    P = c_inf()
    corner = empc.Polytope.from_box([2, -5], [5, -2]).intersect(P)
    return P, [(scaled(P, 0.5, np.zeros(2)), 0.25), (corner, corner.volume() / P.volume())]


def within_3_se(S, subset, fraction):
    p_hat = subset.contains(S, 0.0).mean()
    se = np.sqrt(fraction * (1 - fraction) / len(S))
    return abs(p_hat - fraction) <= 3 * se, p_hat


@pytest.mark.parametrize("name", ["box", "simplex", pytest.param("c_inf", marks=pytest.mark.slow)])  # 600,000 steps
def test_hit_and_run_is_uniform(name):
    P, subsets = known_subsets(name)
    S = empc.hit_and_run(P, N_SAMPLES, rng=np.random.default_rng(1), thin=THIN[name])
    assert S.shape == (N_SAMPLES, P.dim)
    assert np.all(P.contains(S, 1e-9))
    for subset, fraction in subsets:
        ok, p_hat = within_3_se(S, subset, fraction)
        assert ok, (p_hat, fraction)


@pytest.mark.parametrize("name", ["box", "c_inf"])
def test_paper_walk_fails_the_same_test(name):
    # a quarter of the samples: the test's band is twice as wide, so failing it says more;
    # the walk puts 0.13 in the inner set, not 0.25, 20 standard errors off at this size
    P, subsets = known_subsets(name)
    S = empc.paper_hit_and_run(P, N_SAMPLES // 4, rng=np.random.default_rng(1), thin=THIN[name])
    assert np.all(P.contains(S, 1e-9))
    inner, fraction = subsets[0]
    ok, p_hat = within_3_se(S, inner, fraction)
    assert not ok
    assert p_hat < 0.7 * fraction  # mass is pushed out toward the boundary


def test_paper_walk_on_an_interval_follows_the_arcsine_law():
    # Stationary law (2/π) asin(√t) puts exactly 1/3 in the middle half, against 1/2 for uniform.
    P = empc.Polytope.from_box([0.0], [1.0])
    S = empc.paper_hit_and_run(P, N_SAMPLES, rng=np.random.default_rng(2), burn_in=100, thin=10)[:, 0]
    middle = np.mean((S > 0.25) & (S < 0.75))
    assert abs(middle - 1 / 3) <= 3 * np.sqrt(2 / 9 / N_SAMPLES)
    U = empc.hit_and_run(P, N_SAMPLES, rng=np.random.default_rng(2), thin=10)[:, 0]
    assert abs(np.mean((U > 0.25) & (U < 0.75)) - 0.5) <= 3 * np.sqrt(0.25 / N_SAMPLES)


def test_samplers_are_reproducible_and_start_where_told():
    P = c_inf()
    a = empc.hit_and_run(P, 50, rng=np.random.default_rng(3))
    b = empc.hit_and_run(P, 50, rng=np.random.default_rng(3))
    assert np.array_equal(a, b)
    x0 = np.array([4.9, -4.9])
    first = empc.hit_and_run(P, 1, rng=np.random.default_rng(3), x0=x0, burn_in=0)[0]
    # one step from x0, along the walk's first draw: a Gaussian direction, normalized
    d = np.random.default_rng(3).standard_normal(2)
    d /= np.linalg.norm(d)
    step = first - x0
    assert np.linalg.norm(step) > 0 and P.contains(first, 1e-9)
    np.testing.assert_allclose(step, (step @ d) * d, rtol=0, atol=1e-12)
    with pytest.raises(empc.InvalidValueError, match="x0"):
        empc.hit_and_run(P, 5, rng=np.random.default_rng(0), x0=[6.0, 0.0])


def test_uniform_rejection_is_iid_uniform():
    P, subsets = known_subsets("c_inf")
    S = empc.uniform_rejection(P, N_SAMPLES, rng=np.random.default_rng(4))
    assert S.shape == (N_SAMPLES, 2) and np.all(P.contains(S, 0.0))
    for subset, fraction in subsets:
        assert within_3_se(S, subset, fraction)[0]
    diagonal_strip = empc.Polytope(np.vstack([np.eye(2), -np.eye(2), [[1, -1], [-1, 1]]]),
                                   np.r_[1, 1, 0, 0, 1e-4, 1e-4])  # fills 2e-4 of its bounding box
    with pytest.raises(SamplingError, match="acceptance"):
        empc.uniform_rejection(diagonal_strip, 10, rng=np.random.default_rng(0), max_draws=10_000)


def test_grid_counts_points():
    G = empc.grid(box_2d(), 11)
    assert G.shape == (121, 2)
    T = empc.grid(empc.Polytope(np.vstack([-np.eye(2), np.ones((1, 2))]), np.r_[0, 0, 1.0]), 11, tol=1e-12)
    assert len(T) == 66  # points with i + j ≤ 10 on an 11×11 lattice


def test_bad_arguments():
    P = box_2d()
    rng = np.random.default_rng(0)
    with pytest.raises(empc.ArgumentError, match="rng"):
        empc.hit_and_run(P, 5, rng=0)
    with pytest.raises(empc.InvalidValueError, match="n"):
        empc.hit_and_run(P, 0, rng=rng)
    with pytest.raises(empc.InvalidValueError, match="thin"):
        empc.hit_and_run(P, 5, rng=rng, thin=0)
    with pytest.raises(empc.UnboundedError):
        empc.hit_and_run(empc.Polytope(np.array([[1.0, 0.0]]), np.array([1.0])), 5, rng=rng)
    with pytest.raises(empc.InvalidValueError, match="full-dimensional"):
        empc.paper_hit_and_run(empc.Polytope(np.vstack([np.eye(2), -np.eye(2)]), np.r_[1, 0, 0, 0.0]), 5, rng=rng)
    with pytest.raises(empc.InvalidValueError, match="points_per_dim"):
        empc.grid(P, 1)


@pytest.mark.slow  # 400,000 steps on 146 facets
def test_hit_and_run_is_uniform_on_the_four_state_feasible_set(example):
    # the set the 4-state learning experiment draws from (C∞ is too costly there)
    _, part = example("coupled_masses_N5")
    P = part.domain
    centre = P.chebyshev_ball()[0]
    S = empc.hit_and_run(P, N_SAMPLES, rng=np.random.default_rng(2), thin=20)
    assert np.all(P.contains(S, 1e-9))
    for s in (0.5, 0.8):  # exact volume fractions s⁴
        ok, p_hat = within_3_se(S, scaled(P, s, centre), s**4)
        assert ok, (s, p_hat)
