"""Session-wide fixtures: every example and random problem is solved once, and each example's
oracle (feasibility of a shared sample of states) is computed once, for all the test modules
that check against them."""

import functools

import numpy as np
import pytest
from _helpers import EXAMPLES, online_oracle

import empc
from empc.examples import random_mpc


@pytest.fixture(scope="session")
def di_partition():
    mpc = empc.examples.double_integrator()
    return mpc, empc.solve_explicit(mpc.to_mpqp())


@pytest.fixture(scope="session")
def example():
    """``example(name)``: ``(mpqp, partition)`` of ``_helpers.EXAMPLES[name]`` (default method)."""

    @functools.cache
    def get(name):
        q = EXAMPLES[name]().to_mpqp()
        return q, empc.solve_explicit(q)

    return get


@pytest.fixture(scope="session")
def oracle(example):
    """``oracle(name)``: the :class:`_helpers.Oracle` of an example, 2,000 box draws."""

    @functools.cache
    def get(name):
        q, part = example(name)
        return online_oracle(q, part, n_box=2_000, rng=np.random.default_rng(0))

    return get


@pytest.fixture(scope="session")
def random_problem():
    """``random_problem(seed, nx=2, N=None)``: ``(mpqp, partition)`` of ``random_mpc``."""

    @functools.cache
    def get(seed, nx=2, N=None):
        q = random_mpc(seed, nx=nx, N=N).to_mpqp()
        return q, empc.solve_explicit(q)

    return get
