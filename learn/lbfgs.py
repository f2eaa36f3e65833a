"""Limited-memory BFGS for many independent problems at once, on one ``(E, P)`` array.

The trainer's polish (:class:`learn.train.TrainConfig` ``polish="lbfgs"``) minimizes each
net's full-batch Sobolev loss from where Adam left it.  Every quantity here is per row: each
net has its own history of curvature pairs, its own step and its own stopping point, so a net
comes out the same whether it is polished alone or beside others.  Rows that stop leave the
working set.

Liu & Nocedal, "On the limited memory BFGS method for large scale optimization",
Mathematical Programming 45 (1989); the two-loop recursion and the backtracking (Armijo)
line search as in Nocedal & Wright, *Numerical Optimization* (2006), Algorithms 7.4 and 3.1.
"""

import numpy as np

__all__ = ["lbfgs"]

#: Armijo's sufficient-decrease constant and the line search's halvings before a row stops.
_C1 = 1e-4
_MAX_HALVINGS = 40
#: A row stops once its largest gradient entry or its accepted decrease falls below these
#: (torch.optim.LBFGS's ``tolerance_grad`` and ``tolerance_change``).
_TOL_GRAD = 1e-7
_TOL_CHANGE = 1e-9


def _dot(a, b):
    return (a * b).sum(axis=1)


def _direction(g, S, Y, rho, scale, newest_first):
    """``−H g`` by the two-loop recursion, per row; pairs with ``rho = 0`` are unused slots."""
    q = g.copy()
    alpha = np.zeros((len(g), len(newest_first)))
    for j, i in enumerate(newest_first):
        alpha[:, j] = rho[:, i] * _dot(S[:, i], q)
        q -= alpha[:, j, None] * Y[:, i]
    r = q * scale[:, None]
    for j in range(len(newest_first) - 1, -1, -1):
        i = newest_first[j]
        beta = rho[:, i] * _dot(Y[:, i], r)
        r += S[:, i] * (alpha[:, j] - beta)[:, None]
    return -r


def lbfgs(fun, theta, steps, memory=10):
    """Minimize ``E`` independent functions with L-BFGS, one row of ``theta`` each.

    Parameters
    ----------
    fun : callable
        ``fun(theta_rows, rows) -> (f, g)``: for parameters ``theta_rows`` (n, P) of the rows
        ``rows`` (n,) (indices into ``theta``), their values (n,) and gradients (n, P).
    theta : ndarray, shape (E, P)
        Starting points (not modified).
    steps : int
        Iterations at most (each one a direction and a line search).
    memory : int
        Curvature pairs kept per row.

    Returns
    -------
    theta : ndarray, shape (E, P)
        The last accepted point of each row; its value never exceeds the starting value.
    f : ndarray, shape (E,)
        The values there.
    iterations : ndarray of int, shape (E,)
        Accepted steps per row.

    Notes
    -----
    A step is accepted by backtracking from length 1 until Armijo's condition holds; a row
    whose line search fails, whose gradient vanishes or whose decrease stalls stops there.
    A pair with ``sᵀy ≤ 0`` (possible on the piecewise-quadratic loss of a ReLU net) is not
    stored, and a row whose direction is not a descent direction restarts from ``−g``.
    """
    theta = np.array(theta, dtype=float)
    E, P = theta.shape
    f, g = fun(theta, np.arange(E))
    S, Y = np.zeros((E, memory, P)), np.zeros((E, memory, P))
    rho = np.zeros((E, memory))
    scale = np.minimum(1.0, 1.0 / np.maximum(np.abs(g).sum(axis=1), 1e-300))  # torch's first step
    iterations = np.zeros(E, dtype=int)
    active = np.flatnonzero(np.abs(g).max(axis=1) > _TOL_GRAD)
    for k in range(steps):
        if not len(active):
            break
        slots = [(k - 1 - j) % memory for j in range(min(k, memory))]
        d = _direction(g[active], S[active], Y[active], rho[active], scale[active], slots)
        gd = _dot(g[active], d)
        uphill = gd >= 0
        if uphill.any():  # forget the history of these rows and go down the gradient
            rows = active[uphill]
            rho[rows] = 0.0
            d[uphill] = -g[rows] * np.minimum(1.0, 1.0 / np.abs(g[rows]).sum(axis=1))[:, None]
            gd[uphill] = _dot(g[rows], d[uphill])
        t = np.ones(len(active))
        f_new, g_new = np.empty(len(active)), np.empty((len(active), P))
        pending = np.arange(len(active))
        for _ in range(_MAX_HALVINGS):
            trial = theta[active[pending]] + t[pending, None] * d[pending]
            fp, gp = fun(trial, active[pending])
            ok = fp <= f[active[pending]] + _C1 * t[pending] * gd[pending]
            f_new[pending[ok]], g_new[pending[ok]] = fp[ok], gp[ok]
            pending = pending[~ok]
            if not len(pending):
                break
            t[pending] *= 0.5
        accepted = np.ones(len(active), dtype=bool)
        accepted[pending] = False
        rows = active[accepted]
        s = t[accepted, None] * d[accepted]
        y = g_new[accepted] - g[rows]
        sy = _dot(s, y)
        slot = k % memory
        S[rows, slot], Y[rows, slot] = s, y
        good = sy > 1e-10 * np.sqrt(_dot(s, s) * _dot(y, y))
        rho[rows, slot] = np.where(good, 1.0 / np.where(good, sy, 1.0), 0.0)
        scale[rows[good]] = sy[good] / _dot(y[good], y[good])
        decrease = f[rows] - f_new[accepted]
        theta[rows] += s
        f[rows], g[rows] = f_new[accepted], g_new[accepted]
        iterations[rows] += 1
        moving = (np.abs(g[rows]).max(axis=1) > _TOL_GRAD) & (decrease > _TOL_CHANGE) \
            & (np.abs(s).max(axis=1) > _TOL_CHANGE)
        active = rows[moving]
    return theta, f, iterations
