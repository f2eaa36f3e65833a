"""Exact linear regions of ReLU nets: both engines, grids, hand-built nets, worst-case error."""

import numpy as np
import pytest
import torch

import empc
from learn import mlp
from learn.models import init_parameters, set_parameters
from learn.regions import compare_with_partition, linear_regions


def random_net(seed, hidden, nx=2, nu=1):
    return set_parameters(mlp(nx, nu, hidden), init_parameters(nx, nu, hidden, np.random.default_rng(seed)))


@pytest.fixture(scope="module")
def c_inf(di_partition):
    mpc, _ = di_partition
    return empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)


@pytest.mark.parametrize("seed,hidden", [(0, (8, 8)), (1, (16, 16)), (2, (6, 5, 4)), (3, (12,))])
def test_engines_agree_and_tile_the_domain(seed, hidden, c_inf):
    net = random_net(seed, hidden)
    planar = linear_regions(net, c_inf, engine="planar")
    walk = linear_regions(net, c_inf, engine="traversal")
    assert len(planar) == len(walk) > 5
    assert {tuple(r.pattern) for r in planar.regions} == {tuple(r.pattern) for r in walk.regions}
    area = c_inf.volume()
    for regs in (planar, walk):
        assert abs(regs.volumes().sum() - area) <= 1e-9 * area
    by_pattern = {tuple(r.pattern): r for r in walk.regions}
    for r in planar.regions:
        s = by_pattern[tuple(r.pattern)]
        assert abs(r.volume - s.volume) <= 1e-9 * area
        np.testing.assert_allclose(r.W, s.W, atol=1e-12)
    assert planar.n_pieces() == walk.n_pieces()
    assert {tuple(p) for p in planar.adjacency} == {
        tuple(sorted((planar_index(planar, walk, i), planar_index(planar, walk, j)))) for i, j in walk.adjacency}


def planar_index(planar, walk, i):
    patterns = [tuple(r.pattern) for r in planar.regions]
    return patterns.index(tuple(walk.regions[i].pattern))


def test_grid_patterns_are_all_enumerated_and_maps_are_exact(c_inf):
    net = random_net(4, (16, 16))
    regs = linear_regions(net, c_inf)
    X = empc.grid(c_inf, 400)
    with torch.no_grad():
        layers = [m for m in net]
        h, bits = torch.tensor(X), []
        for m in layers:
            h = m(h)
            if isinstance(m, torch.nn.Linear) and m is not layers[-1]:
                bits.append((h > 0).numpy())
    seen = {tuple(p) for p in np.concatenate(bits, axis=1)}
    assert seen <= {tuple(r.pattern) for r in regs.regions}
    P = np.array([r.point for r in regs.regions])
    with torch.no_grad():
        out = net(torch.tensor(P)).numpy()
    ours = np.array([r.W @ r.point + r.c for r in regs.regions])
    np.testing.assert_allclose(ours, out, atol=1e-12)
    assert np.all(c_inf.contains(P, 0.0))
    idx = regs.locate(P)
    assert np.array_equal(idx, np.arange(len(regs)))


def hand_built_net(output_weights):
    """relu(x) + relu(y) + w·relu(x + y − 0.5): three lines, known arrangement."""
    net = mlp(2, 1, (3,))
    with torch.no_grad():
        net[0].weight.copy_(torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
        net[0].bias.copy_(torch.tensor([0.0, 0.0, -0.5]))
        net[2].weight.copy_(torch.tensor([output_weights]))
        net[2].bias.zero_()
    return net


@pytest.mark.parametrize("engine", ["planar", "traversal"])
def test_hand_built_net_has_the_known_regions_and_pieces(engine):
    box = empc.Polytope.from_box([-1, -1], [1, 1])
    # 3 lines, 3 crossings inside the box: 1 + 3 + 3 = 7 faces
    regs = linear_regions(hand_built_net([1.0, 1.0, 2.0]), box, engine=engine)
    assert len(regs) == 7 and regs.n_pieces() == 7
    # the third neuron's output weight 0: its line no longer bends the function
    regs = linear_regions(hand_built_net([1.0, 1.0, 0.0]), box, engine=engine)
    assert len(regs) == 7 and regs.n_pieces() == 4
    assert abs(regs.volumes().sum() - 4.0) <= 1e-12


def test_traversal_in_three_dimensions():
    box = empc.Polytope.from_box([-1, -1, -1], [1, 1, 1])
    net = random_net(5, (6, 6), nx=3)
    regs = linear_regions(net, box)
    assert regs.engine == "traversal"
    assert abs(regs.volumes().sum() - 8.0) <= 1e-9 * 8
    X = np.random.default_rng(0).uniform(-1, 1, (20000, 3))
    with torch.no_grad():
        h = torch.tensor(X)
        pats = []
        for m in net:
            h = m(h)
            if isinstance(m, torch.nn.Linear) and m is not net[-1]:
                pats.append((h > 0).numpy())
    assert {tuple(p) for p in np.concatenate(pats, axis=1)} <= {tuple(r.pattern) for r in regs.regions}


def test_worst_case_error_against_a_dense_sample(di_partition, c_inf):
    _, part = di_partition
    net = random_net(6, (8, 8))
    with torch.no_grad():
        net[-1].weight.mul_(0.3)
    regs = linear_regions(net, c_inf)
    cmp = compare_with_partition(regs, part)
    X = empc.grid(c_inf, 301)
    with torch.no_grad():
        err = np.abs(net(torch.tensor(X)).numpy() - part.evaluate(X))[:, 0]
    assert cmp.worst_case_error >= err.max() - 1e-12
    # Resolution: every point of C∞ is within 2√2 h of a grid point in C∞ (h = 10/300), and
    # the error is Lipschitz with constant max‖W‖ + max‖K‖.
    lip = max(np.linalg.norm(r.W) for r in regs.regions) + max(np.linalg.norm(r.K) for r in part.regions)
    assert cmp.worst_case_error - err.max() <= lip * 2 * np.sqrt(2) * 10 / 300
    assert cmp.worst_case_error - err.max() >= 0
    assert abs(cmp.volume - c_inf.volume()) <= 1e-6 * c_inf.volume()
    assert 0.0 <= cmp.gradient_match_share <= 1.0
    assert cmp.n_critical_regions == 9 and cmp.n_laws == 7


def test_an_affine_net_against_the_partition(di_partition, c_inf):
    _, part = di_partition
    unconstrained = max(part.regions, key=lambda r: r.polytope.volume())
    net = mlp(2, 1, ())
    with torch.no_grad():
        net[0].weight.copy_(torch.tensor(unconstrained.K))
        net[0].bias.copy_(torch.tensor(unconstrained.k))
    cmp = compare_with_partition(linear_regions(net, c_inf), part)
    share = sum(r.polytope.volume() for r in part.regions if np.allclose(r.K, unconstrained.K)) / c_inf.volume()
    assert cmp.gradient_match_share == pytest.approx(share, rel=1e-9)
    V = np.vstack([r.polytope.vertices() for r in part.regions])
    expected = np.abs(V @ unconstrained.K.T + unconstrained.k - part.evaluate(V, tol=1e-7)).max()
    assert cmp.worst_case_error == pytest.approx(expected, abs=1e-9)
    assert cmp.n_regions == 1 and cmp.n_pieces == 1


def test_bad_arguments(c_inf):
    net = random_net(0, (4,))
    with pytest.raises(empc.InvalidValueError, match="engine"):
        linear_regions(net, c_inf, engine="grid")
    with pytest.raises(empc.DimensionError, match="domain"):
        linear_regions(net, empc.Polytope.from_box([0, 0, 0], [1, 1, 1]))
    with pytest.raises(empc.DimensionError, match="planar"):
        linear_regions(random_net(0, (4,), nx=3), empc.Polytope.from_box([0, 0, 0], [1, 1, 1]), engine="planar")
    with pytest.raises(empc.ArgumentError, match="alternate"):
        linear_regions(torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.ReLU()), c_inf)


def test_a_merged_partition_compares_as_the_original_and_a_clipped_one_is_refused(di_partition, c_inf):
    _, part = di_partition
    regs = linear_regions(random_net(6, (8, 8)), c_inf)
    original = compare_with_partition(regs, part)
    merged = compare_with_partition(regs, part.merged())
    assert merged.worst_case_error == pytest.approx(original.worst_case_error, rel=1e-9)
    with pytest.raises(empc.InvalidValueError, match="before clipped"):
        compare_with_partition(regs, part.clipped())


def _exact_error_check(part, hidden, seed, n_samples=20_000):
    """The exact worst case against 20,000 uniform states of the partition's feasible set."""
    D = part.feasible_set
    net = random_net(seed, hidden, nx=part.nx)
    with torch.no_grad():
        net[-1].weight.mul_(0.3)
    regs = linear_regions(net, D)
    assert regs.engine == "traversal"
    assert abs(regs.volumes().sum() - D.volume()) <= 1e-9 * D.volume()
    cmp = compare_with_partition(regs, part)
    assert abs(cmp.volume - D.volume()) <= 1e-9 * D.volume()
    X = empc.uniform_rejection(D, n_samples, rng=np.random.default_rng(seed))
    with torch.no_grad():
        err = np.linalg.norm(net(torch.tensor(X)).numpy() - part.evaluate(X), axis=1)
        at = np.linalg.norm(net(torch.tensor(cmp.worst_case_point[None])).numpy()
                            - part.evaluate(cmp.worst_case_point[None], tol=1e-7), axis=1)[0]
    assert D.contains(cmp.worst_case_point, 1e-9)
    assert cmp.worst_case_error >= err.max()
    assert abs(at - cmp.worst_case_error) <= 1e-9
    return cmp


def test_exact_worst_case_error_in_three_states():
    mpc = empc.examples.triple_integrator(N=3)
    part = empc.solve_explicit(mpc.mpqp)
    cmp = _exact_error_check(part, (6, 6), 0)
    assert cmp.n_regions > 50 and cmp.n_cells > cmp.n_regions and cmp.n_critical_regions == len(part.regions)


@pytest.mark.slow
def test_exact_worst_case_error_in_four_states():
    mpc = empc.examples.coupled_masses(N=5)
    part = empc.solve_explicit(mpc.mpqp)
    cmp = _exact_error_check(part, (4, 4), 1)
    assert cmp.n_regions > 10 and cmp.n_cells > len(part.regions)


def test_public_vertices_and_hull_volume_of_a_cut_cube():
    from empc.geometry import hull_volume, vertices

    cube = empc.Polytope.from_box([0, 0, 0], [1, 1, 1])
    A, b = np.vstack([cube.A, [[1.0, 1.0, 1.0]]]), np.concatenate([cube.b, [1.0]])  # the corner simplex
    V = vertices(A, b)
    assert len(V) == 4 and hull_volume(V) == pytest.approx(1 / 6, rel=1e-12)
    W = vertices(A, b, interior=[0.1, 0.1, 0.1])
    np.testing.assert_allclose(W[np.lexsort(np.round(W, 9).T)], V[np.lexsort(np.round(V, 9).T)], atol=1e-12)
    with pytest.raises(empc.InvalidValueError, match="lower-dimensional"):
        hull_volume(V[:3])
    with pytest.raises(empc.DimensionError, match="interior"):
        vertices(A, b, interior=[0.1, 0.1])


def test_compare_with_partition_of_a_one_state_law():
    # a cell of a 1-state net is an interval: its length, where the 3-D path's hull refused it
    mpc = empc.LinearMPC(A=[[1.2]], B=[[1.0]], Q=[[1.0]], R=[[1.0]], N=3, X=empc.Polytope.from_box([-5], [5]),
                         U=empc.Polytope.from_box([-1], [1]))
    part = empc.solve_explicit(mpc.mpqp)
    torch.manual_seed(1)
    net = mlp(1, 1, (4, 4))
    cmp = compare_with_partition(linear_regions(net, part.domain), part)
    X = np.linspace(*part.domain.bounding_box(), 20_001).reshape(-1, 1)
    with torch.no_grad():
        y = net(torch.tensor(X)).numpy()
        at = net(torch.tensor(cmp.worst_case_point[None])).numpy()
    # the exact worst case bounds the sampled one and is attained at its point
    assert np.abs(y - part.evaluate(X)).max() <= cmp.worst_case_error + 1e-9
    assert np.abs(at - part.evaluate(cmp.worst_case_point[None])).max() == pytest.approx(cmp.worst_case_error,
                                                                                         abs=1e-9)


def test_a_traversal_past_max_regions_raises_a_typed_error():
    torch.manual_seed(0)
    net = mlp(3, 1, (8, 8))
    box = empc.Polytope.from_box([-1, -1, -1], [1, 1, 1])
    with pytest.raises(empc.RegionLimitError, match="max_regions = 5") as info:
        linear_regions(net, box, max_regions=5)
    assert info.value.limit == 5
    assert len(linear_regions(net, box).regions) > 5
