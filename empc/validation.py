"""Argument checks for code built on empc: the validators empc itself uses, as a public face.

Each function coerces one argument to a float64 array (or a number), checks it, and raises an
error naming the argument when it does not fit: :class:`~empc.exceptions.ArgumentError` for a
wrong type (text, complex, ``None``), :class:`~empc.exceptions.DimensionError` for a wrong
shape and :class:`~empc.exceptions.InvalidValueError` for a wrong value (NaN, inf, out of range).
:class:`KeepsArraysReadOnly` is the mixin that keeps a frozen dataclass's arrays read-only,
also through pickling.
"""

from . import _validation
from ._validation import KeepsArraysReadOnly

__all__ = ["KeepsArraysReadOnly", "as_array", "as_count", "as_matrix", "as_points", "as_positive", "as_real_array",
           "as_vector", "read_only_view", "readonly"]


def as_array(x, name, shape):
    """``x`` as a read-only, finite float64 array of exactly ``shape``.

    Parameters
    ----------
    x : array_like
    name : str
        The argument's name, for the error message.
    shape : tuple of int or None
        ``None`` entries match any length: ``(None, 3)`` is any ``(n, 3)``.  The shape is
        checked before the entries, so a NaN never reads like a shape error.

    Returns
    -------
    ndarray, shape ``shape``
        A read-only copy.

    Raises
    ------
    ArgumentError
        On a non-numeric input.
    DimensionError
        On another shape.
    InvalidValueError
        On NaN / inf entries.
    """
    return _validation.as_array(x, name, shape)


def as_real_array(x, name):
    """``x`` as a float64 array of any shape, NaN and inf allowed (for outputs of user code,
    whose shape and values the caller checks).

    Parameters
    ----------
    x : array_like
    name : str
        The argument's name, for the error message.

    Returns
    -------
    ndarray
        A view where ``x`` is already float64, else a copy.

    Raises
    ------
    ArgumentError
        On complex values, text or ``None``.
    """
    return _validation.as_real_array(x, name)


def as_matrix(x, name, rows=None, cols=None, allow_empty_rows=False):
    """``x`` as a read-only, finite float64 matrix.

    Parameters
    ----------
    x : array_like
        2-D; a 0-D or 1-D input only where ``rows=1`` or ``cols=1`` makes its shape certain.
    name : str
        The argument's name, for the error message.
    rows, cols : int, optional
        Required numbers of rows and columns.
    allow_empty_rows : bool
        Accept a matrix with no rows.

    Returns
    -------
    ndarray, shape (rows, cols)
        A read-only copy.

    Raises
    ------
    ArgumentError
        On a non-numeric input.
    DimensionError
        On another shape.
    InvalidValueError
        On NaN / inf entries.
    """
    return _validation.as_matrix(x, name, rows=rows, cols=cols, allow_empty_rows=allow_empty_rows)


def as_vector(x, name, size=None):
    """``x`` as a read-only, finite float64 vector (a scalar becomes a vector of length 1).

    Parameters
    ----------
    x : array_like
    name : str
        The argument's name, for the error message.
    size : int, optional
        Required length.

    Returns
    -------
    ndarray, shape (size,)
        A read-only copy.

    Raises
    ------
    ArgumentError
        On a non-numeric input.
    DimensionError
        On another shape.
    InvalidValueError
        On NaN / inf entries.
    """
    return _validation.as_vector(x, name, size=size)


def as_points(X, dim, name="points", allow_single=True, copy=True):
    """A batch of points as a finite float64 array of shape ``(N, dim)``.

    Parameters
    ----------
    X : array_like, shape (N, dim), or (dim,) for one point
    dim : int
        The points' dimension.
    name : str
        The argument's name, for the error message.
    allow_single : bool
        Accept one point of shape ``(dim,)``, returned as ``(1, dim)``.
    copy : bool
        With ``False`` a float64 input is returned as is (a view), for read-only use.

    Returns
    -------
    ndarray, shape (N, dim)

    Raises
    ------
    ArgumentError
        On a non-numeric input.
    DimensionError
        On another shape.
    InvalidValueError
        On NaN / inf entries.
    """
    return _validation.as_points(X, dim, name=name, allow_single=allow_single, copy=copy)


def as_positive(x, name, strict=True):
    """``x`` as a finite float that is positive (non-negative with ``strict=False``).

    Parameters
    ----------
    x : real number
    name : str
        The argument's name, for the error message.
    strict : bool
        Refuse zero.

    Returns
    -------
    float

    Raises
    ------
    ArgumentError
        On a non-number (a bool and a string included).
    InvalidValueError
        On NaN, inf or a value out of range.
    """
    return _validation.as_positive(x, name, strict=strict)


def as_count(x, name, minimum=0):
    """``x`` as an ``int`` of at least ``minimum`` (a bool is refused, a numpy integer taken).

    Parameters
    ----------
    x : int
    name : str
        The argument's name, for the error message.
    minimum : int

    Returns
    -------
    int

    Raises
    ------
    ArgumentError
        On a non-integer (a bool included).
    InvalidValueError
        On a value below ``minimum``.
    """
    return _validation.as_count(x, name, minimum=minimum)


def readonly(arr):
    """A read-only float64 copy of ``arr``.

    Parameters
    ----------
    arr : array_like

    Returns
    -------
    ndarray
    """
    return _validation.readonly(arr)


def read_only_view(arr):
    """A read-only view of ``arr`` (no copy; ``arr`` itself stays writable if it was).

    Parameters
    ----------
    arr : array_like

    Returns
    -------
    ndarray
    """
    return _validation.read_only_view(arr)
