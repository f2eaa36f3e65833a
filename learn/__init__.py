"""learn: ReLU networks that imitate explicit MPC laws from values and gradients.

Imports :mod:`empc` (never the other way round) and torch.
"""

from .codegen import to_c
from .data import Dataset, label_by_lookup, label_by_online_qp
from .experiments import ExperimentConfig, run_experiment
from .horizon import first_input_policy
from .losses import sobolev_loss
from .metrics import nmse, to_db
from .models import DEFAULT_HIDDEN, input_jacobian, mlp
from .regions import (
    ActivationRegion,
    NetRegions,
    PartitionComparison,
    compare_with_partition,
    linear_regions,
)
from .train import TrainConfig, TrainedNets, train_ensemble, train_reference

__all__ = [
    "ActivationRegion",
    "DEFAULT_HIDDEN",
    "NetRegions",
    "PartitionComparison",
    "compare_with_partition",
    "linear_regions",
    "Dataset",
    "ExperimentConfig",
    "TrainConfig",
    "TrainedNets",
    "first_input_policy",
    "input_jacobian",
    "label_by_lookup",
    "label_by_online_qp",
    "mlp",
    "nmse",
    "run_experiment",
    "sobolev_loss",
    "to_c",
    "to_db",
    "train_ensemble",
    "train_reference",
]
