"""A batch of ReLU nets with one flat parameter array, and the Sobolev loss's exact gradient.

This is the trainer's hot path.  Its nets are tiny (tens of units) and its mini-batches are
five samples, so the cost of a step is the number of array operations, not their size:
one step for all nets together costs about what one step of one net costs in a plain
autograd loop.  Everything is numpy on contiguous arrays (``matmul`` on transposed views
falls back to a slow loop, so transposes are copied), the parameters of all nets live in one
``(E, P)`` array so that Adam is a handful of elementwise operations, and the gradient of the
loss, including its Jacobian term, is written out by hand (checked against autograd in the
tests):

* forward mode for the Jacobian: each batch is stacked with the unit tangents ``e_j`` of
  every sample (:func:`stack_inputs`), so one product ``W_l [a | T]`` per layer carries the
  values and the tangents together; a unit's ReLU mask ``D_l`` gates its value and its
  tangents alike, and biases act on values only.  The output stack holds ``μ(x)`` and every
  column ``∂μ/∂x_j``;
* backward: ordinary backpropagation through that stacked forward pass.  The masks are
  locally constant, so this is the exact gradient of the loss wherever it exists.

Arrays are in column layout: ``B`` points for ``E`` nets are ``(E, features, B)``; stacked
with tangents they are ``(E, features, (1 + nx) B)``.
"""

import numpy as np

__all__ = ["ParameterLayout", "stack_inputs", "stack_targets", "sobolev_loss_and_grad", "adam_step"]


class ParameterLayout:
    """Where each layer's ``W`` (out, in) and ``b`` (out,) live in a flat parameter vector.

    Parameters
    ----------
    widths : sequence of int
        ``(nx, h_1, …, h_L, nu)``.

    Attributes
    ----------
    size : int
        ``P``, the parameters per net.
    weight_mask : ndarray, shape (P,)
        1.0 at the entries of the weight matrices, 0.0 at the biases (for the weight decay).
    """

    def __init__(self, widths):
        self.widths = tuple(int(w) for w in widths)
        self.slices = []
        off = 0
        for n_in, n_out in zip(self.widths[:-1], self.widths[1:]):
            self.slices.append((slice(off, off + n_out * n_in), slice(off + n_out * n_in, off + n_out * (n_in + 1)),
                                n_out, n_in))
            off += n_out * (n_in + 1)
        self.size = off
        self.weight_mask = np.zeros(self.size)
        for sw, _, _, _ in self.slices:
            self.weight_mask[sw] = 1.0

    def weight_penalty(self, theta):
        """Per-net sum of the squared weight-matrix entries (biases left out), shape (E,).

        Parameters
        ----------
        theta : ndarray, shape (E, P)

        Returns
        -------
        ndarray, shape (E,)
            ``Σ_l ‖W_l‖_F²`` of each net; its gradient is ``2 theta * weight_mask``.
        """
        return (theta * theta * self.weight_mask).sum(axis=1)

    def views(self, theta):
        """``[(W (E, out, in), b (E, out)), …]`` as views into ``theta`` (E, P)."""
        E = theta.shape[0]
        return [(theta[:, sw].reshape(E, o, i), theta[:, sb]) for sw, sb, o, i in self.slices]

    def pack(self, params_per_net):
        """``theta`` (E, P) from one ``[(W, b), …]`` list per net."""
        theta = np.empty((len(params_per_net), self.size))
        for e, params in enumerate(params_per_net):
            for (sw, sb, _, _), (W, b) in zip(self.slices, params):
                theta[e, sw] = W.ravel()
                theta[e, sb] = b
        return theta

    def unpack(self, theta_row):
        """One net's ``[(W, b), …]`` (copies) from a row of ``theta``."""
        return [(theta_row[sw].reshape(o, i).copy(), theta_row[sb].copy()) for sw, sb, o, i in self.slices]


def stack_inputs(X):
    """Values and unit tangents of a batch, shape (E, nx, (1 + nx) B), from ``X`` (E, nx, B).

    Columns ``[x_1 … x_B | e_1 … e_1 | … | e_nx … e_nx]``: pushing this stack through the net
    gives the outputs in the first ``B`` columns and, in block ``j``, the Jacobian column
    ``∂μ/∂x_j`` of every sample (forward-mode differentiation in one matrix product per layer).
    """
    E, nx, B = X.shape
    S = np.zeros((E, nx, 1 + nx, B))
    S[:, :, 0, :] = X
    S[:, np.arange(nx), np.arange(1, nx + 1), :] = 1.0
    return S.reshape(E, nx, (1 + nx) * B)


def stack_targets(U, DU, weight, gamma, grad_weight=None):
    """Targets ``[u | u′_{:,1} | … | u′_{:,nx}]`` (E, nu, (1+nx) B) and loss weights (E, 1, (1+nx) B).

    ``U`` is (E, nu, B), ``DU`` (E, nu, B, nx), ``weight`` (E, B) and ``gamma`` (E,): a value
    column weighs ``w``, a Jacobian column ``γ w`` (``γ w g`` with ``grad_weight`` g, (E, B)).
    """
    E, nu, B = U.shape
    T = np.concatenate([U[:, :, None, :], DU.transpose(0, 1, 3, 2)], axis=2).reshape(E, nu, -1)
    nx = DU.shape[3]
    gw = gamma[:, None] * weight if grad_weight is None else gamma[:, None] * weight * grad_weight
    Wt = np.concatenate([weight[:, None, :], np.repeat(gw[:, None, :], nx, axis=1)],
                        axis=1).reshape(E, 1, -1)
    return T, Wt


def _t(a):
    """Contiguous transpose of the last two axes (numpy's matmul is slow on strided views)."""
    return np.ascontiguousarray(np.swapaxes(a, -1, -2))


def sobolev_loss_and_grad(layout, theta, S, T, Wt, B, *, grad=True):
    r"""Per-net Sobolev loss of a batch and its exact gradient in the flat parameters.

    .. math::

        L_e = \sum_b w_{eb}\Big(\|u_{eb} - \mu_e(x_{eb})\|^2
              + \gamma_e \|u'_{eb} - \partial_x\mu_e(x_{eb})\|_F^2\Big)

    Parameters
    ----------
    layout : ParameterLayout
    theta : ndarray, shape (E, P)
    S : ndarray, shape (E, nx, (1 + nx) B)
        Inputs and tangents (:func:`stack_inputs`).
    T, Wt : ndarray, shapes (E, nu, (1 + nx) B) and (E, 1, (1 + nx) B)
        Targets and weights (:func:`stack_targets`).
    B : int
        Samples in the batch (the first ``B`` columns are values).
    grad : bool
        Also return the gradient.

    Returns
    -------
    loss : ndarray, shape (E,)
    grad : ndarray, shape (E, P)
        Only when ``grad`` is true.
    """
    layers = layout.views(theta)
    a = S
    inputs, masks = [], []
    for l, (W, b) in enumerate(layers):
        inputs.append(a)
        z = W @ a
        z[:, :, :B] += b[:, :, None]      # biases act on values, not on tangents
        if l == len(layers) - 1:
            break
        d = (z[:, :, :B] > 0).astype(np.float64)
        d = np.tile(d, (1, 1, a.shape[2] // B))  # a unit's mask gates its value and tangents
        masks.append(d)
        a = z * d
    r = z - T
    wr = Wt * r
    loss = (wr * r).sum(axis=(1, 2))
    if not grad:
        return loss
    g = np.empty_like(theta)
    g_views = layout.views(g)
    G = 2.0 * wr                          # ∂L/∂z_l for the whole stack, (E, h_l, (1+nx) B)
    for l in range(len(layers) - 1, -1, -1):
        W, _ = layers[l]
        gW, gb = g_views[l]
        gW[...] = G @ _t(inputs[l])
        gb[...] = G[:, :, :B].sum(axis=2)
        if l == 0:
            break
        G = (_t(W) @ G) * masks[l - 1]
    return loss, g


def adam_step(theta, g, m, v, t, *, lr, beta1, beta2, eps):
    """One Adam update of all nets in place, with the arithmetic of ``torch.optim.Adam``.

    Parameters
    ----------
    theta, g, m, v : ndarray, shape (E, P)
        Parameters, gradient, first and second moments (updated in place).
    t : int
        Step number after this update (≥ 1), shared by all nets in the array.
    lr : float or ndarray, shape (E,)
        Step size, one for all nets or one per net.

    Notes
    -----
    Kingma & Ba, "Adam: a method for stochastic optimization", ICLR 2015.
    """
    tmp = g - m
    tmp *= 1.0 - beta1
    m += tmp                              # torch's lerp form, for identical rounding
    v *= beta2
    np.multiply(g, g, out=tmp)
    tmp *= 1.0 - beta2
    v += tmp
    bias1 = 1.0 - beta1 ** t
    bias2 = 1.0 - beta2 ** t
    np.sqrt(v, out=tmp)
    tmp /= np.sqrt(bias2)
    tmp += eps
    np.divide(m, tmp, out=tmp)
    tmp *= (np.asarray(lr, dtype=float) / bias1).reshape(-1, 1) if np.ndim(lr) else lr / bias1
    theta -= tmp
