"""Training throughput: the vectorized ensemble against a plain one-net-at-a-time PyTorch loop.

Run:  python benchmarks/bench_training.py [--epochs 50]

1. The cost of one loss-and-gradient step of the Sobolev loss for one net on a mini-batch of
   five, with the input Jacobian computed three ways in torch (double backpropagation,
   ``torch.func.vmap(jacrev)``, the analytic masked-weight product of
   ``learn.input_jacobian``), next to the ensemble's hand-written numpy kernel per net.
2. The paper's 120 nets (3 set sizes × 4 γ × 10 nets, batch 5, Adam) on the same truncated
   schedule: ``train_ensemble`` once, and ``train_reference`` (nn.Module + optim.Adam) for
   each net in turn; the results agree to rounding, and the ratio of wall times is printed.
"""

import argparse
import platform
import time

import numpy as np
import torch

import empc
import learn
from learn.ensemble import (
    ParameterLayout,
    sobolev_loss_and_grad,
    stack_inputs,
    stack_targets,
)
from learn.models import init_parameters, set_parameters
from learn.train import TrainConfig, train_ensemble, train_reference


def time_per_call(fn, repeats):
    fn()
    t = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t) / repeats


def jacobian_methods(hidden, repeats=2000):
    rng = np.random.default_rng(0)
    net = set_parameters(learn.mlp(2, 1, hidden), init_parameters(2, 1, hidden, rng))
    x = torch.tensor(rng.normal(size=(5, 2)))
    u = torch.tensor(rng.normal(size=(5, 1)))
    du = torch.tensor(rng.normal(size=(5, 1, 2)))

    def double_backprop():
        xr = x.clone().requires_grad_(True)
        y = net(xr)
        (J,) = torch.autograd.grad(y.sum(), xr, create_graph=True)   # nu = 1: J = ∂y/∂x
        loss = ((u - y) ** 2).sum() + ((du[:, 0] - J) ** 2).sum()
        net.zero_grad()
        loss.backward()

    def func_jacrev():
        J = torch.func.vmap(torch.func.jacrev(net))(x)
        loss = ((u - net(x)) ** 2).sum() + ((du - J) ** 2).sum()
        net.zero_grad()
        loss.backward()

    def analytic():
        net.zero_grad()
        learn.sobolev_loss(net, x, u, du, 1.0).backward()

    E = 120
    layout = ParameterLayout((2, *hidden, 1))
    theta = layout.pack([init_parameters(2, 1, hidden, rng) for _ in range(E)])
    S = stack_inputs(rng.normal(size=(E, 2, 5)))
    T, Wt = stack_targets(rng.normal(size=(E, 1, 5)), rng.normal(size=(E, 1, 5, 2)), np.ones((E, 5)), np.ones(E))
    out = {name: time_per_call(fn, repeats) for name, fn in
           (("double backprop", double_backprop), ("torch.func jacrev", func_jacrev), ("analytic product", analytic))}
    out["ensemble kernel, per net (E=120)"] = time_per_call(
        lambda: sobolev_loss_and_grad(layout, theta, S, T, Wt, 5), repeats // 4) / E
    return out


def paper_datasets(rng):
    mpc = empc.examples.double_integrator()
    part = empc.solve_explicit(mpc.mpqp)
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    datasets, gammas, seeds = [], [], []
    for s in (25, 50, 100):
        sets = [learn.label_by_lookup(part, empc.paper_hit_and_run(C, s, rng=rng)) for _ in range(10)]
        for g in (0.0, 0.1, 1.0, 10.0):
            datasets += sets
            gammas += [g] * 10
            seeds += list(range(len(seeds), len(seeds) + 10))
    return datasets, gammas, seeds


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--epochs", type=int, default=50, help="truncated epoch cap for the comparison")
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d')}, {platform.processor() or platform.machine()}, numpy {np.__version__}, "
          f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    hidden = learn.DEFAULT_HIDDEN
    print(f"\n## one Sobolev-loss gradient step, batch of 5, net 2-{'-'.join(map(str, hidden))}-1")
    for name, sec in jacobian_methods(hidden).items():
        print(f"{name:>34}: {sec * 1e6:8.1f} µs")

    datasets, gammas, seeds = paper_datasets(np.random.default_rng(0))
    config = TrainConfig(max_epochs=args.epochs)
    print(f"\n## 120 nets, the paper's protocol truncated to {args.epochs} epochs")
    ens = train_ensemble(datasets, gammas, seeds, config)
    t = time.perf_counter()
    ref = [train_reference(d, g, s, config) for d, g, s in zip(datasets, gammas, seeds)]
    t_ref = time.perf_counter() - t
    diff = max(np.abs(W - W1).max() for i, r in enumerate(ref) for (W, _), (W1, _) in zip(ens.params[i], r.params[0]))
    print(f"ensemble: {ens.wall_time:7.2f} s   plain loop: {t_ref:7.2f} s   speed-up {t_ref / ens.wall_time:6.1f}x"
          f"   (max weight difference {diff:.1e})")


if __name__ == "__main__":
    main()
