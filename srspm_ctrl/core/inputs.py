"""Checking the arguments of numpy-facing calls: shapes, types, finiteness, one named error each."""

import numbers

import numpy as np

from ..errors import InputError, InputTypeError, short

__all__ = ["as_points", "broadcast_points", "as_positive", "as_count"]

_REFUSED_TYPES = (str, bytes, bytearray, dict, set, frozenset)


def as_points(value, width, name, *, batch=True):
    """An argument as a float array of points: ``(width,)`` for one point, ``(N, width)`` for a batch.

    Parameters
    ----------
    value : array-like
        Real numbers: a (width,) vector, or with ``batch`` an (N, width) stack (N >= 1).
    width : int
        Entries per point.
    name : str
        The argument's name, for the error.
    batch : bool
        Accept an (N, width) stack.

    Returns
    -------
    points : (N, width) ndarray of float
        A new array (N = 1 for a single point).
    single : bool
        True when ``value`` was one point.

    Raises
    ------
    InputTypeError
        Not numbers (None, a string, a mapping, complex or boolean values, ...).
    InputError
        The wrong shape, or a non-finite entry (the error names the row of a batch).
    """
    if value is None or isinstance(value, _REFUSED_TYPES):
        raise InputTypeError(f"expected {width} real numbers, got {short(value)}", argument=name)
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - numpy raises many kinds for ragged or odd input
        raise InputTypeError(f"expected {width} real numbers, got {short(value)}", argument=name) from None
    if arr.dtype == object:
        try:
            arr = arr.astype(float)
        except (TypeError, ValueError):
            raise InputTypeError(f"expected {width} real numbers, got {short(value)}", argument=name) from None
    if np.iscomplexobj(arr):
        raise InputTypeError("complex numbers are not accepted (the imaginary part would be lost)", argument=name)
    if arr.dtype.kind not in "fiu":
        raise InputTypeError(f"expected real numbers, got {arr.dtype} values {short(value)}", argument=name)
    shapes = f"({width},)" + (f" or (N, {width})" if batch else "")
    if arr.ndim == 1 and arr.shape == (width,):
        single = True
        arr = arr.reshape(1, width)
    elif batch and arr.ndim == 2 and arr.shape[1] == width and arr.shape[0] >= 1:
        single = False
    else:
        raise InputError(f"expected shape {shapes}, got {arr.shape}", argument=name)
    arr = np.array(arr, dtype=float)
    bad = ~np.all(np.isfinite(arr), axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"non-finite entries {short(arr[row].tolist())}", argument=name,
                         row=None if single else row)
    return arr, single


def broadcast_points(named, widths):
    """Several point arguments checked by :func:`as_points` and broadcast to one row count.

    Parameters
    ----------
    named : dict of str -> array-like
        Argument name to value, in call order.
    widths : dict of str -> int

    Returns
    -------
    arrays : list of (N, width_i) ndarray
    single : bool
        True when every argument was a single point.

    Raises
    ------
    InputError
        Batches of different lengths.
    """
    checked = {name: as_points(value, widths[name], name) for name, value in named.items()}
    rows = {name: arr.shape[0] for name, (arr, single) in checked.items() if not single}
    counts = set(rows.values())
    if len(counts) > 1:
        raise InputError(f"batched arguments have different lengths {rows}", argument=next(iter(rows)))
    n = counts.pop() if counts else 1
    out = [np.repeat(arr, n, axis=0) if arr.shape[0] != n else arr for arr, _ in checked.values()]
    return out, not rows


def as_positive(value, name):
    """A finite number > 0 (a tolerance, a step) or InputTypeError/InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputTypeError(f"expected a positive number, got {short(value)}", argument=name)
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise InputError(f"expected a finite number > 0, got {short(value)}", argument=name)
    return value


def as_count(value, name, minimum=0):
    """An integer >= ``minimum`` (an iteration cap) or InputTypeError/InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputTypeError(f"expected an integer, got {short(value)}", argument=name)
    if value < minimum:
        raise InputError(f"expected an integer >= {minimum}, got {value}", argument=name)
    return int(value)
