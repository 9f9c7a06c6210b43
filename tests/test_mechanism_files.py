"""The test mechanisms as files, in every format that can express them (tests/mechanisms/).

Each mechanism (a four-bar with an axis or a weld closure, a planar delta, a ball-jointed rod
with an idle spin, a floating-base leg with a knee linkage) is read from URDF+, URDF + YAML,
an onshape-style URDF and MJCF by :func:`ppm_pin.load`, unedited. Independent routes:

- the same dynamics from every format (the readers agree with each other);
- reduced forward dynamics equal to ``pin.constraintDynamics`` on the file's own tree with
  Pinocchio rigid constraints built here from the closures (KKT, not a null-space reduction);
- equal to a rigid KKT solution built from MuJoCo's own ``qM``, ``qfrc_bias`` and equality
  rows of ``efc_J`` (its soft-constraint terms left out; ``Jdot v`` by central differences of
  MuJoCo's ``efc_J`` along the motion) on the MJCF version of each mechanism;
- energy conserved in open-loop simulation to RK4's order; inverse(forward) round trip;
  singular poses raise.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.errors import SingularConfigurationError

from .mechanisms import generate

HERE = Path(__file__).parent / "mechanisms"

MECHANISMS = {m.name: m for m in generate.MECHANISMS}
FORMATS = ("urdf+", "urdf+yaml", "onshape", "mjcf")
ONSHAPE_MATES = {
    "fourbar": "axis",
    "fourbar_weld": "weld",
    "delta": "axis",
    "ballrod": "point",
    "leg": "axis",
    "leg_rig": "axis",
    "tripod": "point",
}
SEED = 20240611
N_STATES = 5
FORMATS_RTOL = 1e-9  # same tree and inertias: the readers differ by the assembly's round-off
KKT_RTOL = 1e-9  # null-space reduction vs Pinocchio's KKT (proximal, mu = 1e-10)
MUJOCO_RTOL = 1e-6  # Jdot v from central differences of MuJoCo's efc_J (step 1e-6)
ROUND_TRIP_ATOL = 1e-9


def path_of(name: str, fmt: str) -> Path:
    return {
        "urdf+": HERE / f"{name}_urdfplus.urdf",
        "urdf+yaml": HERE / f"{name}_yaml" / "robot.urdf",
        "onshape": HERE / f"{name}_onshape.urdf",
        "mjcf": HERE / f"{name}.xml",
    }[fmt]


def options(name: str, fmt: str) -> dict:
    out = {}
    if MECHANISMS[name].floating and fmt != "mjcf":
        out["floating_base"] = True  # URDF has no floating joint: Pinocchio's free-flyer root
    if fmt == "onshape":
        out["closure_type"] = ONSHAPE_MATES[name]
        out["actuated"] = list(MECHANISMS[name].actuated)  # onshape exports carry no actuation
    return out


CASES = [(name, fmt) for name in MECHANISMS for fmt in FORMATS]


@pytest.fixture(scope="module")
def models():
    return {(name, fmt): ppm_pin.load(path_of(name, fmt), **options(name, fmt)) for name, fmt in CASES}


def states(model, n=N_STATES, seed=SEED, spread=0.2):
    """Independent states around the file's closed pose: x (n, nx), u (n, nu), F (n, nu).

    ``spread`` [rad] on an angle; on a slide, half ``spread`` times the length scale [m] (the tripod's
    legs are 0.25 m long: +-0.2 m would pull them apart)."""
    rng = np.random.default_rng(seed)
    x0 = model.reference_coordinates()
    root = 6 if model.floating_base is not None else 0
    slide = np.array([lin and i >= root for i, lin in enumerate(model.linear_coordinates)])
    width = np.where(slide, 0.5 * spread * model.length_scale, spread)
    xs = [model.integrate(x0, rng.uniform(-width, width), 1.0) for _ in range(n)]
    return np.array(xs), rng.uniform(-1.5, 1.5, (n, model.nv)), rng.uniform(-1.0, 1.0, (n, model.nv))


def rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - b)) / max(np.max(np.abs(b)), 1e-300))


def test_the_files_are_what_the_generator_writes():
    for path, text in generate.files().items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path.name} is stale: run tests/mechanisms/generate.py"
        )


@pytest.mark.parametrize(
    "name, closure_types, tree_dof, rank, mobility, idle",
    [
        ("fourbar", {"urdf+": "axis", "onshape": "axis", "urdf+yaml": "point", "mjcf": "point"}, 3, 2, 1, ()),
        ("fourbar_weld", dict.fromkeys(FORMATS, "weld"), 4, 3, 1, ()),
        ("delta", {"urdf+": "axis", "onshape": "axis", "urdf+yaml": "point", "mjcf": "point"}, 4, 2, 2, ()),
        ("ballrod", dict.fromkeys(FORMATS, "point"), 5, 3, 2, ("ball_x",)),
        ("leg", {"urdf+": "axis", "onshape": "axis", "urdf+yaml": "point", "mjcf": "point"}, 10, 2, 8, ()),
        ("leg_rig", {"urdf+": "axis", "onshape": "axis", "urdf+yaml": "point", "mjcf": "point"}, 4, 2, 2, ()),
        ("tripod", dict.fromkeys(FORMATS, "point"), 9, 6, 3, ()),
    ],
)
def test_mobility_as_read_from_each_format(models, name, closure_types, tree_dof, rank, mobility, idle):
    for fmt in FORMATS:
        model = models[name, fmt]
        mob = model.mobility
        assert {c.type for c in model.closures} == {closure_types[fmt]}, fmt
        equations = {"point": 3, "axis": 5, "weld": 6}[closure_types[fmt]] * len(model.closures)
        assert (mob.tree_dof, mob.closure_equations, mob.rank, mob.mobility) == (
            tree_dof,
            equations,
            rank,
            mobility,
        ), fmt
        assert mob.redundant_equations == equations - rank
        assert mob.idle_joints == idle, fmt
        assert mob.actuated_joints == MECHANISMS[name].actuated, fmt
        assert (mob.floating_base is not None) == MECHANISMS[name].floating, fmt
        # The files are written at a closed pose: the reference is that pose.
        np.testing.assert_allclose(
            model.closure_residual(model.assemble(model.reference_coordinates())).max(), 0, atol=1e-12
        )


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_the_same_dynamics_from_every_format(models, name):
    ref = models[name, "mjcf"]
    x, u, F = states(ref)
    M, C, a = ref.mass_matrix(x), ref.bias(x, u), ref.forward_dynamics(x, u, F)
    assert np.min(np.abs(C)) > 0 or np.linalg.norm(C) > 1e-3  # velocity and gravity terms act
    for fmt in ("urdf+", "urdf+yaml", "onshape"):
        other = models[name, fmt]
        assert rel(other.mass_matrix(x), M) < FORMATS_RTOL, fmt
        assert rel(other.bias(x, u), C) < FORMATS_RTOL, fmt
        assert rel(other.forward_dynamics(x, u, F), a) < FORMATS_RTOL, fmt


def _rigid_constraints(model):
    """Pinocchio RigidConstraintModels of the model's closures (axis closures as their point part)."""
    out = pin.StdVec_RigidConstraintModel()
    tree = model.model
    for c in model.closures:
        sides = []
        for frame, xyz, rpy in (
            (c.parent_link, c.parent_xyz, c.parent_rpy),
            (c.child_link, c.child_xyz, c.child_rpy),
        ):
            f = tree.frames[tree.getFrameId(frame)]
            sides.append(
                (f.parentJoint, f.placement * pin.SE3(pin.rpy.rpyToMatrix(np.array(rpy)), np.array(xyz)))
            )
        kind = pin.ContactType.CONTACT_6D if c.type == "weld" else pin.ContactType.CONTACT_3D
        (j1, p1), (j2, p2) = sides
        out.append(pin.RigidConstraintModel(kind, tree, j1, p1, j2, p2, pin.ReferenceFrame.LOCAL))
    return out


@pytest.mark.parametrize("name, fmt", CASES)
def test_reduced_forward_dynamics_equal_pinocchio_constraint_dynamics(models, name, fmt):
    model = models[name, fmt]
    tree = pin.Model(model.model)
    data = tree.createData()
    cms = _rigid_constraints(model)
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    pin.initConstraintDynamics(tree, data, cms, cds)
    prox = pin.ProximalSettings(1e-13, 1e-10, 50)  # mu > 0: the planar chains have redundant rows
    idx = list(model.independent_velocity_indices)
    x, u, F = states(model, seed=SEED + 1)
    for xi, ui, Fi in zip(x, u, F):
        q, v = model.full_state(xi, ui)
        tau = np.zeros(tree.nv)
        tau[idx] = Fi
        ddq = pin.constraintDynamics(tree, data, q, v, tau, cms, cds, prox)
        qdd = model.forward_dynamics(xi, ui, Fi)
        assert rel(qdd, ddq[idx]) < KKT_RTOL
        M, C = model.dynamics(xi, ui)
        assert rel(np.linalg.solve(M, Fi - C), ddq[idx]) < KKT_RTOL


# ------------------------------------------------------------------ MuJoCo's own matrices
class MujocoRigid:
    """A rigid (hard) KKT solution of an MJCF file from MuJoCo's qM, qfrc_bias and efc_J."""

    def __init__(self, path: Path, tree: pin.Model):
        self.mj = pytest.importorskip("mujoco")
        mujoco = self.mj
        self.m = mujoco.MjModel.from_xml_path(str(path))
        self.m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
        self.d = mujoco.MjData(self.m)
        self.tree = tree
        self.joints = []  # (pinocchio idx_q, idx_v, mujoco qposadr, dofadr, free?)
        for j in range(1, tree.njoints):
            mj_joint = self.m.joint(tree.names[j])
            free = mj_joint.type[0] == mujoco.mjtJoint.mjJNT_FREE
            jm = tree.joints[j]
            self.joints.append((jm.idx_q, jm.idx_v, mj_joint.qposadr[0], mj_joint.dofadr[0], free))

    def set_state(self, q, v):
        d = self.d
        for iq, iv, aq, av, free in self.joints:
            if free:
                R = pin.Quaternion(q[iq + 6], *q[iq + 3 : iq + 6]).matrix()
                d.qpos[aq : aq + 3] = q[iq : iq + 3]
                d.qpos[aq + 3 : aq + 7] = [q[iq + 6], *q[iq + 3 : iq + 6]]  # w x y z
                d.qvel[av : av + 3] = R @ v[iv : iv + 3]  # world-frame linear velocity
                d.qvel[av + 3 : av + 6] = v[iv + 3 : iv + 6]  # body-frame angular velocity
            else:
                d.qpos[aq], d.qvel[av] = q[iq], v[iv]

    def to_pinocchio_acceleration(self, q, v, qacc):
        out = np.zeros(self.tree.nv)
        for iq, iv, _aq, av, free in self.joints:
            if free:
                R = pin.Quaternion(q[iq + 6], *q[iq + 3 : iq + 6]).matrix()
                w, vl = v[iv + 3 : iv + 6], v[iv : iv + 3]
                out[iv : iv + 3] = R.T @ qacc[av : av + 3] - np.cross(w, vl)
                out[iv + 3 : iv + 6] = qacc[av + 3 : av + 6]
            else:
                out[iv] = qacc[av]
        return out

    def to_mujoco_force(self, q, tau):
        out = np.zeros(self.m.nv)
        for iq, iv, _aq, av, free in self.joints:
            if free:
                R = pin.Quaternion(q[iq + 6], *q[iq + 3 : iq + 6]).matrix()
                out[av : av + 3] = R @ tau[iv : iv + 3]
                out[av + 3 : av + 6] = tau[iv + 3 : iv + 6]
            else:
                out[av] = tau[iv]
        return out

    def _equality_jacobian(self, qpos):
        mujoco = self.mj
        self.d.qpos[:] = qpos
        mujoco.mj_forward(self.m, self.d)
        rows = self.d.efc_type[: self.d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        return self.d.efc_J[: self.d.nefc * self.m.nv].reshape(-1, self.m.nv)[rows].copy()

    def forward(self, q, v, tau, h=1e-6):
        mujoco, m, d = self.mj, self.m, self.d
        self.set_state(q, v)
        qpos0, qvel = d.qpos.copy(), d.qvel.copy()
        shifted = []
        for sign in (1.0, -1.0):
            qpos = qpos0.copy()
            mujoco.mj_integratePos(m, qpos, qvel, sign * h)
            shifted.append(self._equality_jacobian(qpos))
        J = self._equality_jacobian(qpos0)  # last: d holds the state at (q, v) again
        drift = (shifted[0] - shifted[1]) @ qvel / (2 * h)  # Jdot v along the motion
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        n = J.shape[0]
        kkt = np.block([[M, J.T], [J, np.zeros((n, n))]])
        rhs = np.concatenate([self.to_mujoco_force(q, tau) - d.qfrc_bias, -drift])
        qacc = np.linalg.lstsq(kkt, rhs, rcond=None)[0][: m.nv]  # redundant rows: min-norm forces
        return self.to_pinocchio_acceleration(q, v, qacc), J


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_mjcf_dynamics_equal_a_rigid_kkt_solution_from_mujoco(models, name):
    model = models[name, "mjcf"]
    rigid = MujocoRigid(path_of(name, "mjcf"), model.model)
    idx = list(model.independent_velocity_indices)
    x, u, F = states(model, seed=SEED + 2)
    for xi, ui, Fi in zip(x, u, F):
        q, v = model.full_state(xi, ui)
        tau = np.zeros(model.model.nv)
        tau[idx] = Fi
        qdd_mj, J = rigid.forward(q, v, tau)
        assert J.shape[0] == sum({"weld": 6}.get(c.type, 3) for c in model.closures)
        qdd = model.forward_dynamics(xi, ui, Fi)
        assert rel(qdd, qdd_mj[idx]) < MUJOCO_RTOL, (qdd, qdd_mj[idx])


# ------------------------------------------------------------------ simulation and inverse
def _rk4_energy_drift(model, x, u, dt, steps):
    def f(x, u):
        return model.forward_dynamics(x, u, np.zeros(model.nv))

    def energy(x, u):
        return float(model.kinetic_energy(x, u) + model.potential_energy(x))

    E0 = energy(x, u)
    for _ in range(steps):
        k1 = f(x, u)
        u2 = u + dt / 2 * k1
        k2 = f(model.integrate(x, u, dt / 2), u2)
        u3 = u + dt / 2 * k2
        k3 = f(model.integrate(x, u2, dt / 2), u3)
        u4 = u + dt * k3
        k4 = f(model.integrate(x, u3, dt), u4)
        x = model.integrate(x, (u + 2 * u2 + 2 * u3 + u4) / 6, dt)
        u = u + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return abs(energy(x, u) - E0) / abs(E0)


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_energy_is_conserved_in_open_loop_simulation(models, name):
    model = models[name, "mjcf"]
    x = model.reference_coordinates()
    u = np.random.default_rng(SEED + 3).uniform(-0.8, 0.8, model.nv)
    coarse = _rk4_energy_drift(model, x, u, 4e-3, 20)
    fine = _rk4_energy_drift(model, x, u, 2e-3, 40)
    assert fine < 1e-6
    if coarse > 1e-11:  # above round-off, the drift falls with the integrator's order
        # 4th order for the fixed-base chains; the Lie-group stepping of the free flyer here is >= 2nd.
        assert coarse / fine > (3.0 if MECHANISMS[name].floating else 2**3.5), (coarse, fine)


@pytest.mark.parametrize("name, fmt", CASES)
def test_inverse_of_forward_dynamics_round_trips(models, name, fmt):
    model = models[name, fmt]
    x, u, F = states(model, seed=SEED + 4)
    qdd = model.forward_dynamics(x, u, F)
    np.testing.assert_allclose(model.inverse_dynamics(x, u, qdd), F, rtol=1e-9, atol=ROUND_TRIP_ATOL)


def test_the_idle_spin_needs_no_force(models):
    model = models["ballrod", "mjcf"]
    assert model.mobility.independent_joints == ("crank_joint", "ball_x")
    x, u, F = states(model, seed=SEED + 5)
    F[:, 1] = 0.0
    qdd = model.forward_dynamics(x, u, F)
    np.testing.assert_allclose(model.inverse_dynamics(x, u, qdd)[:, 1], 0.0, atol=1e-10)


def test_the_floating_leg_falls_freely(models):
    for fmt in FORMATS:
        model = models["leg", fmt]
        x = model.reference_coordinates()
        qdd = model.forward_dynamics(x, np.zeros(model.nv), np.zeros(model.nv))
        np.testing.assert_allclose(qdd[:3], [0, 0, -9.81], atol=1e-9)  # identity base orientation
        np.testing.assert_allclose(qdd[3:], 0.0, atol=1e-9)


def test_the_delta_raises_where_its_forearms_fold_onto_each_other(models):
    """Both elbows at one point (arms meeting below the base): the forearms' common direction is free."""
    spec = {b.joint: b for b in MECHANISMS["delta"].bodies if b.joint}
    z = math.sqrt(0.15**2 - 0.08**2)
    # Rotation about +y takes +x to (cos t, 0, -sin t).
    t_l = math.atan2(z, 0.08) - spec["shoulder_l"].angle
    t_r = math.atan2(z, -0.08) - spec["shoulder_r"].angle
    for fmt in FORMATS:
        model = models["delta", fmt]
        for gap in (0.0, 1e-6):
            with pytest.raises(SingularConfigurationError, match="smallest singular value"):
                model.mass_matrix([t_l + gap, t_r])
        model.reset_warm_start()
        model.mass_matrix(model.reference_coordinates())  # and recovers away from it
