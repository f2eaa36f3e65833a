"""Accuracy of a learned law: the paper's NMSE, in linear and decibel scale."""

import numpy as np

from empc.validation import as_real_array
from empc.exceptions import DimensionError, InvalidValueError

__all__ = ["nmse", "to_db"]


def nmse(u_hat, u):
    r"""Normalized mean squared error, exactly as the paper defines it (Section 6):

    .. math::

        \mathrm{NMSE} = \frac{\mathrm E\,\|\hat u - u\|_2^2}{\mathrm E\,\|u\|_2^2}

    with :math:`\mathrm E` the average over the samples.

    Parameters
    ----------
    u_hat, u : array_like, shape (n, nu)

    Returns
    -------
    float

    Raises
    ------
    ArgumentError
        If an argument is not a real array (complex values included).
    DimensionError
        On mismatched shapes.
    InvalidValueError
        On non-finite entries, or ``u ≡ 0`` (the ratio is undefined).
    """
    u_hat, u = as_real_array(u_hat, "u_hat"), as_real_array(u, "u")
    if u_hat.shape != u.shape or u.ndim != 2:
        raise DimensionError(f"u_hat and u must have the same (n, nu) shape, got {u_hat.shape} and {u.shape}")
    if not (np.all(np.isfinite(u_hat)) and np.all(np.isfinite(u))):
        raise InvalidValueError("u_hat and u must be finite")
    power = np.mean(np.sum(u * u, axis=1))
    if power == 0:
        raise InvalidValueError("NMSE is undefined when every target u is zero")
    return float(np.mean(np.sum((u_hat - u) ** 2, axis=1)) / power)


def to_db(ratio):
    """``10 log10(ratio)``: a power ratio in decibels."""
    return 10.0 * np.log10(ratio)
