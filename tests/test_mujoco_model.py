"""The MuJoCo peer model: MJCF equivalent to the URDF, soft closures close to the reference.

MuJoCo is optional (``pip install -e '.[test,mujoco]'``); without it only the
error-path tests run and the rest skip.
"""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest
from numpy.testing import assert_allclose

import ppm_pin
from ppm_pin.errors import ActuatorRangeError, OptionalDependencyError
from ppm_pin.models import DynamicsModel
from ppm_pin.paper.models import mujoco_model

from .states import box_states

N_STATES = 40
STATE_RTOL = 1e-12  # closed-form assembly against Pinocchio's Newton assembly
# MuJoCo's soft closures: at the stiffest impedance (0.9999) the acceleration error
# is about (1 - d)/d = 1e-4 relative (up to ~1e-3 has been seen); at MuJoCo's defaults
# (d = 0.9 .. 0.95) it is ~5-10 %.
STIFFEST_RTOL = 2e-3
DEFAULT_RTOL = 0.2
AFFINE_RTOL = 1e-8  # inverse of forward dynamics of the same soft model


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco", minversion="3.7.0", reason="needs pip install 'ppm_pin[mujoco]'")


@pytest.fixture(scope="module")
def reference():
    return ppm_pin.ReferenceModel()


class _States:
    def __init__(self, n: int, seed: int) -> None:
        self.q, self.qd = box_states(n, seed)
        self.F = np.random.default_rng(seed + 1).uniform(-10.0, 10.0, size=(n, 2))  # [N]


@pytest.fixture(scope="module")
def states():
    return _States(N_STATES, seed=7)


def test_missing_mujoco_raises_with_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` fail
    with pytest.raises(OptionalDependencyError, match=r"pip install 'ppm_pin\[mujoco\]'"):
        mujoco_model.MujocoModel()


def test_old_mujoco_is_refused(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", types.SimpleNamespace(__version__="3.6.1"))
    with pytest.raises(OptionalDependencyError, match="3.6.1 is too old"):
        mujoco_model.import_mujoco()


def test_mjcf_bodies_carry_the_parameters(mujoco):
    p = ppm_pin.Parameters.paper().replace(m2=0.11, r4=0.045, I2=8e-5)
    mj = mujoco_model.MujocoModel(p)
    m = mj.model
    body = {
        name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        for name in ("slider_1", "link2", "slider_3", "link4", "platform")
    }
    assert_allclose([m.body_mass[body[b]] for b in body], [p.m1, p.m2, p.m3, p.m4, p.mp], rtol=1e-15)
    assert_allclose(m.body_ipos[body["link2"]], [p.r2, 0, 0], atol=1e-15)
    assert_allclose(m.body_ipos[body["link4"]], [p.r4, 0, 0], atol=1e-15)
    # MuJoCo may reorder principal axes; the in-plane inertia I_zz is the largest (slender bar).
    assert_allclose(max(m.body_inertia[body["link2"]]), p.I2, rtol=1e-12)
    assert_allclose(max(m.body_inertia[body["link4"]]), p.I4, rtol=1e-12)
    assert m.neq == 2 and m.opt.gravity[2] < 0 and m.opt.gravity[0] == m.opt.gravity[1] == 0


def test_reference_configuration_is_assembled(mujoco):
    mj = mujoco_model.MujocoModel()
    mujoco.mj_forward(mj.model, mj.data)  # data.qpos starts at qpos0
    assert mj.closure_gap() < 1e-15


def test_full_state_matches_pinocchio_assembly(mujoco, reference, states):
    mj = mujoco_model.MujocoModel()
    for q, qd in zip(states.q[:10], states.qd[:10]):
        qpos, qvel = mj.full_state(q, qd)
        pq, pv = reference.full_state(q, qd)
        by_name_q, by_name_v = reference.joint_positions(pq), reference.joint_positions(pv)
        assert_allclose(qpos, [by_name_q[n] for n in mujoco_model.JOINT_NAMES], rtol=STATE_RTOL, atol=1e-15)
        assert_allclose(qvel, [by_name_v[n] for n in mujoco_model.JOINT_NAMES], rtol=1e-10, atol=1e-13)
        mj.set_state(q, qd, np.zeros(2))
        mujoco.mj_forward(mj.model, mj.data)
        assert mj.closure_gap() < 1e-14


@pytest.mark.parametrize("stiff, rtol", [(True, STIFFEST_RTOL), (False, DEFAULT_RTOL)])
def test_forward_dynamics_close_to_reference(mujoco, reference, states, stiff, rtol):
    mj = mujoco_model.MujocoModel.stiffest() if stiff else mujoco_model.MujocoModel()
    a_mj = mj.forward_dynamics(states.q, states.qd, states.F)
    a_ref = reference.forward_dynamics(states.q, states.qd, states.F)
    err = np.linalg.norm(a_mj - a_ref, axis=-1) / np.linalg.norm(a_ref, axis=-1)
    assert np.max(err) < rtol


def test_stiffer_closures_are_closer(mujoco, reference, states):
    soft, stiff = mujoco_model.MujocoModel(), mujoco_model.MujocoModel.stiffest()
    a_ref = reference.forward_dynamics(states.q, states.qd, states.F)
    e_soft = np.abs(soft.forward_dynamics(states.q, states.qd, states.F) - a_ref)
    e_stiff = np.abs(stiff.forward_dynamics(states.q, states.qd, states.F) - a_ref)
    assert np.median(e_stiff) < 1e-2 * np.median(e_soft)


def test_soft_model_interface_round_trips(mujoco, states):
    mj = mujoco_model.MujocoModel.stiffest()
    q, qd, F = states.q[:5], states.qd[:5], states.F[:5]
    qdd = mj.forward_dynamics(q, qd, F)
    assert_allclose(mj.inverse_dynamics(q, qd, qdd), F, rtol=AFFINE_RTOL, atol=1e-9)
    M = mj.mass_matrix(q)
    assert_allclose(M, np.swapaxes(M, -1, -2), rtol=1e-6)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_soft_model_dynamics_is_the_interface_pair(mujoco, states):
    mj = mujoco_model.MujocoModel.stiffest()
    q, qd, F = states.q[:4], states.qd[:4], states.F[:4]
    assert isinstance(mj, DynamicsModel)
    M, C = mj.dynamics(q, qd)
    assert M.shape == (4, 2, 2) and C.shape == (4, 2)
    assert_allclose(M, mj.mass_matrix(q), rtol=1e-12, atol=0.0)
    assert_allclose(C, mj.bias(q, qd), rtol=1e-12, atol=0.0)
    # Independent route: the pair must reproduce mj_forward's own accelerations, qdd = M^-1 (F - C).
    qdd = np.linalg.solve(M, (F - C)[..., None])[..., 0]
    assert_allclose(qdd, mj.forward_dynamics(q, qd, F), rtol=AFFINE_RTOL, atol=1e-9)


def test_out_of_range_state_raises(mujoco):
    mj = mujoco_model.MujocoModel()
    with pytest.raises(ActuatorRangeError):
        mj.forward_dynamics([0.01, 0.13], [0, 0], [0, 0])


def test_written_mjcf_loads(mujoco, tmp_path):
    path = mujoco_model.write_mjcf(tmp_path / "ppm.xml", solimp=mujoco_model.STIFFEST_SOLIMP)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.njnt == len(mujoco_model.JOINT_NAMES) and m.neq == 2
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)] == list(
        mujoco_model.JOINT_NAMES
    )
    assert_allclose(m.eq_solimp[0], mujoco_model.STIFFEST_SOLIMP)
