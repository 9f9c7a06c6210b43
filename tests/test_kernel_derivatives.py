"""The compiled kernel's closed-chain derivatives against the Python path and finite differences.

``forward_dynamics_derivatives`` and ``inverse_dynamics_derivatives`` run in the kernel
(``ppk_forward_derivatives`` / ``ppk_inverse_derivatives``) when it is available. Here they are
compared with the same methods on the Python path (``use_kernel = False``) on the paper's
manipulator and every mechanism of ppm_pin.description.examples (point, axis and weld closures,
idle DoFs, a coupling with a spring, a free-flyer root), batched and single, seeded states
across the workspace with nonzero velocities; with fourth-order central differences of the
kernel's own dynamics on a few; and on the error paths (the kernel hands a state back to the
Python path, which raises the same typed error). Skipped where the kernel cannot be built.
"""

import numpy as np
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.errors import InputShapeError, NonFiniteInputError, SingularConfigurationError

from .test_dynamics_derivatives import _compare, _numeric
from .test_kernel import BUILDERS, _pair, _states, kernel_lib  # noqa: F401 (kernel_lib: a fixture)

KERNEL_DERIVATIVE_RTOL = 1e-10
"""Kernel vs Python path, relative to the largest entry of the three blocks together: the same
algorithm, with Eigen's instead of LAPACK's rounding (measured: <= 4e-13)."""
FD_RTOL = 1e-7  # kernel vs fourth-order central differences (as tests/test_dynamics_derivatives.py)
N_STATES = 4


def _blocks_close(got, want, rtol=KERNEL_DERIVATIVE_RTOL):
    assert len(got) == len(want) == 3
    for g, w in zip(got, want):
        assert g.shape == w.shape
    scale = max(float(np.max(np.abs(w))) for w in want)
    err = max(float(np.max(np.abs(g - w))) for g, w in zip(got, want)) / scale
    assert err <= rtol, f"relative difference {err:.3e} > {rtol:g}"


@pytest.fixture(scope="module", params=["ppm", *BUILDERS])
def pair(request, kernel_lib):  # noqa: F811
    fast, slow = _pair(request.param)
    assert fast._kernel_ready() is not None, f"{request.param}: no kernel handle"
    return request.param, fast, slow


def test_batches_equal_python(pair):
    name, fast, slow = pair
    x, u, F = _states(name, fast, N_STATES, seed=31)
    for model in (fast, slow):
        model.reset_warm_start()
    fwd = fast.forward_dynamics_derivatives(x, u, F)
    assert all(b.shape == (N_STATES, fast.nu, fast.nu) for b in fwd)
    _blocks_close(fwd, slow.forward_dynamics_derivatives(x, u, F))
    qdd = fast.forward_dynamics(x, u, F)
    inv = fast.inverse_dynamics_derivatives(x, u, qdd)
    _blocks_close(inv, slow.inverse_dynamics_derivatives(x, u, qdd))
    # the two are consistent through the kernel alone: dqdd/dF = M_u^-1, dqdd/dx = -M_u^-1 dF/dx
    Minv = np.linalg.inv(inv[2])
    _blocks_close(fwd, (-Minv @ inv[0], -Minv @ inv[1], Minv), rtol=1e-9)


def test_single_states_and_batch_of_one_equal_python(pair):
    name, fast, slow = pair
    x, u, F = _states(name, fast, 2, seed=32)
    for xi, ui, Fi in zip(x, u, F):
        for method in ("forward_dynamics_derivatives", "inverse_dynamics_derivatives"):
            got = getattr(fast, method)(xi, ui, Fi)
            assert all(b.shape == (fast.nu, fast.nu) for b in got)
            _blocks_close(got, getattr(slow, method)(xi, ui, Fi))
            one = getattr(fast, method)(xi[None], ui[None], Fi[None])
            assert all(b.shape == (1, fast.nu, fast.nu) for b in one)
            _blocks_close([b[0] for b in one], got)


def test_actuated_force_columns_and_broadcasting(kernel_lib):  # noqa: F811
    """F given on the actuated entries only (na < nu: a free-flyer root), and leading dimensions."""
    fast, slow = _pair("floating_leg")
    assert fast.na < fast.nu
    x, u, F = _states("floating_leg", fast, 6, seed=33)
    Fa = F[:, : fast.na]
    got = fast.forward_dynamics_derivatives(x.reshape(2, 3, -1), u.reshape(2, 3, -1), Fa.reshape(2, 3, -1))
    assert got[0].shape == (2, 3, fast.nu, fast.nu) and got[2].shape == (2, 3, fast.nu, fast.na)
    want = slow.forward_dynamics_derivatives(x, u, Fa)
    _blocks_close([g.reshape((6,) + g.shape[2:]) for g in got], want)


@pytest.mark.parametrize("name", ["ppm", "four_bar_axis", "ball_rod", "floating_leg"])
def test_kernel_derivatives_match_central_differences(kernel_lib, name):  # noqa: F811
    fast, _ = _pair(name)
    x, u, F = _states(name, fast, 2, seed=34)
    for xi, ui, Fi in zip(x, u, F):
        fwd = fast.forward_dynamics_derivatives(xi, ui, Fi)
        assert _compare(fwd, _numeric(fast.forward_dynamics, fast, xi, ui, Fi)) <= FD_RTOL
        qdd = fast.forward_dynamics(xi, ui, Fi)
        inv = fast.inverse_dynamics_derivatives(xi, ui, qdd)
        assert _compare(inv, _numeric(fast.inverse_dynamics, fast, xi, ui, qdd)) <= FD_RTOL


def test_singular_pose_same_error(kernel_lib):  # noqa: F811
    """The PPM folded (d3 = d1): the kernel returns the state, the Python path raises; in a batch too."""
    fast, slow = (ReferenceModel(check_range=False) for _ in range(2))
    slow.use_kernel = False
    q = np.array([0.1, 0.1 + 1e-9])
    for method in ("forward_dynamics_derivatives", "inverse_dynamics_derivatives"):
        messages = []
        for model in (fast, slow):
            with pytest.raises(SingularConfigurationError) as err:
                getattr(model, method)(q, np.zeros(2), np.zeros(2))
            messages.append(str(err.value))
        assert messages[0] == messages[1]
        batch = np.array([[0.08, 0.14], q, [0.09, 0.15]])
        with pytest.raises(SingularConfigurationError):
            getattr(fast, method)(batch, np.zeros((3, 2)), np.zeros((3, 2)))


def test_bad_inputs_same_error(kernel_lib):  # noqa: F811
    fast, slow = _pair("floating_leg")
    x, u, F = _states("floating_leg", fast, 1, seed=35)
    cases = [
        (NonFiniteInputError, (x[0], np.where(np.arange(fast.nu) == 2, np.nan, u[0]), F[0])),
        (InputShapeError, (x[0, :-1], u[0], F[0])),  # one coordinate short
        (InputShapeError, (np.concatenate([x[0, :3], 1.1 * x[0, 3:7], x[0, 7:]]), u[0], F[0])),  # quaternion
    ]
    for error, args in cases:
        for method in ("forward_dynamics_derivatives", "inverse_dynamics_derivatives"):
            messages = []
            for model in (fast, slow):
                with pytest.raises(error) as err:
                    getattr(model, method)(*args)
                messages.append(str(err.value))
            assert messages[0] == messages[1]


def test_python_path_switch_and_hand_back(kernel_lib, monkeypatch):  # noqa: F811
    """use_kernel = False and PPM_PIN_KERNEL=0 give the Python path (no kernel call); a state the
    kernel hands back (status UNSUPPORTED, as for a model with a SphericalZYX joint) is re-run there."""
    from ppm_pin.models import ClosedChainModel
    from ppm_pin.models import kernel as kn

    model = ClosedChainModel.from_description(BUILDERS["five_bar"]())
    x, u, F = _states("five_bar", model, 2, seed=36)
    want = model.forward_dynamics_derivatives(x, u, F)
    handle = model._kernel_ready()
    calls = []
    monkeypatch.setattr(
        type(handle), "forward_derivatives", lambda *a: calls.append(a) or (0, kn.Status.UNSUPPORTED)
    )
    model.use_kernel = False
    _blocks_close(model.forward_dynamics_derivatives(x, u, F), want)
    assert not calls
    model.use_kernel = True
    _blocks_close(model.forward_dynamics_derivatives(x, u, F), want)  # every state handed back
    assert len(calls) == 2
    calls.clear()
    monkeypatch.setenv(kn.KERNEL_SWITCH_ENV, "0")
    fresh = ClosedChainModel.from_description(BUILDERS["five_bar"]())
    _blocks_close(fresh.forward_dynamics_derivatives(x, u, F), want)
    assert not calls


def test_one_state_routes_agree_bit_for_bit(pair):
    """The CPython entry, the ctypes buffers and the general (batch) route: the same C++ call (the
    general route's vectorised initial guess may differ from the scalar one in the last bit)."""
    name, fast, _ = pair
    ctypes_model, general = _pair(name)[0], _pair(name)[0]
    ctypes_model._kernel_ready().ext = None  # one-state calls through ctypes
    models = (fast, ctypes_model, general)
    for model in models:
        model.reset_warm_start()
    x, u, F = _states(name, fast, 2, seed=37)
    for xi, ui, Fi in zip(x, u, F):
        for method in ("forward_dynamics_derivatives", "inverse_dynamics_derivatives"):
            a = getattr(fast, method)(xi, ui, Fi)
            b = getattr(ctypes_model, method)(xi, ui, Fi)
            c = getattr(general, method)(xi.tolist(), ui.tolist(), Fi.tolist())  # lists: the general route
            for got, want in zip(b, a):
                np.testing.assert_array_equal(got, want)
            _blocks_close(c, a, rtol=1e-13)


def test_a_ball_joint_below_another_body_equals_the_python_path(kernel_lib, tmp_path):  # noqa: F811
    """The shared-spin crank-rod-slider of tests/test_shared_spin.py: its dependent ``ball_b`` is a
    JointModelSpherical whose parent is the rod, the case where Pinocchio 4.1's WORLD (and
    LOCAL_WORLD_ALIGNED) acceleration derivatives go wrong (docs/closures.md). The kernel forms the
    world derivatives itself; the Python path rotates Pinocchio's LOCAL ones: the same numbers."""
    import ppm_pin

    from .test_shared_spin import shared_spin_mjcf

    path = shared_spin_mjcf(tmp_path)
    fast, slow = ppm_pin.load(path), ppm_pin.load(path)
    slow.use_kernel = False
    assert fast._kernel_ready() is not None
    model = fast.model
    balls = [j for j in range(1, model.njoints) if model.joints[j].shortname() == "JointModelSpherical"]
    assert balls and all(model.parents[j] > 0 for j in balls)
    rng = np.random.default_rng(38)
    x = fast.reference_coordinates() + rng.uniform(-0.3, 0.3, (3, fast.nx))
    u, F = rng.uniform(-2.0, 2.0, (3, fast.nu)), rng.uniform(-0.5, 0.5, (3, fast.nu))
    _blocks_close(fast.forward_dynamics_derivatives(x, u, F), slow.forward_dynamics_derivatives(x, u, F))
    _blocks_close(fast.inverse_dynamics_derivatives(x, u, F), slow.inverse_dynamics_derivatives(x, u, F))
