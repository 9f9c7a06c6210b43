"""Property-based checks of the public API (hypothesis): any input gives a right answer or a PPMError.

Inputs are drawn over shapes, dtypes (int, float32, float64, bool, complex,
object), NaN/inf, read-only and non-contiguous arrays and the edges of the
actuator box. The properties:

* a call either returns finite arrays of the documented shape, equal to the
  answer for the same values as a plain C-contiguous float64 array, or raises
  a :class:`~ppm_pin.errors.PPMError` (never a bare ``TypeError``,
  ``ValueError``, ``IndexError`` or a NaN);
* inputs are never written to.

The profile is derandomised with few examples so the suite is reproducible
and takes seconds; ``pytest --hypothesis-profile=thorough`` (or ``HYPOTHESIS_PROFILE=thorough``)
searches longer (the profiles: tests/conftest.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ppm_pin import (
    Parameters,
    ReferenceModel,
    example_file,
    forward_kinematics,
    in_workspace,
    inverse_kinematics,
    jacobian,
    load,
)
from ppm_pin.errors import PPMError
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.symbolic import derived_model

pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")

# profiles: tests/conftest.py ("ci" by default, --hypothesis-profile=thorough for a long search)

P = Parameters.paper()
DERIVED = derived_model(P)
REFERENCE = ReferenceModel(P)
LO, HI = np.array(P.actuator_lower), np.array(P.actuator_upper)

DTYPES = st.sampled_from([np.float64, np.float32, np.int64, np.bool_, np.complex128, object])
SHAPES = st.sampled_from([(2,), (1, 2), (3, 2), (2, 1, 2), (3,), (0, 2), (), (2, 3)])


def _box_value(draw, dtype):
    """A value near or inside the box (edges included), or a special float."""
    kind = draw(st.sampled_from(["inside", "edge", "outside", "special"]))
    axis = draw(st.integers(0, 1))
    if kind == "inside":
        return draw(st.floats(float(LO[axis]), float(HI[axis])))
    if kind == "edge":
        return float(draw(st.sampled_from([LO[axis], HI[axis], LO[axis] - 1e-9, HI[axis] + 1e-9])))
    if kind == "outside":
        return draw(st.floats(-1.0, 1.0))
    return draw(
        st.sampled_from([np.nan, np.inf, -np.inf, 1e200, -1e200, 1e300, -1e300, 1e-300, 5e-324, -0.0, 0.0])
    )


@st.composite
def arrays(draw, q_like: bool = True):
    """An input array of any dtype, shape and memory layout."""
    dtype = draw(DTYPES)
    shape = draw(SHAPES)
    n = int(np.prod(shape)) if shape else 1
    values = [_box_value(draw, dtype) if q_like else draw(st.floats(-1e3, 1e3)) for _ in range(n)]
    base = np.array(values, dtype=float).reshape(shape)
    if dtype is np.complex128:
        imag = draw(st.sampled_from([0.0, 1e-12]))
        arr = base.astype(complex) + 1j * imag
    elif dtype is object:
        arr = base.astype(object)
        if n and draw(st.booleans()):
            arr.reshape(-1)[0] = draw(st.sampled_from([None, "0.08", 1j, True]))
    elif dtype in (np.int64, np.bool_):
        with np.errstate(invalid="ignore"):
            arr = np.nan_to_num(base).astype(dtype)
    else:
        with np.errstate(over="ignore", invalid="ignore"):
            arr = base.astype(dtype)
    layout = draw(
        st.sampled_from(["plain", "read-only", "strided", "list", "matrix", "big-endian", "fortran"])
    )
    if layout == "matrix" and arr.ndim <= 2 and arr.dtype.kind in "iufcb":
        return np.matrix(arr)  # two dimensions: a (2,) state becomes a batch of one, (1, 2)
    if layout == "big-endian" and arr.dtype.kind in "iufc":
        return arr.astype(arr.dtype.newbyteorder(">"))
    if layout == "fortran" and arr.ndim >= 2:
        return np.asfortranarray(arr)
    if layout == "read-only":
        arr = arr.copy()
        arr.setflags(write=False)
    elif layout == "strided" and arr.ndim:
        wide = np.repeat(arr, 2, axis=-1)
        arr = wide[..., ::2]
    elif layout == "list":
        return arr.tolist()
    return arr


def _plain(value):
    """The same values as a C-contiguous float64 array, or None when they are not plain reals."""
    arr = np.asarray(value)
    if arr.dtype.kind in "iuf":
        return np.array(arr, dtype=np.float64, order="C")
    return None  # complex, object, bool and text are refused (issue 24), whatever their values


def _fingerprint(a: np.ndarray):
    return repr(a.tolist()) if a.dtype == object else a.tobytes()


def _call(fn, *args):
    """fn(*args) -> result, or None when it raised a PPMError; anything else fails the test."""
    snapshot = [_fingerprint(a) if isinstance(a, np.ndarray) else None for a in args]
    try:
        with np.errstate(all="ignore"):
            out = fn(*args)
    except PPMError:
        out = None
    for a, before in zip(args, snapshot):
        if before is not None:
            assert _fingerprint(a) == before, "an input was modified"
    return out


def _check_against_plain(fn, args, out):
    plain = [_plain(a) for a in args]
    if any(p is None for p in plain):
        assert out is None, f"accepted a non-real input: {args!r}"
        return
    expected = _call(fn, *plain)
    if out is None:
        assert expected is None, f"refused {args!r} but accepted the same values as float64"
        return
    for o, e in zip(
        out if isinstance(out, tuple) else (out,), expected if isinstance(expected, tuple) else (expected,)
    ):
        assert np.all(np.isfinite(o)), f"non-finite result for {args!r}"
        np.testing.assert_array_equal(o, e)


@pytest.mark.parametrize("model", [DERIVED, REFERENCE], ids=["derived", "reference"])
@pytest.mark.parametrize("method", ["bias", "forward_dynamics", "inverse_dynamics"])
@given(q=arrays(), qd=arrays(q_like=False), w=arrays(q_like=False))
def test_dynamics_answer_right_or_raise_a_ppm_error(model, method, q, qd, w):
    fn = getattr(model, method)
    args = (q, qd) if method == "bias" else (q, qd, w)
    out = _call(fn, *args)
    _check_against_plain(fn, args, out)
    if out is not None:
        lead = np.broadcast_shapes(*(np.shape(a)[:-1] for a in args))
        assert out.shape == lead + (2,)


FIVE_BAR = load(example_file("five_bar"))
FIVE_BAR_U = FIVE_BAR.independent_coordinates(FIVE_BAR.q_reference)


@st.composite
def chain_arrays(draw, around=None):
    """A five-bar state (near its reference when ``around``), any dtype, shape, layout and magnitude."""
    arr = draw(arrays(q_like=False))
    if around is None or not isinstance(arr, np.ndarray) or arr.dtype.kind != "f" or not arr.size:
        return arr
    return (arr * 1e-3 + around).astype(arr.dtype) if arr.shape[-1:] == (2,) else arr


@pytest.mark.parametrize("method", ["mass_matrix", "bias", "forward_dynamics", "inverse_dynamics"])
@given(q=chain_arrays(around=FIVE_BAR_U), qd=chain_arrays(), w=chain_arrays())
def test_a_loaded_mechanism_answers_right_or_raises_a_ppm_error(method, q, qd, w):
    """The five-bar file through the same property: the plain float64 answer or a typed error.

    A warm-started data's results differ in the last bits with its call history, so the calls go
    through a history-free data (``create_data(warm_start=False)``): the same input, the same bits.
    """
    data = FIVE_BAR.create_data(warm_start=False)

    def fn(*args):
        return getattr(FIVE_BAR, method)(*args, data=data)

    args = {"mass_matrix": (q,), "bias": (q, qd)}.get(method, (q, qd, w))
    out = _call(fn, *args)
    _check_against_plain(fn, args, out)


@given(q=arrays())
def test_mass_matrix_is_symmetric_positive_definite_where_defined(q):
    out = _call(DERIVED.mass_matrix, q)
    _check_against_plain(DERIVED.mass_matrix, (q,), out)
    if out is not None and out.size:
        np.testing.assert_allclose(out, np.swapaxes(out, -1, -2), rtol=0, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(out.reshape(-1, 2, 2)) > 0.0)


@pytest.mark.parametrize("fn", [forward_kinematics, jacobian, in_workspace], ids=lambda f: f.__name__)
@given(q=arrays())
def test_kinematics_answer_right_or_raise_a_ppm_error(fn, q):
    _check_against_plain(fn, (q,), _call(fn, q))


@given(xy=arrays(q_like=False))
def test_inverse_kinematics_answers_right_or_raises(xy):
    _check_against_plain(inverse_kinematics, (xy,), _call(inverse_kinematics, xy))


@given(t=arrays(q_like=False))
def test_trajectory_samples_are_finite_or_refused(t):
    traj = paper_move()
    out = _call(traj.sample, t)
    _check_against_plain(traj.sample, (t,), out)
