"""Figures of the paper's experiment (matplotlib is imported inside each function)."""

import numpy as np

__all__ = ["plot_nmse_vs_gamma", "plot_nmse_vs_samples", "plot_cost_per_trajectory", "plot_net_regions"]


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def plot_nmse_vs_gamma(results, ax=None):
    """The paper's Figure 2: test NMSE (dB, averaged over the nets) against γ, one line per set.

    γ = 0 is drawn on a symmetric-log axis so it sits left of the positive values.

    Parameters
    ----------
    results : dict
        As returned by :func:`learn.experiments.run_experiment`.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    list of matplotlib.lines.Line2D
        One per set size.
    """
    ax = _axes(ax)
    lines = []
    for size, row in results["nmse_db"].items():
        gammas = sorted(row, key=float)
        g = np.array([float(k) for k in gammas])
        mean = np.array([row[k]["mean"] for k in gammas])
        (line,) = ax.plot(g, mean, marker="o", label=f"S{size}")
        lines.append(line)
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlabel("γ")
    ax.set_ylabel("test NMSE [dB]")
    ax.legend()
    return lines


def plot_nmse_vs_samples(results, ax=None):
    """Test NMSE (dB, averaged over the nets) against the training-set size, one line per γ.

    The band spans ± one standard deviation of the per-net NMSE in dB.

    Parameters
    ----------
    results : dict
        As returned by :func:`learn.experiments.run_experiment`.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    list of matplotlib.lines.Line2D
        One per γ.
    """
    ax = _axes(ax)
    sizes = sorted(results["nmse_db"], key=int)
    n = np.array([int(s) for s in sizes])
    lines = []
    for g in sorted(results["nmse_db"][sizes[0]], key=float):
        mean = np.array([results["nmse_db"][s][g]["mean"] for s in sizes])
        std = np.array([results["nmse_db"][s][g]["std"] for s in sizes])
        (line,) = ax.plot(n, mean, marker="o", label=f"γ = {g}")
        ax.fill_between(n, mean - std, mean + std, color=line.get_color(), alpha=0.15)
        lines.append(line)
    ax.set_xscale("log")
    ax.set_xlabel("training samples")
    ax.set_ylabel("test NMSE [dB]")
    ax.legend()
    return lines


def plot_cost_per_trajectory(results, ax=None):
    """The paper's Figure 3: J per test trajectory (averaged over the nets) for each setting.

    Parameters
    ----------
    results : dict
        As returned by :func:`learn.experiments.run_experiment`.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    list of matplotlib.lines.Line2D
        One per setting in ``results["cost"]`` (the exact MPC included).
    """
    ax = _axes(ax)
    lines = []
    for label, entry in results["cost"].items():
        J = np.asarray(entry["per_trajectory"])
        (line,) = ax.plot(np.arange(len(J)), J, marker=".", linewidth=0.8,
                          label=f"{label} (mean {np.nanmean(J):.3g})")
        lines.append(line)
    ax.set_xlabel("test trajectory")
    ax.set_ylabel("J")
    ax.legend()
    return lines


def plot_net_regions(net_regions, ax=None, *, partition=None, cmap="tab20", tol=1e-9):
    """A 2-D net's activation regions, colored by affine piece, with the true partition on top.

    Parameters
    ----------
    net_regions : learn.NetRegions
        From :func:`learn.linear_regions` on a 2-D domain.
    ax : matplotlib.axes.Axes, optional
    partition : empc.Partition, optional
        Its critical regions are outlined in black over the net's regions.
    cmap : str
    tol : float
        Passed to :meth:`NetRegions.pieces`.

    Returns
    -------
    list of matplotlib.patches.Polygon
        One per activation region (the partition's outlines follow in ``ax.patches``).
    """
    import matplotlib
    from matplotlib.patches import Polygon

    from empc.exceptions import DimensionError

    if net_regions.domain.dim != 2:
        raise DimensionError("only 2-D regions can be plotted")
    ax = _axes(ax)
    piece = net_regions.pieces(tol)
    colors = matplotlib.colormaps[cmap](np.linspace(0, 1, 20))
    patches = []
    for r, p in zip(net_regions.regions, piece):
        patch = Polygon(r.vertices, closed=True, facecolor=colors[p % 20], edgecolor="white", linewidth=0.3)
        ax.add_patch(patch)
        patches.append(patch)
    if partition is not None:
        for region in partition.regions:
            ax.add_patch(Polygon(region.polytope.vertices(), closed=True, facecolor="none", edgecolor="k",
                                 linewidth=1.2))
    ax.autoscale_view()
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    return patches
