"""Every public array-taking method meets the input normaliser before any compiled route (issue 24).

The surface is found, not listed: every public model class of the package (a test fails when one
has no instance here), every public method of each instance whose parameters are named as states
or forces, and the public functions of :mod:`ppm_pin.paper.kinematics`. Each is called with the array
kinds real callers pass (``np.matrix``, big-endian, Fortran-ordered, strided, read-only, float32,
lists) and:

* the answer equals the answer for the same values as a plain C-contiguous native float64
  ``ndarray`` (bit for bit), or both raise the same :class:`~ppm_pin.errors.PPMError` type;
* every array that reaches a compiled route (the closed-chain core's ``ChainData``, the compiled
  closed forms) is an exact ``ndarray``, native-endian, C-contiguous float64: spies on those
  routes fail the test otherwise.

Before the normaliser, ``forward_kinematics(np.matrix([[0.08, 0.14]]))`` returned
``[[0.0732, 0.0732]]`` (values that changed between calls, and segmentation faults in some runs),
and a derived model's ``mass_matrix(np.matrix(...))`` ended in a bare numpy ``ValueError``.
"""

from __future__ import annotations

import copy
import inspect
import warnings
from pathlib import Path

import numpy as np
import pytest

import ppm_pin
import ppm_pin.paper.kinematics as kinematics
from ppm_pin import ClosedChainModel, ReferenceModel, load
from ppm_pin.errors import PPMError
from ppm_pin.paper.symbolic import derived_model, paper_model

MECHANISM_DIR = Path(__file__).parent / "mechanisms"
pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")

ARRAY_PARAMETERS = {"q", "qd", "qdd", "F", "q_full", "qa", "xy", "v", "tau", "a", "x"}
"""Parameter names that take states, velocities, accelerations or forces."""

SKIP_METHODS = {
    # take full tree configurations of nq (not independent coordinates), covered by the loops below
    "closure_residual",
    "closure_error",
    "closure_jacobian",
    "frame_position",
    "dynamics_from_full_state",
    "independent_coordinates",
    "joint_positions",
    # integrators take a time step and a count besides states (test_rk4_held covers them)
    "rk4_held",
    "integrate",
}


def _convention_adapted():
    from ppm_pin.paper.models.convention import ConventionAdapted
    from ppm_pin.paper.validation.conventions import RowConvention

    return ConventionAdapted(paper_model(), RowConvention((1, -1), (0, 1)), name="printed, undone")


def _term_model():
    from ppm_pin.paper.symbolic import TermModel

    from .validation_models import correct_terms

    return TermModel(correct_terms())


def _perturbed_plant():
    from ppm_pin import Parameters
    from ppm_pin.paper.symbolic.perturbed import PERTURBED_PARAMETERS, PerturbedPlantModel

    return PerturbedPlantModel(Parameters.paper(), np.full((1, len(PERTURBED_PARAMETERS)), 1.05))


def _function_model():
    from ppm_pin.models import from_functions

    return from_functions(
        lambda q: np.array([[2.0 + np.cos(q[1]), 0.3], [0.3, 1.0]]),
        lambda q, v: np.array([v[0] * v[1] * np.sin(q[1]), 9.81 * np.cos(q[0])]),
        coordinates=("shoulder", "elbow"),
        name="two callables",
    )


def _factories():
    five_bar = lambda: load(ppm_pin.example_file("five_bar"))  # noqa: E731
    return {
        "ConventionAdapted": _convention_adapted,
        "TermModel": _term_model,
        "PerturbedPlantModel": _perturbed_plant,
        "FunctionModel": _function_model,
        "ReferenceModel": ReferenceModel,
        "DerivedModel": derived_model,
        "PaperModel": paper_model,
        "ClosedChainModel:five_bar": five_bar,
        "ClosedChainModel:tripod": lambda: load(MECHANISM_DIR / "tripod_urdfplus.urdf"),
    }


MODELS = _factories()


def _public_model_classes():
    """Every class in a public ``__all__`` of the package that has the model interface's methods."""
    import importlib
    import pkgutil

    found = {}
    for info in pkgutil.walk_packages(ppm_pin.__path__, "ppm_pin."):
        if any(part.startswith("_") for part in info.name.split(".")) or ".cli" in info.name:
            continue
        try:
            module = importlib.import_module(info.name)
        except ImportError:
            continue
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name, None)
            if getattr(obj, "_is_protocol", False):  # DynamicsModel, DifferentiableModel: interfaces
                continue
            if inspect.isclass(obj) and all(
                callable(getattr(obj, m, None)) for m in ("mass_matrix", "dynamics")
            ):
                found[obj.__name__] = obj
    return found


def test_every_public_model_class_has_an_instance_here():
    covered = {type(f()).__name__ for f in MODELS.values()}
    # bases covered through their subclasses; MujocoModel has its own suite (a peer's simulator)
    bases = {"ClosedFormModel", "SymbolicModel", "ClosedChainModel", "MujocoModel"}
    missing = set(_public_model_classes()) - covered - bases
    assert not missing, f"public model classes without an instance in this test: {sorted(missing)}"


def _kinds(x: np.ndarray):
    """The same values in the array kinds callers pass, with the plain array each stands for."""
    plain = np.ascontiguousarray(x, dtype=np.float64)
    yield "matrix", np.matrix(plain), np.asarray(np.matrix(plain))
    yield "big-endian", plain.astype(">f8"), plain
    yield "fortran", np.asfortranarray(np.stack([plain, plain])), np.stack([plain, plain])
    yield "strided", np.repeat(plain, 2, axis=-1)[..., ::2], plain
    ro = plain.copy()
    ro.flags.writeable = False
    yield "read-only", ro, plain
    yield "list", plain.tolist(), plain
    f32 = plain.astype(np.float32)
    yield "float32", f32, f32.astype(np.float64)


class _Spy:
    """Stands for a compiled route object: checks every array argument, then calls through."""

    def __init__(self, target, where: str) -> None:
        self._target, self._where = target, where

    def __getattr__(self, name):
        attr = getattr(self._target, name)
        if not callable(attr):
            return attr

        def checked(*args, **kwargs):
            for a in (*args, *kwargs.values()):
                if isinstance(a, np.ndarray):
                    assert type(a) is np.ndarray, f"{self._where}.{name} got a {type(a).__name__}"
                    assert a.dtype == np.float64 and a.dtype.isnative, (
                        f"{self._where}.{name} got dtype {a.dtype.str}"
                    )
                    assert a.flags.c_contiguous, f"{self._where}.{name} got a non-C-contiguous array"
            return attr(*args, **kwargs)

        return checked


def _spied(model):
    """``model`` with spies on its compiled routes (a copy; the route objects are shared)."""
    original, model = model, copy.copy(model)
    if isinstance(model, ClosedChainModel):
        # the original's default data (the copy's own would start another warm-start history)
        model._local.core = _Spy(original._thread_data().core, "ChainData")
    compiled = getattr(model, "_compiled", None)
    if compiled is not None and not callable(compiled):
        route = copy.copy(compiled)
        for op in ("dynamics", "forward", "inverse", "forward_derivatives", "inverse_derivatives"):
            fn = getattr(route, op)

            def checked(config, *arrays, _fn=fn, _op=op):
                for a in arrays:
                    if isinstance(a, np.ndarray) or hasattr(a, "__array__"):
                        assert (
                            type(a) is np.ndarray
                            or not isinstance(a, np.ndarray)
                            or (a.dtype == np.float64 and a.dtype.isnative and a.flags.c_contiguous)
                        ), f"compiled {_op} got {type(a).__name__} {getattr(a, 'dtype', None)}"
                return _fn(config, *arrays)

            setattr(route, op, checked)
        model._compiled = route
    return model


def _state(model, rng):
    """A state of ``model``'s independent coordinates inside its range, with nonzero rates."""
    n = len(model.coordinates)
    if type(model).__name__ == "FunctionModel":
        q = rng.uniform(-1.0, 1.0, n)
    elif not isinstance(model, ClosedChainModel) or isinstance(model, ReferenceModel):
        p = model.params
        lo, hi = np.array(p.actuator_lower), np.array(p.actuator_upper)
        q = lo + (hi - lo) * rng.uniform(0.3, 0.7, 2)
    else:
        q = model.independent_coordinates(model.q_reference) + 0.02 * rng.standard_normal(n)
    return {"q": q, "v": rng.uniform(-0.3, 0.3, n), "w": rng.uniform(-1.0, 1.0, n)}


def _arguments(method, state):
    """The positional arguments of ``method`` from ``state``, or None when it takes others."""
    names = [
        p.name
        for p in inspect.signature(method).parameters.values()
        if p.default is inspect.Parameter.empty and p.kind is p.POSITIONAL_OR_KEYWORD
    ]
    if not names or not set(names) <= ARRAY_PARAMETERS:
        return None
    pick = {"q": "q", "qa": "q", "qd": "v", "v": "v"}
    return names, [state[pick.get(n, "w")] for n in names]


def _calls():
    for label, factory in MODELS.items():
        model = factory()
        for name, method in inspect.getmembers(model, inspect.ismethod):
            if name.startswith("_") or name in SKIP_METHODS:
                continue
            if _arguments(method, {"q": 0, "v": 0, "w": 0}) is None:
                continue
            yield pytest.param(label, name, id=f"{label}.{name}")


_BUILT: dict = {}


def _model(label):
    if label not in _BUILT:
        _BUILT[label] = MODELS[label]()
    return _BUILT[label]


def _outcome(fn, args):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            out = fn(*args)
        except PPMError as exc:
            return type(exc)
    parts = out if isinstance(out, tuple) else (out,)
    return tuple(np.asarray(p) if isinstance(p, np.ndarray) or np.isscalar(p) else p for p in parts)


def _same(a, b, where):
    if isinstance(a, type) or isinstance(b, type):
        assert a == b, f"{where}: {a!r} against {b!r} for the plain array"
        return
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            assert type(x) is np.ndarray, f"{where}: returned a {type(x).__name__}"
            assert x.shape == np.shape(y), f"{where}: shape {x.shape} against {np.shape(y)}"
            np.testing.assert_array_equal(x, y, err_msg=where)


@pytest.mark.parametrize(("label", "name"), list(_calls()))
def test_every_array_kind_gives_the_plain_float64_answer_and_reaches_compiled_code_normalised(label, name):
    base = _model(label)
    spied = _spied(base)
    method = getattr(spied, name)
    rng = np.random.default_rng(24)
    names, args = _arguments(method, _state(base, rng))
    for i, arg_name in enumerate(names):
        for kind, value, plain in _kinds(np.asarray(args[i])):
            given = list(args)
            given[i] = value
            expected_args = list(args)
            expected_args[i] = plain
            got = _outcome(method, given)
            want = _outcome(getattr(base, name), expected_args)
            _same(got, want, f"{label}.{name}({arg_name} as {kind})")


KINEMATICS = [
    getattr(kinematics, n) for n in kinematics.__all__ if inspect.isfunction(getattr(kinematics, n))
]


@pytest.mark.parametrize(
    "fn",
    [
        f
        for f in KINEMATICS
        if "q" in inspect.signature(f).parameters or "xy" in inspect.signature(f).parameters
    ],
    ids=lambda f: f.__name__,
)
def test_kinematics_take_every_array_kind_as_the_plain_array(fn):
    params = inspect.signature(fn).parameters
    value = np.array([0.08, 0.14]) if "q" in params else np.array([0.11, 0.0732 + 0.0])
    if "xy" in params:
        value = kinematics.forward_kinematics(np.array([0.08, 0.14]))
    for kind, given, plain in _kinds(value):
        _same(_outcome(fn, [given]), _outcome(fn, [plain]), f"{fn.__name__}({kind})")


BAD_VALUES = {
    "None": None,
    "text": "abc",
    "one number short": "short",
    "a NaN": "nan",
    "1e300": "huge",
    "an empty batch": "empty",
    "nested text": "nested",
}


def _bad(kind: str, good: np.ndarray):
    if kind in ("None", "text"):
        return BAD_VALUES[kind]
    if kind == "one number short":
        return good[:-1].tolist()
    if kind == "a NaN":
        bad = good.copy()
        bad[-1] = np.nan
        return bad
    if kind == "1e300":
        return np.full_like(good, 1e300)
    if kind == "an empty batch":
        return np.zeros((0, good.size))
    return [[str(x) for x in good]]


def _bad_calls():
    for label, factory in MODELS.items():
        model = factory()
        for name, method in inspect.getmembers(model, inspect.ismethod):
            if name.startswith("_") or name in SKIP_METHODS - {"joint_positions", "closure_residual"}:
                continue
            if _arguments(method, {"q": 0, "v": 0, "w": 0}) is None and name not in ("joint_positions",):
                continue
            for kind in BAD_VALUES:
                yield pytest.param(label, name, kind, id=f"{label}.{name}-{kind}")


@pytest.mark.parametrize(("label", "name", "kind"), list(_bad_calls()))
def test_bad_values_in_any_argument_raise_a_typed_error_or_give_finite_results(label, name, kind):
    """Issue 24: eleven ReferenceModel methods ended in raw ValueError/LinAlgError, joint_positions took
    None, text, a wrong shape and NaN. Now each argument of each public method, given None, text, a
    short state, NaN, 1e300, an empty batch or nested text, raises a PPMError or (an empty batch, a
    huge but valid velocity) returns finite arrays."""
    model = _model(label)
    method = getattr(model, name)
    state = _state(model, np.random.default_rng(7))
    if name == "joint_positions":
        names, args = ["q_full"], [model.assemble(state["q"])]
    else:
        names, args = _arguments(method, state)
    for i in range(len(args)):
        given = list(args)
        given[i] = _bad(kind, np.asarray(args[i], dtype=float))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                out = method(*given)
            except PPMError:
                continue
        parts = out if isinstance(out, tuple) else tuple(out.values()) if isinstance(out, dict) else (out,)
        for part in parts:
            if isinstance(part, np.ndarray):
                assert np.all(np.isfinite(part)), (
                    f"{label}.{name}({names[i]} = {kind}) returned non-finite values"
                )
        assert kind in ("an empty batch", "1e300"), f"{label}.{name}({names[i]} = {kind}) was accepted"
