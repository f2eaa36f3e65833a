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


# ---------------------------------------------------------------- slices and 3-D (issue 15, item 5)
SLICES = [("triple_integrator_N5", {2: 0.5}), ("triple_integrator_N5", {0: -1.0}),
          ("coupled_masses_N3", {2: 0.5, 3: -0.5}), ("coupled_masses_N3", {0: 0.3, 1: -0.2})]


@pytest.mark.parametrize("name, fixed", SLICES, ids=lambda v: str(v))
def test_slice_areas_match_the_domain_slice_and_a_grid(example, name, fixed):
    _, part = example(name)
    cut = part.slice(fixed)
    areas = np.array([P.volume() for P in cut.polytopes])
    domain_area = cut.domain.volume()
    assert len(cut.regions) > 1 and np.all(areas > 0)
    assert areas.sum() == pytest.approx(domain_area, rel=1e-9)
    # cell centres of a fine grid over the slice's box, located at the full states
    n = 300
    lo, hi = cut.domain.bounding_box()
    g = [lo[j] + (np.arange(n) + 0.5) * (hi[j] - lo[j]) / n for j in range(2)]
    Y = np.column_stack([a.ravel() for a in np.meshgrid(*g)])
    X = cut.lift(Y)
    assert np.array_equal(X[:, list(cut.free)], Y) and np.all(X[:, list(fixed)] == list(fixed.values()))
    idx = part.locate(X)
    cell = np.prod(hi - lo) / n**2
    assert set(idx[idx >= 0]) <= set(cut.regions.tolist())
    shares = np.array([np.count_nonzero(idx == i) for i in cut.regions]) * cell
    # a grid's share differs from the area by at most the cells along the boundary
    assert np.abs(shares - areas).max() <= 0.01 * domain_area
    assert shares.sum() == pytest.approx(domain_area, rel=0.01)


def test_slice_plots_draw_the_sections_and_name_the_free_states(example):
    _, part = example("coupled_masses_N3")
    fixed = {0: 0.3, 2: 0.5}
    cut = part.slice(fixed)
    fig, ax = plt.subplots()
    patches = plotting.plot_partition(part, ax, fixed=fixed, labels=True, color_by="law")
    assert len(patches) == len(cut.regions) == len(ax.texts)
    assert [t.get_text() for t in ax.texts] == [str(i) for i in cut.regions]
    for patch, P in zip(patches, cut.polytopes):
        assert np.allclose(patch.get_xy()[:-1], P.vertices())
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$x_2$", "$x_4$")
    assert "x_1" in ax.get_title() and "x_3" in ax.get_title()
    fig, ax = plt.subplots()
    (mesh,) = plotting.plot_law(part, ax, fixed=fixed, resolution=20)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$x_2$", "$x_4$")
    lo, hi = cut.domain.bounding_box()
    g = [np.linspace(lo[j], hi[j], 20) for j in range(2)]
    u = part.evaluate(cut.lift(np.column_stack([a.ravel() for a in np.meshgrid(*g)])))[:, 0]
    drawn = mesh.get_array()
    assert np.array_equal(drawn.mask.ravel(), np.isnan(u)) and np.allclose(drawn.compressed(), u[~np.isnan(u)])
    assert len(plotting.plot_value(part, fixed=fixed, resolution=15)) == 1


def test_slice_outside_the_domain_raises(example):
    _, part = example("triple_integrator_N5")
    for call in (lambda: part.slice({2: 4.5}), lambda: plotting.plot_partition(part, fixed={2: 4.5}),
                 lambda: plotting.plot_law(part, fixed={0: -4.5}), lambda: plotting.plot_value(part, fixed={1: 9.0})):
        with pytest.raises(empc.InvalidValueError, match="misses the partition's domain"):
            call()


@pytest.mark.parametrize("fixed, error", [
    ([(2, 0.5)], empc.ArgumentError),          # not a dict
    ({2.0: 0.5}, empc.ArgumentError),          # a float index
    ({True: 0.5}, empc.ArgumentError),         # a bool index
    ({2: "0.5"}, empc.ArgumentError),          # text for a value
    ({3: 0.5}, empc.InvalidValueError),        # out of range
    ({-1: 0.5}, empc.InvalidValueError),       # negative
    ({2: np.nan}, empc.InvalidValueError),
    ({2: np.inf}, empc.InvalidValueError),
    ({1: 0.0, 2: 0.0}, empc.DimensionError),   # leaves one state free
    ({}, empc.DimensionError),                 # leaves three
], ids=repr)
def test_bad_fixed_raises_a_typed_error_naming_it(example, fixed, error):
    _, part = example("triple_integrator_N5")
    for fn in (plotting.plot_partition, plotting.plot_law, plotting.plot_value):
        with pytest.raises(error, match="fixed"):
            fn(part, fixed=fixed)


def test_the_number_of_states_decides_what_needs_fixed(example, di_partition):
    box = empc.Polytope.from_box([-1.0], [1.0])
    one = empc.solve_explicit(empc.LinearMPC(np.array([[0.9]]), np.array([[1.0]]), np.eye(1), np.eye(1), N=2,
                                             X=box, U=box).mpqp)
    with pytest.raises(empc.DimensionError, match="1 state; a picture needs two"):
        plotting.plot_partition(one)
    _, two = di_partition
    assert len(plotting.plot_partition(two, fixed={})) == len(two.regions)  # nothing to fix: the whole plane
    _, part = example("coupled_masses_N3")
    for fn in (plotting.plot_partition, plotting.plot_law, plotting.plot_value):
        with pytest.raises(empc.DimensionError, match="pass fixed"):
            fn(part)
    _, part3 = example("triple_integrator_N5")
    for fn in (plotting.plot_law, plotting.plot_value):  # no 3-D picture of a law over 3 states
        with pytest.raises(empc.DimensionError, match="pass fixed"):
            fn(part3)


def test_partition_3d_limits_are_the_domains_box_whatever_unused_memory_holds(example, monkeypatch):
    # matplotlib 3.11 pads a Poly3DCollection's ragged faces with np.empty and autoscaled to
    # that padding: now and then NaN limits ("Axis limits cannot be NaN or Inf", notebook 06);
    # here the padding is the largest float every time
    from mpl_toolkits.mplot3d import art3d

    _, part = example("triple_integrator_N5")
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    real_empty = np.empty

    def nan_empty(*args, **kwargs):
        out = real_empty(*args, **kwargs)
        if np.issubdtype(out.dtype, np.floating):
            out.fill(np.finfo(out.dtype).max)
        return out

    monkeypatch.setattr(art3d.np, "empty", nan_empty)
    plotting.plot_partition(part, ax)
    monkeypatch.undo()
    lb, ub = part.domain.bounding_box()
    for get, lo, hi in zip((ax.get_xlim, ax.get_ylim, ax.get_zlim), lb, ub):
        assert get() == pytest.approx((lo, hi))


def test_partition_3d_is_one_closed_polytope_per_region(example):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    _, part = example("triple_integrator_N5")
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    colls = plotting.plot_partition(part, ax, color_by="law", cmap="viridis")  # tab20 has 20 colors
    assert len(colls) == len(part.regions) == len(ax.collections)
    assert all(isinstance(c, Poly3DCollection) for c in colls)
    assert len({tuple(c.get_facecolor()[0]) for c in colls}) == part.n_laws
    # the faces are planar loops that close each region: the pyramids from its interior point
    # over them add up to its volume
    for r in part.regions[::10]:
        faces = plotting._faces(r.polytope.A, r.polytope.b, r.polytope.vertices())
        vol = 0.0
        for F in faces:
            area = 0.5 * np.sum(np.cross(F - F[0], np.roll(F, -1, axis=0) - F[0]), axis=0)  # vector area
            assert np.allclose((F - F[0]) @ area, 0.0, atol=1e-9)
            vol += abs((F[0] - r.interior_point) @ area) / 3
        assert vol == pytest.approx(r.polytope.volume(), rel=1e-9)
    with pytest.raises(empc.ArgumentError, match="3-D axes"):
        plotting.plot_partition(part, plt.subplots()[1])
