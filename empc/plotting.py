"""Pictures of polytopes, partitions, laws, samples and trajectories.

matplotlib is imported inside the functions; every function takes ``ax=None`` (a new figure's
axes when omitted) and returns the artists it drew, never calling ``plt.show()``.

Partitions of more than two states are drawn on a 2-D slice: ``fixed={index: value, ...}``
holds ``nx - 2`` states (0-based indices) at values, and :func:`plot_partition`,
:func:`plot_law` and :func:`plot_value` draw the exact sections of the regions in the plane of
the other two (:meth:`Partition.slice`), the law and value evaluated at the full states.
:func:`plot_partition` also draws a 3-state partition whole, as polytopes in 3-D.  Axes are
labelled as in the math, from 1: state index ``i`` is ``x_{i+1}``.
"""

import numpy as np

from ._validation import as_fixed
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


def _state_label(i):
    """``$x_{i+1}$`` for the 0-based state index ``i`` (braces only where TeX needs them)."""
    return f"$x_{i + 1}$" if i < 9 else f"$x_{{{i + 1}}}$"


def _label_axes(ax, free, fixed=None):
    """Name the free states on the axes, and the fixed ones in the title of a slice."""
    for set_label, i in zip((ax.set_xlabel, ax.set_ylabel, getattr(ax, "set_zlabel", None)), free):
        set_label(_state_label(i))
    if fixed:
        ax.set_title(", ".join(f"{_state_label(i)[:-1]} = {v:g}$" for i, v in sorted(fixed.items())))


def _plane(partition, fixed, what):
    """The slice to draw: None for a 2-state partition drawn whole, else its PartitionSlice."""
    if partition.nx < 2:
        raise DimensionError(f"{what}: the partition has {partition.nx} state; a picture needs two")
    if fixed is None:
        if partition.nx == 2:
            return None
        raise DimensionError(f"{what}: the partition has {partition.nx} states; pass fixed={{index: value, ...}} "
                             f"for {partition.nx - 2} of them (0-based) to draw the 2-D slice of the other two")
    index, value, _ = as_fixed(fixed, partition.nx, free=2)
    return partition.slice(dict(zip(index.tolist(), value.tolist())))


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


def plot_partition(partition, ax=None, *, color_by="region", labels=False, cmap="tab20", edgecolor="k",
                   fixed=None, alpha=None):
    """Draw the critical regions of a partition: whole in 2-D and 3-D, else on a 2-D slice.

    Parameters
    ----------
    partition : Partition
    ax : matplotlib.axes.Axes, optional
        A 3-D axes (``projection="3d"``) for a 3-state partition drawn without ``fixed``.
    color_by : {"region", "law", "active_set"}
        Regions with the same key share a color.
    labels : bool
        Write each region's index at a point inside it (its section's Chebyshev center on a
        slice).
    cmap : str
    edgecolor : color
    fixed : dict of int to float, optional
        ``nx - 2`` states (0-based indices) held at these values: the regions' exact sections
        in the plane of the other two are drawn.  Needed for ``nx ≥ 4``; for ``nx = 3``
        without it the regions are drawn as polytopes in 3-D.
    alpha : float, optional
        Opacity of the faces; by default opaque in 2-D and 0.3 in 3-D (so inner regions show).

    Returns
    -------
    list of matplotlib.patches.Polygon, or of mpl_toolkits.mplot3d.art3d.Poly3DCollection
        One per region drawn (the regions a slice cuts, in increasing index), and the text
        labels are in ``ax.texts``.

    Raises
    ------
    DimensionError
        If ``nx`` is not 2 or 3 and ``fixed`` is not given, or ``fixed`` does not leave
        exactly two states free.
    InvalidValueError
        If the slice misses the partition's domain, or ``fixed`` holds an index out of range
        or a value that is not finite.
    ArgumentError
        If ``fixed`` is not a dict of integer indices to real numbers, or ``ax`` is not a 3-D
        axes where one is needed.
    """
    import matplotlib

    if not isinstance(partition, Partition):
        raise ArgumentError(f"partition must be a Partition, got {type(partition).__name__}")
    keys = _region_colors(partition, color_by)
    colors = matplotlib.colormaps[cmap](np.linspace(0, 1, max(int(keys.max()) + 1, 2)) if len(keys) else [])
    if fixed is None and partition.nx == 3:
        return _plot_partition_3d(partition, ax, keys, colors, labels, edgecolor, 0.3 if alpha is None else alpha)
    plane = _plane(partition, fixed, "plot_partition")
    if plane is None:
        shown, polytopes, free = range(len(partition.regions)), [r.polytope for r in partition.regions], (0, 1)
        centers = [r.interior_point for r in partition.regions]
    else:
        shown, polytopes, free = plane.regions, plane.polytopes, plane.free
        centers = [P.chebyshev_ball()[0] for P in polytopes] if labels else []
    ax = _axes(ax)
    patches = _draw_polygons(ax, [P.vertices() for P in polytopes], [colors[keys[i]] for i in shown], edgecolor,
                             alpha)
    if labels:
        for i, c in zip(shown, centers):
            ax.text(*c, str(i), ha="center", va="center", fontsize=8)
    ax.autoscale_view()
    _label_axes(ax, free, None if plane is None else plane.fixed)
    return patches


def _draw_polygons(ax, vertex_lists, colors, edgecolor, alpha):
    from matplotlib.patches import Polygon

    patches = []
    for V, color in zip(vertex_lists, colors):
        patch = Polygon(V, closed=True, facecolor=color, edgecolor=edgecolor, linewidth=0.6, alpha=alpha)
        ax.add_patch(patch)
        patches.append(patch)
    return patches


def _faces(A, b, V):
    """The facets of a 3-D polytope as vertex loops: for each row of its minimal ``A x ≤ b``
    (unit normals) the vertices ``V`` on it, in angular order around their mean."""
    scale = max(1.0, float(np.abs(V).max()))
    faces = []
    for a, beta in zip(A, b):
        on = V[np.abs(V @ a - beta) <= 1e-7 * scale]
        if len(on) < 3:
            continue  # not a facet of these vertices (a row Qhull saw as a lower face)
        u, w = np.linalg.svd(a[None, :])[2][1:]  # an orthonormal basis of the facet's plane
        d = on - on.mean(axis=0)
        faces.append(on[np.argsort(np.arctan2(d @ w, d @ u))])
    return faces


def _plot_partition_3d(partition, ax, keys, colors, labels, edgecolor, alpha):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax = _axes(ax, projection="3d")
    if getattr(ax, "name", None) != "3d":
        raise ArgumentError("ax must be a 3-D axes (projection='3d') to draw a 3-state partition; "
                            "or pass fixed={index: value} to draw a 2-D slice")
    collections = []
    for i, (region, V, key) in enumerate(zip(partition.regions, partition._vertices, keys)):
        if V is None:  # too thin for the shared vertex pass: the polytope's own, from a fresh center
            V = region.polytope.vertices()
        coll = Poly3DCollection(_faces(region.polytope.A, region.polytope.b, V), facecolor=colors[key],
                                edgecolor=edgecolor, linewidth=0.3, alpha=alpha)
        # no autolim: matplotlib pads ragged faces with np.empty and scales to that padding
        # (3.11: NaN or huge limits now and then); the domain's box sets the limits below
        ax.add_collection3d(coll, autolim=False)
        collections.append(coll)
        if labels:
            ax.text(*region.interior_point, str(i), ha="center", va="center", fontsize=8)
    lo, hi = partition.domain.bounding_box()
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    _label_axes(ax, (0, 1, 2))
    return collections


def _grid_values(partition, fn, resolution, plane):
    """``fn`` on a grid over the domain's bounding box (in the plane's free states, at full states)."""
    lo, hi = (partition.domain if plane is None else plane.domain).bounding_box()
    g1, g2 = np.linspace(lo[0], hi[0], resolution), np.linspace(lo[1], hi[1], resolution)
    X1, X2 = np.meshgrid(g1, g2)
    Y = np.column_stack([X1.ravel(), X2.ravel()])
    Z = fn(Y if plane is None else plane.lift(Y)).reshape(X1.shape)
    return X1, X2, Z


def _surface_or_map(partition, fn, ax, kind, resolution, label, fixed, what):
    if kind not in ("surface", "heatmap"):
        raise InvalidValueError(f"kind must be 'surface' or 'heatmap', got {kind!r}")
    plane = _plane(partition, fixed, what)
    X1, X2, Z = _grid_values(partition, fn, resolution, plane)
    if kind == "surface":
        ax = _axes(ax, projection="3d")
        art = ax.plot_surface(X1, X2, np.ma.masked_invalid(Z), cmap="viridis", linewidth=0)
        ax.set_zlabel(label)
    else:
        ax = _axes(ax)
        art = ax.pcolormesh(X1, X2, np.ma.masked_invalid(Z), shading="auto", cmap="viridis")
        ax.figure.colorbar(art, ax=ax, label=label)
    _label_axes(ax, (0, 1) if plane is None else plane.free, None if plane is None else plane.fixed)
    return [art]


def plot_law(partition, ax=None, *, input_index=0, kind="heatmap", resolution=200, fixed=None):
    """The explicit law ``u*(x)`` (one input component) as a heat map or a 3-D surface.

    Parameters
    ----------
    partition : Partition
    ax : matplotlib.axes.Axes, optional
        A 3-D axes for ``kind="surface"``.
    input_index : int
    kind : {"heatmap", "surface"}
    resolution : int
        Grid points per axis over the feasible set's bounding box, or its slice's (NaN
        outside is blank).
    fixed : dict of int to float, optional
        ``nx - 2`` states (0-based indices) held at these values: the law over the 2-D slice
        of the domain in the other two states, evaluated at the full states.  Needed unless
        ``nx = 2``.

    Returns
    -------
    list
        The mesh or surface artist.

    Raises
    ------
    DimensionError, InvalidValueError, ArgumentError
        On a missing or bad ``fixed``, as for :func:`plot_partition`; InvalidValueError also
        on an unknown ``kind`` or ``input_index`` out of range.
    """
    if not 0 <= input_index < partition.nu:
        raise InvalidValueError(f"input_index must be in [0, {partition.nu}), got {input_index}")
    return _surface_or_map(partition, lambda X: partition.evaluate(X)[:, input_index], ax, kind, resolution,
                           f"$u^*_{input_index}$", fixed, "plot_law")


def plot_value(partition, ax=None, *, kind="surface", resolution=200, fixed=None):
    """The value function ``V*(x)`` (piecewise quadratic) as a 3-D surface or heat map.

    Parameters
    ----------
    partition : Partition
    ax : matplotlib.axes.Axes, optional
        A 3-D axes for ``kind="surface"``.
    kind : {"surface", "heatmap"}
    resolution : int
        Grid points per axis.
    fixed : dict of int to float, optional
        ``nx - 2`` states (0-based indices) held at these values: the value over the 2-D
        slice of the domain in the other two states, evaluated at the full states.  Needed
        unless ``nx = 2``.

    Returns
    -------
    list
        The surface or mesh artist.

    Raises
    ------
    DimensionError, InvalidValueError, ArgumentError
        On a missing or bad ``fixed``, as for :func:`plot_partition`; InvalidValueError also
        on an unknown ``kind``.
    """
    return _surface_or_map(partition, partition.value, ax, kind, resolution, "$V^*$", fixed, "plot_value")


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
