"""Plot functions run headless and return one artist per drawn item."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import empc  # noqa: E402
from empc import plotting  # noqa: E402
from empc.simulate import simulate  # noqa: E402
from learn import linear_regions, mlp  # noqa: E402
from learn.plotting import (  # noqa: E402
    plot_cost_per_trajectory,
    plot_net_regions,
    plot_nmse_vs_gamma,
    plot_nmse_vs_samples,
)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.mark.parametrize("color_by", ["region", "law", "active_set"])
def test_partition_has_one_patch_per_region(di_partition, color_by):
    _, part = di_partition
    fig, ax = plt.subplots()
    patches = plotting.plot_partition(part, ax, color_by=color_by, labels=True)
    assert len(patches) == len(part.regions) == len(ax.patches)
    assert len(ax.texts) == len(part.regions)
    colors = {tuple(p.get_facecolor()) for p in patches}
    expected = {"region": len(part.regions), "law": part.n_laws,
                "active_set": len({r.active_set for r in part.regions})}[color_by]
    assert len(colors) == expected


def test_other_plots(di_partition):
    mpc, part = di_partition
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    assert len(plotting.plot_law(part, resolution=50)) == 1
    assert len(plotting.plot_law(part, kind="surface", resolution=30)) == 1
    assert len(plotting.plot_value(part, resolution=30)) == 1
    patch = plotting.plot_polytope(C)
    assert len(patch.get_xy()) == len(C.vertices()) + 1      # closed polygon repeats the first vertex
    S = empc.hit_and_run(C, 300, rng=np.random.default_rng(0))
    arts = plotting.plot_samples(S, over=C)
    assert len(arts) == 2 and len(arts[1].get_offsets()) == 300
    traj = simulate(mpc.A, mpc.B, part.evaluate, S[:7], 3)
    fig, ax = plt.subplots()
    lines = plotting.plot_trajectories(traj.states, ax, partition=part)
    assert len(lines) == 7 and len(ax.patches) == len(part.regions)


def test_net_regions_plot(di_partition):
    mpc, part = di_partition
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    regs = linear_regions(mlp(2, 1, (6, 6)), C)
    fig, ax = plt.subplots()
    patches = plot_net_regions(regs, ax, partition=part)
    assert len(patches) == len(regs) and len(ax.patches) == len(regs) + len(part.regions)


def test_experiment_figures():
    results = {"nmse_db": {"25": {"0": {"mean": -3.0}, "1": {"mean": -9.0}}, "100": {"0": {"mean": -5.0},
                                                                                   "1": {"mean": -30.0}}},
               "cost": {"S25_gamma1": {"per_trajectory": [1.0, 2.0, 3.0]}, "mpc": {"per_trajectory": [1.0, 1.5, 2]}}}
    assert len(plot_nmse_vs_gamma(results)) == 2
    assert len(plot_cost_per_trajectory(results)) == 2


def test_nmse_vs_samples_has_one_line_per_gamma_in_size_order():
    cell = {"std": 1.0}
    results = {"nmse_db": {"1000": {"0": {**cell, "mean": -20.0}, "1": {**cell, "mean": -30.0}},
                           "25": {"0": {**cell, "mean": -3.0}, "1": {**cell, "mean": -9.0}}}}
    lines = plot_nmse_vs_samples(results)
    assert [line.get_label() for line in lines] == ["γ = 0", "γ = 1"]
    np.testing.assert_array_equal(lines[1].get_xdata(), [25, 1000])
    np.testing.assert_array_equal(lines[1].get_ydata(), [-9.0, -30.0])


def test_bad_input(di_partition):
    _, part = di_partition
    with pytest.raises(empc.InvalidValueError, match="color_by"):
        plotting.plot_partition(part, color_by="nothing")
    with pytest.raises(empc.DimensionError, match="2-D"):
        plotting.plot_polytope(empc.Polytope.from_box([0, 0, 0], [1, 1, 1]))
    with pytest.raises(empc.InvalidValueError, match="kind"):
        plotting.plot_law(part, kind="contour")
