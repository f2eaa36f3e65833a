"""learn: the net's Jacobian, the loss gradient, the ensemble trainer against the plain loop."""

from dataclasses import replace

import numpy as np
import pytest
import torch

import empc
from learn import (
    Dataset,
    TrainConfig,
    input_jacobian,
    label_by_lookup,
    mlp,
    nmse,
    sobolev_loss,
    train_ensemble,
    train_reference,
)
from learn.ensemble import (
    ParameterLayout,
    sobolev_loss_and_grad,
    stack_inputs,
    stack_targets,
)
from learn.models import init_parameters, set_parameters


def random_net(seed, hidden=(8, 8), nx=2, nu=1):
    return set_parameters(mlp(nx, nu, hidden), init_parameters(nx, nu, hidden, np.random.default_rng(seed)))


def random_data(rng, n, nx=2, nu=1):
    return Dataset(rng.normal(size=(n, nx)), rng.normal(size=(n, nu)), rng.normal(size=(n, nu, nx)))


@pytest.mark.parametrize("hidden,nx,nu", [((8, 8), 2, 1), ((5, 7, 3), 3, 2), ((), 2, 2)])
def test_input_jacobian_matches_finite_differences_and_autograd(hidden, nx, nu):
    net = random_net(0, hidden, nx, nu)
    x = torch.tensor(np.random.default_rng(1).normal(size=(50, nx)))
    y, J = input_jacobian(net, x)
    assert torch.allclose(y, net(x), atol=1e-14)
    h = 1e-6
    fd = torch.stack([(net(x + h * e) - net(x - h * e)) / (2 * h) for e in torch.eye(nx, dtype=x.dtype)], -1)
    assert torch.allclose(J, fd, atol=1e-7)
    jac = torch.func.vmap(torch.func.jacrev(net))(x)
    assert torch.allclose(J, jac, atol=1e-14)


def test_loss_gradient_passes_gradcheck():
    net = random_net(2)
    rng = np.random.default_rng(3)
    d = random_data(rng, 7)
    x, u, du = (torch.tensor(a) for a in (d.x, d.u, d.du))
    params = tuple(p.detach().clone().requires_grad_(True) for p in net.parameters())

    def loss(*ps):
        return sobolev_loss(net_with(ps, (8, 8)), x, u, du, 0.7)

    assert torch.autograd.gradcheck(loss, params, eps=1e-6, atol=1e-6)
    loss(*params).backward()                  # and the loss really depends on every tensor
    assert all(p.grad is not None and p.grad.abs().max() > 0 for p in params)


def net_with(ps, hidden):
    """The library's MLP with its parameters replaced by the tensors ``ps`` (W₁, b₁, W₂, …),
    so that ``sobolev_loss`` itself is a function of them (for gradcheck)."""
    net = mlp(2, 1, hidden)
    for lin, W, b in zip(net[::2], ps[::2], ps[1::2]):
        del lin.weight, lin.bias
        lin.weight, lin.bias = W, b
    return net


def test_substituted_parameters_give_the_same_loss():
    net = random_net(4)
    d = random_data(np.random.default_rng(5), 9)
    x, u, du = (torch.tensor(a) for a in (d.x, d.u, d.du))
    ps = tuple(p.detach() for p in net.parameters())
    assert torch.allclose(sobolev_loss(net, x, u, du, 0.7), sobolev_loss(net_with(ps, (8, 8)), x, u, du, 0.7))


def test_ensemble_kernel_gradient_equals_autograd():
    rng = np.random.default_rng(6)
    hidden, E, B = (8, 6), 4, 5
    layout = ParameterLayout((2, *hidden, 1))
    params = [init_parameters(2, 1, hidden, rng) for _ in range(E)]
    data = [random_data(rng, B) for _ in range(E)]
    gamma = np.array([0.0, 0.1, 1.0, 10.0])
    weight = np.ones((E, B))
    weight[3, 4] = 0.0                       # a padded sample counts for nothing
    X = np.stack([d.x.T for d in data])
    T, Wt = stack_targets(np.stack([d.u.T for d in data]), np.stack([d.du.transpose(1, 0, 2) for d in data]),
                          weight, gamma)
    loss, grad = sobolev_loss_and_grad(layout, layout.pack(params), stack_inputs(X), T, Wt, B)
    for e in range(E):
        net = set_parameters(mlp(2, 1, hidden), params[e])
        keep = weight[e] > 0
        L = sobolev_loss(net, *(torch.tensor(a[keep]) for a in (data[e].x, data[e].u, data[e].du)), gamma[e])
        L.backward()
        ref = np.concatenate([np.concatenate([m.weight.grad.numpy().ravel(), m.bias.grad.numpy()]) for m in net[::2]])
        assert loss[e] == pytest.approx(L.item(), rel=1e-13)
        np.testing.assert_allclose(grad[e], ref, atol=1e-13)


def affine_data(rng, n):
    """Samples of u = x₁ − x₂/2 + 0.3 with its gradient: a target a small net fits fast."""
    x = rng.normal(size=(n, 2))
    g = np.array([[1.0, -0.5]])
    return Dataset(x, x @ g.T + 0.3, np.broadcast_to(g, (n, 1, 2)))


@pytest.fixture(scope="module")
def small_problem():
    rng = np.random.default_rng(7)
    return [affine_data(rng, 10), affine_data(rng, 25), random_data(rng, 12)]


@pytest.mark.parametrize("lr_final, keep_best", [(None, False), (1e-5, False), (None, True)])
def test_ensemble_equals_each_net_trained_alone_and_the_plain_loop(small_problem, lr_final, keep_best):
    config = TrainConfig(hidden=(8, 8), max_epochs=40, lr_final=lr_final, keep_best=keep_best)
    gammas, seeds = [0.0, 1.0, 0.5], [11, 12, 13]
    together = train_ensemble(small_problem, gammas, seeds, config, chunk_steps=7)
    for i in range(3):
        alone = train_ensemble([small_problem[i]], gammas[i], [seeds[i]], config)
        for (W, b), (W1, b1) in zip(together.params[i], alone.params[0]):
            assert np.array_equal(W, W1) and np.array_equal(b, b1)
        plain = train_reference(small_problem[i], gammas[i], seeds[i], config)
        for (W, b), (W1, b1) in zip(together.params[i], plain.params[0]):
            np.testing.assert_allclose(W, W1, atol=1e-10)
            np.testing.assert_allclose(b, b1, atol=1e-10)
        assert together.epochs[i] == plain.epochs[0] == alone.epochs[0]
        assert together.final_loss[i] == pytest.approx(plain.final_loss[0], rel=1e-8)


def test_keep_best_returns_the_epoch_with_the_lowest_training_loss(small_problem):
    """Trained for 1..E epochs, the best iterate is the net of the epoch with the lowest loss."""
    E = 12
    config = TrainConfig(hidden=(8, 8), max_epochs=E, lr=0.05)  # a large step: the loss goes up and down
    best = train_ensemble(small_problem, 1.0, [4, 5, 6], replace(config, keep_best=True))
    last = [train_ensemble(small_problem, 1.0, [4, 5, 6], replace(config, max_epochs=e)) for e in range(1, E + 1)]
    for i in range(3):
        losses = np.array([run.final_loss[i] for run in last])
        e = int(np.argmin(losses))
        assert losses[-1] > losses[e], "the test needs a loss that rises after its minimum"
        assert best.final_loss[i] == losses[e]
        for (W, b), (W1, b1) in zip(best.params[i], last[e].params[i]):
            assert np.array_equal(W, W1) and np.array_equal(b, b1)


def test_each_net_stops_at_its_own_epoch(small_problem):
    config = TrainConfig(hidden=(8, 8), max_epochs=3000, stop_loss=0.5)
    res = train_ensemble(small_problem, [0.0, 0.0, 10.0], [1, 2, 3], config)
    assert res.converged[0] and res.converged[1]
    assert np.all(res.final_loss[res.converged] <= 0.5)
    assert len(set(res.epochs.tolist())) > 1
    assert np.all((res.epochs == 3000) | res.converged)
    net = res.net(0)
    x = torch.tensor(small_problem[0].x)
    assert torch.allclose(net(x), torch.tensor(res.predict(0, small_problem[0].x)), atol=1e-12)


def test_gradient_data_beats_values_alone_on_small_sets(di_partition):
    """The paper's claim, on exact labels: with 25 samples γ = 1 reaches a lower test NMSE."""
    mpc, part = di_partition
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    rng = np.random.default_rng(8)
    train = [label_by_lookup(part, empc.hit_and_run(C, 25, rng=rng, thin=5)) for _ in range(4)]
    test = label_by_lookup(part, empc.uniform_rejection(C, 2000, rng=rng))
    config = TrainConfig(hidden=(16, 16), max_epochs=2000)
    res = train_ensemble(train * 2, [0.0] * 4 + [1.0] * 4, [0, 1, 2, 3] * 2, config)
    err = np.array([nmse(res.predict(i, test.x), test.u) for i in range(8)])
    assert err[4:].mean() < 0.5 * err[:4].mean()


def test_bad_arguments(small_problem):
    with pytest.raises(empc.InvalidValueError, match="lr"):
        TrainConfig(lr=0)
    with pytest.raises(empc.InvalidValueError, match="betas"):
        TrainConfig(betas=(0.9, 1.0))
    with pytest.raises(empc.ArgumentError, match="keep_best"):
        TrainConfig(keep_best="yes")
    with pytest.raises(empc.InvalidValueError, match="gammas"):
        train_ensemble(small_problem, [-1.0, 0, 0], [1, 2, 3])
    with pytest.raises(empc.DimensionError, match="seeds"):
        train_ensemble(small_problem, 0.0, [1, 2])
    with pytest.raises(empc.DimensionError, match="datasets"):
        train_ensemble([], 0.0, [])
    with pytest.raises(empc.InvalidValueError, match="gamma"):
        sobolev_loss(random_net(0), torch.zeros(2, 2, dtype=torch.float64), torch.zeros(2, 1, dtype=torch.float64),
                     torch.zeros(2, 1, 2, dtype=torch.float64), -1.0)
    with pytest.raises(empc.ArgumentError, match="alternate"):
        input_jacobian(torch.nn.Sequential(torch.nn.Linear(2, 3), torch.nn.Tanh(), torch.nn.Linear(3, 1)),
                       torch.zeros(1, 2))
    with pytest.raises(empc.InvalidValueError, match="NMSE"):
        nmse(np.zeros((3, 1)), np.zeros((3, 1)))
    with pytest.raises(empc.DimensionError, match="shape"):
        nmse(np.zeros((3, 1)), np.ones((2, 1)))


def test_nmse_definition():
    u = np.array([[1.0], [2.0], [-2.0]])
    assert nmse(u + 1.0, u) == pytest.approx(1.0 / 3.0)
    assert nmse(u, u) == 0.0
