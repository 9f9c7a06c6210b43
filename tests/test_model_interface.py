"""Every kind of model of the package is an instance of the one model interface (issue 22, section 1).

Pinocchio's names: ``q, v, a, tau``; ``nq, nv, nu`` and ``coordinates``; leading batch dimensions
everywhere. One parametrised test per property, over every kind of model: loaded mechanisms of
several formats, the paper's printed and derived closed forms, the Pinocchio reference of the
paper's robot, the per-run perturbed plant model, the row-convention adapter, a sympy
``TermModel``, the MuJoCo peer, a user's closed form from two callables (directly and through
``--model PATH.py:M,bias``).
"""

from __future__ import annotations

import dataclasses
import textwrap
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.models import from_functions
from ppm_pin.models.interface import DifferentiableModel, DynamicsModel

from .states import box_states

MECHANISMS = Path(__file__).resolve().parent / "mechanisms"
SEED = 2205
LEAD = (2, 3)
"""Two leading (batch) dimensions."""
BATCH_RTOL = 1e-10
"""A batch against the same states one by one: the same arithmetic, up to a warm-started Newton
assembly of a closed chain (converged to far below this)."""
BATCH_ATOL = 1e-12


def _two_link_M(q):
    """A two-link arm's mass matrix [kg m^2] (relative second angle)."""
    c = np.cos(q[1])
    return np.array([[2.0 + 0.6 * c, 0.4 + 0.3 * c], [0.4 + 0.3 * c, 0.4]])


def _two_link_bias(q, v):
    """Its velocity products and gravity [N m]."""
    s = np.sin(q[1])
    return np.array(
        [
            -0.3 * s * (2.0 * v[0] * v[1] + v[1] ** 2) + 9.81 * np.cos(q[0]),
            0.3 * s * v[0] ** 2 + 2.0 * np.cos(q[0] + q[1]),
        ]
    )


@dataclasses.dataclass
class Case:
    """How to make one kind of model and states it accepts."""

    make: Callable[[], object]
    states: Callable[[object, np.random.Generator, tuple[int, ...]], np.ndarray]
    """``(model, rng, lead) -> q`` of shape ``lead + unit + (nq,)``."""
    unit: tuple[int, ...] = ()
    """Leading axes that are part of one evaluation (the perturbed model's runs)."""
    speed: float = 0.2


def _chain_states(model, rng, lead):
    x0 = model.reference_coordinates()
    return x0 + rng.uniform(-0.02, 0.02, lead + (model.nq,)) * model.length_scale


def _paper_states(model, rng, lead):
    n = int(np.prod(lead, dtype=int))
    q, _ = box_states(max(n, 1), seed=int(rng.integers(1 << 30)), margin=0.002)
    return q[:n].reshape(lead + (2,))


def _run_states(model, rng, lead):
    n = int(np.prod(lead, dtype=int)) * model.n_runs
    q, _ = box_states(n, seed=int(rng.integers(1 << 30)), margin=0.002)
    return q.reshape(lead + (model.n_runs, 2))


def _free_states(model, rng, lead):
    return rng.uniform(-1.0, 1.0, lead + (model.nq,))


def _load(name):
    return lambda: ppm_pin.load(MECHANISMS / name)


def _paper(kind):
    def make():
        from ppm_pin.paper.symbolic.numeric import derived_model, paper_model

        return {"printed": paper_model, "derived": derived_model}[kind]()

    return make


def _reference():
    from ppm_pin.paper.models.reference import ReferenceModel

    return ReferenceModel()


def _perturbed():
    from ppm_pin import Parameters
    from ppm_pin.paper.symbolic.perturbed import PERTURBED_PARAMETERS, PerturbedPlantModel

    factors = np.random.default_rng(SEED).uniform(0.9, 1.1, (3, len(PERTURBED_PARAMETERS)))
    return PerturbedPlantModel(Parameters.paper(), factors)


def _adapted():
    from ppm_pin.paper.models.convention import ConventionAdapted
    from ppm_pin.paper.symbolic.numeric import paper_model
    from ppm_pin.paper.validation.conventions import RowConvention

    return ConventionAdapted(paper_model(), RowConvention(signs=(1, -1), order=(0, 1)))


def _term_model():
    from ppm_pin.paper.symbolic.terms import TermModel, derived_term_set

    return TermModel(derived_term_set())


def _mujoco():
    pytest.importorskip("mujoco")
    from ppm_pin.paper.models.mujoco_model import MujocoModel

    return MujocoModel()


def _functions():
    return from_functions(_two_link_M, _two_link_bias, coordinates=("shoulder", "elbow"), name="two-link arm")


_USER_FILE = textwrap.dedent(
    """
    import numpy as np

    COORDINATES = ("shoulder", "elbow")


    def M(q):
        c = np.cos(q[1])
        return np.array([[2.0 + 0.6 * c, 0.4 + 0.3 * c], [0.4 + 0.3 * c, 0.4]])


    def bias(q, v):
        s = np.sin(q[1])
        return np.array([-0.3 * s * (2.0 * v[0] * v[1] + v[1] ** 2) + 9.81 * np.cos(q[0]),
                         0.3 * s * v[0] ** 2 + 2.0 * np.cos(q[0] + q[1])])
    """
)


def _cli_functions(tmp: Path):
    def make():
        from ppm_pin.cli.user_model import _load_user_model

        path = tmp / "two_link.py"
        path.write_text(_USER_FILE, encoding="utf-8")
        return _load_user_model(f"{path}:M,bias")

    return make


CASES = {
    "urdf+yaml five-bar": Case(_load("fivebar_yaml/robot.urdf"), _chain_states),
    "urdf+ five-bar": Case(_load("fivebar_urdfplus.urdf"), _chain_states),
    "mjcf four-bar": Case(_load("fourbar.xml"), _chain_states),
    "sdformat four-bar": Case(_load("fourbar_sdf17.sdf"), _chain_states),
    "paper printed": Case(_paper("printed"), _paper_states),
    "paper derived": Case(_paper("derived"), _paper_states),
    "paper reference": Case(_reference, _paper_states),
    "perturbed plant": Case(_perturbed, _run_states, unit=(3,)),
    "convention adapted": Case(_adapted, _paper_states),
    "sympy TermModel": Case(_term_model, _paper_states),
    "mujoco": Case(_mujoco, _paper_states),
    "from_functions": Case(_functions, _free_states, speed=1.0),
    "--model PATH.py:M,bias": Case(None, _free_states, speed=1.0),  # made in the fixture (a file)
}


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def case(request, tmp_path_factory):
    spec = CASES[request.param]
    make = spec.make if spec.make is not None else _cli_functions(tmp_path_factory.mktemp("user_model"))
    return dataclasses.replace(spec, make=make), make()


def _state(case_, model, lead=()):
    """One state (``lead=()``) or a batch: ``q``, ``v``, ``tau``, ``a`` of matching shapes."""
    spec = case_
    rng = np.random.default_rng(SEED)
    q = spec.states(model, rng, lead)
    shape = q.shape[:-1] + (model.nv,)
    v = rng.uniform(-spec.speed, spec.speed, shape)
    tau = rng.uniform(-1.0, 1.0, shape)
    a = rng.uniform(-1.0, 1.0, shape)
    return q, v, tau, a


def test_every_model_satisfies_the_protocol(case):
    _, model = case
    assert isinstance(model, DynamicsModel)


def test_sizes_and_coordinates_match_the_shapes(case):
    spec, model = case
    for size in (model.nq, model.nv, model.nu):
        assert isinstance(size, (int, np.integer)) and not isinstance(size, bool)
    assert 1 <= model.nv <= model.nq and 0 <= model.nu <= model.nv
    names = tuple(model.coordinates)
    assert len(names) == model.nv and len(set(names)) == model.nv and all(isinstance(n, str) for n in names)
    q, v, tau, a = _state(spec, model)
    assert q.shape == spec.unit + (model.nq,)
    M, b = model.dynamics(q, v)
    assert M.shape == spec.unit + (model.nv, model.nv) and b.shape == spec.unit + (model.nv,)
    assert model.forward_dynamics(q, v, tau).shape == spec.unit + (model.nv,)
    assert model.inverse_dynamics(q, v, a).shape == spec.unit + (model.nv,)


def test_methods_take_pinocchio_keyword_names(case):
    spec, model = case
    q, v, tau, a = _state(spec, model)
    np.testing.assert_array_equal(model.mass_matrix(q=q), model.mass_matrix(q))
    np.testing.assert_array_equal(model.bias(q=q, v=v), model.bias(q, v))
    for kw, pos in zip(model.dynamics(q=q, v=v), model.dynamics(q, v)):
        np.testing.assert_array_equal(kw, pos)
    np.testing.assert_array_equal(
        model.forward_dynamics(q=q, v=v, tau=tau), model.forward_dynamics(q, v, tau)
    )
    np.testing.assert_array_equal(model.inverse_dynamics(q=q, v=v, a=a), model.inverse_dynamics(q, v, a))
    if isinstance(model, DifferentiableModel):
        for kw, pos in zip(
            model.forward_dynamics_derivatives(q=q, v=v, tau=tau),
            model.forward_dynamics_derivatives(q, v, tau),
        ):
            np.testing.assert_array_equal(kw, pos)
        for kw, pos in zip(
            model.inverse_dynamics_derivatives(q=q, v=v, a=a), model.inverse_dynamics_derivatives(q, v, a)
        ):
            np.testing.assert_array_equal(kw, pos)


def test_batches_over_two_leading_dimensions(case):
    spec, model = case
    q, v, tau, a = _state(spec, model, LEAD)
    nv = model.nv
    M, b = model.dynamics(q, v)
    fd = model.forward_dynamics(q, v, tau)
    inv = model.inverse_dynamics(q, v, a)
    assert M.shape == LEAD + spec.unit + (nv, nv) and b.shape == LEAD + spec.unit + (nv,)
    assert fd.shape == inv.shape == LEAD + spec.unit + (nv,)
    assert model.mass_matrix(q).shape == M.shape and model.bias(q, v).shape == b.shape
    for i in np.ndindex(*LEAD):
        Mi, bi = model.dynamics(q[i], v[i])
        np.testing.assert_allclose(M[i], Mi, rtol=BATCH_RTOL, atol=BATCH_ATOL)
        np.testing.assert_allclose(b[i], bi, rtol=BATCH_RTOL, atol=BATCH_ATOL)
        np.testing.assert_allclose(
            fd[i], model.forward_dynamics(q[i], v[i], tau[i]), rtol=BATCH_RTOL, atol=BATCH_ATOL
        )
        np.testing.assert_allclose(
            inv[i], model.inverse_dynamics(q[i], v[i], a[i]), rtol=BATCH_RTOL, atol=BATCH_ATOL
        )
    # the two directions are one another's inverse, batched
    np.testing.assert_allclose(model.inverse_dynamics(q, v, fd), tau, rtol=1e-7, atol=1e-9)


def test_a_model_of_two_callables_is_the_functions():
    """from_functions evaluates the user's functions as given, and refuses what is not a model."""
    from ppm_pin.errors import ArgumentTypeError, ModelEvaluationError, ParameterError, ValidationError

    model = _functions()
    q, v = np.array([0.3, -0.7]), np.array([0.5, 1.5])
    np.testing.assert_array_equal(model.mass_matrix(q), _two_link_M(q))
    np.testing.assert_array_equal(model.bias(q, v), _two_link_bias(q, v))
    tau = model.inverse_dynamics(q, v, [1.0, -2.0])
    np.testing.assert_allclose(model.forward_dynamics(q, v, tau), [1.0, -2.0], rtol=1e-12)
    assert (model.nq, model.nv, model.nu, model.coordinates) == (2, 2, 2, ("shoulder", "elbow"))
    with pytest.raises(ArgumentTypeError, match="mass_matrix must be a callable"):
        from_functions(None, _two_link_bias, coordinates=("a", "b"))
    with pytest.raises(ParameterError, match="nu must be at most nv = 2"):
        from_functions(_two_link_M, _two_link_bias, coordinates=("a", "b"), nu=3)
    wrong = from_functions(_two_link_M, lambda q, v: [0.0], coordinates=("a", "b"), name="short bias")
    with pytest.raises(ValidationError, match=r"short bias: bias\(q, v\) returned shape \(1,\)"):
        wrong.bias(q, v)
    singular = from_functions(
        lambda q: np.zeros((2, 2)), _two_link_bias, coordinates=("a", "b"), name="massless"
    )
    with pytest.raises(ModelEvaluationError, match="massless: M\\(q\\) is singular"):
        singular.forward_dynamics(q, v, [0.0, 0.0])
