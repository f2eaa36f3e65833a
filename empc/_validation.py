"""The one place where user input is coerced to float64 arrays and checked.

Every public function validates its arguments here, once, and then trusts them.  What the
checks raise: :class:`~empc.ArgumentError` for what is not real and numeric (complex values,
text, ``None``, a bool where a number is asked for), :class:`~empc.DimensionError` for a wrong
or ragged shape, :class:`~empc.InvalidValueError` for NaN, inf and numbers out of range.
"""

import numbers
from collections.abc import Mapping

import numpy as np

from .exceptions import ArgumentError, DimensionError, InvalidValueError


def _as_float_array(x, name, copy=True):
    """``x`` as float64, refusing what a cast would change or invent.

    numpy would keep only the real part of complex values (with a warning), read strings such
    as ``"1.5"`` as numbers and turn ``None`` into NaN in object arrays; each is refused here.
    """
    given = type(x).__name__
    if not isinstance(x, np.ndarray):
        try:
            x = np.asarray(x)
        except ValueError as exc:  # numpy's "inhomogeneous shape": a ragged nested sequence
            raise DimensionError(f"{name} must be a rectangular array, got nested sequences of unequal "
                                 f"lengths") from exc
    kind = x.dtype.kind
    if kind == "c":
        raise ArgumentError(f"{name} must be real, got complex values (dtype {x.dtype})")
    if kind == "O":  # mixed Python objects: numpy would read None as NaN and "1.5" as 1.5
        bad = [v for v in x.flat if not isinstance(v, numbers.Real)]
        if bad:
            raise ArgumentError(f"{name} must hold real numbers only, got {bad[0]!r}")
        return np.array(x, dtype=np.float64)
    if kind not in "biuf":
        raise ArgumentError(f"{name} must be numeric array-like, got {given} of dtype {x.dtype}")
    return np.array(x, dtype=np.float64, copy=True) if copy else np.asarray(x, dtype=np.float64)


def _check_finite(arr, name):
    if not np.all(np.isfinite(arr)):
        first = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        where = f" (first at index {first[0] if len(first) == 1 else first})" if first else ""
        raise InvalidValueError(f"{name} contains NaN or inf{where}")


def as_real_array(x, name):
    """Return ``x`` as a float64 array of any shape, NaN and inf allowed.

    For outputs of user code (a policy's inputs), whose shape the caller checks.  Complex
    values, text and ``None`` are refused with :class:`~empc.ArgumentError`.
    """
    return _as_float_array(x, name, copy=False)


def as_array(x, name, shape):
    """Return ``x`` as a read-only finite float64 array of exactly ``shape``.

    ``shape`` is a tuple whose ``None`` entries match any length (``(None, 3)`` is any
    ``(n, 3)``); it is checked before the entries, so a NaN never reads like a shape error.
    """
    arr = _as_float_array(x, name)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise DimensionError(f"{name} must have shape {want}, got {arr.shape}")
    _check_finite(arr, name)
    arr.setflags(write=False)
    return arr


def as_matrix(x, name, rows=None, cols=None, allow_empty_rows=False):
    """Return ``x`` as a read-only finite float64 matrix of shape ``(rows, cols)``.

    Scalars are not promoted; a 1-D input is rejected (no silent column/row guessing),
    except that ``rows=1`` or ``cols=1`` allow a 0-D/1-D input of the matching length.
    """
    arr = _as_float_array(x, name)
    if arr.ndim == 0 and rows in (1, None) and cols in (1, None):
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1 and cols == 1 and rows in (None, arr.shape[0]):
        arr = arr.reshape(-1, 1)
    elif arr.ndim == 1 and rows == 1 and cols in (None, arr.shape[0]):
        arr = arr.reshape(1, -1)
    if arr.ndim != 2:
        raise DimensionError(f"{name} must be a 2-D matrix, got an array of shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise DimensionError(f"{name} must have {rows} rows, got shape {arr.shape}")
    if cols is not None and arr.shape[1] != cols:
        raise DimensionError(f"{name} must have {cols} columns, got shape {arr.shape}")
    if arr.shape[0] == 0 and not allow_empty_rows:
        raise DimensionError(f"{name} must not be empty, got shape {arr.shape}")
    _check_finite(arr, name)
    arr.setflags(write=False)
    return arr


def as_vector(x, name, size=None):
    """Return ``x`` as a read-only finite float64 vector of shape ``(size,)``."""
    arr = _as_float_array(x, name)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise DimensionError(f"{name} must be a 1-D vector, got an array of shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise DimensionError(f"{name} must have length {size}, got {arr.shape[0]}")
    _check_finite(arr, name)
    arr.setflags(write=False)
    return arr


def as_points(X, dim, name="points", allow_single=True, copy=True):
    """Return a batch of points as a float64 ``(N, dim)`` array.

    A single point of shape ``(dim,)`` is accepted when ``allow_single`` and returned as
    ``(1, dim)``; the caller decides whether to squeeze the result again.  Points must be
    finite: NaN is not a valid state.  With ``copy=False`` a float64 input is returned as
    is (a view), for read-only use on hot paths.
    """
    arr = _as_float_array(X, name, copy)
    if arr.ndim == 1 and allow_single and arr.shape[0] == dim:
        arr = arr.reshape(1, dim)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise DimensionError(f"{name} must have shape (N, {dim}), got {arr.shape}")
    _check_finite(arr, name)
    return arr


def _is_real_number(x):
    """A real scalar that is not a bool (``True`` as a tolerance or a count is a mistake)."""
    if isinstance(x, np.ndarray) and x.ndim == 0:
        x = x[()]
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def as_positive(x, name, strict=True):
    """Return ``x`` as a float that is positive (or non-negative when ``strict=False``).

    Raises
    ------
    ArgumentError
        If ``x`` is not a real number (a string, a bool, a complex number, an array).
    InvalidValueError
        If it is NaN, infinite or out of range.
    """
    if not _is_real_number(x):
        raise ArgumentError(f"{name} must be a real number, got {x!r}")
    val = float(x)
    if not np.isfinite(val) or (val <= 0 if strict else val < 0):
        kind = "positive" if strict else "non-negative"
        raise InvalidValueError(f"{name} must be a finite {kind} number, got {x!r}")
    return val


def as_count(x, name, minimum=0):
    """Return ``x`` as an ``int`` that is at least ``minimum`` (booleans are rejected).

    Raises
    ------
    ArgumentError
        If ``x`` is not an integer (``2.0`` and ``True`` are not).
    InvalidValueError
        If it is below ``minimum``.
    """
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)):
        raise ArgumentError(f"{name} must be an integer, got {x!r}")
    if x < minimum:
        raise InvalidValueError(f"{name} must be >= {minimum}, got {x}")
    return int(x)


def as_fixed(fixed, dim, name="fixed", free=None):
    """Check a map ``{coordinate index: value}`` of coordinates held fixed (a slice's plane).

    Parameters
    ----------
    fixed : Mapping
        Integer indices in ``[0, dim)`` (0-based) to finite real values.
    dim : int
        The ambient dimension.
    name : str
        The argument's name, for the error messages.
    free : int, optional
        Exactly this many coordinates must stay free; by default at least one.

    Returns
    -------
    index : ndarray of int, shape (k,)
        The fixed coordinates, increasing.
    value : ndarray, shape (k,)
        Their values.
    free : ndarray of int, shape (dim - k,)
        The other coordinates, increasing.

    Raises
    ------
    ArgumentError
        If ``fixed`` is not a mapping, a key is not an integer or a value not a real number.
    InvalidValueError
        If an index is out of range or a value is NaN or infinite.
    DimensionError
        If it leaves another number of coordinates free than ``free`` (or none).
    """
    if not isinstance(fixed, Mapping):
        raise ArgumentError(f"{name} must be a dict {{state index: value}}, got {type(fixed).__name__}")
    for key, val in fixed.items():
        if isinstance(key, (bool, np.bool_)) or not isinstance(key, (int, np.integer)):
            raise ArgumentError(f"{name}: every key must be an integer state index, got {key!r}")
        if not 0 <= key < dim:
            raise InvalidValueError(f"{name}: state index {key} is out of range [0, {dim})")
        if not _is_real_number(val):
            raise ArgumentError(f"{name}[{key}] must be a real number, got {val!r}")
        if not np.isfinite(float(val)):
            raise InvalidValueError(f"{name}[{key}] must be finite, got {val!r}")
    index = np.array(sorted(int(k) for k in fixed), dtype=int)
    n_free = dim - len(index)
    if free is None and n_free < 1:
        raise DimensionError(f"{name} must leave at least one of the {dim} states free, got all {dim} fixed")
    if free is not None and n_free != free:
        raise DimensionError(f"{name} must fix exactly {dim - free} of the {dim} states (leaving {free} free), "
                             f"got {len(index)} fixed: {index.tolist()}")
    value = np.array([float(fixed[k]) for k in index.tolist()])
    return index, value, np.setdiff1d(np.arange(dim), index)


def as_system(A, B):
    """``(A, B)`` of ``x⁺ = A x + B u`` as matrices: ``A`` square (nx, nx), ``B`` (nx, nu)."""
    A = as_matrix(A, "A")
    A = as_matrix(A, "A", rows=A.shape[0], cols=A.shape[0])
    return A, as_matrix(B, "B", rows=A.shape[0])


def readonly(arr):
    """Return a read-only float64 copy of ``arr``."""
    out = np.array(arr, dtype=np.float64, copy=True)
    out.setflags(write=False)
    return out


def read_only_view(arr):
    """A read-only view of ``arr`` (same dtype, no copy; ``arr`` itself keeps its flag)."""
    view = np.asarray(arr).view()
    view.setflags(write=False)
    return view


def _read_only_paths(value, path=(), out=None):
    """Paths (index tuples) to the read-only arrays in ``value`` and its nested tuples/lists.

    A list and plain recursion into containers only: with generators, pickling a region (its
    facet sources are tuples of tuples) spent three quarters of its time here.
    """
    out = [] if out is None else out
    if isinstance(value, np.ndarray):
        if not value.flags.writeable:
            out.append(path)
    elif isinstance(value, (tuple, list)):
        for i, item in enumerate(value):
            if isinstance(item, (np.ndarray, tuple, list)):
                _read_only_paths(item, path + (i,), out)
    return out


class KeepsArraysReadOnly:
    """Mixin for the frozen dataclasses (value types, DESIGN.md rule 3): read-only arrays.

    Classes without a ``__post_init__`` of their own get one that replaces each writable array
    field by a read-only view (the caller's array keeps its flag).  Pickling keeps the flags:
    numpy does not pickle ``writeable``, so without this a copy made by :mod:`pickle` (or sent
    to another process) would hold writable arrays.

    A class names in ``_FIELDS_WITHOUT_ARRAYS`` the container fields that never hold an
    array, which pickling then does not search (a region's facet sources, a tuple of tuples,
    took a third of the time of pickling it, and workers of the enumerator pickle thousands).
    """

    _FIELDS_WITHOUT_ARRAYS = ()

    def __post_init__(self):
        for name, value in list(vars(self).items()):
            if isinstance(value, np.ndarray) and value.flags.writeable:
                object.__setattr__(self, name, read_only_view(value))

    def __getstate__(self):
        state = dict(self.__dict__)
        skip = self._FIELDS_WITHOUT_ARRAYS
        state["_read_only_arrays"] = [(k,) + p for k, v in state.items() if k not in skip
                                      for p in _read_only_paths(v)]
        return state

    def __setstate__(self, state):
        state = dict(state)
        for name, *index in state.pop("_read_only_arrays", ()):
            arr = state[name]
            for i in index:
                arr = arr[i]
            arr.setflags(write=False)
        self.__dict__.update(state)
