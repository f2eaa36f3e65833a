import numpy as np
import pytest

import empc


def sample_feasible(mpqp, n, rng):
    """Uniform samples of the mpQP's feasible parameter set (rejection from its bounding box).

    The feasible set comes from Fourier–Motzkin projection, independent of the enumerator.
    """
    K = mpqp.feasible_set()
    lb, ub = K.bounding_box()
    out = []
    while sum(len(o) for o in out) < n:
        X = rng.uniform(lb, ub, size=(4 * n, mpqp.nx))
        out.append(X[K.contains(X, tol=0.0)])
    return np.vstack(out)[:n]


@pytest.fixture(scope="session")
def di_partition():
    mpc = empc.examples.double_integrator()
    return mpc, empc.solve_explicit(mpc.to_mpqp())
