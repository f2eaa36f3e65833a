"""Training ReLU nets with the Sobolev loss: many nets at once, and the plain one-net loop.

The paper's protocol (its Section 5.2): Adam, mini-batches of five samples, one Adam step per
mini-batch, and training until the loss on the whole training set is at most 0.01 or for at
most 50,000 epochs.  :func:`train_ensemble` runs that protocol for many nets in lock-step,
each with its own data, seed, batch order, optimizer state and stopping epoch;
:func:`train_reference` is the same protocol as an ordinary PyTorch loop over one net, kept as
the cross-check and as the benchmark's peer.  :class:`TrainConfig` also holds options beyond
the paper (restarts, an L-BFGS polish, data-placed initial kinks, weight decay), all off by
default.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from empc.exceptions import ArgumentError, DimensionError, DivergenceError, InvalidValueError
from empc.validation import KeepsArraysReadOnly, as_count, as_points, as_positive, as_vector, readonly

from .data import Dataset
from .ensemble import (
    ParameterLayout,
    adam_step,
    sobolev_loss_and_grad,
    stack_inputs,
    stack_targets,
)
from .lbfgs import lbfgs
from .losses import GRADIENT_WEIGHTS, gradient_weights, sobolev_loss
from .models import DEFAULT_HIDDEN, init_parameters, mlp, set_parameters

__all__ = ["TrainConfig", "TrainedNets", "train_ensemble", "train_reference"]

#: Values of ``TrainConfig.polish`` and ``TrainConfig.init``.
POLISHERS = (None, "lbfgs")
INITS = ("torch", "data")
#: L-BFGS curvature pairs kept per net in the polish (torch.optim.LBFGS's default history).
_POLISH_MEMORY = 10
#: The settings of :meth:`TrainConfig.improved` (measured in benchmarks/study_stalls.py).
IMPROVED = dict(init="data", polish="lbfgs", weight_decay=1e-3)


@dataclass(frozen=True)
class TrainConfig:
    """The training protocol; the defaults are the paper's (learning rate: Adam's default).

    Attributes
    ----------
    hidden : tuple of int
        Hidden widths (:data:`learn.models.DEFAULT_HIDDEN`).
    lr : float
        Adam step size at the first epoch (the paper does not state it; 1e-3 is Adam's and
        torch's default).
    lr_final : float or None
        If given, the step size decays geometrically per epoch, from ``lr`` at epoch 0 to
        ``lr_final`` at epoch ``max_epochs``: ``lr_e = lr (lr_final/lr)^(e/max_epochs)``.  The
        paper states no schedule; ``None`` keeps ``lr`` constant.
    batch_size : int
        Samples per mini-batch (5).
    max_epochs : int
        Epoch cap (50,000).
    stop_loss : float
        Stop a net once its loss summed over its whole training set is at most this (0.01).
    betas : tuple of float
    eps : float
        Adam's other constants (torch's defaults).
    keep_best : bool
        Return each net's parameters at the end of the epoch with the lowest loss on its
        training set, instead of those at the end of training (the paper's protocol, and the
        default).  Decided on training data only.
    restarts : int
        Initial weights drawn per net (1, the paper's).  Each draw is trained (and polished)
        in full, and the one with the lowest final loss on the net's training set is
        returned: a choice on training data only.  Draw 0 is the paper's (the net's seed
        alone); draw ``r > 0`` starts from ``numpy.random.default_rng([seed, r])``.
    polish : str or None
        ``"lbfgs"``: after Adam, minimize each net's loss on its whole training set with
        L-BFGS (Liu & Nocedal 1989) for at most ``polish_steps`` iterations; the result never
        has a higher training loss than Adam's.  ``None`` (the paper's): no polish.
    polish_steps : int
        L-BFGS iterations at most (used only with ``polish``).
    init : str
        ``"torch"`` (the paper's): torch's default uniform weights and biases.  ``"data"``:
        the same draws, then each first-layer unit's bias set so that its hyperplane (its
        kink) passes through a training state drawn at random by the net's generator, so that
        no first-layer kink starts away from the data, where no sample constrains it.
    gradient_weights : str
        ``"uniform"`` (the paper's): every sample's gradient term weighs γ.  ``"capped"``:
        sample ``i``'s weighs ``γ min(1, m / ‖u′_i‖²_F)``, with ``m`` the median over the
        net's training set (:func:`learn.losses.gradient_weights`), so that the few states
        with very large gains do not decide the fit.
    weight_decay : float
        ``λ ≥ 0``: the training objective of a net becomes its loss on its training set plus
        ``λ Σ_l ‖W_l‖_F²`` over its weight matrices (not its biases), an L2 penalty (Krogh &
        Hertz, "A simple weight decay can improve generalization", NIPS 1991).  ``0`` (the
        paper's): none.  Each mini-batch of ``b`` of the net's ``n`` samples carries
        ``λ (b/n) Σ‖W‖²``, so that the batches of an epoch add up to the full-set objective;
        the stopping test (``stop_loss``), ``keep_best``, ``restarts``, the polish and
        ``TrainedNets.final_loss`` all use the penalized objective.  A net then stops early
        only where ``λ Σ‖W‖²`` alone is below ``stop_loss``.
    """

    hidden: tuple = DEFAULT_HIDDEN
    lr: float = 1e-3
    lr_final: float | None = None
    batch_size: int = 5
    max_epochs: int = 50_000
    stop_loss: float = 0.01
    betas: tuple = (0.9, 0.999)
    eps: float = 1e-8
    keep_best: bool = False
    restarts: int = 1
    polish: str | None = None
    polish_steps: int = 2000
    init: str = "torch"
    gradient_weights: str = "uniform"
    weight_decay: float = 0.0

    def __post_init__(self):
        try:
            hidden = tuple(self.hidden)
        except TypeError as exc:
            raise ArgumentError(f"hidden must be a sequence of layer widths, got {self.hidden!r}") from exc
        object.__setattr__(self, "hidden", tuple(as_count(h, "hidden", minimum=1) for h in hidden))
        as_positive(self.lr, "lr")
        if self.lr_final is not None:
            as_positive(self.lr_final, "lr_final")
        as_count(self.batch_size, "batch_size", minimum=1)
        as_count(self.max_epochs, "max_epochs", minimum=1)
        as_positive(self.stop_loss, "stop_loss", strict=False)
        as_positive(self.eps, "eps")
        if not isinstance(self.keep_best, (bool, np.bool_)):
            raise ArgumentError(f"keep_best must be True or False, got {self.keep_best!r}")
        betas = as_vector(self.betas, "betas", size=2)
        if not np.all((0 <= betas) & (betas < 1)):
            raise InvalidValueError(f"betas must be two numbers in [0, 1), got {self.betas}")
        as_count(self.restarts, "restarts", minimum=1)
        if self.polish not in POLISHERS:
            raise InvalidValueError(f"polish must be one of {POLISHERS}, got {self.polish!r}")
        as_count(self.polish_steps, "polish_steps", minimum=1)
        if self.init not in INITS:
            raise InvalidValueError(f"init must be one of {INITS}, got {self.init!r}")
        if self.gradient_weights not in GRADIENT_WEIGHTS:
            raise InvalidValueError(f"gradient_weights must be one of {GRADIENT_WEIGHTS}, "
                                    f"got {self.gradient_weights!r}")
        object.__setattr__(self, "weight_decay", as_positive(self.weight_decay, "weight_decay", strict=False))

    @classmethod
    def improved(cls, **overrides):
        """The paper's protocol with first-layer kinks through the data, an L-BFGS polish and
        a weight decay of 1e-3.

        Chosen with ``benchmarks/study_stalls.py``: on the paper's problem the polish lowers
        the training loss (at 5,000 epochs the γ = 1 nets' median from 0.15 to 0.07 at S25, by
        15 % at S50) and the data-placed kinks gave the best S25 cells, while restarts chosen
        by training loss did not help the test NMSE (its rank correlation with the training
        loss over initializations of one training set is about zero) and are left at 1.  The
        weight decay (session 10, γ = 1, two training draws × 101 test sets each) lifted every
        cell, by 2.3–8.7 dB (S25: −24.6 and −21.8 dB against −20.8 and −13.1; S50: −27.1 and
        −26.4 against −24.3 and −24.1), and all 404 pairs beat the paper's Table 1, against
        400 without it.  Nets with a weight decay rarely reach the stopping loss, so they train
        to the epoch cap.

        Parameters
        ----------
        **overrides
            :class:`TrainConfig` fields that replace the preset's (e.g. ``max_epochs``).

        Returns
        -------
        TrainConfig
        """
        return cls(**{**IMPROVED, **overrides})

    def lr_at(self, epoch):
        """Step size during (0-based) ``epoch``; ``epoch`` may be an integer array."""
        epoch = np.asarray(epoch, dtype=float)
        if self.lr_final is None:
            return np.full_like(epoch, self.lr)
        return self.lr * (self.lr_final / self.lr) ** (epoch / self.max_epochs)


@dataclass(frozen=True, eq=False)
class TrainedNets(KeepsArraysReadOnly):
    """The outcome of training: parameters and stopping record of each net.

    Attributes
    ----------
    widths : tuple of int
        ``(nx, *hidden, nu)``.
    params : tuple of tuple of (ndarray, ndarray)
        Per net, ``((W_1, b_1), …)`` with ``W_l`` of shape (out, in) (read-only).
    epochs : ndarray of int, shape (E,)
        Epochs each net trained for.
    final_loss : ndarray, shape (E,)
        The loss of the returned parameters on the net's whole training set (those at the
        end, or with ``keep_best`` those of the best epoch), with ``TrainConfig.weight_decay``
        the penalized one.
    converged : ndarray of bool, shape (E,)
        Whether it stopped by reaching ``stop_loss`` (otherwise by the epoch cap).
    wall_time : float
        Seconds spent training.
    """

    widths: tuple
    params: tuple
    epochs: np.ndarray
    final_loss: np.ndarray
    converged: np.ndarray
    wall_time: float = field(default=0.0)

    def __post_init__(self):
        object.__setattr__(self, "params", tuple(tuple((readonly(W), readonly(b)) for W, b in net)
                                                 for net in self.params))
        super().__post_init__()

    def __len__(self):
        return len(self.params)

    def _index(self, i):
        i = as_count(i, "i")
        if i >= len(self):
            raise InvalidValueError(f"i must be below the number of nets, {len(self)}, got {i}")
        return i

    def net(self, i, *, dtype=torch.float64):
        """Net ``i`` as a :class:`torch.nn.Sequential` (a fresh copy)."""
        net = mlp(self.widths[0], self.widths[-1], self.widths[1:-1], dtype=dtype)
        return set_parameters(net, self.params[self._index(i)])

    def predict(self, i, x):
        """Net ``i``'s output at states ``x`` as numpy, without torch.

        Parameters
        ----------
        i : int
            Which net.
        x : array_like, shape (N, nx) or (nx,)
            Finite states.

        Returns
        -------
        ndarray, shape (N, nu) or (nu,)
        """
        params = self.params[self._index(i)]
        h = as_points(x, self.widths[0], "x", copy=False)
        for l, (W, b) in enumerate(params):
            h = h @ W.T + b
            if l < len(params) - 1:
                h = np.maximum(h, 0.0)
        return h[0] if np.ndim(x) == 1 else h


def _as_list(x, name):
    try:
        return list(x)
    except TypeError as exc:
        raise ArgumentError(f"{name} must be a sequence, got {type(x).__name__}") from exc


def _check_inputs(datasets, gammas, seeds):
    if isinstance(datasets, Dataset):
        datasets = [datasets]
    datasets = _as_list(datasets, "datasets")
    if not all(isinstance(d, Dataset) for d in datasets):
        raise ArgumentError("datasets must be a sequence of learn.Dataset")
    if not datasets:
        raise DimensionError("datasets must hold at least one learn.Dataset")
    nx, nu = datasets[0].nx, datasets[0].nu
    if any((d.nx, d.nu) != (nx, nu) for d in datasets):
        raise DimensionError("all datasets must have the same state and input dimensions")
    E = len(datasets)
    if np.ndim(gammas) == 0:
        gammas = np.full(E, as_positive(gammas, "gammas", strict=False))
    else:
        gammas = np.array(as_vector(gammas, "gammas", size=E))
        if np.any(gammas < 0):
            raise InvalidValueError(f"gammas must be non-negative, got {gammas}")
    seeds = [as_count(s, "seeds") for s in _as_list(seeds, "seeds")]
    if len(seeds) != E:
        raise DimensionError(f"seeds must have one entry per dataset ({E}), got {len(seeds)}")
    return datasets, gammas, seeds


def _diverged(rows, epoch, datasets, lr, restarts=1):
    """The error for nets whose loss on their training set stopped being finite; ``rows`` index
    ``datasets``, in which each net has ``restarts`` consecutive rows."""
    top = max(float(np.abs(datasets[int(rows[0])].u).max()), float(np.abs(datasets[int(rows[0])].du).max()))
    nets = sorted({int(r) // restarts for r in rows})
    i = nets[0]
    return DivergenceError(f"training diverged: the loss of net {i} on its training set is not finite after "
                           f"epoch {epoch} (nets {[int(n) for n in nets]}); its targets reach {top:.3g} in "
                           f"magnitude, whose squares overflow above about 1e154, and lr = {lr:g}: scale the "
                           f"data or lower lr", indices=nets)


#: Adam's moments of a parameter with zero gradient (a dead ReLU unit) decay geometrically
#: into subnormal floats within ~7,000 steps, and arithmetic on subnormals is ~10× slower on
#: x86.  Every ``_FLUSH_EVERY`` steps moments below ``_TINY`` are set to zero; they cannot
#: underflow in between (0.9⁵⁰⁰ · 1e-250 > 1e-300), and their effect on an update is
#: below 1e-240.
_FLUSH_EVERY = 500
_TINY = 1e-250


def _flush_tiny(*arrays):
    for a in arrays:
        a[np.abs(a) < _TINY] = 0.0


class _BatchSchedule:
    """Each net's mini-batch indices: one fresh permutation of its samples per epoch.

    A partial last batch is padded with the index ``pad`` (a sample of weight 0).
    """

    def __init__(self, rngs, sizes, batch_size, pad):
        self.rngs, self.sizes, self.B, self.pad = rngs, sizes, batch_size, pad
        self.n_batches = -(-np.asarray(sizes) // batch_size)
        self.pending = [np.empty((0, batch_size), dtype=np.intp) for _ in sizes]

    def take(self, nets, steps):
        """Indices for the next ``steps`` steps of the given nets, shape (len(nets), steps, B)."""
        out = np.empty((len(nets), steps, self.B), dtype=np.intp)
        for row, i in enumerate(nets):
            nb, n = self.n_batches[i], self.sizes[i]
            have = len(self.pending[i])
            n_epochs = max(0, -(-(steps - have) // nb))
            # one call draws n_epochs permutations, the same stream as n_epochs calls of permutation(n)
            perms = np.full((n_epochs, nb * self.B), self.pad, dtype=np.intp)
            perms[:, :n] = self.rngs[i].permuted(np.broadcast_to(np.arange(n), (n_epochs, n)), axis=1)
            block = np.concatenate([self.pending[i], perms.reshape(-1, self.B)])
            out[row] = block[:steps]
            self.pending[i] = block[steps:]
        return out


# Overflow is caught by the finiteness check of every epoch's loss, which raises DivergenceError;
# numpy's warnings on the way there would only precede that error.
@np.errstate(over="ignore", invalid="ignore")
def train_ensemble(datasets, gammas, seeds, config=TrainConfig(), *, callback=None, chunk_steps=2000):
    """Train one ReLU net per dataset, all at once, with the paper's protocol.

    Every net draws its initial weights and then one permutation of its samples per epoch
    from its own ``numpy.random.default_rng(seed)``, so net ``i`` comes out the same as
    when trained alone with the same seed and data (and the same as :func:`train_reference`,
    to floating-point rounding).  Nets stop independently; stopped nets leave the working
    arrays, so the cost of a step falls as they finish.

    With ``config.restarts = k`` each net is trained from ``k`` initializations side by side
    (``k`` times the work) and the one of lowest final training loss is kept; with
    ``config.polish = "lbfgs"`` every net then goes through :func:`learn.lbfgs.lbfgs` on its
    whole training set, all nets at once and each with its own history and line search.

    Parameters
    ----------
    datasets : sequence of Dataset
        One training set per net (sizes may differ).
    gammas : float or sequence of float
        Gradient-term weight, one for all nets or one per net.
    seeds : sequence of int
        One per net.
    config : TrainConfig
    callback : callable, optional
        ``callback(step, n_active, n_nets)``, called every ``chunk_steps`` steps and at the end
        of Adam (``n_nets`` counts every restart).
    chunk_steps : int
        Steps between batch-schedule refills and callbacks.

    Returns
    -------
    TrainedNets

    Raises
    ------
    DivergenceError
        If the loss of some net on its training set stops being finite (at the end of an
        epoch), e.g. because the targets are so large that their squares overflow.

    Notes
    -----
    The loss is the paper's eq. (7) summed over each mini-batch; the gradient is exact (see
    :mod:`learn.ensemble`).  Winqvist, Venkitaraman & Wahlberg, Section 5.2.
    """
    datasets, gammas, seeds = _check_inputs(datasets, gammas, seeds)
    if not isinstance(config, TrainConfig):
        raise ArgumentError(f"config must be a TrainConfig, got {type(config).__name__}")
    chunk_steps = as_count(chunk_steps, "chunk_steps", minimum=1)
    start = time.perf_counter()
    k, E = config.restarts, len(datasets)
    # restart r of net i is row i k + r, trained like any other net
    datasets = [d for d in datasets for _ in range(k)]
    gammas = np.repeat(gammas, k)
    rngs = [_restart_rng(s, r) for s in seeds for r in range(k)]
    widths = (datasets[0].nx, *config.hidden, datasets[0].nu)
    layout = ParameterLayout(widths)
    theta, epochs, final_loss, converged = _adam(layout, datasets, gammas, rngs, config, callback, chunk_steps)
    if k > 1:
        pick = np.arange(E) * k + np.argmin(final_loss.reshape(E, k), axis=1)
        theta, epochs, final_loss, converged = theta[pick], epochs[pick], final_loss[pick], converged[pick]
    params = [layout.unpack(theta[i]) for i in range(E)]
    return TrainedNets(widths, params, epochs, final_loss, converged, time.perf_counter() - start)


def _restart_rng(seed, r):
    """The generator of restart ``r`` of the net with ``seed``: restart 0 is the paper's net."""
    return np.random.default_rng(seed if r == 0 else [seed, r])


def _initial(dataset, config, rng):
    """A net's initial ``[(W, b), …]`` by ``config.init`` (see :class:`TrainConfig`)."""
    params = init_parameters(dataset.nx, dataset.nu, config.hidden, rng)
    if config.init == "data":
        W, _ = params[0]
        through = dataset.x[rng.integers(0, len(dataset), len(W))]
        params[0] = (W, -np.sum(W * through, axis=1))
    return params


def _adam(layout, datasets, gammas, rngs, config, callback, chunk_steps):
    """The Adam phase of :func:`train_ensemble` (then the polish), one row per dataset.

    Returns
    -------
    theta : ndarray, shape (E, P)
    epochs : ndarray of int, shape (E,)
    final_loss : ndarray, shape (E,)
    converged : ndarray of bool, shape (E,)
    """
    E, nx, nu = len(datasets), datasets[0].nx, datasets[0].nu
    theta = layout.pack([_initial(d, config, r) for d, r in zip(datasets, rngs)])
    sizes = np.array([len(d) for d in datasets])
    n_pad = sizes.max() + 1                      # the last column is a weight-0 dummy sample
    X = np.zeros((E, nx, n_pad))
    U = np.zeros((E, nu, n_pad))
    DU = np.zeros((E, nu, n_pad, nx))
    weight = np.zeros((E, n_pad))
    grad_weight = np.zeros((E, n_pad))
    for i, d in enumerate(datasets):
        X[i, :, : len(d)] = d.x.T
        U[i, :, : len(d)] = d.u.T
        DU[i, :, : len(d)] = d.du.transpose(1, 0, 2)
        weight[i, : len(d)] = 1.0
        grad_weight[i, : len(d)] = gradient_weights(d.du, config.gradient_weights)
    T, Wt = stack_targets(U, DU, weight, gammas, None if config.gradient_weights == "uniform" else grad_weight)
    T, Wt = T.reshape(E, nu, 1 + nx, n_pad), Wt.reshape(E, 1, 1 + nx, n_pad)
    S_full = stack_inputs(X).reshape(E, nx, 1 + nx, n_pad)
    schedule = _BatchSchedule(rngs, sizes, config.batch_size, n_pad - 1)
    B = config.batch_size
    wd, mask = config.weight_decay, layout.weight_mask

    def full_loss(th_rows, nets):
        """Each net's loss on its whole training set (columns beyond the largest set cut)."""
        cols = sizes[nets].max()
        S, Tn, Wn = (A[nets][..., :cols].reshape(len(nets), A.shape[1], -1) for A in (S_full, T, Wt))
        loss = sobolev_loss_and_grad(layout, th_rows, S, Tn, Wn, cols, grad=False)
        return loss + wd * layout.weight_penalty(th_rows) if wd else loss

    epochs = np.zeros(E, dtype=int)
    best_loss = np.full(E, np.inf)
    best_theta = theta.copy()
    final_loss = np.full(E, np.nan)
    converged = np.zeros(E, dtype=bool)
    beta1, beta2 = config.betas
    active = np.arange(E)
    th, m, v = theta.copy(), np.zeros_like(theta), np.zeros_like(theta)
    nba = schedule.n_batches
    S_batch = stack_inputs(np.zeros((E, nx, B))).reshape(E, nx, 1 + nx, B)
    Xa, Ta, Wta = X, T, Wt                       # the active nets' rows, compacted as nets stop
    t = 0
    while len(active):
        idx = schedule.take(active, chunk_steps)
        if wd:  # each step's share b/n of the penalty: b real samples (not the pad) of the net's n
            share = 2.0 * wd * (idx != n_pad - 1).sum(axis=2) / sizes[active][:, None]
        for k in range(chunk_steps):
            sel = idx[:, k]
            S_batch[:, :, 0, :] = np.take_along_axis(Xa, sel[:, None, :], axis=2)
            Tb = np.take_along_axis(Ta, sel[:, None, None, :], axis=3).reshape(len(active), nu, -1)
            Wb = np.take_along_axis(Wta, sel[:, None, None, :], axis=3).reshape(len(active), 1, -1)
            _, g = sobolev_loss_and_grad(layout, th, S_batch.reshape(len(active), nx, -1), Tb, Wb, B)
            if wd:
                g += share[:, k, None] * th * mask
            t += 1
            lr = config.lr if config.lr_final is None else config.lr_at((t - 1) // nba)
            adam_step(th, g, m, v, t, lr=lr, beta1=beta1, beta2=beta2, eps=config.eps)
            if t % _FLUSH_EVERY == 0:
                _flush_tiny(m, v)
            ends = np.flatnonzero(t % nba == 0)
            if not len(ends):
                continue
            full = full_loss(th[ends], active[ends])
            ep = t // nba[ends]
            if not np.all(np.isfinite(full)):
                bad = ~np.isfinite(full)
                raise _diverged(active[ends[bad]], int(ep[bad][0]), datasets, float(config.lr_at(ep[bad][0] - 1)),
                                config.restarts)
            if config.keep_best:
                better = full < best_loss[active[ends]]
                best_loss[active[ends[better]]] = full[better]
                best_theta[active[ends[better]]] = th[ends[better]]
            done = (full <= config.stop_loss) | (ep >= config.max_epochs)
            if not done.any():
                continue
            rows = ends[done]
            nets = active[rows]
            theta[nets] = best_theta[nets] if config.keep_best else th[rows]
            epochs[nets] = ep[done]
            final_loss[nets] = best_loss[nets] if config.keep_best else full[done]
            converged[nets] = full[done] <= config.stop_loss
            keep = np.setdiff1d(np.arange(len(active)), rows)
            active, idx, nba = active[keep], idx[keep], nba[keep]
            if wd:
                share = share[keep]
            th, m, v, S_batch = th[keep], m[keep], v[keep], S_batch[keep]
            Xa, Ta, Wta = Xa[keep], Ta[keep], Wta[keep]
            if not len(active):
                break
        if callback is not None:
            callback(t, len(active), E)
    if config.polish == "lbfgs":
        def loss_and_grad(th_rows, nets):
            # nets grouped by set size, each with exactly its own columns: a net's sums then do not
            # depend on the nets beside it (padding would change their rounding)
            f, g = np.empty(len(nets)), np.empty_like(th_rows)
            for n in np.unique(sizes[nets]):
                rows = np.flatnonzero(sizes[nets] == n)
                S, Tn, Wn = (A[nets[rows]][..., :n].reshape(len(rows), A.shape[1], -1) for A in (S_full, T, Wt))
                f[rows], g[rows] = sobolev_loss_and_grad(layout, th_rows[rows], S, Tn, Wn, n)
            if wd:
                f += wd * layout.weight_penalty(th_rows)
                g += 2.0 * wd * th_rows * mask
            return f, g

        polished, loss, _ = lbfgs(loss_and_grad, theta, config.polish_steps, _POLISH_MEMORY)
        if not np.all(np.isfinite(loss)):
            raise _diverged(np.flatnonzero(~np.isfinite(loss)), int(epochs.max()), datasets, config.lr, config.restarts)
        better = loss < final_loss
        theta[better], final_loss[better] = polished[better], loss[better]
        converged |= final_loss <= config.stop_loss
    return theta, epochs, final_loss, converged


def train_reference(dataset, gamma, seed, config=TrainConfig()):
    """The same protocol for one net as a plain PyTorch loop (``nn.Module`` + ``optim.Adam``).

    The Jacobian in the loss is :func:`learn.models.input_jacobian` differentiated by autograd.
    Slow by design of the setting (one tiny net, batches of five); it is the cross-check of
    :func:`train_ensemble` and the peer its benchmark is measured against.  The polish is
    ``torch.optim.LBFGS`` with its strong-Wolfe line search, so with ``polish`` the two
    trainers agree on the Adam phase but not step for step after it.

    Parameters
    ----------
    dataset : Dataset
    gamma : float
    seed : int
    config : TrainConfig
        As for :func:`train_ensemble` (one net).

    Returns
    -------
    TrainedNets
        With one net.

    Raises
    ------
    DivergenceError
        As :func:`train_ensemble`.
    """
    (dataset,), gammas, (seed,) = _check_inputs([dataset], gamma, [seed])
    if not isinstance(config, TrainConfig):
        raise ArgumentError(f"config must be a TrainConfig, got {type(config).__name__}")
    start = time.perf_counter()
    runs = [_reference_run(dataset, float(gammas[0]), _restart_rng(seed, r), config) for r in range(config.restarts)]
    params, epoch, loss, converged = min(runs, key=lambda run: run[2])  # the first of equal losses
    return TrainedNets((dataset.nx, *config.hidden, dataset.nu), [params], np.array([epoch]), np.array([loss]),
                       np.array([converged]), time.perf_counter() - start)


def _weight_penalty(net):
    """``Σ_l ‖W_l‖_F²`` of a :func:`learn.models.mlp` (biases left out), differentiable."""
    return sum((lin.weight ** 2).sum() for lin in net[::2])


def _net_params(net):
    return [(lin.weight.detach().numpy().copy(), lin.bias.detach().numpy().copy()) for lin in net[::2]]


def _reference_run(dataset, gamma, rng, config):
    """One initialization of :func:`train_reference`: ``(params, epochs, final loss, converged)``."""
    net = set_parameters(mlp(dataset.nx, dataset.nu, config.hidden), _initial(dataset, config, rng))
    opt = torch.optim.Adam(net.parameters(), lr=config.lr, betas=config.betas, eps=config.eps)
    x, u, du = (torch.tensor(a) for a in (dataset.x, dataset.u, dataset.du))
    w = (None if config.gradient_weights == "uniform"
         else torch.tensor(gradient_weights(dataset.du, config.gradient_weights)))
    n, B = len(dataset), config.batch_size
    wd = config.weight_decay

    def objective():
        """The loss on the whole training set, with the weight penalty if any."""
        loss = sobolev_loss(net, x, u, du, gamma, w)
        return loss + wd * _weight_penalty(net) if wd else loss

    full, best, best_params = np.nan, np.inf, None
    for epoch in range(1, config.max_epochs + 1):
        for group in opt.param_groups:
            group["lr"] = float(config.lr_at(epoch - 1))
        perm = torch.as_tensor(rng.permutation(n))
        for s in range(0, n, B):
            b = perm[s: s + B]
            opt.zero_grad()
            loss = sobolev_loss(net, x[b], u[b], du[b], gamma, None if w is None else w[b])
            if wd:
                loss = loss + wd * len(b) / n * _weight_penalty(net)
            loss.backward()
            opt.step()
        with torch.no_grad():
            full = float(objective())
        if not np.isfinite(full):
            raise _diverged([0], epoch, [dataset], float(config.lr_at(epoch - 1)))
        if full < best:
            best, best_params = full, _net_params(net)
        if full <= config.stop_loss:
            break
    params, loss = (best_params, best) if config.keep_best else (_net_params(net), full)
    converged = full <= config.stop_loss
    if config.polish == "lbfgs":
        set_parameters(net, params)
        lbfgs = torch.optim.LBFGS(net.parameters(), lr=1.0, max_iter=config.polish_steps,
                                  history_size=_POLISH_MEMORY, line_search_fn="strong_wolfe")

        def closure():
            lbfgs.zero_grad()
            loss = objective()
            loss.backward()
            return loss

        lbfgs.step(closure)
        with torch.no_grad():
            polished = float(objective())
        if polished < loss:
            params, loss = _net_params(net), polished
        converged = converged or loss <= config.stop_loss
    return params, epoch, loss, converged
