"""The input normaliser shared by every array-taking public function (internal).

One place decides what counts as a usable numeric input, so every dynamics,
kinematics and control entry refuses the same things the same way, and every
compiled route receives exactly one kind of array:

* any array-like (lists, tuples, 0-d values, ``np.matrix`` and other ndarray
  subclasses, read-only, strided, Fortran-ordered and non-native byte order
  arrays, ``int``/``float16``/``float32``/``float64``) becomes a plain,
  native-byte-order, C-contiguous ``float64`` :class:`numpy.ndarray`
  (``np.asarray``, never ``np.asanyarray``: an ``np.matrix`` keeps two
  dimensions under indexing and gave wrong answers); the caller's array is
  read, never written;
* ``complex`` (even with a zero imaginary part), ``object`` (``None``,
  ``Decimal``, mixed lists), text and ``bool`` arrays are refused with
  :class:`~ppm_pin.errors.InputTypeError`, as is a masked array with masked
  entries (its hidden values would be read);
* NaN and infinity are refused (:class:`~ppm_pin.errors.NonFiniteInputError`);
* a result that is not finite although its inputs were (float64 overflow,
  e.g. a velocity of 1e200 m/s squared) is refused by
  :func:`require_finite_result` (:class:`~ppm_pin.errors.ModelEvaluationError`).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import (
    ArgumentTypeError,
    InputShapeError,
    InputTypeError,
    ModelEvaluationError,
    NonFiniteInputError,
    ParameterError,
)

_SMALL = 64  # below this many entries a Python sum of the list beats a numpy reduction


def sum_is_finite(arr: np.ndarray) -> bool:
    """True when the sum of ``arr`` is finite, which proves every entry finite (one cheap pass).

    False does not prove an entry non-finite (a sum of large finite values can overflow):
    callers then run the exact ``np.isfinite`` check.
    """
    if arr.size <= _SMALL:
        return math.isfinite(sum(arr.ravel().tolist()))
    return math.isfinite(np.add.reduce(arr, axis=None))


def _index_text(arr: np.ndarray, mask: np.ndarray) -> str:
    bad = np.argwhere(mask)[0] if mask.ndim else ()
    return f" at index {tuple(int(i) for i in bad)}" if len(bad) else ""


def _refuse_kind(arr: np.ndarray, value, name: str, expected: str) -> None:
    kind = arr.dtype.kind
    if kind == "c":
        imaginary = arr.imag != 0.0
        if np.any(imaginary):
            where = _index_text(arr, imaginary)
            v = arr[tuple(np.argwhere(imaginary)[0])] if arr.ndim else arr[()]
            raise InputTypeError(
                f"{name} must be real: got the complex value {complex(v)!r}{where}; pass the real part "
                "explicitly if dropping the imaginary part is intended"
            )
        raise InputTypeError(
            f"{name} must be a real (float or int) array of {expected}, got a complex array (dtype "
            f"{arr.dtype}) whose imaginary parts are zero; pass its real part (np.real(...)) explicitly"
        )
    if kind == "b":
        raise InputTypeError(
            f"{name} must be a numeric array of {expected} holding real numbers, got booleans"
        )
    if kind == "O":
        flat = arr.reshape(-1)
        bad = next(
            (x for x in flat if not isinstance(x, numbers.Real) or isinstance(x, (bool, np.bool_))), None
        )
        example = bad if bad is not None else (flat[0] if len(flat) else None)
        raise InputTypeError(
            f"{name} must be a numeric array of {expected} holding real numbers, got an object array "
            f"(holding {example!r}, {type(example).__name__}); convert it first, e.g. "
            "np.asarray(value, dtype=float)"
        )
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    raise InputTypeError(
        f"{name} must be a numeric array of {expected} holding real numbers, got {text} (dtype {arr.dtype})"
    )


def as_real_array(value, name: str, expected: str = "any shape") -> np.ndarray:
    """``value`` as a plain, native-byte-order, C-contiguous ``float64`` ndarray (no shape or finiteness check).

    Raises :class:`InputTypeError` for complex, boolean, object and text
    values and masked arrays with masked entries, and :class:`InputShapeError`
    for ragged nested lists. ``expected`` names the shape for the message (e.g.
    ``"shape (..., 2)"``). A plain C-contiguous native ``float64`` array is
    returned as it is (no copy).
    """
    if type(value) is np.ndarray:
        arr = value
    else:
        if isinstance(value, np.ma.MaskedArray) and np.ma.is_masked(value):
            raise InputTypeError(
                f"{name} is a masked array with masked entries; fill them (value.filled(...)) or pass "
                "the unmasked values"
            )
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError) as exc:  # ragged nesting
            raise InputShapeError(f"{name} must be a numeric array of {expected}, got {value!r}") from exc
    if arr.dtype.kind not in "iuf":
        _refuse_kind(arr, value, name, expected)
    if arr.dtype is _F8 and arr.flags.c_contiguous:
        return arr
    return np.require(arr, dtype=np.float64, requirements="C")


_F8 = np.dtype(np.float64)


def as_state_array(value, name: str, size: int = 2) -> np.ndarray:
    """Return ``value`` as a float array of shape ``(..., size)``.

    Raises :class:`InputTypeError` for values that are not real numbers
    (see :func:`as_real_array`), :class:`InputShapeError` when the last axis
    is not ``size`` and :class:`NonFiniteInputError` when any entry is NaN or
    infinite.
    """
    if type(value) is np.ndarray and value.dtype is _F8 and value.flags.c_contiguous:
        # The common case, kept cheap (this runs on every dynamics call): one state of the right
        # size whose sum is finite holds no NaN or infinity (a sum that overflows takes the full check).
        if value.ndim == 1 and value.shape[0] == size and sum_is_finite(value):
            return value
        arr = value
    else:
        arr = as_real_array(value, name, f"shape (..., {size})")
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise InputShapeError(f"{name} must have shape ({size},) or (N, {size}), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise NonFiniteInputError(
            f"{name} must be finite, got {float(arr[tuple(bad)])!r} at index {tuple(int(i) for i in bad)}"
        )
    return arr


def broadcast_states(*arrays: np.ndarray, names: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    """Broadcast state arrays to a common leading shape, with a clear error."""
    try:
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
    except ValueError as exc:
        shapes = ", ".join(f"{n}{a.shape}" for n, a in zip(names, arrays))
        raise InputShapeError(f"leading (batch) dimensions do not match: {shapes}") from exc
    return tuple(np.broadcast_to(a, lead + a.shape[-1:]) for a in arrays)


def require_finite_result(result: np.ndarray, what: str, states: dict[str, np.ndarray]) -> np.ndarray:
    """Return ``result`` if every entry is finite, else raise :class:`ModelEvaluationError`.

    ``result`` has a leading batch dimension ``(N, ...)`` matching the
    ``(N, k)`` arrays of ``states`` (``{"q": ..., "qd": ...}``); the message
    names the first state whose result is not finite. The inputs were finite
    (checked on the way in), so this is float64 overflow of absurd but finite
    values (e.g. ``|qd| = 1e200`` m/s, whose square is infinite).
    """
    finite = np.isfinite(result)
    if finite.all():
        return result
    row = int(np.argmax(~finite.reshape(finite.shape[0], -1).all(axis=1)))
    at = ", ".join(f"{k} = {np.asarray(v)[row].tolist()}" for k, v in states.items())
    raise ModelEvaluationError(
        f"{what} is not finite at state {row} ({at}) although the inputs are: the values overflow "
        "float64 (check their magnitudes and units)"
    )


def real_scalar(value, name: str, unit: str = "") -> float:
    """``value`` as a Python float, or :class:`ArgumentTypeError` when it is not a real number.

    Accepts ``int``, ``float`` and numpy scalars (and ``inf``/NaN: range and
    finiteness are the caller's to check); refuses ``bool``, text, ``None``,
    complex numbers and arrays.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        unit_text = f" [{unit}]" if unit else ""
        raise ArgumentTypeError(
            f"{name}{unit_text} must be a real number, got {value!r} ({type(value).__name__})"
        )
    return float(value)


def as_flag(value, name: str) -> bool:
    """``value`` as a Python bool, or :class:`ArgumentTypeError` naming it unless it is ``True``/``False``
    (a numpy bool included): ``"no"``, ``0`` or ``None`` are refused, not taken by truthiness."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentTypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def whole_number(value, name: str, minimum: int = 1, what: str = "") -> int:
    """``value`` as a Python int ``>= minimum``, or :class:`~ppm_pin.errors.ParameterError` naming it.

    Refuses ``bool``, floats (also ``2.0``: a count is not a measurement), text and ``None``.
    ``what`` says what is counted, for the message.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        about = f" ({what})" if what else ""
        raise ParameterError(f"{name}{about} must be an integer >= {minimum}, got {value!r}")
    return int(value)
