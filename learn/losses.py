"""The gradient-regularized (Sobolev) training loss of the paper."""

import numpy as np

from empc.validation import as_positive
from empc.exceptions import DimensionError, InvalidValueError

from .models import input_jacobian

__all__ = ["GRADIENT_WEIGHTS", "gradient_weights", "sobolev_loss"]

#: How the gradient term weighs each sample (:func:`gradient_weights`).
GRADIENT_WEIGHTS = ("uniform", "capped")


def gradient_weights(du, how="uniform"):
    r"""Each sample's weight in the gradient term of the loss.

    ``"uniform"`` (the paper's): 1 for every sample.  ``"capped"``: the weight of sample ``i``
    is :math:`\min(1, m / \|u'_i\|_F^2)`, with :math:`m` the median of
    :math:`\|u'\|_F^2` over the samples of the set where it is not zero (a saturated input
    has a zero gain, and such states can be most of a set).  No sample's gradient term then
    counts for more than a typical sample's.  The gains of an MPC law are heavy-tailed: on the 4-state coupled masses
    (``coupled_masses(N=5)``) the median :math:`\|K\|_F` of uniformly drawn states is 0.82,
    and 0.8 % of them lie in thin regions where it reaches 20 to 585.  One such sample
    outweighs the rest of a training set, and the net fits that gain at the cost of the values
    (``benchmarks/RESULTS.md``, issue 17).

    Parameters
    ----------
    du : ndarray, shape (n, nu, nx)
        The gradient labels.
    how : {"uniform", "capped"}

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    InvalidValueError
        If ``how`` is not one of :data:`GRADIENT_WEIGHTS`.
    """
    if how not in GRADIENT_WEIGHTS:
        raise InvalidValueError(f"how must be one of {GRADIENT_WEIGHTS}, got {how!r}")
    du = np.asarray(du, dtype=float)
    if how == "uniform" or not len(du):
        return np.ones(len(du))
    g2 = (du ** 2).sum(axis=(1, 2))
    if not np.any(g2 > 0):
        return np.ones(len(du))
    m = np.median(g2[g2 > 0])  # saturated states (K = 0) are many and constrain nothing here
    with np.errstate(divide="ignore"):
        return np.where(g2 > m, m / g2, 1.0)


def sobolev_loss(net, x, u, du, gamma, weight=None):
    r"""The paper's training loss on a batch, eq. (7):

    .. math::

        \mathcal L_{tr}(\theta) = \sum_i \|u_i - \mu(x_i)\|_2^2
            + \gamma\, w_i \Big\|u'_i - \frac{\partial\mu}{\partial x}(x_i)\Big\|_F^2 ,

    with :math:`w_i = 1` (the paper's) unless ``weight`` gives them (:func:`gradient_weights`).

    Parameters
    ----------
    net : torch.nn.Sequential
        A ReLU net (see :func:`learn.models.relu_layers`).
    x : torch.Tensor, shape (N, nx)
    u : torch.Tensor, shape (N, nu)
    du : torch.Tensor, shape (N, nu, nx)
    gamma : float
        Non-negative weight of the gradient term.
    weight : torch.Tensor, shape (N,), optional
        Each sample's weight in the gradient term.

    Returns
    -------
    torch.Tensor, shape ()
        A sum over the batch (not a mean), differentiable in the net's parameters.

    Raises
    ------
    ArgumentError
        If ``gamma`` is not a real number.
    InvalidValueError
        If ``gamma`` is negative, NaN or inf.
    DimensionError
        If the shapes of ``u`` and ``du`` do not fit the net's output at ``x``.

    Notes
    -----
    Winqvist, Venkitaraman & Wahlberg, "Learning models of model predictive controllers
    using gradient data", eq. (7); Czarnecki et al., "Sobolev training for neural networks",
    NeurIPS 2017.
    """
    gamma = as_positive(gamma, "gamma", strict=False)
    y, J = input_jacobian(net, x)
    if u.shape != y.shape or du.shape != J.shape:
        raise DimensionError(f"u and du must have shapes {tuple(y.shape)} and {tuple(J.shape)}, "
                             f"got {tuple(u.shape)} and {tuple(du.shape)}")
    value = ((u - y) ** 2).sum()
    if gamma == 0:
        return value
    if weight is None:
        return value + gamma * ((du - J) ** 2).sum()
    if weight.shape != (len(x),):
        raise DimensionError(f"weight must have shape ({len(x)},), got {tuple(weight.shape)}")
    return value + gamma * (weight[:, None, None] * (du - J) ** 2).sum()
