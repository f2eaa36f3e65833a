"""benchmarks/study_stalls.py's parts 2 and 3 (issue 17), at a few epochs: the figures they
print are the ones a direct training gives."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from learn import TrainConfig, train_ensemble

EPOCHS = 20  # a few epochs: the checks are of bookkeeping, not of the fit


@pytest.fixture(scope="module")
def study():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "study_stalls.py"
    spec = importlib.util.spec_from_file_location("study_stalls", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, module.Problem()


def direct_cell(study, config, size, d):
    """Draw ``d``'s cell dB and per-net dB on its own test set, trained here."""
    module, problem = study
    train, tests = module.draw_data(problem, size, d, 1)
    nets = train_ensemble(train, 1.0, module.net_seeds(d), config)
    return module.cell_db(nets, range(module.NETS), tests[0])


def test_targets_keep_the_improved_preset_weight_decay_and_summarize_the_draws(study):
    module, problem = study
    config = TrainConfig.improved(max_epochs=EPOCHS)
    summary = module.targets(problem, [25], 2, 1, EPOCHS, [config], trainings=("improved",))
    (row,) = summary
    assert row["pairs"] == 4 and row["draws"] == 2
    for d in range(2):
        db, cell = direct_cell(study, config, 25, d)
        # the preset's weight decay 1e-3 is kept (a default of 0 used to replace it)
        assert row["cell_db"][d] == pytest.approx(cell, abs=1e-9)
        assert row["spread_db"][d] == pytest.approx(db.max() - db.min(), abs=1e-9)
    assert row["draws_beating"] == int((row["cell_db"] < row["paper_db"]).sum())
    no_decay = direct_cell(study, TrainConfig.improved(max_epochs=EPOCHS, weight_decay=0.0), 25, 0)[1]
    assert abs(no_decay - row["cell_db"][0]) > 1e-3
    # an explicit value replaces the decay, and two epoch caps are two trainings
    two = module.targets(problem, [25], 1, 0, EPOCHS, [config, TrainConfig.improved(max_epochs=2 * EPOCHS)],
                         trainings=("improved",), decays=(0.0,))
    assert [r["training"] for r in two] == [f"improved {EPOCHS} ep, wd 0", f"improved {2 * EPOCHS} ep, wd 0"]
    assert two[0]["cell_db"][0] == pytest.approx(no_decay, abs=1e-9) and two[0]["pairs"] == 1


def test_decompose_starts_from_part_two_nets_and_bounds_the_oracle(study):
    module, problem = study
    config = TrainConfig.improved(max_epochs=EPOCHS)
    (row,) = module.decompose(problem, [25], 1, 3, config, 3)
    db, cell = direct_cell(study, config, 25, 3)
    # initialization 0 of each set is part 2's net (same seed; nets train independently)
    assert row["draw"] == 3 and row["cell_first"] == pytest.approx(cell, abs=1e-6)
    assert row["first"] == pytest.approx(db.max() - db.min(), abs=1e-6)
    # each set's best initialization by test error is at least as good as any other choice
    assert row["cell_best"] <= min(row["cell_first"], row["cell_kept3"]) + 1e-12
    assert 0 <= row["within_median"] <= row["within_max"]
    assert np.isfinite([row[k] for k in ("kept3", "kept_all", "between_median", "between_best")]).all()
