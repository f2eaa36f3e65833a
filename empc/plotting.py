"""Pictures of polytopes, partitions, laws, samples and trajectories (2-D states).

matplotlib is imported inside the functions; every function takes ``ax=None`` (a new figure's
axes when omitted) and returns the artists it drew, never calling ``plt.show()``.
"""

import numpy as np

from .exceptions import ArgumentError, DimensionError, InvalidValueError
from .partition import Partition
from .polytope import as_polytope

__all__ = ["plot_polytope", "plot_partition", "plot_law", "plot_value", "plot_samples", "plot_trajectories"]

#: What :func:`plot_partition` can color regions by.
COLOR_BY = ("region", "law", "active_set")


def _axes(ax, projection=None):
    if ax is None:
        import matplotlib.pyplot as plt

        fig = plt.figure()
        ax = fig.add_subplot(projection=projection)
    return ax


def _check_2d(dim, what):
    if dim != 2:
        raise DimensionError(f"{what} must be 2-D to be plotted, got dimension {dim}")


def plot_polytope(P, ax=None, **style):
    """Draw a bounded 2-D polytope as a filled polygon.

    Parameters
    ----------
    P : Polytope
    ax : matplotlib.axes.Axes, optional
    **style
        Passed to :class:`matplotlib.patches.Polygon` (defaults: translucent fill, black edge).

    Returns
    -------
    matplotlib.patches.Polygon
    """
    from matplotlib.patches import Polygon

    _check_2d(as_polytope(P, "P").dim, "P")
    ax = _axes(ax)
    patch = Polygon(P.vertices(), closed=True, **{"alpha": 0.4, "edgecolor": "k", "linewidth": 0.8, **style})
    ax.add_patch(patch)
    ax.autoscale_view()
    return patch


def _region_colors(partition, color_by):
    if color_by == "region":
        keys = np.arange(len(partition.regions))
    elif color_by == "law":
        keys = partition.law_ids
    elif color_by == "active_set":
        sets = [tuple(r.active_set) for r in partition.regions]
        keys = np.array([sorted(set(sets)).index(s) for s in sets])
    else:
        raise InvalidValueError(f"color_by must be one of {COLOR_BY}, got {color_by!r}")
    return keys


def plot_partition(partition, ax=None, *, color_by="region", labels=False, cmap="tab20", edgecolor="k"):
    """Draw the critical regions of a 2-D partition.

    Parameters
    ----------
    partition : Partition
    ax : matplotlib.axes.Axes, optional
    color_by : {"region", "law", "active_set"}
        Regions with the same key share a color.
    labels : bool
        Write each region's index at its interior point.
    cmap : str
    edgecolor : color

    Returns
    -------
    list of matplotlib.patches.Polygon
        One patch per region (and the text labels are in ``ax.texts``).
    """
    import matplotlib
    from matplotlib.patches import Polygon

    if not isinstance(partition, Partition):
        raise ArgumentError(f"partition must be a Partition, got {type(partition).__name__}")
    _check_2d(partition.nx, "the partition's states")
    keys = _region_colors(partition, color_by)
    colors = matplotlib.colormaps[cmap](np.linspace(0, 1, max(int(keys.max()) + 1, 2)) if len(keys) else [])
    ax = _axes(ax)
    patches = []
    for i, (region, key) in enumerate(zip(partition.regions, keys)):
        patch = Polygon(region.polytope.vertices(), closed=True, facecolor=colors[key], edgecolor=edgecolor,
                        linewidth=0.6)
        ax.add_patch(patch)
        patches.append(patch)
        if labels:
            ax.text(*region.interior_point, str(i), ha="center", va="center", fontsize=8)
    ax.autoscale_view()
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    return patches


def _grid_values(partition, fn, resolution):
    lo, hi = partition.domain.bounding_box()
    g1, g2 = np.linspace(lo[0], hi[0], resolution), np.linspace(lo[1], hi[1], resolution)
    X1, X2 = np.meshgrid(g1, g2)
    Z = fn(np.column_stack([X1.ravel(), X2.ravel()])).reshape(X1.shape)
    return X1, X2, Z


def _surface_or_map(partition, fn, ax, kind, resolution, label):
    _check_2d(partition.nx, "the partition's states")
    X1, X2, Z = _grid_values(partition, fn, resolution)
    if kind == "surface":
        ax = _axes(ax, projection="3d")
        art = ax.plot_surface(X1, X2, np.ma.masked_invalid(Z), cmap="viridis", linewidth=0)
        ax.set_zlabel(label)
    elif kind == "heatmap":
        ax = _axes(ax)
        art = ax.pcolormesh(X1, X2, np.ma.masked_invalid(Z), shading="auto", cmap="viridis")
        ax.figure.colorbar(art, ax=ax, label=label)
    else:
        raise InvalidValueError(f"kind must be 'surface' or 'heatmap', got {kind!r}")
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    return [art]


def plot_law(partition, ax=None, *, input_index=0, kind="heatmap", resolution=200):
    """The explicit law ``u*(x)`` (one input component) as a heat map or a 3-D surface.

    Parameters
    ----------
    partition : Partition
    ax : matplotlib.axes.Axes, optional
        A 3-D axes for ``kind="surface"``.
    input_index : int
    kind : {"heatmap", "surface"}
    resolution : int
        Grid points per axis over the feasible set's bounding box (NaN outside is blank).

    Returns
    -------
    list
        The mesh or surface artist.
    """
    if not 0 <= input_index < partition.nu:
        raise InvalidValueError(f"input_index must be in [0, {partition.nu}), got {input_index}")
    return _surface_or_map(partition, lambda X: partition.evaluate(X)[:, input_index], ax, kind, resolution,
                           f"$u^*_{input_index}$")


def plot_value(partition, ax=None, *, kind="surface", resolution=200):
    """The value function ``V*(x)`` (piecewise quadratic) as a 3-D surface or heat map.

    Parameters
    ----------
    partition : Partition
    ax : matplotlib.axes.Axes, optional
        A 3-D axes for ``kind="surface"``.
    kind : {"surface", "heatmap"}
    resolution : int
        Grid points per axis.

    Returns
    -------
    list
        The surface or mesh artist.
    """
    return _surface_or_map(partition, partition.value, ax, kind, resolution, "$V^*$")


def plot_samples(points, ax=None, *, over=None, **style):
    """Scatter 2-D samples, optionally over the polytope they were drawn from.

    Parameters
    ----------
    points : array_like, shape (N, 2)
    ax : matplotlib.axes.Axes, optional
    over : Polytope, optional
        Drawn first, as a light outline.
    **style
        Passed to ``ax.scatter``.

    Returns
    -------
    list
        ``[PathCollection]``, preceded by the polytope's patch when ``over`` is given.
    """
    X = np.asarray(points, dtype=float)
    if X.ndim != 2:
        raise DimensionError(f"points must have shape (N, 2), got {X.shape}")
    _check_2d(X.shape[1], "points")
    ax = _axes(ax)
    artists = [] if over is None else [plot_polytope(over, ax, facecolor="none", alpha=1.0)]
    artists.append(ax.scatter(X[:, 0], X[:, 1], **{"s": 4, "alpha": 0.6, **style}))
    return artists


def plot_trajectories(states, ax=None, *, partition=None, **style):
    """Closed-loop state trajectories, optionally over a partition.

    Parameters
    ----------
    states : array_like, shape (T, steps + 1, 2)
        E.g. ``Trajectories.states``.
    ax : matplotlib.axes.Axes, optional
    partition : Partition, optional
        Drawn underneath, colored by law.
    **style
        Passed to ``ax.plot``.

    Returns
    -------
    list of matplotlib.lines.Line2D
        One per trajectory.
    """
    S = np.asarray(states, dtype=float)
    if S.ndim != 3:
        raise DimensionError(f"states must have shape (T, steps + 1, 2), got {S.shape}")
    _check_2d(S.shape[2], "states")
    ax = _axes(ax)
    if partition is not None:
        plot_partition(partition, ax, color_by="law")
    lines = []
    for traj in S:
        (line,) = ax.plot(traj[:, 0], traj[:, 1], **{"marker": ".", "linewidth": 1.0, **style})
        lines.append(line)
    return lines
