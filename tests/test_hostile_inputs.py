"""Hostile inputs (issue 16): each gets a typed error that says what is wrong, or a documented result."""

import warnings
from dataclasses import replace

import numpy as np
import pytest
import torch

import empc
import learn
from empc.exceptions import ArgumentError, DimensionError, EmpcError, InvalidValueError, SamplingError


# ------------------------------------------------------------------------- the error hierarchy
@pytest.mark.parametrize("exc, builtin", [(ArgumentError, TypeError), (DimensionError, ValueError),
                                          (InvalidValueError, ValueError), (SamplingError, RuntimeError)])
def test_every_error_is_an_empc_error_and_a_builtin(exc, builtin):
    assert issubclass(exc, EmpcError) and issubclass(exc, builtin)


def test_the_three_kinds_of_bad_argument_are_distinct():
    assert not issubclass(InvalidValueError, DimensionError) and not issubclass(DimensionError, InvalidValueError)
    assert empc.InvalidValueError is InvalidValueError


def test_sampling_error_lives_in_exceptions_and_stays_importable_from_sampling():
    from empc.sampling import SamplingError as from_sampling

    assert from_sampling is SamplingError is empc.SamplingError
    assert SamplingError.__module__ == "empc.exceptions"


# ------------------------------------------------------------ arrays: complex, text, None, ragged
@pytest.fixture(scope="module")
def di(di_partition):
    mpc, part = di_partition
    return mpc, part, empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)


def _strict(fn, *args, **kwargs):
    """Call ``fn`` with warnings as errors: a refusal must not be a warning plus a cast."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn(*args, **kwargs)


def test_complex_states_are_refused_not_cast_to_their_real_part(di):
    mpc, part, C = di
    x = np.array([[1.0 + 1e-3j, 0.5]])
    for call in (lambda: part.evaluate(x), lambda: part.locate(x), lambda: mpc.solve_online(x[0]),
                 lambda: empc.simulate.simulate(mpc.A, mpc.B, part.evaluate, x, 2),
                 lambda: empc.hit_and_run(C, 2, rng=np.random.default_rng(0), x0=x[0])):
        with pytest.raises(ArgumentError, match="complex"):
            _strict(call)
    with pytest.raises(ArgumentError, match="A must be real"):
        _strict(empc.LinearMPC, mpc.A + 0j, mpc.B, mpc.Q, mpc.R, 2, mpc.X, mpc.U)


@pytest.mark.parametrize("bad, exc, msg", [
    ([[1.0, None]], ArgumentError, "real numbers only"),   # numpy would read None as NaN
    ([["1", "2"]], ArgumentError, "numeric"),               # and "1" as 1.0
    ([[1.0, 2.0], [3.0]], DimensionError, "rectangular"),
    ([[1.0, np.inf]], InvalidValueError, r"NaN or inf \(first at index \(0, 1\)\)"),
])
def test_points_that_are_not_real_numbers_get_a_typed_error(di, bad, exc, msg):
    _, part, _ = di
    with pytest.raises(exc, match=msg):
        _strict(part.evaluate, bad)


@pytest.mark.parametrize("bad, exc", [("1e-9", ArgumentError), (True, ArgumentError), (1j, ArgumentError),
                                      (None, ArgumentError), (-1.0, InvalidValueError),
                                      (np.nan, InvalidValueError)])
def test_a_tolerance_must_be_a_real_number_in_range(di, bad, exc):
    mpc, _, _ = di
    with pytest.raises(exc, match="tol"):
        empc.simulate.SafetyProjection(mpc.A, mpc.B, mpc.X, mpc.U, tol=bad)


@pytest.mark.parametrize("bad, exc", [(2.0, ArgumentError), (True, ArgumentError), ("3", ArgumentError),
                                      (0, InvalidValueError)])
def test_a_count_must_be_an_integer_in_range(di, bad, exc):
    mpc, part, _ = di
    with pytest.raises(exc, match="steps"):
        empc.simulate.simulate(mpc.A, mpc.B, part.evaluate, [[0.1, 0.1]], bad)


# ------------------------------------------------------------------------------------ simulate
def test_a_policy_that_returns_a_scalar_gets_a_shape_error(di):
    mpc, _, _ = di
    x0 = np.array([[1.0, 1.0], [0.5, 0.5]])
    with pytest.raises(DimensionError, match=r"returned shape \(\) at step 0"):
        empc.simulate.simulate(mpc.A, mpc.B, lambda x: 1.0, x0, 3)
    with pytest.raises(DimensionError, match=r"returned shape \(2,\)"):
        empc.simulate.simulate(mpc.A, mpc.B, lambda x: x[:, 0], x0, 3)  # (T,) is not (T, nu)
    with pytest.raises(ArgumentError, match="complex"):
        _strict(empc.simulate.simulate, mpc.A, mpc.B, lambda x: x[:, :1] + 0j, x0, 3)
    with pytest.raises(ArgumentError, match="callable"):
        empc.simulate.simulate(mpc.A, mpc.B, "lqr", x0, 3)


@pytest.fixture(scope="module")
def di_n1():
    """The double integrator with N = 1: its feasible set is larger than C∞."""
    mpc = empc.examples.double_integrator(N=1)
    return mpc, empc.solve_explicit(mpc.mpqp)


def test_a_partition_policy_from_outside_c_inf_ends_the_trajectory_with_nan(di_n1):
    mpc, part = di_n1
    x_leaves = np.array([0.4350025, -3.91699259])  # feasible, but x_1 is not: u(x_1) is NaN
    assert part.locate(x_leaves)[0] >= 0
    x0 = np.array([[0.1, 0.1], x_leaves, [5.0, 5.0]])  # stays; leaves at step 1; outside at step 0
    traj = empc.simulate.simulate(mpc.A, mpc.B, part.evaluate, x0, 6)
    ended = np.isnan(traj.inputs[:, :, 0])
    np.testing.assert_array_equal(ended.argmax(axis=1)[1:], [1, 0])
    assert not ended[0].any() and ended[1, 1:].all() and ended[2].all()
    assert np.isnan(traj.states[1, 2:]).all() and np.isfinite(traj.states[1, :2]).all()
    # the documented count: every NaN step is a violation, and J is NaN for the ended ones
    sv, iv = traj.violations(mpc.X, mpc.U)
    np.testing.assert_array_equal(sv, [0, 5, 6])  # x_1 of the second one is still in X
    np.testing.assert_array_equal(iv, [0, 5, 6])
    J = empc.simulate.normalized_cost(mpc, traj)
    assert np.isfinite(J[0]) and np.isnan(J[1:]).all()


def test_the_policy_sees_only_the_running_trajectories(di_n1):
    mpc, part = di_n1
    seen = []

    def policy(x):
        seen.append(len(x))
        return part.evaluate(x)

    empc.simulate.simulate(mpc.A, mpc.B, policy, np.array([[0.1, 0.1], [0.4350025, -3.91699259]]), 3)
    assert seen == [2, 2, 1]


def test_safety_projection_refuses_a_nan_proposal(di):
    mpc, _, C = di
    proj = empc.simulate.SafetyProjection(mpc.A, mpc.B, C, mpc.U)
    with pytest.raises(InvalidValueError, match="u_hat"):
        proj(np.array([[0.5, 0.5]]), np.array([[np.nan]]))
    with pytest.raises(DimensionError, match="u_hat"):
        proj(np.array([[0.5, 0.5], [0.1, 0.1]]), np.array([[0.0]]))


# --------------------------------------------------------------------------------------- learn
@pytest.fixture(scope="module")
def tiny_data():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (20, 2))
    return learn.Dataset(x, x[:, :1].copy(), np.tile([[[1.0, 0.0]]], (20, 1, 1)))


TINY = dict(hidden=(4,), max_epochs=3)


@pytest.mark.parametrize("gammas, exc", [("a", ArgumentError), ([0.1, "a"], ArgumentError),
                                         (-1.0, InvalidValueError), ([np.nan], InvalidValueError),
                                         ([0.1, 0.2], DimensionError)])
def test_train_ensemble_types_its_gammas(tiny_data, gammas, exc):
    with pytest.raises(exc, match="gammas"):
        learn.train_ensemble([tiny_data], gammas, [0], learn.TrainConfig(**TINY))


@pytest.mark.parametrize("args, exc, msg", [((2.7, 1), ArgumentError, "nx"), ((2, 1, (16.5,)), ArgumentError, "hidden"),
                                            ((2, 1, 16), ArgumentError, "hidden"), ((0, 1), InvalidValueError, "nx")])
def test_mlp_refuses_widths_that_are_not_positive_integers(args, exc, msg):
    with pytest.raises(exc, match=msg):  # int(2.7) would silently build a 2-input net
        learn.mlp(*args)


def test_train_config_refuses_a_bare_width_and_bad_betas():
    with pytest.raises(ArgumentError, match="hidden"):
        learn.TrainConfig(hidden=16)
    with pytest.raises(ArgumentError, match="betas"):
        learn.TrainConfig(betas=("a", "b"))
    with pytest.raises(DimensionError, match="betas"):
        learn.TrainConfig(betas=(0.9,))


def test_predict_checks_the_net_index_and_the_input_width(tiny_data):
    trained = learn.train_ensemble([tiny_data], 0.1, [0], learn.TrainConfig(**TINY))
    with pytest.raises(DimensionError, match=r"x must have shape \(N, 2\)"):
        trained.predict(0, np.zeros((3, 5)))
    with pytest.raises(InvalidValueError, match="i must be below"):
        trained.predict(1, np.zeros((3, 2)))
    np.testing.assert_array_equal(trained.predict(0, np.zeros(2)), trained.predict(0, np.zeros((1, 2)))[0])


def test_compare_with_partition_refuses_what_is_not_net_regions(di):
    _, part, _ = di
    with pytest.raises(ArgumentError, match="net_regions"):
        learn.compare_with_partition([], part)


def test_linear_regions_refuses_a_net_with_nan_weights():
    net = learn.mlp(2, 1, (4,))
    with torch.no_grad():
        net[2].bias[0] = float("nan")
    with pytest.raises(InvalidValueError, match="bias of its Linear layer 1"):
        learn.linear_regions(net, empc.Polytope.from_box([-1, -1], [1, 1]))


def test_training_on_overflowing_targets_raises_divergence_error(tiny_data):
    huge = learn.Dataset(tiny_data.x, np.full((20, 1), 1.5e308), tiny_data.du)
    config = learn.TrainConfig(**TINY)
    with pytest.raises(empc.DivergenceError, match="not finite after epoch 1") as info:
        _strict(learn.train_ensemble, [tiny_data, huge], 0.1, [0, 1], config)  # no overflow warnings first
    assert info.value.indices == (1,)
    with pytest.raises(empc.DivergenceError, match="1.5e"):
        learn.train_reference(huge, 0.1, 0, config)
    # with restarts each net has several rows: the error names the net, not the row
    with pytest.raises(empc.DivergenceError, match="loss of net 1 ") as info:
        _strict(learn.train_ensemble, [tiny_data, huge], 0.1, [0, 1], replace(config, restarts=3))
    assert info.value.indices == (1,)


def test_a_nan_in_du_is_not_reported_as_a_shape_error(tiny_data):
    du = np.array(tiny_data.du)
    du[3, 0, 1] = np.nan
    with pytest.raises(InvalidValueError, match=r"du contains NaN or inf \(first at index \(3, 0, 1\)\)"):
        learn.Dataset(tiny_data.x, tiny_data.u, du)
    with pytest.raises(DimensionError, match=r"du must have shape \(20, 1, 2\), got \(20, 2, 1\)"):
        learn.Dataset(tiny_data.x, tiny_data.u, np.zeros((20, 2, 1)))


def test_nmse_refuses_complex_inputs():
    with pytest.raises(ArgumentError, match="u_hat"):
        _strict(learn.nmse, np.ones((3, 1)) + 1j, np.ones((3, 1)))


# ------------------------------------------------------------------------- solvers: Clarabel
class PanicException(BaseException):
    """Stands in for pyo3's PanicException, which derives from BaseException, not Exception."""


class _FailingSolver:
    def __init__(self, error):
        self.error = error

    def __call__(self, *args, **kwargs):
        return self

    def solve(self):
        raise self.error


@pytest.mark.parametrize("error", [PanicException("called `Option::unwrap()` on a `None` value"),
                                   Exception("Bad input data: A and q incompatible dimensions")])
def test_any_failure_of_clarabel_arrives_as_solver_error(monkeypatch, error):
    import clarabel

    from empc.solvers import solve_qp

    monkeypatch.setattr(clarabel, "DefaultSolver", _FailingSolver(error))
    with pytest.raises(empc.SolverError, match="Clarabel failed on a QP with 1 variables") as info:
        solve_qp(np.eye(1), np.zeros(1), np.eye(1), np.ones(1))
    assert info.value.__cause__ is error


def test_an_interrupt_inside_clarabel_is_not_turned_into_a_solver_error(monkeypatch):
    import clarabel

    from empc.solvers import solve_qp

    monkeypatch.setattr(clarabel, "DefaultSolver", _FailingSolver(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        solve_qp(np.eye(1), np.zeros(1), np.eye(1), np.ones(1))



def test_a_state_on_the_feasible_sets_boundary_is_solved_online():
    # 4e-14 outside the triple integrator's feasible set: Clarabel ran to its iteration limit at
    # tol = 1e-10 (an AMD EPYC, session 9); solved at RETRY_TOL and polished to the explicit law
    q = empc.examples.triple_integrator(N=5).to_mpqp()
    x = np.array([-2.772749191072176, -1.8509708130669111, 0.9141066749447142])
    part = empc.solve_explicit(q)
    np.testing.assert_allclose(q.solve_at(x).u, part.evaluate(x, tol=1e-9)[0], atol=1e-9)


class _StallingRun:
    """Clarabel's runs, with the iteration limit reported at the tolerances in ``stall_at``."""

    def __init__(self, stall_at):
        from empc import solvers

        self.run, self.stall_at, self.tols = solvers._run_clarabel, stall_at, []

    def __call__(self, P, q, G, h, tol, max_iter):
        import clarabel

        self.tols.append(tol)
        if tol in self.stall_at:
            return clarabel.SolverStatus.MaxIterations, np.full(len(q), np.nan), np.full(len(h), np.nan)
        return self.run(P, q, G, h, tol, max_iter)


def test_clarabel_stopping_short_is_retried_once_at_the_retry_tolerance(monkeypatch):
    from empc import solvers

    run = _StallingRun({1e-10})
    monkeypatch.setattr(solvers, "_run_clarabel", run)
    res = solvers.solve_qp(np.eye(1), np.array([-2.0]), np.eye(1), np.ones(1))
    assert run.tols == [1e-10, solvers.RETRY_TOL]
    np.testing.assert_allclose(res.z, [1.0], rtol=0, atol=1e-14)  # polished onto z ≤ 1
    np.testing.assert_allclose(res.multipliers, [1.0], rtol=0, atol=1e-12)
    run = _StallingRun({1e-10, solvers.RETRY_TOL})
    monkeypatch.setattr(solvers, "_run_clarabel", run)
    with pytest.raises(empc.SolverError, match="MaxIterations"):
        solvers.solve_qp(np.eye(1), np.array([-2.0]), np.eye(1), np.ones(1))
    assert run.tols == [1e-10, solvers.RETRY_TOL]

# ------------------------------------------------------------- weights of any scale (Q = 1e300·I)
@pytest.mark.parametrize("scale", [1e-12, 1e-8, 1e8, 1e20, 1e300])
def test_the_online_qp_does_not_depend_on_the_scale_of_the_cost(di, scale):
    # Clarabel's tolerances are absolute: unscaled, 1e8 gave inputs off by 2e-2 and 1e20 "infeasible"
    mpc, part, C = di
    scaled = empc.LinearMPC(mpc.A, mpc.B, scale * mpc.Q, scale * mpc.R, mpc.N, mpc.X, mpc.U)
    for x in empc.hit_and_run(C, 30, rng=np.random.default_rng(3)):
        np.testing.assert_allclose(scaled.solve_online(x), part.evaluate(x)[0], atol=1e-9)


def test_a_huge_state_weight_is_solved_online_as_a_negligible_input_weight(di):
    mpc, _, C = di
    huge_q = empc.LinearMPC(mpc.A, mpc.B, 1e300 * mpc.Q, mpc.R, mpc.N, mpc.X, mpc.U)
    tiny_r = empc.LinearMPC(mpc.A, mpc.B, mpc.Q, 1e-11 * mpc.R, mpc.N, mpc.X, mpc.U)
    for x in empc.hit_and_run(C, 30, rng=np.random.default_rng(4)):
        np.testing.assert_allclose(huge_q.solve_online(x), tiny_r.solve_online(x), atol=1e-8)


def test_the_geometric_enumerator_solves_a_cost_scaled_by_1e100(di):
    # it walks with online QPs: before, it stopped with "could not find a full-dimensional region"
    mpc, part, C = di
    scaled = empc.LinearMPC(mpc.A, mpc.B, 1e100 * mpc.Q, 1e100 * mpc.R, mpc.N, mpc.X, mpc.U)
    geo = empc.solve_explicit(scaled.mpqp, method="geometric")
    assert len(geo.regions) == len(part.regions)
    X = empc.hit_and_run(C, 500, rng=np.random.default_rng(5))
    np.testing.assert_allclose(geo.evaluate(X), part.evaluate(X), atol=1e-9)


def test_an_unknown_lp_method_is_an_invalid_value():
    from empc.solvers import solve_lp

    with pytest.raises(InvalidValueError, match="method"):
        solve_lp(np.ones(1), np.eye(1), np.ones(1), method="simplex")


@pytest.mark.parametrize("kwargs, exc", [(dict(sampler="mcmc"), InvalidValueError),
                                         (dict(test_size=0), InvalidValueError),
                                         (dict(n_trajectories=2.5), ArgumentError),
                                         (dict(gammas=(-1.0,)), InvalidValueError),
                                         (dict(train={"lr": 1e-3}), ArgumentError)])
def test_experiment_config_checks_every_setting(kwargs, exc):
    from learn.experiments import ExperimentConfig

    with pytest.raises(exc, match=next(iter(kwargs))):
        ExperimentConfig(**kwargs)


# ------------------------------------------ DimensionError is for shapes only (issue 16's audit)
@pytest.mark.parametrize("call, exc", [
    (lambda: empc.examples.coupled_masses(n_inputs=3), InvalidValueError),
    (lambda: empc.hit_and_run(empc.Polytope.from_box([0, 0], [1, 1]), 3, rng=0), ArgumentError),
    (lambda: empc.max_positive_invariant_set(np.eye(2), empc.Polytope.from_box([0, 0], [1, 1]), K=np.ones((1, 2))),
     ArgumentError),
    (lambda: empc.Polytope.from_box([0, 0], [1, 1]).project([0, 0]), InvalidValueError),
    (lambda: empc.MPQP(np.array([[1.0, 0.0], [0.0, -1.0]]), np.ones((2, 2)), np.eye(2), np.ones(2), np.zeros((2, 2))),
     InvalidValueError),
])
def test_errors_that_are_not_about_shapes_are_not_dimension_errors(call, exc):
    with pytest.raises(exc) as info:
        call()
    assert not isinstance(info.value, DimensionError)


def _squashed_lp(seed, squash):
    """A random LP of 5-39 unit rows in 2-7 variables with one direction squashed to the
    relative size ``squash``, bounded only by its last row, which the objective is minus."""
    rng = np.random.default_rng(seed)
    m, n = rng.integers(5, 40), rng.integers(2, 8)
    A = rng.standard_normal((m, n))
    A /= np.linalg.norm(A, axis=1)[:, None]
    b = 1.0 + rng.random(m)
    d = rng.standard_normal(n)
    d /= np.linalg.norm(d)
    A = A - (1 - squash) * np.outer(A @ d, d)
    b[-1] += 1.0
    return -A[-1], A, b


def test_lps_that_crash_float_cddlib_go_to_highs():
    # float cddlib's dual simplex corrupts its heap on nearly rank-deficient rows, and the
    # interpreter dies when the LP is freed (segfault, bus error, "free(): invalid size"):
    # the 19 x 6 LP found in session 18 (smallest singular value 1.6e-10, optimum at |x| about
    # 8.7e9, HiGHS -4.79953), and seed 320 of the squashed LPs at 1e-8 each did so alone.
    # solve_lp must send such LPs to HiGHS; run apart, since a crash takes its process along
    import pathlib
    import subprocess
    import sys

    from empc.solvers import _nearly_rank_deficient, solve_lp

    data = pathlib.Path(__file__).parent / "data" / "cdd_dual_simplex_crash.npz"
    cases = [(seed, squash) for squash in (1e-9, 1e-8, 1e-7) for seed in range(310, 330)]
    code = ("import sys, numpy as np; from empc.solvers import solve_lp; import test_hostile_inputs as t; "
            "d = np.load(sys.argv[1]); r = solve_lp(d['c'], d['A'], d['b']); print(r.status.name, repr(r.fun)); "
            f"[print(solve_lp(*t._squashed_lp(s, e)).fun) for s, e in {cases!r}]")
    run = subprocess.run([sys.executable, "-c", code, str(data)], capture_output=True, text=True, timeout=300,
                         cwd=pathlib.Path(__file__).parent)
    assert run.returncode == 0, run.stderr[-500:]
    lines = run.stdout.split("\n")
    status, fun = lines[0].split()
    assert status == "OPTIMAL" and abs(float(fun) + 4.79953) < 1e-4
    expected = [solve_lp(*_squashed_lp(seed, squash), method="highs").fun for seed, squash in cases]
    np.testing.assert_allclose([float(v) for v in lines[1:1 + len(cases)]], expected, rtol=1e-9)
    # the guard: nearly, not exactly, rank deficient rows
    d = np.load(data)
    assert _nearly_rank_deficient(d["A"])
    assert not _nearly_rank_deficient(np.vstack([np.eye(3), -np.eye(3)]))
    flat = np.random.default_rng(0).standard_normal((8, 3)) @ np.diag([1.0, 1.0, 0.0])
    assert not _nearly_rank_deficient(flat)  # exactly of rank 2: cddlib's, as before
    assert not _nearly_rank_deficient(flat[:2])  # fewer rows than variables
