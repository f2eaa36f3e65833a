"""learn.train's options beyond the paper's protocol: restarts, the L-BFGS polish, data-placed kinks,
capped gradient weights, weight decay."""

from dataclasses import replace

import numpy as np
import pytest

import empc
from learn import Dataset, TrainConfig, label_by_lookup, train_ensemble, train_reference
from learn.experiments import SAMPLERS
from learn.losses import gradient_weights
from learn.train import IMPROVED


def affine_data(rng, n):
    x = rng.normal(size=(n, 2))
    g = np.array([[1.0, -0.5]])
    return Dataset(x, x @ g.T + 0.3, np.broadcast_to(g, (n, 1, 2)))


def random_data(rng, n):
    return Dataset(rng.normal(size=(n, 2)), rng.normal(size=(n, 1)), rng.normal(size=(n, 1, 2)))


@pytest.fixture(scope="module")
def small_problem():
    rng = np.random.default_rng(7)
    return [affine_data(rng, 10), affine_data(rng, 25), random_data(rng, 12)]


def recomputed_loss(nets, i, data, gamma, weights="uniform", weight_decay=0.0):
    """The Sobolev loss of net ``i`` on ``data`` (plus the weight penalty), from its returned parameters (numpy)."""
    h, J = data.x, np.broadcast_to(np.eye(2), (len(data), 2, 2))
    for l, (W, b) in enumerate(nets.params[i]):
        h, J = h @ W.T + b, np.einsum("oi,nij->noj", W, J)
        if l < len(nets.params[i]) - 1:
            h, J = h * (h > 0), J * (h > 0)[:, :, None]
    w = gradient_weights(data.du, weights)
    penalty = weight_decay * sum((W ** 2).sum() for W, _ in nets.params[i])
    return ((h - data.u) ** 2).sum() + gamma * (w[:, None, None] * (J - data.du) ** 2).sum() + penalty


def test_the_paper_protocol_is_unchanged(small_problem):
    """Pinned from the code before restarts, polish and init existed (it gave these to the last bit)."""
    assert (TrainConfig().restarts, TrainConfig().polish, TrainConfig().init) == (1, None, "torch")
    res = train_ensemble(small_problem, [0.0, 1.0, 0.5], [11, 12, 13], TrainConfig(hidden=(8, 8), max_epochs=60))
    assert res.final_loss.tolist() == pytest.approx([2.2539805846421817, 4.2992795752670485, 23.677555199591637],
                                                    rel=1e-12)
    sums = [sum(W.sum() + b.sum() for W, b in net) for net in res.params]
    assert sums == pytest.approx([-2.3023098069360186, 6.493898621312217, 6.314669689026261], rel=1e-12)


def test_options_are_validated():
    with pytest.raises(empc.InvalidValueError, match="restarts"):
        TrainConfig(restarts=0)
    with pytest.raises(empc.ArgumentError, match="restarts"):
        TrainConfig(restarts=2.5)
    with pytest.raises(empc.InvalidValueError, match="polish"):
        TrainConfig(polish="adam")
    with pytest.raises(empc.InvalidValueError, match="polish_steps"):
        TrainConfig(polish_steps=0)
    with pytest.raises(empc.InvalidValueError, match="init"):
        TrainConfig(init="xavier")
    with pytest.raises(empc.InvalidValueError, match="gradient_weights"):
        TrainConfig(gradient_weights="huber")
    for bad in (-1e-3, np.nan, np.inf):
        with pytest.raises(empc.InvalidValueError, match="weight_decay"):
            TrainConfig(weight_decay=bad)
    with pytest.raises(empc.ArgumentError, match="weight_decay"):
        TrainConfig(weight_decay="1e-3")
    assert TrainConfig().weight_decay == 0.0 and TrainConfig.improved().weight_decay == 1e-3
    assert TrainConfig.improved() == TrainConfig(**IMPROVED)
    assert TrainConfig.improved(max_epochs=7).max_epochs == 7


@pytest.mark.parametrize("options", [dict(restarts=3), dict(polish="lbfgs", polish_steps=50),
                                     dict(init="data", restarts=2, polish="lbfgs", polish_steps=50),
                                     dict(gradient_weights="capped", polish="lbfgs", polish_steps=20),
                                     dict(weight_decay=1e-2, restarts=2, keep_best=True, polish="lbfgs",
                                          polish_steps=20)])
def test_each_net_is_the_same_alone_or_beside_others(small_problem, options):
    config = TrainConfig(hidden=(8, 8), max_epochs=30, **options)
    gammas, seeds = [0.0, 1.0, 0.5], [11, 12, 13]
    together = train_ensemble(small_problem, gammas, seeds, config)
    for i in range(3):
        alone = train_ensemble([small_problem[i]], gammas[i], [seeds[i]], config)
        for (W, b), (W1, b1) in zip(together.params[i], alone.params[0]):
            assert np.array_equal(W, W1) and np.array_equal(b, b1)
        # Adam's epoch losses sum over as many columns as the largest set beside the net: rounding
        assert together.final_loss[i] == pytest.approx(alone.final_loss[0], rel=1e-12)
        assert together.final_loss[i] == pytest.approx(
            recomputed_loss(together, i, small_problem[i], gammas[i], config.gradient_weights,
                            config.weight_decay), rel=1e-10)


def test_restarts_keep_the_lowest_training_loss_and_match_the_plain_loop(small_problem):
    config = TrainConfig(hidden=(8, 8), max_epochs=30)
    one = train_ensemble(small_problem, 1.0, [1, 2, 3], config)
    three = train_ensemble(small_problem, 1.0, [1, 2, 3], replace(config, restarts=3))
    assert np.all(three.final_loss <= one.final_loss) and np.any(three.final_loss < one.final_loss)
    plain = train_reference(small_problem[0], 1.0, 1, replace(config, restarts=3))  # net 0 changes restart
    assert three.final_loss[0] < one.final_loss[0]
    assert three.final_loss[0] == pytest.approx(plain.final_loss[0], rel=1e-8)
    for (W, b), (W1, b1) in zip(three.params[0], plain.params[0]):
        np.testing.assert_allclose(W, W1, atol=1e-10)
        np.testing.assert_allclose(b, b1, atol=1e-10)


def test_the_polish_lowers_the_training_loss_in_both_trainers(small_problem):
    config = TrainConfig(hidden=(8, 8), max_epochs=30)
    adam = train_ensemble(small_problem, 1.0, [4, 5, 6], config)
    polished = train_ensemble(small_problem, 1.0, [4, 5, 6], replace(config, polish="lbfgs", polish_steps=200))
    assert np.all(polished.final_loss <= adam.final_loss)
    # an 8-8 net can fit the two affine targets exactly: L-BFGS gets >100× closer than Adam's 30 epochs
    assert np.all(polished.final_loss[:2] < 1e-2 * adam.final_loss[:2])
    plain = train_reference(small_problem[0], 1.0, 4, replace(config, polish="lbfgs", polish_steps=200))
    assert plain.final_loss[0] < 0.1 * adam.final_loss[0]  # torch's LBFGS (strong Wolfe) stops earlier here


def test_improved_training_converges_where_the_paper_protocol_stalls(di_partition):
    """Training set 1 of the paper's pipeline (seed 0, S25, γ = 1), 300 epochs.

    The paper's protocol ends at a loss of 0.96 there; the improved one without its weight
    decay at 0.058, 16× lower, and with it (the preset) at a fit (its loss less the decay's
    penalty) of 0.24, 4× lower: the decay trades fit on the training set for the test NMSE
    it was chosen by.  Not a general law: benchmarks/study_stalls.py measures how often and
    how much.
    """
    mpc, part = di_partition
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    rng = np.random.default_rng(0)
    sets = []
    for _ in range(2):
        x0 = empc.uniform_rejection(C, 1, rng=rng)[0]
        sets.append(label_by_lookup(part, SAMPLERS["paper"](C, 25, rng=rng, x0=x0)))
    paper = train_ensemble(sets[1:], 1.0, [1], TrainConfig(max_epochs=300))
    assert not paper.converged[0] and paper.final_loss[0] > 0.5
    for config, factor in ((TrainConfig.improved(max_epochs=300, weight_decay=0.0), 0.1),
                           (TrainConfig.improved(max_epochs=300), 0.3)):
        improved = train_ensemble(sets[1:], 1.0, [1], config)
        penalty = config.weight_decay * sum(float(np.sum(W**2)) for W, _ in improved.params[0])
        assert improved.final_loss[0] - penalty < factor * paper.final_loss[0]


def test_capped_gradient_weights_bound_each_samples_share():
    rng = np.random.default_rng(3)
    du = rng.normal(size=(9, 1, 2))
    du[0] *= 100.0  # a state of a thin, steep region
    du[1:4] = 0.0  # saturated states: zero gain
    w = gradient_weights(du, "capped")
    g2 = (du ** 2).sum(axis=(1, 2))
    m = np.median(g2[g2 > 0])
    np.testing.assert_allclose(w * g2, np.minimum(g2, m))  # no weighted term above the typical one
    assert w[0] < 1e-3 and np.all(w[1:4] == 1.0)
    assert np.all(gradient_weights(du) == 1.0)
    assert np.all(gradient_weights(np.zeros((4, 1, 2)), "capped") == 1.0)
    with pytest.raises(empc.InvalidValueError, match="how must be one of"):
        gradient_weights(du, "capped ")


def test_capped_gradient_weights_train_as_the_plain_loop(small_problem):
    data = small_problem[2]
    steep = Dataset(data.x, data.u, data.du * np.where(np.arange(len(data)) == 0, 50.0, 1.0)[:, None, None])
    config = TrainConfig(hidden=(8, 8), max_epochs=30, gradient_weights="capped")
    ens = train_ensemble([steep], 1.0, [5], config)
    plain = train_reference(steep, 1.0, 5, config)
    assert ens.final_loss[0] == pytest.approx(plain.final_loss[0], rel=1e-8)
    assert ens.final_loss[0] == pytest.approx(recomputed_loss(ens, 0, steep, 1.0, "capped"), rel=1e-10)


def test_weight_decay_zero_is_the_paper_protocol_to_the_bit(small_problem):
    """``weight_decay=0.0`` takes no penalty path at all: the same bits as the default config."""
    config = TrainConfig(hidden=(8, 8), max_epochs=40, polish="lbfgs", polish_steps=20)
    default = train_ensemble(small_problem, [0.0, 1.0, 0.5], [11, 12, 13], config)
    zero = train_ensemble(small_problem, [0.0, 1.0, 0.5], [11, 12, 13], replace(config, weight_decay=0.0))
    assert np.array_equal(default.final_loss, zero.final_loss)
    for net, net0 in zip(default.params, zero.params):
        assert all(np.array_equal(W, W0) and np.array_equal(b, b0) for (W, b), (W0, b0) in zip(net, net0))


@pytest.mark.parametrize("options", [dict(), dict(keep_best=True, restarts=2),
                                     dict(polish="lbfgs", polish_steps=30)])
def test_weight_decay_trains_as_the_plain_loop(small_problem, options):
    # set 1 has 25 samples: five full batches; set 2 has 12: a padded last batch (2 of 5 samples)
    for i in (1, 2):
        config = TrainConfig(hidden=(8, 8), max_epochs=30, weight_decay=0.05, **options)
        ens = train_ensemble([small_problem[i]], 1.0, [5], config)
        plain = train_reference(small_problem[i], 1.0, 5, config)
        assert ens.final_loss[0] == pytest.approx(recomputed_loss(ens, 0, small_problem[i], 1.0,
                                                                  weight_decay=0.05), rel=1e-10)
        if config.polish is None:  # the two polishes differ (torch's strong Wolfe search): Adam agrees
            assert ens.final_loss[0] == pytest.approx(plain.final_loss[0], rel=1e-8)
            for (W, b), (W1, b1) in zip(ens.params[0], plain.params[0]):
                np.testing.assert_allclose(W, W1, atol=1e-10)
                np.testing.assert_allclose(b, b1, atol=1e-10)
        else:
            assert plain.final_loss[0] == pytest.approx(recomputed_loss(plain, 0, small_problem[i], 1.0,
                                                                        weight_decay=0.05), rel=1e-10)


def test_a_large_weight_decay_shrinks_the_weights_and_not_the_biases(small_problem):
    config = TrainConfig(hidden=(8, 8), max_epochs=200)
    gammas, seeds = [0.0, 1.0, 0.5], [11, 12, 13]
    plain = train_ensemble(small_problem, gammas, seeds, config)
    decayed = train_ensemble(small_problem, gammas, seeds, replace(config, weight_decay=10.0))
    for net, net_d in zip(plain.params, decayed.params):
        # Σ‖W‖² from 9.0 / 9.6 / 10.5 to 0.56 / 2.9 / 0.33; Σ‖b‖² from 1.5 / 3.3 / 2.0 to 1.2 / 6.3 / 2.9
        norm, norm_d = (sum((W ** 2).sum() for W, _ in p) for p in (net, net_d))
        bias, bias_d = (sum((b ** 2).sum() for _, b in p) for p in (net, net_d))
        assert norm_d < 0.35 * norm and bias_d > 0.7 * bias
    # the penalty is part of the objective the polish minimizes
    polished = train_ensemble(small_problem, gammas, seeds, replace(config, weight_decay=10.0, polish="lbfgs",
                                                                     polish_steps=100))
    assert np.all(polished.final_loss <= decayed.final_loss)
