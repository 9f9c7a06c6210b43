"""The compiled closed-chain kernel (ppm_pin.models.kernel) against the Python path.

Same numbers to 1e-12 relative on the paper's manipulator and on every mechanism of
ppm_pin.description.examples (states across the workspace, nonzero velocities, seeded),
single states and batches, along a warm-started trajectory; the same typed errors on the
error paths (the kernel hands those states back to the Python path); the cache (a corrupt
library is rebuilt); the switches. Skipped where no C++ compiler can build the kernel (the
Python path is tested by the rest of the suite either way).
"""

import logging
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.description import examples as em
from ppm_pin.errors import (
    ActuatorRangeError,
    AssemblyError,
    InputShapeError,
    ParameterError,
    SingularConfigurationError,
)
from ppm_pin.kinematics import RANGE_TOLERANCE
from ppm_pin.models import ClosedChainModel
from ppm_pin.models import kernel as kn

KERNEL_RTOL = 1e-12  # kernel vs Python path: same algorithm, different BLAS/LAPACK rounding
N_STATES = 8

BUILDERS = em.EXAMPLES


@pytest.fixture(scope="session")
def kernel_lib():
    """Build (or load the cached) kernel once per test session; skip without a compiler."""
    if not kn.enabled():
        pytest.skip("PPM_PIN_KERNEL switches the compiled kernel off")
    lib = kn.library()
    if lib is None:
        pytest.skip("the compiled kernel cannot be built here (no C++ compiler or headers)")
    return lib


def _pair(name):
    if name == "ppm":
        fast, slow = ReferenceModel(), ReferenceModel()
    else:
        fast = ClosedChainModel.from_description(BUILDERS[name]())
        slow = ClosedChainModel.from_description(BUILDERS[name]())
    slow.use_kernel = False
    return fast, slow


@pytest.fixture(scope="module", params=["ppm", *BUILDERS])
def pair(request, kernel_lib):
    fast, slow = _pair(request.param)
    assert fast._kernel_ready() is not None, f"{request.param}: no kernel handle"
    return request.param, fast, slow


def _states(name, model, n, seed, spread=0.15):
    rng = np.random.default_rng(seed)
    if name == "ppm":
        p = model.params
        x = np.column_stack([rng.uniform(p.d1_min, p.d1_max, n), rng.uniform(p.d3_min, p.d3_max, n)])
        return x, rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-20.0, 20.0, (n, 2))
    x0 = model.reference_coordinates()
    x = np.array([model.integrate(x0, rng.uniform(-spread, spread, model.nu), 1.0) for _ in range(n)])
    return x, rng.uniform(-1.0, 1.0, (n, model.nu)), rng.uniform(-1.0, 1.0, (n, model.nu))


def _close(a, b, rtol=KERNEL_RTOL, scale=0.0):
    """max |a - b| <= rtol * max(max |b|, scale)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    scale = max(float(np.max(np.abs(b))), scale, 1e-300)
    err = float(np.max(np.abs(a - b))) / scale
    assert err <= rtol, f"relative difference {err:.3e} > {rtol:g}"


def _bias_scale(model, x, u):
    """Size of the terms that make up C_u (gravity on the tree joints, M_u u^2): C_u itself can be
    far smaller by cancellation (gravity normal to a planar motion), rounding is relative to these."""
    x, u = np.atleast_2d(x), np.atleast_2d(u)
    scale = 0.0
    for xi, ui in zip(x, u):
        q, _ = model.full_state(xi, ui)
        g = pin.computeGeneralizedGravity(model.model, model.model.createData(), q)
        M = model.mass_matrix(xi)
        scale = max(scale, float(np.max(np.abs(g))), float(np.max(np.abs(M)) * np.max(ui**2)))
    return scale


def test_batches_equal_python(pair):
    name, fast, slow = pair
    x, u, F = _states(name, fast, N_STATES, seed=11)
    for model in (fast, slow):
        model.reset_warm_start()
    _close(fast.assemble(x), slow.assemble(x))
    M, C = fast.dynamics(x, u)
    Ms, Cs = slow.dynamics(x, u)
    _close(M, Ms)
    c_scale = _bias_scale(slow, x, u)
    _close(C, Cs, scale=c_scale)
    _close(fast.mass_matrix(x), Ms)
    _close(fast.bias(x, u), Cs, scale=c_scale)
    qdd = fast.forward_dynamics(x, u, F)
    _close(qdd, slow.forward_dynamics(x, u, F))
    _close(fast.inverse_dynamics(x, u, qdd), slow.inverse_dynamics(x, u, qdd))
    _close(fast.inverse_dynamics(x, u, qdd), F, rtol=1e-9)  # round trip through the kernel alone


def test_single_states_equal_python(pair):
    name, fast, slow = pair
    x, u, F = _states(name, fast, 3, seed=12)
    for xi, ui, Fi in zip(x, u, F):
        M, C = fast.dynamics(xi, ui)
        assert M.shape == (fast.nu, fast.nu) and C.shape == (fast.nu,)
        Ms, Cs = slow.dynamics(xi, ui)
        c_scale = _bias_scale(slow, xi, ui)
        _close(M, Ms)
        _close(C, Cs, scale=c_scale)
        _close(fast.forward_dynamics(xi, ui, Fi), slow.forward_dynamics(xi, ui, Fi))
        _close(fast.inverse_dynamics(xi, ui, Fi), slow.inverse_dynamics(xi, ui, Fi))
        q, v = slow.full_state(xi, ui)
        Mf, Cf = fast.dynamics_from_full_state(q, v)
        _close(Mf, Ms)
        _close(Cf, Cs, scale=c_scale)


def test_warm_started_trajectory_equal_python(pair):
    """A finely sampled path: the kernel's warm start (predictor, one Newton step) as Python's."""
    name, fast, slow = pair
    x, u, F = _states(name, fast, 2, seed=13, spread=0.1)
    t = np.linspace(0.0, 1.0, 40)[:, None]
    path = x[0] + t * (x[1] - x[0])
    if fast.nx != fast.nu:  # floating root: keep the quaternion unit
        path[:, 3:7] /= np.linalg.norm(path[:, 3:7], axis=1, keepdims=True)
    for model in (fast, slow):
        model.reset_warm_start()
    for xi in path:  # state by state, as a simulator calls it
        _close(fast.forward_dynamics(xi, u[0], F[0]), slow.forward_dynamics(xi, u[0], F[0]))
    _close(fast.assemble(path[-1]), slow.assemble(path[-1]))


def test_broadcast_and_leading_dims(kernel_lib):
    fast, slow = _pair("five_bar")
    x, u, _ = _states("five_bar", fast, 6, seed=14)
    M, C = fast.dynamics(x.reshape(2, 3, -1), u[0])
    Ms, Cs = slow.dynamics(x.reshape(2, 3, -1), u[0])
    assert M.shape == (2, 3, 2, 2) and C.shape == (2, 3, 2)
    _close(M, Ms)
    _close(C, Cs, scale=_bias_scale(slow, x, np.tile(u[0], (6, 1))))


def test_singular_pose_same_error(kernel_lib):
    """The PPM folded (d3 = d1): the kernel returns the state, Python raises the same error."""
    fast, slow = (ReferenceModel(check_range=False) for _ in range(2))
    slow.use_kernel = False
    q = [0.1, 0.1 + 1e-9]
    with pytest.raises(SingularConfigurationError) as e_fast:
        fast.dynamics(q, [0.0, 0.0])
    with pytest.raises(SingularConfigurationError) as e_slow:
        slow.dynamics(q, [0.0, 0.0])
    assert str(e_fast.value) == str(e_slow.value)
    # A batch with the singular state in the middle raises it too; states before it were fine.
    good = np.array([[0.08, 0.14], q, [0.09, 0.15]])
    with pytest.raises(SingularConfigurationError):
        fast.forward_dynamics(good, np.zeros((3, 2)), np.zeros((3, 2)))


def test_unclosable_pose_same_error(kernel_lib):
    fast, slow = (ReferenceModel(check_range=False) for _ in range(2))
    slow.use_kernel = False
    q = [0.0, 1.0]  # rails 1 m apart, links far shorter: the loop cannot close
    with pytest.raises(AssemblyError) as e_fast:
        fast.assemble(q)
    with pytest.raises(AssemblyError) as e_slow:
        slow.assemble(q)
    assert str(e_fast.value) == str(e_slow.value)


def test_bad_quaternion_same_error(kernel_lib):
    fast, slow = _pair("floating_leg")
    x, u, _ = _states("floating_leg", fast, 1, seed=15)
    x[0, 3:7] *= 1.1
    with pytest.raises(InputShapeError) as e_fast:
        fast.dynamics(x[0], u[0])
    with pytest.raises(InputShapeError) as e_slow:
        slow.dynamics(x[0], u[0])
    assert str(e_fast.value) == str(e_slow.value)


def test_kernel_switches(kernel_lib, monkeypatch):
    model = ClosedChainModel.from_description(em.five_bar())
    model.use_kernel = False
    assert model._kernel_ready() is None
    model.use_kernel = True
    assert model._kernel_ready() is not None
    monkeypatch.setenv(kn.KERNEL_SWITCH_ENV, "0")
    assert not kn.enabled() and kn.library() is None
    fresh = ClosedChainModel.from_description(em.five_bar())
    assert fresh._kernel_ready() is None
    x, u, _ = _states("five_bar", fresh, 2, seed=16)
    M, _ = fresh.dynamics(x, u)  # the Python path
    _close(M, model.dynamics(x, u)[0])


@pytest.mark.parametrize("value", ["1", "on", "Yes", " TRUE ", ""])
def test_kernel_switch_on_values(monkeypatch, value):
    monkeypatch.setenv(kn.KERNEL_SWITCH_ENV, value)
    assert kn.enabled()


@pytest.mark.parametrize("value", ["maybe", "2", "of"])
def test_kernel_switch_unknown_value_is_refused_by_name(monkeypatch, value):
    monkeypatch.setenv(kn.KERNEL_SWITCH_ENV, value)
    with pytest.raises(ParameterError, match=rf"PPM_PIN_KERNEL='{value}'.*'off'"):
        kn.enabled()


def test_corrupt_library_rebuilt(kernel_lib, tmp_path, caplog, monkeypatch):
    """A cached library whose bytes do not match its checksum is rebuilt, never loaded.

    The compiler is replaced by a copy of the session's library (the build logic is under
    test here, not the compiler: the session fixture compiled the real one).
    """
    good = Path(kernel_lib._name).read_bytes()
    compiled = []

    def fake_compile(command):
        out = Path(command[command.index("-o") + 1])
        out.write_bytes(good)
        compiled.append(out)

    monkeypatch.setattr(kn, "_compile", fake_compile)
    first = kn.build_library(tmp_path)
    assert len(compiled) == 1 and first.read_bytes() == good
    assert kn.build_library(tmp_path) == first and len(compiled) == 1  # cached: not rebuilt
    first.write_bytes(b"\x7fELF garbage")
    with caplog.at_level(logging.WARNING, logger="ppm_pin.models.kernel"):
        again = kn.build_library(tmp_path)
    assert "does not match its checksum" in caplog.text
    assert len(compiled) == 2 and again.read_bytes() == good
    assert kn._load(again).ppk_abi_version() == kn._ABI_VERSION


def test_no_compiler_falls_back(kernel_lib, monkeypatch, caplog):
    """Without a compiler: one warning, the Python path, the same numbers."""
    monkeypatch.setattr(kn, "_state", {})
    monkeypatch.setattr(kn, "_compiler", lambda: None)
    with caplog.at_level(logging.WARNING, logger="ppm_pin.models.kernel"):
        assert kn.library() is None
        assert kn.library() is None
    assert caplog.text.count("unavailable") == 1
    model = ClosedChainModel.from_description(em.five_bar())
    assert model._kernel_ready() is None
    x, u, _ = _states("five_bar", model, 2, seed=17)
    M, _ = model.dynamics(x, u)
    assert np.isfinite(M).all()


def test_vectorised_initial_guesses_equal_the_scalar_one():
    ref = ReferenceModel()
    rng = np.random.default_rng(18)
    p = ref.params
    x = np.column_stack([rng.uniform(p.d1_min, p.d1_max, 50), rng.uniform(p.d3_min, p.d3_max, 50)])
    np.testing.assert_allclose(
        ref.initial_guesses(x), np.array([ref.initial_guess(xi) for xi in x]), rtol=0, atol=1e-15
    )


def test_full_state_bad_input_same_error(kernel_lib):
    from ppm_pin.errors import NonFiniteInputError

    fast, slow = _pair("five_bar")
    x, u, _ = _states("five_bar", fast, 1, seed=20)
    q, v = slow.full_state(x[0], u[0])
    v[1] = np.nan
    errors = []
    for model in (fast, slow):
        with pytest.raises(NonFiniteInputError) as err:
            model.dynamics_from_full_state(q, v)
        errors.append(str(err.value))
    assert errors[0] == errors[1]
    for model in (fast, slow):  # the single-state short route of the other queries too
        with pytest.raises(NonFiniteInputError) as err:
            model.forward_dynamics(x[0], np.array([np.inf, 0.0]), u[0])
        errors.append(str(err.value))
    assert errors[2] == errors[3]


def test_cache_off_means_no_build(kernel_lib, monkeypatch):
    """With the disk cache switched off the kernel is not compiled (it would be, in every process)."""
    monkeypatch.setenv("PPM_PIN_CACHE", "off")
    with pytest.raises(FileNotFoundError, match="switched off"):
        kn.build_library()


def test_batch_of_one_equal_python(pair):
    name, fast, slow = pair
    x, u, F = _states(name, fast, 1, seed=21)
    a = fast.forward_dynamics(x, u, F)
    assert a.shape == (1, fast.nu)
    _close(a, slow.forward_dynamics(x, u, F))
    M, C = fast.dynamics(x, u)
    assert M.shape == (1, fast.nu, fast.nu) and C.shape == (1, fast.nu)


def test_near_fold_states_equal_python(kernel_lib):
    """Towards the PPM's fold (d3 - d1 -> 2 l): where the QR route's bound no longer certifies the
    state, the exact SVD route decides; kernel and Python agree, or raise the same error."""
    fast, slow = (ReferenceModel(check_range=False) for _ in range(2))
    slow.use_kernel = False
    two_l = 2.0 * fast.params.l
    raised = agreed = 0
    for margin in np.geomspace(1e-2, 1e-10, 17):
        q, qd = np.array([0.05, 0.05 + two_l - margin]), np.array([0.01, -0.02])
        try:
            Ms, Cs = slow.dynamics(q, qd)
        except SingularConfigurationError as exc:
            with pytest.raises(SingularConfigurationError) as info:
                fast.dynamics(q, qd)
            assert str(info.value) == str(exc)
            raised += 1
            continue
        M, C = fast.dynamics(q, qd)
        _close(M, Ms, rtol=1e-9)  # conditioning near the fold: eps * cond(A)^2 at worst
        _close(C, Cs, rtol=1e-9, scale=_bias_scale(slow, q, qd))
        agreed += 1
    assert raised and agreed, (raised, agreed)


def test_one_state_short_route_and_general_route_agree(kernel_lib):
    """(k,) and (1, k) float64 arrays take the bound buffers; lists, ints, float32 and views the general route."""
    fast = ReferenceModel()
    x, u, F = np.array([0.0795, 0.1395]), np.array([0.1, -0.2]), np.array([1.0, 2.0])
    ref = fast.forward_dynamics(x, u, F)
    assert ref.shape == (2,)
    np.testing.assert_array_equal(fast.forward_dynamics(x[None], u[None], F[None]), ref[None])
    np.testing.assert_array_equal(fast.forward_dynamics(x.tolist(), u.tolist(), F.tolist()), ref)
    np.testing.assert_allclose(fast.forward_dynamics(x, u, np.array([1, 2])), ref, rtol=1e-15)
    np.testing.assert_allclose(
        fast.forward_dynamics(x.astype(np.float32), u, F),
        fast.forward_dynamics(x.astype(np.float32).astype(float), u, F),
        rtol=1e-15,
    )
    wide = np.array([[0.0795, 9.0, 0.1395]])[:, ::2]  # a non-contiguous view
    np.testing.assert_allclose(fast.forward_dynamics(wide, u, F), ref[None], rtol=1e-15)
    M, C = fast.dynamics(x, u)
    M1, C1 = fast.dynamics(x[None], u[None])
    np.testing.assert_array_equal(M1[0], M)
    np.testing.assert_array_equal(C1[0], C)


def test_python_extension_route_equals_the_ctypes_route(pair):
    """One-state calls through the library's CPython entry give the ctypes route's numbers bit for bit."""
    name, fast, _ = pair
    if fast._kernel_ready().ext is None:
        pytest.skip("the kernel was built for ctypes only (no Python or numpy headers)")
    other = _pair(name)[0]
    other._kernel_ready().ext = None  # this one calls through ctypes
    for model in (fast, other):
        model.reset_warm_start()
    x, u, F = _states(name, fast, 3, seed=21)
    for xi, ui, Fi in zip(x, u, F):
        np.testing.assert_array_equal(fast.assemble(xi), other.assemble(xi))
        for got, want in zip(fast.dynamics(xi, ui), other.dynamics(xi, ui)):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(fast.forward_dynamics(xi, ui, Fi), other.forward_dynamics(xi, ui, Fi))
        np.testing.assert_array_equal(fast.inverse_dynamics(xi, ui, Fi), other.inverse_dynamics(xi, ui, Fi))
        q, v = fast.full_state(xi, ui)
        for got, want in zip(fast.dynamics_from_full_state(q, v), other.dynamics_from_full_state(q, v)):
            np.testing.assert_array_equal(got, want)
        one = fast.forward_dynamics(xi[None], ui[None], Fi[None])  # a batch of one keeps its axis
        assert one.shape == (1, fast.nu)
        M, C = fast.dynamics(xi[None], ui[None])
        assert M.shape == (1, fast.nu, fast.nu) and C.shape == (1, fast.nu)


def test_python_extension_refuses_what_is_not_one_state(kernel_lib):
    """The CPython entry answers None (the caller's general route) for anything but exact one-state arrays."""
    ext = kn.extension()
    if ext is None:
        pytest.skip("the kernel was built for ctypes only (no Python or numpy headers)")
    model = ReferenceModel()
    h = model._kernel_ready()
    x, u, F = np.array([0.0795, 0.1395]), np.array([0.1, -0.2]), np.array([1.0, 2.0])
    assert ext.one(h.address, 2, x, u, F, None)[0] == 0
    bad = [
        (x.astype(np.float32), u, F),
        (x.tolist(), u, F),
        (np.array([[0.0795, 0.0, 0.1395]])[:, ::2], u, F),  # not contiguous
        (x, u[None], F),  # mixed shapes
        (np.tile(x, (2, 1)), np.tile(u, (2, 1)), np.tile(F, (2, 1))),  # a batch of two
        (x[:1], u, F),
    ]
    for a, b, c in bad:
        assert ext.one(h.address, 2, a, b, c, None) is None
    assert ext.one(h.address, 2, x, u, F, np.zeros(3)) is None  # a guess of the wrong size
    assert ext.one(h.address, 9, x, u, F, None) is None  # no such op
    with pytest.raises(TypeError):
        ext.one(h.address, 2, x, u)


_ONE_STATE_METHODS = (
    ("dynamics", 1),
    ("forward_dynamics", 2),
    ("inverse_dynamics", 2),
    ("forward_dynamics_derivatives", 2),
    ("inverse_dynamics_derivatives", 2),
)


def test_short_route_checks_the_actuator_box(kernel_lib):
    """A state outside the actuator range, one state or a batch of one, through the CPython entry
    raises what the Python path raises; with check_range=False it is evaluated; the box follows it."""
    fast, slow = ReferenceModel(), ReferenceModel()
    slow.use_kernel = False
    p = fast.params
    u, F = np.array([0.1, -0.2]), np.array([1.0, 2.0])
    outside = [np.array([p.d1_min - 1e-3, 0.1395]), np.array([0.0795, p.d3_max + 1e-3])]
    for x in outside:
        for xs, us, Fs in ((x, u, F), (x[None], u[None], F[None])):
            for method, n_args in _ONE_STATE_METHODS:
                args = (us, Fs)[:n_args]
                with pytest.raises(ActuatorRangeError) as got:
                    getattr(fast, method)(xs, *args)
                with pytest.raises(ActuatorRangeError) as want:
                    getattr(slow, method)(xs, *args)
                assert str(got.value) == str(want.value)
    fast.check_range = slow.check_range = False
    for x in outside:
        _close(fast.forward_dynamics(x, u, F), slow.forward_dynamics(x, u, F))
        _close(fast.inverse_dynamics(x, u, F), slow.inverse_dynamics(x, u, F))
    assert fast._kernel_ready().box is None
    fast.check_range = True
    with pytest.raises(ActuatorRangeError):
        fast.forward_dynamics(outside[0], u, F)
    # inside the tolerance band at the range's edge: evaluated by both
    edge = np.array([p.d1_min - 0.5 * RANGE_TOLERANCE, 0.1395])
    _close(fast.forward_dynamics(edge, u, F), slow.forward_dynamics(edge, u, F))


def test_python_extension_box_and_list_seed(kernel_lib):
    """The entry refuses a state outside the box it was given (status OUT_OF_BOX, nothing
    evaluated) and reads a seed given as a list of floats as the same seed given as an array."""
    ext = kn.extension()
    if ext is None:
        pytest.skip("the kernel was built for ctypes only (no Python or numpy headers)")
    model = ReferenceModel()
    h = model._kernel_ready()
    assert h.box is model._kernel_box()
    x, u, F = np.array([0.0795, 0.1395]), np.array([0.1, -0.2]), np.array([1.0, 2.0])
    out = np.array([model.params.d1_min - 1e-3, 0.1395])
    assert ext.one(h.address, 2, out, u, F, None) == (kn.Status.OUT_OF_BOX,)
    assert ext.one(h.address, 1, out, u, None, None) == (kn.Status.OUT_OF_BOX,)
    rng = np.random.default_rng(5)
    for _ in range(5):
        xi = x + rng.uniform(-0.015, 0.015, 2)
        seed = model._kernel_seed(xi)
        assert isinstance(seed, list) and len(seed) == model.model.nq
        np.testing.assert_array_equal(np.array(seed), model.initial_guess(xi))
        by_list = ext.one(h.address, 2, xi, u, F, seed)
        by_array = ext.one(h.address, 2, xi, u, F, model.initial_guess(xi))
        assert by_list[0] == by_array[0] == 0
        np.testing.assert_array_equal(by_list[1], by_array[1])
    seed = model._kernel_seed(x)
    assert ext.one(h.address, 2, x, u, F, seed[:-1]) is None  # too short
    assert ext.one(h.address, 2, x, u, F, [*seed[:-1], 1]) is None  # an int, not a float
    assert ext.one(h.address, 2, x, u, F, tuple(seed)) is None  # a tuple: the general route


def test_seed_follows_a_replaced_q_reference(kernel_lib):
    """The list seed is initial_guess, also after q_reference is replaced (the kernel is rebuilt)."""
    model = ReferenceModel()
    x = np.array([0.0795, 0.1395])
    before = model.forward_dynamics(x, np.array([0.1, -0.2]), np.array([1.0, 2.0]))
    model.q_reference = model.initial_guess(np.array([0.07, 0.15]))
    np.testing.assert_array_equal(np.array(model._kernel_seed(x)), model.initial_guess(x))
    _close(model.forward_dynamics(x, np.array([0.1, -0.2]), np.array([1.0, 2.0])), before)


def test_closure_gaps_equal_python(pair):
    """closure_residual of one configuration ((nq,) or (1, nq)) through the kernel's CPython entry
    equals the Python path's, at closed and at opened (perturbed) configurations."""
    name, fast, slow = pair
    if fast._kernel_ready().ext_gaps is None:
        pytest.skip("the kernel was built for ctypes only (no Python or numpy headers)")
    x, _, _ = _states(name, fast, 3, seed=31)
    rng = np.random.default_rng(31)
    model = fast.model
    for xi in x:
        q = slow.assemble(xi)
        opened = pin.integrate(model, q, rng.uniform(-0.05, 0.05, model.nv))
        for qi in (q, opened):
            want = slow.closure_residual(qi)
            got = fast.closure_residual(qi)
            assert got.shape == want.shape == (len(slow.closures),)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(fast.closure_residual(qi[None]), want[None], rtol=1e-12, atol=1e-15)
    with pytest.raises(InputShapeError):
        fast.closure_residual(np.zeros(model.nq + 1))
