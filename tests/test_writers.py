"""Writing what we read: ``ppm_pin.save`` (URDF+, MJCF) and ``ppm-pin convert``.

Round trip: for every mechanism file of ``tests/mechanisms`` (every format), the shipped five-bar,
the paper's ``ppm.urdf`` and example-robot-data's Cassie, ``load(save(m))`` has the same joints and
independent coordinates, and the same reduced dynamics (mass matrix, bias, forward dynamics) at
seeded closed states with nonzero velocities, to :data:`ROUND_TRIP_RTOL`. The written MJCF runs in
MuJoCo and its accelerations agree with Pinocchio's within MuJoCo's (soft) constraint error.

Joints are matched by name: Pinocchio's URDF parser orders sibling joints by name, so a tree
written as URDF may come back with its branches in another order (the same mechanism).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.cli import main
from ppm_pin.description.examples import example_file
from ppm_pin.description.writers import _urdf_plus_string, mjcf_string
from ppm_pin.errors import ArgumentTypeError, DescriptionError, OutputExistsError
from ppm_pin.models.saving import _description_of
from ppm_pin.paper.models.mujoco_model import STIFFEST_SOLIMP, STIFFEST_SOLREF, STIFFEST_TIMESTEP
from ppm_pin.paper.urdf import PAPER_URDF

from .mechanisms import generate

SEED = 20250612
N_STATES = 3
ROUND_TRIP_RTOL = 1e-12
"""Reduced M, C and forward dynamics of ``load(save(m))`` against ``m``, relative to each one's
largest entry (C_u: or to the largest force of the state, when larger)."""
STEP = 0.05
"""Largest step of each independent coordinate from the reference [rad, m]."""
CASSIE_STEP = 2e-3
"""Cassie's step (its closure Jacobian is near singular beyond it: tests/test_sdformat.py)."""

HERE = generate.HERE


def _cassie() -> Path | None:
    try:
        from ppm_pin.description.example_robots import _robots_dir

        path = _robots_dir() / "cassie_description" / "robots" / "cassie.sdf"
    except ppm_pin.PPMError:
        return None
    return path if path.is_file() else None


CASSIE_ACTUATED = [
    f"{side}-{joint}"
    for side in ("left", "right")
    for joint in ("roll-op", "yaw-op", "pitch-op", "knee-op", "foot-op")
]


def _files() -> dict[str, tuple[Path, dict]]:
    out: dict[str, tuple[Path, dict]] = {}
    for path in sorted(HERE.glob("*.urdf")) + sorted(HERE.glob("*.xml")) + sorted(HERE.glob("*.sdf")):
        out[path.name] = (path, {})
    for path in sorted(HERE.glob("*_yaml/robot.urdf")):
        out[path.parent.name] = (path, {})
    out["five_bar.urdf"] = (example_file("five_bar"), {})
    out["ppm.urdf"] = (PAPER_URDF, {})
    cassie = _cassie()
    if cassie is not None:
        out["cassie.sdf"] = (cassie, {"actuated": CASSIE_ACTUATED})
    return out


FILES = _files()
REFUSED = {("cassie.sdf", "urdf+"): "spring"}
"""What a writer refuses, by (file, format): Cassie's knee and heel springs have no URDF element."""

_LOADED: dict[str, ppm_pin.ClosedChainModel] = {}


def _load(path, **options) -> ppm_pin.ClosedChainModel:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # CAD inertias of Cassie's feet: listed, tested elsewhere
        return ppm_pin.load(path, **options)


def loaded(name: str) -> ppm_pin.ClosedChainModel:
    if name not in _LOADED:
        path, options = FILES[name]
        _LOADED[name] = _load(path, **options)
    return _LOADED[name]


# ------------------------------------------------------------------------------ state maps by joint name
def _joint_blocks(model: pin.Model) -> dict[str, tuple[int, int, int, int, str]]:
    return {
        model.names[j]: (model.joints[j].idx_q, model.joints[j].nq, model.joints[j].idx_v, model.joints[j].nv,
                         model.joints[j].shortname())
        for j in range(1, model.njoints)
    }  # fmt: skip


def map_configuration(src: pin.Model, dst: pin.Model, q: np.ndarray) -> np.ndarray:
    """``q`` of ``src`` in ``dst``'s layout (by joint name; a continuous joint's (cos, sin) as its angle)."""
    a, b = _joint_blocks(src), _joint_blocks(dst)
    out = np.zeros(dst.nq)
    for name, (iq, nq, _, _, _) in a.items():
        jq, mq = b[name][0], b[name][1]
        if nq == mq:
            out[jq : jq + mq] = q[iq : iq + nq]
        elif (nq, mq) == (2, 1):
            out[jq] = np.arctan2(q[iq + 1], q[iq])
        else:
            out[jq : jq + 2] = np.cos(q[iq]), np.sin(q[iq])
    return out


def map_velocity(src: pin.Model, dst: pin.Model, v: np.ndarray) -> np.ndarray:
    a, b = _joint_blocks(src), _joint_blocks(dst)
    out = np.zeros(dst.nv)
    for name, (_, _, iv, nv, _) in a.items():
        out[b[name][2] : b[name][2] + nv] = v[iv : iv + nv]
    return out


def independent_order(m: ppm_pin.ClosedChainModel, other: ppm_pin.ClosedChainModel) -> np.ndarray:
    """Indices that put ``other``'s independent velocities in ``m``'s order."""

    def slots(model):
        out, k = {}, 0
        for name in model.independent_joints:
            nv = model.model.joints[model.model.getJointId(name)].nv
            out[name] = list(range(k, k + nv))
            k += nv
        return out

    theirs = slots(other)
    return np.array([i for name in m.independent_joints for i in theirs[name]], dtype=int)


def closed_states(m: ppm_pin.ClosedChainModel, step: float, n: int = N_STATES):
    """Seeded independent states near the reference, with velocities and forces: ``(x, u, F)``."""
    rng = np.random.default_rng(SEED)
    x0 = m.reference_coordinates()
    for _ in range(n):
        x = m.integrate(x0, rng.uniform(-step, step, m.nv), 1.0)
        yield x, rng.normal(0.0, 0.5, m.nv), rng.normal(0.0, 1.0, m.nv)


def _relative(a: np.ndarray, b: np.ndarray, scale: np.ndarray | None = None) -> float:
    """``max |a - b|`` over the largest entry of ``b`` (or of ``scale``, when larger)."""
    size = max(float(np.max(np.abs(b))), 0.0 if scale is None else float(np.max(np.abs(scale))), 1e-300)
    return float(np.max(np.abs(a - b)) / size)


def reloaded(m: ppm_pin.ClosedChainModel, path: Path) -> ppm_pin.ClosedChainModel:
    """``load(path)``; for a passive ``m`` with its idle joints as the coordinates.

    A passive file names no coordinates: the loader picks them (a pivoted QR at its reference), and
    Pinocchio's URDF parser orders sibling joints by name, so a reloaded passive mechanism may pick
    others. Its dynamics in ``m``'s coordinates are those with ``m``'s idle joints chosen (``F``
    has all ``nu`` entries either way)."""
    m2 = _load(path)
    if not m.actuated_joints and sorted(m2.independent_joints) != sorted(m.independent_joints):
        m2 = _load(path, actuated=list(m.idle_joints))
    return m2


def round_trip_errors(
    m: ppm_pin.ClosedChainModel, m2: ppm_pin.ClosedChainModel, step: float
) -> dict[str, float]:
    """Largest relative differences of M_u, C_u and forward dynamics between ``m`` and ``m2`` (by name)."""
    assert sorted(m2.model.names) == sorted(m.model.names)
    assert sorted(m2.independent_joints) == sorted(m.independent_joints)
    assert m2.actuated_joints in (m.actuated_joints, m.idle_joints)
    order = independent_order(m, m2)
    worst = {"M": 0.0, "C": 0.0, "forward": 0.0}
    for x, u, F in closed_states(m, step):
        q, v = m.full_state(x, u)
        M, C = m.dynamics(x, u)
        a = m.forward_dynamics(x, u, F)
        q2, v2 = map_configuration(m.model, m2.model, q), map_velocity(m.model, m2.model, v)
        x2 = m2.independent_coordinates(q2)
        u2 = np.empty(m.nv)
        u2[order] = u
        F2 = np.empty(m.nv)
        F2[order] = F
        np.testing.assert_allclose(m2.assemble(x2, q_start=q2), q2, atol=1e-10)
        M2, C2 = m2.dynamics_from_full_state(q2, v2)
        a2 = m2.forward_dynamics(x2, u2, F2)
        worst["M"] = max(worst["M"], _relative(M2[np.ix_(order, order)], M))
        # C_u against the forces it is set against (C_u alone can be ~1e-5 N where nothing moves fast)
        worst["C"] = max(worst["C"], _relative(C2[order], C, F))
        worst["forward"] = max(worst["forward"], _relative(a2[order], a))
    return worst


CASES = [(name, fmt) for name in FILES for fmt in ("urdf+", "mjcf")]


@pytest.mark.parametrize(("name", "fmt"), CASES, ids=[f"{n}-{f}" for n, f in CASES])
def test_load_of_save_has_the_same_dynamics(name, fmt, tmp_path):
    m = loaded(name)
    out = tmp_path / ("robot.urdf" if fmt == "urdf+" else "robot.xml")
    if (name, fmt) in REFUSED:
        with pytest.raises(DescriptionError, match=REFUSED[(name, fmt)]):
            ppm_pin.save(m, out)
        assert not out.exists()
        return
    ppm_pin.save(m, out)
    m2 = reloaded(m, out)
    errors = round_trip_errors(m, m2, CASSIE_STEP if name == "cassie.sdf" else STEP)
    assert max(errors.values()) < ROUND_TRIP_RTOL, errors


# ------------------------------------------------------------------------------ MuJoCo runs the MJCF
MUJOCO_SOFT_RTOL = 0.3
"""MuJoCo's own ``mj_forward`` accelerations against Pinocchio's, relative to the largest. Its equality
constraints are soft even at the stiffest settings (``solimp`` impedance 0.9999, MuJoCo's cap;
``solref`` two time steps): the constraint force is regularised by ``R = (1 - d)/d`` times each row's
effective inverse mass. Measured: 2.4e-3 (the legs), 1.6e-2 (the geared four-bar from SDFormat) up to
0.18 on the light rotor (4e-6 kg m^2) of the URDF+ geared four-bar, whose coupling row has ``R = 25``."""
EXACT_RTOL = 1e-7
"""The rigid solution from MuJoCo's own terms (``M``, ``qfrc_bias``, ``efc_J``; ``Jdot v`` by central
differences of ``efc_J v`` over 1e-6 s) against Pinocchio's: the same mechanism, up to the differences."""


def _mujoco_state(mj, model, m: ppm_pin.ClosedChainModel, q, v):
    """MuJoCo's qpos, qvel of the Pinocchio state (q, v), joint by joint."""
    mujoco = pytest.importorskip("mujoco")
    qpos, qvel = np.zeros(model.nq), np.zeros(model.nv)
    blocks = _joint_blocks(m.model)
    for jid in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, jid)
        iq, nq, iv, nv, kind = blocks[name]
        a, b = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
        if kind == "JointModelFreeFlyer":
            quat = q[iq + 3 : iq + 7]  # x y z w
            R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
            qpos[a : a + 7] = [*q[iq : iq + 3], quat[3], *quat[:3]]
            qvel[b : b + 3] = R @ v[iv : iv + 3]  # MuJoCo: world-frame linear velocity
            qvel[b + 3 : b + 6] = v[iv + 3 : iv + 6]
        elif kind == "JointModelSpherical":
            qpos[a : a + 4] = [q[iq + 3], *q[iq : iq + 3]]
            qvel[b : b + 3] = v[iv : iv + 3]
        else:
            qpos[a] = q[iq] if nq == 1 else np.arctan2(q[iq + 1], q[iq])
            qvel[b] = v[iv]
    return qpos, qvel


def _pinocchio_qacc(mj, model, m, q, v, ddq):
    """Pinocchio's accelerations in MuJoCo's velocity layout."""
    mujoco = pytest.importorskip("mujoco")
    out = np.zeros(model.nv)
    blocks = _joint_blocks(m.model)
    for jid in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, jid)
        iq, nq, iv, nv, kind = blocks[name]
        b = model.jnt_dofadr[jid]
        if kind == "JointModelFreeFlyer":
            quat = q[iq + 3 : iq + 7]
            R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
            w, vl = v[iv + 3 : iv + 6], v[iv : iv + 3]
            out[b : b + 3] = R @ (ddq[iv : iv + 3] + np.cross(w, vl))
            out[b + 3 : b + 6] = ddq[iv + 3 : iv + 6]
        else:
            out[b : b + nv] = ddq[iv : iv + nv]
    return out


MUJOCO_CASES = [name for name in FILES if (name, "mjcf") not in REFUSED]


@pytest.mark.parametrize("name", MUJOCO_CASES)
def test_mujoco_runs_the_written_mjcf_and_agrees(name, tmp_path):
    mujoco = pytest.importorskip("mujoco")
    m = loaded(name)
    out = ppm_pin.save(
        m, tmp_path / "robot.xml", solref=STIFFEST_SOLREF, solimp=STIFFEST_SOLIMP, timestep=STIFFEST_TIMESTEP
    )
    model = mujoco.MjModel.from_xml_path(str(out))
    # The written joint ranges are MuJoCo limit constraints; the closed-chain dynamics compared here has
    # none (a reference pose may lie outside them: Cassie's right hip roll by 0.6 rad).
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    data = mujoco.MjData(model)
    assert model.nu == len(m.actuated_joints)
    reference = with_mujoco_inertias(mujoco, model, m) if "balanceinertia" in out.read_text() else m
    step = CASSIE_STEP if name == "cassie.sdf" else STEP
    worst = exact = 0.0
    for x, u, F in closed_states(m, step):
        q, v = m.full_state(x, u)
        sol = reference.solve_constrained(x, u, F)
        data.qpos[:], data.qvel[:] = _mujoco_state(mujoco, model, m, q, v)
        tau = np.zeros(m.model.nv)  # F on the independent velocities, in the tree's layout
        k = 0
        for joint in m.independent_joints:
            jm = m.model.joints[m.model.getJointId(joint)]
            tau[jm.idx_v : jm.idx_v + jm.nv] = F[k : k + jm.nv]
            k += jm.nv
        motors = np.zeros(m.model.nv)  # the actuated joints' share goes through the written motors (gear 1)
        for i, joint in enumerate(m.actuated_joints):
            iv = m.model.joints[m.model.getJointId(joint)].idx_v
            data.ctrl[i], motors[iv] = tau[iv], tau[iv]
        data.qfrc_applied[:] = _mujoco_forces(mujoco, model, m, q, tau - motors)
        mujoco.mj_forward(model, data)
        expected = _pinocchio_qacc(mujoco, model, m, q, v, sol.a_tree)
        worst = max(worst, _relative(data.qacc, expected))
        exact = max(exact, _relative(_rigid_qacc(mujoco, model, data), expected))
    print(f"{name}: MuJoCo soft {worst:.3g}, rigid from MuJoCo's terms {exact:.3g}")
    assert exact < EXACT_RTOL, exact
    assert worst < MUJOCO_SOFT_RTOL, worst


def with_mujoco_inertias(mujoco, model, m: ppm_pin.ClosedChainModel) -> ppm_pin.ClosedChainModel:
    """``m`` with the body inertias MuJoCo compiled (``balanceinertia`` changes the CAD ones that break
    the triangle inequality: Cassie's foot-reference links), so both sides hold the same bodies."""
    inertias = []
    for j in range(1, m.model.njoints):
        body = model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, m.model.names[j])]
        w, x, y, z = model.body_iquat[body]
        R = pin.Quaternion(w, x, y, z).toRotationMatrix()
        rotational = R @ np.diag(model.body_inertia[body]) @ R.T
        inertias.append(
            pin.Inertia(float(model.body_mass[body]), np.array(model.body_ipos[body]), rotational)
        )
    return m.with_inertias(inertias)


def _rigid_qacc(mujoco, model, data, h: float = 1e-6) -> np.ndarray:
    """The rigid (KKT) accelerations from MuJoCo's own mass matrix, forces and constraint Jacobian."""
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    J = data.efc_J.reshape(data.nefc, model.nv).copy()
    rhs = data.qfrc_applied + data.qfrc_actuator + data.qfrc_passive - data.qfrc_bias
    Jv = []
    for sign in (1.0, -1.0):  # d/dt (J v) at constant v: Jdot v
        other = mujoco.MjData(model)
        other.qpos[:] = data.qpos
        mujoco.mj_integratePos(model, other.qpos, data.qvel, sign * h)
        other.qvel[:] = data.qvel
        mujoco.mj_forward(model, other)
        Jv.append(other.efc_J.reshape(other.nefc, model.nv) @ data.qvel)
    jdot_v = (Jv[0] - Jv[1]) / (2 * h)
    n = len(J)
    kkt = np.block([[M, J.T], [J, np.zeros((n, n))]])
    return np.linalg.lstsq(kkt, np.concatenate([rhs, -jdot_v]), rcond=None)[0][: model.nv]


def _mujoco_forces(mujoco, model, m, q, f):
    """Generalised forces of Pinocchio's layout in MuJoCo's (a free-flyer's force as a world-frame one)."""
    out = np.zeros(model.nv)
    blocks = _joint_blocks(m.model)
    for jid in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, jid)
        iq, nq, iv, nv, kind = blocks[name]
        b = model.jnt_dofadr[jid]
        if kind == "JointModelFreeFlyer":
            quat = q[iq + 3 : iq + 7]
            R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
            out[b : b + 3] = R @ f[iv : iv + 3]
            out[b + 3 : b + 6] = f[iv + 3 : iv + 6]
        else:
            out[b : b + nv] = f[iv : iv + nv]
    return out


# ------------------------------------------------------------------------------ refusals and the CLI
def test_an_existing_file_is_not_overwritten(tmp_path):
    m = loaded("five_bar.urdf")
    for suffix in (".urdf", ".xml"):
        out = tmp_path / f"mine{suffix}"
        out.write_text("mine")
        with pytest.raises(OutputExistsError, match="overwrite=True"):
            ppm_pin.save(m, out)
        assert out.read_text() == "mine"
        ppm_pin.save(m, out, overwrite=True)
        assert out.read_text() != "mine"


def test_format_and_arguments_are_checked(tmp_path):
    m = loaded("five_bar.urdf")
    with pytest.raises(DescriptionError, match="suffix '.txt'"):
        ppm_pin.save(m, tmp_path / "robot.txt")
    with pytest.raises(DescriptionError, match="cannot be written"):
        ppm_pin.save(m, tmp_path / "robot.urdf", format="sdformat")
    with pytest.raises(DescriptionError, match="MJCF options"):
        ppm_pin.save(m, tmp_path / "robot.urdf", solref=(0.02, 1.0))
    with pytest.raises(ArgumentTypeError, match="ClosedChainModel"):
        ppm_pin.save("five_bar", tmp_path / "robot.urdf")
    path = ppm_pin.save(m, tmp_path / "robot.model", format="mjcf")
    assert _load(path, format="mjcf").nv == m.nv
    assert list(tmp_path.iterdir()) == [path]


def test_a_ball_joint_is_refused_in_urdf_and_written_in_mjcf():
    """URDF has no ball joint: the URDF+ writer names the joint and the format that has one."""
    desc = _description_of(loaded("ballrod.xml"))
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    model.addBodyFrame("rod", j, pin.SE3.Identity(), 0)
    ball = type(desc)(model=model, actuated_joints=None)
    with pytest.raises(DescriptionError, match=r"joint 'ball' .*no ball joint; write MJCF"):
        _urdf_plus_string(ball)
    assert '<joint name="ball" type="ball"/>' in mjcf_string(ball)


def test_convert_round_trips_and_refuses_to_overwrite(tmp_path, capsys):
    """``ppm-pin convert`` from a Gepetto YAML robot to MJCF and back to URDF+; a foreign OUT is kept."""
    src = HERE / "leg_yaml" / "robot.urdf"
    mjcf, urdf = tmp_path / "leg.xml", tmp_path / "leg.urdf"
    assert main(["convert", str(src), str(mjcf)]) == 0
    assert main(["convert", str(mjcf), str(urdf)]) == 0
    m = _load(src)
    m2 = reloaded(m, urdf)
    errors = round_trip_errors(m, m2, STEP)
    assert max(errors.values()) < ROUND_TRIP_RTOL, errors
    assert main(["convert", str(src), str(mjcf)]) == 0  # ppm-pin wrote it: replaced
    foreign = tmp_path / "mine.xml"
    foreign.write_text("mine")
    capsys.readouterr()
    assert main(["convert", str(src), str(foreign)]) != 0
    assert foreign.read_text() == "mine"
    assert "--force" in capsys.readouterr().err
    assert main(["convert", str(src), str(foreign), "--force"]) == 0
    assert _load(foreign).nv == m.nv


def test_the_paper_mjcf_writer_keeps_existing_files_and_has_motors(tmp_path):
    """``write_mjcf`` (the paper's robot for the MuJoCo peer) refuses to replace a file and declares its
    two slider motors, so ``ppm_pin.load`` reads the actuated joints from it."""
    from ppm_pin.paper.models.mujoco_model import write_mjcf

    out = tmp_path / "ppm.xml"
    out.write_text("mine")
    with pytest.raises(OutputExistsError, match="overwrite=True"):
        write_mjcf(out)
    assert out.read_text() == "mine"
    write_mjcf(out, overwrite=True)
    assert _load(out).actuated_joints == ("slider1", "slider3")
