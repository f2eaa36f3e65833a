"""ReLU multilayer perceptrons and their exact input Jacobians (torch)."""

import numpy as np
import torch
from torch import nn

from empc.validation import as_count
from empc.exceptions import ArgumentError, DimensionError, InvalidValueError

__all__ = ["DEFAULT_HIDDEN", "mlp", "relu_layers", "check_finite", "input_jacobian", "init_parameters",
           "set_parameters"]

#: Default hidden widths.  The paper does not state its architecture; the authors' earlier
#: code used two hidden layers of 8 units.  We use two layers of 16: in our runs it reached
#: a lower test NMSE than 8-8 at every set size, while 32-32 was no better and twice as slow
#: (benchmarks/RESULTS.md).
DEFAULT_HIDDEN = (16, 16)


def _widths(nx, nu, hidden):
    """``(nx, *hidden, nu)`` as positive ints; ``int()`` would read ``2.7`` as 2, so it is refused."""
    try:
        hidden = tuple(hidden)
    except TypeError as exc:
        raise ArgumentError(f"hidden must be a sequence of layer widths, got {hidden!r}") from exc
    return (as_count(nx, "nx", minimum=1), *(as_count(h, "hidden", minimum=1) for h in hidden),
            as_count(nu, "nu", minimum=1))


def mlp(nx, nu, hidden=DEFAULT_HIDDEN, *, dtype=torch.float64):
    """A ReLU network ``Linear → ReLU → … → Linear`` as a :class:`torch.nn.Sequential`.

    Parameters
    ----------
    nx, nu : int
        Input (state) and output (input) dimensions.
    hidden : sequence of int
        Widths of the hidden layers (may be empty: an affine map).
    dtype : torch.dtype

    Returns
    -------
    torch.nn.Sequential
        With torch's default initialization; :func:`set_parameters` loads given weights.

    Raises
    ------
    ArgumentError
        If a width is not an integer (``2.7`` is not read as 2).
    InvalidValueError
        If a width is below 1.
    """
    widths = _widths(nx, nu, hidden)
    layers = []
    for i, (n_in, n_out) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(n_in, n_out, dtype=dtype))
        if i < len(widths) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def relu_layers(net):
    """The affine layers of a ``Linear``/``ReLU`` alternation, validated.

    Parameters
    ----------
    net : torch.nn.Sequential
        ``Linear, ReLU, Linear, ReLU, …, Linear`` (a ReLU after the last layer is rejected:
        the output of a controller net is not clipped at zero).

    Returns
    -------
    list of torch.nn.Linear

    Raises
    ------
    ArgumentError
        If the net is not such an alternation.
    DimensionError
        If the widths do not chain.
    """
    if not isinstance(net, nn.Sequential):
        raise ArgumentError(f"net must be a torch.nn.Sequential, got {type(net).__name__}")
    mods = list(net)
    ok = len(mods) % 2 == 1 and all(isinstance(m, nn.Linear) for m in mods[::2]) \
        and all(isinstance(m, nn.ReLU) for m in mods[1::2])
    if not ok:
        raise ArgumentError("net must alternate Linear and ReLU layers, starting and ending with Linear")
    linears = mods[::2]
    for a, b in zip(linears[:-1], linears[1:]):
        if a.out_features != b.in_features:
            raise DimensionError(f"layer widths do not chain: {a.out_features} → {b.in_features}")
    return linears


def check_finite(net, name="net"):
    """Check that every weight and bias of a ReLU net is finite.

    Parameters
    ----------
    net : torch.nn.Sequential
        See :func:`relu_layers`.
    name : str
        How the net is called in the error message.

    Raises
    ------
    InvalidValueError
        Naming the first layer (0-based, among the ``Linear`` ones) with NaN or inf.
    """
    for i, lin in enumerate(relu_layers(net)):
        for part in ("weight", "bias"):
            if not bool(torch.isfinite(getattr(lin, part)).all()):
                raise InvalidValueError(f"{name} has NaN or inf in the {part} of its Linear layer {i}")


def input_jacobian(net, x):
    r"""Outputs and exact input Jacobians of a ReLU net at a batch of points.

    On the activation region of ``x`` the net is affine, with Jacobian

    .. math::

        \frac{\partial\mu}{\partial x} = W_{L+1} D_L W_L \cdots D_1 W_1,
        \qquad D_l = \operatorname{diag}(\mathbb 1[z_l(x) > 0]),

    computed here as that masked product (forward mode, one pass).  It is differentiable in
    the weights by autograd (the masks are locally constant), so a loss on it needs no
    double backpropagation.  At a point where some pre-activation is exactly zero the
    one-sided convention ``ReLU'(0) = 0`` is used, as in autograd.

    Parameters
    ----------
    net : torch.nn.Sequential
        See :func:`relu_layers`.
    x : torch.Tensor, shape (N, nx)

    Returns
    -------
    y : torch.Tensor, shape (N, nu)
    J : torch.Tensor, shape (N, nu, nx)
    """
    linears = relu_layers(net)
    if x.ndim != 2 or x.shape[1] != linears[0].in_features:
        raise DimensionError(f"x must have shape (N, {linears[0].in_features}), got {tuple(x.shape)}")
    h = x
    M = linears[0].weight.expand(x.shape[0], -1, -1)
    for i, lin in enumerate(linears):
        if i:
            M = lin.weight @ M
        h = lin(h)
        if i < len(linears) - 1:
            mask = h > 0
            h = h * mask
            M = M * mask.unsqueeze(-1)
    return h, M


def init_parameters(nx, nu, hidden, rng):
    """Weights drawn like torch's default ``nn.Linear`` init, from a numpy ``rng``.

    Every entry of ``W_l`` and ``b_l`` is uniform on ``±1/sqrt(fan_in)`` (Kaiming-uniform
    with ``a = √5``, torch's default), drawn in layer order W, b.

    Returns
    -------
    list of (ndarray (out, in), ndarray (out,))
    """
    widths = _widths(nx, nu, hidden)
    params = []
    for n_in, n_out in zip(widths[:-1], widths[1:]):
        bound = 1.0 / np.sqrt(n_in)
        params.append((rng.uniform(-bound, bound, (n_out, n_in)), rng.uniform(-bound, bound, n_out)))
    return params


def set_parameters(net, params):
    """Copy ``[(W, b), ...]`` (numpy) into the net's ``Linear`` layers, in place; returns ``net``."""
    linears = relu_layers(net)
    if len(params) != len(linears):
        raise DimensionError(f"params has {len(params)} layers, the net {len(linears)}")
    with torch.no_grad():
        for lin, (W, b) in zip(linears, params):
            if W.shape != tuple(lin.weight.shape) or b.shape != tuple(lin.bias.shape):
                raise DimensionError(f"parameter shapes {W.shape}, {b.shape} do not fit {lin}")
            lin.weight.copy_(torch.tensor(W))
            lin.bias.copy_(torch.tensor(b))
    return net
