"""learn: ReLU networks that imitate explicit MPC laws from values and gradients.

Imports :mod:`empc` (never the other way round) and torch.
"""

from .data import Dataset, label_by_lookup, label_by_online_qp

__all__ = [
    "Dataset",
    "label_by_lookup",
    "label_by_online_qp",
]
