"""The gradient-regularized (Sobolev) training loss of the paper."""

from empc.validation import as_positive
from empc.exceptions import DimensionError

from .models import input_jacobian

__all__ = ["sobolev_loss"]


def sobolev_loss(net, x, u, du, gamma):
    r"""The paper's training loss on a batch, eq. (7):

    .. math::

        \mathcal L_{tr}(\theta) = \sum_i \|u_i - \mu(x_i)\|_2^2
            + \gamma \Big\|u'_i - \frac{\partial\mu}{\partial x}(x_i)\Big\|_F^2 .

    Parameters
    ----------
    net : torch.nn.Sequential
        A ReLU net (see :func:`learn.models.relu_layers`).
    x : torch.Tensor, shape (N, nx)
    u : torch.Tensor, shape (N, nu)
    du : torch.Tensor, shape (N, nu, nx)
    gamma : float
        Non-negative weight of the gradient term.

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
    return value + gamma * ((du - J) ** 2).sum()
