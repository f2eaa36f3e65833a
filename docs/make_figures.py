"""Regenerate the README's figure: python docs/make_figures.py"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import empc  # noqa: E402
import learn  # noqa: E402
from empc import plotting  # noqa: E402
from learn.plotting import plot_net_regions  # noqa: E402


def main():
    mpc = empc.examples.double_integrator()
    part = empc.solve_explicit(mpc.mpqp)
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    rng = np.random.default_rng(0)
    train = learn.label_by_lookup(part, empc.hit_and_run(C, 50, rng=rng, thin=10))
    nets = learn.train_ensemble([train], 1.0, [0], learn.TrainConfig(max_epochs=3000))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    plotting.plot_partition(part, axes[0], color_by="law", labels=True)
    axes[0].set_title(f"exact partition: {len(part.regions)} regions, {part.n_laws} laws")
    plotting.plot_law(part, axes[1], resolution=300)
    axes[1].set_title("explicit law $u^*(x)$")
    regs = learn.linear_regions(nets.net(0), C)
    plot_net_regions(regs, axes[2], partition=part)
    axes[2].set_title(f"a 2-16-16-1 net (γ = 1, 50 samples): {len(regs)} regions")
    fig.tight_layout()
    out = Path(__file__).parent / "partition.png"
    fig.savefig(out, dpi=110)
    print("wrote", out)


if __name__ == "__main__":
    main()
