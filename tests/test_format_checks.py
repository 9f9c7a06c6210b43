"""An independent check of every reader, on the project's own files (issue 23).

The readers (:mod:`ppm_pin.description`: URDF+, URDF + Gepetto YAML, onshape-style URDF, MJCF) turn a
file into an open tree plus closures. Here each file is read a second time *without* them:

* the tree by Pinocchio's own parser (``pin.buildModelFromUrdf``; ``pin.buildModelFromMJCF`` on a copy
  whose top-level bodies are put under one jointless body, as Pinocchio 4.1 reads only the first one
  and crashed on three of our files without that);
* the closures from the file's own closure list, parsed in this module (lxml, yaml): URDF+ ``<loop>``
  frames (the link frame times ``<origin>``, the axis in that frame, ``1 0 0`` by default) and
  ``<mimic>``; the YAML ``closed_loop`` frame pairs with their ``3d`` / ``6d`` types; onshape's
  ``closing_<name>_1`` / ``_2`` frames (a revolute mate turns about the frames' z); MJCF ``<equality>``
  ``connect`` / ``weld`` on sites, placed from the ``<site pos>`` in its body's frame. They become
  Pinocchio ``RigidConstraintModel`` objects: ``CONTACT_3D`` for a point, ``CONTACT_6D`` for a weld, a
  hinge as two ``CONTACT_3D`` points on its axis (one length apart), a mimic joint as a KKT row.

The package's states are moved onto that tree by joint name. Checked, one parametrised test per
property:

* the package's assembled states close the file's closures (and a perturbed state does not);
* its full accelerations equal ``pin.constraintDynamics`` of the file's closures (URDF+, YAML, onshape,
  MJCF), and the MJCF connects parsed here equal Pinocchio's own MJCF constraint reader's;
* MuJoCo's own ``mj_forward`` on each MJCF file agrees within the acceleration error its soft
  constraints explain (measured from its constraint violation), at default and at stiff settings;
* URDF+: the package's inverse dynamics of Pinocchio's constrained accelerations give the forces back;
  over one simulated second (RK4) the energy computed on Pinocchio's tree is conserved to the
  integrator's measured error, and with joint dampers it balances the dissipated power.

The SDFormat reader has its own independent check in tests/test_sdformat.py.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from lxml import etree

import ppm_pin

from .mechanisms import generate
from .test_mechanism_files import MECHANISMS, ONSHAPE_MATES, MujocoRigid, options, path_of

HERE = generate.HERE
SEED = 20250614
N_STATES = 3
STEP = 0.15
"""Largest tangent step of each independent coordinate from the file's closed pose [rad]; a slide's is a
quarter of it times the length scale [m]."""
CLOSED_ATOL = 1e-10
"""Residual of the file's closures at the package's assembled states [m, rad], and their closing rate
relative to |J| |v| (the assembly's Newton stops near 1e-12; measured <= 9e-14 and 2.3e-13)."""
OPENED_MIN = 1e-6
"""Smallest residual a perturbed (opened) configuration must show: the check can fail."""
FORWARD_RTOL = 1e-9
"""Full accelerations vs ``pin.constraintDynamics`` (proximal, mu = 1e-10), relative to the largest
acceleration (two exact solves of one KKT system; measured <= 1.9e-13, on URDF+'s hinge pairs)."""
ROUND_TRIP_RTOL = 1e-9
"""The package's inverse dynamics of Pinocchio's accelerations vs the forces, relative to the
largest force or the bias size (one exact KKT solve in each direction; measured <= 1.4e-13)."""
PLACEMENT_ATOL = 1e-15
"""Closure placements parsed here vs Pinocchio's MJCF reader's [m] (the same numbers from the text)."""
HINGE_LENGTH = 0.1
"""Distance [m] between the two points that stand for a hinge closure."""
PROXIMAL = (1e-13, 1e-10, 50)
"""``pin.ProximalSettings``: mu > 0 as planar chains have redundant rows (NOTES.md)."""

NAMES = [m.name for m in generate.MECHANISMS]
EXTRA = {  # hand-written files of tests/mechanisms beside the generated ones
    ("fivebar", "urdf+"): HERE / "fivebar_urdfplus.urdf",
    ("fivebar", "urdf+yaml"): HERE / "fivebar_yaml" / "robot.urdf",
    ("fivebar", "mjcf"): HERE / "fivebar.xml",
    ("geared_fourbar", "urdf+"): HERE / "geared_fourbar_urdfplus.urdf",
}
LOADED_WELD = "fourbar_weld_loaded"
"""fourbar_weld with 0.1 kg on its stub 5 cm from the weld (a copy written here): the generated stub has
its mass on the weld's origin and no torque to carry, so a weld read as a point gave the same dynamics."""
FORMATS = ("urdf+", "urdf+yaml", "onshape", "mjcf")
CASES = [
    *((fmt, name) for fmt in FORMATS for name in NAMES),
    *((fmt, name) for name, fmt in EXTRA),
    *((fmt, LOADED_WELD) for fmt in FORMATS),
]


def file_of(fmt: str, name: str) -> Path:
    return EXTRA.get((name, fmt)) or path_of(name, fmt)


def spec_name(name: str) -> str:
    return "fourbar_weld" if name == LOADED_WELD else name


def load_options(fmt: str, name: str) -> dict:
    return options(spec_name(name), fmt) if spec_name(name) in MECHANISMS else {}


def floating(fmt: str, name: str) -> bool:
    name = spec_name(name)
    return name in MECHANISMS and MECHANISMS[name].floating and fmt != "mjcf"


def loaded_weld_copy(fmt: str, folder: Path) -> Path:
    """The fourbar_weld file of ``fmt`` with the stub's inertial moved to 5 cm along it and made 0.1 kg."""
    source = file_of(fmt, "fourbar_weld")
    tree = etree.parse(str(source))
    if fmt == "mjcf":
        (inertial,) = tree.getroot().xpath("//body[@name='stub']/inertial")
        inertial.set("pos", "0.05 0 0")
        inertial.set("mass", "0.1")
    else:
        (inertial,) = tree.getroot().xpath("//link[@name='stub']/inertial")
        inertial.find("origin").set("xyz", "0.05 0 0")
        inertial.find("mass").set("value", "0.1")
    out = folder / source.name
    tree.write(str(out))
    if fmt == "urdf+yaml":
        (folder / "robot.yaml").write_text(
            (source.parent / "robot.yaml").read_text(encoding="utf-8"), encoding="utf-8"
        )
    return out


# ------------------------------------------------------------------------ the file, read here
@dataclasses.dataclass
class FileModel:
    """Pinocchio's tree of a file and the file's closures, read without the package's readers.

    ``constraints``: ``(name, contact type, joint 1, placement 1, joint 2, placement 2)``; ``couplings``:
    ``(joint, reference joint, ratio, offset)`` for ``q_joint = ratio q_reference + offset``.
    """

    model: pin.Model
    constraints: list[tuple]
    couplings: list[tuple]

    def constraint_models(self):
        cms = pin.StdVec_RigidConstraintModel()
        for name, kind, j1, p1, j2, p2 in self.constraints:
            cm = pin.RigidConstraintModel(kind, self.model, j1, p1, j2, p2, pin.ReferenceFrame.LOCAL)
            cm.name = name
            cms.append(cm)
        return cms

    def residuals(self, q: np.ndarray) -> np.ndarray:
        """Each constraint's gap at ``q``: point distance [m], or ``|log6|`` of the relative placement."""
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, q)
        out = []
        for _name, kind, j1, p1, j2, p2 in self.constraints:
            oM1, oM2 = data.oMi[j1] * p1, data.oMi[j2] * p2
            if kind == pin.ContactType.CONTACT_6D:
                out.append(np.linalg.norm(pin.log6(oM1.actInv(oM2)).vector))
            else:
                out.append(np.linalg.norm(oM1.translation - oM2.translation))
        for joint, reference, ratio, offset in self.couplings:
            out.append(abs(q[self.idx_q(joint)] - ratio * q[self.idx_q(reference)] - offset))
        return np.array(out)

    def idx_q(self, joint: str) -> int:
        return self.model.joints[self.model.getJointId(joint)].idx_q

    def idx_v(self, joint: str) -> int:
        return self.model.joints[self.model.getJointId(joint)].idx_v


def _frame(model: pin.Model, name: str, kind=None) -> tuple[int, pin.SE3]:
    """(parent joint, placement) of a Pinocchio frame named ``name``."""
    fid = model.getFrameId(name) if kind is None else model.getFrameId(name, kind)
    assert fid < model.nframes, f"no frame {name!r}"
    frame = model.frames[fid]
    return frame.parentJoint, frame.placement


def _numbers(text: str | None, default: str) -> np.ndarray:
    return np.array([float(t) for t in (text or default).split()])


def _hinge(name, model, side1, side2, axis) -> list[tuple]:
    """A hinge closure: the loop frames' origins and the points one HINGE_LENGTH along ``axis`` (the
    same vector in both frames) coincide."""
    (j1, p1), (j2, p2) = side1, side2
    out = []
    for tag, offset in (("origin", np.zeros(3)), ("axis", HINGE_LENGTH * np.asarray(axis, dtype=float))):
        shift = pin.SE3(np.eye(3), offset)
        out.append((f"{name}/{tag}", pin.ContactType.CONTACT_3D, j1, p1 * shift, j2, p2 * shift))
    return out


def urdf_tree(path: Path, free: bool) -> pin.Model:
    return (
        pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        if free
        else pin.buildModelFromUrdf(str(path))
    )


def read_urdf_plus_here(path: Path, free: bool) -> FileModel:
    """URDF+ loops (Chignoli et al. 2024): a loop joint of a URDF type between the predecessor's and the
    successor's loop frames, each the link frame times the side's ``<origin>``; ``<axis>`` in that
    frame. ``<mimic>``: ``q = multiplier q_joint + offset``."""
    model = urdf_tree(path, free)
    root = etree.parse(str(path)).getroot()
    assert root.find("coupling") is None, "rolling couplings are not read in this check"
    constraints = []
    for loop in root.findall("loop"):
        name, kind = loop.get("name"), loop.get("type")
        sides = []
        for tag in ("predecessor", "successor"):
            el = loop.find(tag)
            joint, placement = _frame(model, el.get("link"), pin.FrameType.BODY)
            origin = el.find("origin")
            xyz = _numbers(None if origin is None else origin.get("xyz"), "0 0 0")
            rpy = _numbers(None if origin is None else origin.get("rpy"), "0 0 0")
            sides.append((joint, placement * pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)))
        if kind in ("revolute", "continuous"):
            axis = loop.find("axis")
            e = _numbers(None if axis is None else axis.get("xyz"), "1 0 0")
            constraints += _hinge(name, model, *sides, e / np.linalg.norm(e))
        else:
            contact = {"fixed": pin.ContactType.CONTACT_6D, "spherical": pin.ContactType.CONTACT_3D}[kind]
            (j1, p1), (j2, p2) = sides
            constraints.append((name, contact, j1, p1, j2, p2))
    couplings = []
    for joint in root.findall("joint"):
        mimic = joint.find("mimic")
        if mimic is not None:
            couplings.append(
                (
                    joint.get("name"),
                    mimic.get("joint"),
                    float(mimic.get("multiplier", "1")),
                    float(mimic.get("offset", "0")),
                )
            )
    return FileModel(model, constraints, couplings)


def read_yaml_here(path: Path, free: bool) -> FileModel:
    """Gepetto's ``robot.yaml``: ``closed_loop`` pairs of frame names, ``type`` 3d (origins) or 6d
    (frames)."""
    model = urdf_tree(path, free)
    content = yaml.safe_load((path.parent / "robot.yaml").read_text(encoding="utf-8"))
    assert "joint_name" not in content, "joint replacements are not read in this check"
    constraints = []
    for (a, b), kind in zip(content["closed_loop"], content["type"], strict=True):
        contact = {"3d": pin.ContactType.CONTACT_3D, "6d": pin.ContactType.CONTACT_6D}[kind.lower()]
        (j1, p1), (j2, p2) = _frame(model, a), _frame(model, b)
        constraints.append((f"{a}C{b}", contact, j1, p1, j2, p2))
    return FileModel(model, constraints, [])


def read_onshape_here(path: Path, free: bool, mate: str) -> FileModel:
    """onshape-to-robot: frames ``closing_<name>_1`` and ``_2`` coincide (a fastened mate), their
    origins do (a ball), or they turn about their common z (a revolute mate)."""
    model = urdf_tree(path, free)
    constraints = []
    for frame in model.frames:
        if not (frame.name.startswith("closing_") and frame.name.endswith("_1")):
            continue
        name = frame.name[len("closing_") : -2]
        sides = _frame(model, frame.name), _frame(model, f"closing_{name}_2")
        if mate == "axis":
            constraints += _hinge(name, model, *sides, (0.0, 0.0, 1.0))
        else:
            contact = pin.ContactType.CONTACT_6D if mate == "weld" else pin.ContactType.CONTACT_3D
            (j1, p1), (j2, p2) = sides
            constraints.append((name, contact, j1, p1, j2, p2))
    assert constraints, f"{path.name}: no closing_*_1 frames"
    return FileModel(model, constraints, [])


def single_root_copy(path: Path, folder: Path) -> Path:
    """The MJCF file with every top-level body and site under one jointless, massless body at the world
    origin (the same physics; Pinocchio 4.1 reads only the first top-level body)."""
    tree = etree.parse(str(path))
    world = tree.getroot().find("worldbody")
    holder = etree.Element("body", name="single_root")
    etree.SubElement(holder, "inertial", pos="0 0 0", mass="0", diaginertia="0 0 0")
    for child in list(world):
        if child.tag in ("body", "site"):
            holder.append(child)
    world.append(holder)
    out = folder / path.name
    tree.write(str(out))
    return out


def read_mjcf_here(path: Path, folder: Path) -> FileModel:
    """MJCF ``<equality>`` ``connect`` / ``weld`` between two sites: the site frames' origins (connect)
    or the frames (weld) coincide; a site's frame is its body's frame moved by ``pos``."""
    root = etree.parse(str(path)).getroot()
    compiler = root.find("compiler")
    assert compiler is not None and compiler.get("angle") == "radian"
    model = pin.buildModelFromMJCF(str(single_root_copy(path, folder)))
    option = root.find("option")
    model.gravity = pin.Motion(
        _numbers(None if option is None else option.get("gravity"), "0 0 -9.81"), np.zeros(3)
    )
    sites = {}
    for site in root.iter("site"):
        assert site.get("quat") is None and site.get("euler") is None, "site orientations are not read here"
        body = site.getparent()
        placement = pin.SE3(np.eye(3), _numbers(site.get("pos"), "0 0 0"))
        if body.tag == "worldbody":
            sites[site.get("name")] = (0, placement)
        else:
            joint, frame = _frame(model, body.get("name"), pin.FrameType.BODY)
            sites[site.get("name")] = (joint, frame * placement)
    constraints = []
    for eq in root.find("equality"):
        assert eq.tag in ("connect", "weld") and eq.get("site1"), "only site equalities are read here"
        contact = pin.ContactType.CONTACT_6D if eq.tag == "weld" else pin.ContactType.CONTACT_3D
        (j1, p1), (j2, p2) = sites[eq.get("site1")], sites[eq.get("site2")]
        constraints.append((eq.get("name"), contact, j1, p1, j2, p2))
    return FileModel(model, constraints, [])


def read_here(fmt: str, name: str, path: Path, folder: Path) -> FileModel:
    if fmt == "urdf+":
        return read_urdf_plus_here(path, floating(fmt, name))
    if fmt == "urdf+yaml":
        return read_yaml_here(path, floating(fmt, name))
    if fmt == "onshape":
        return read_onshape_here(path, floating(fmt, name), ONSHAPE_MATES[spec_name(name)])
    return read_mjcf_here(path, folder)


# ------------------------------------------------------------------------ the package's states there
class StateMap:
    """The package's full states ``(q, v, a, tau)`` on the file's tree, joint by joint by name."""

    def __init__(self, chain, file: FileModel):
        ours, theirs = chain.model, file.model
        assert (ours.nq, ours.nv) == (theirs.nq, theirs.nv), "the package's tree has other joints"
        self.q_index = np.empty(theirs.nq, dtype=int)
        self.v_index = np.empty(theirs.nv, dtype=int)
        for jid in range(1, theirs.njoints):
            mine = theirs.joints[jid]
            other = ours.joints[ours.getJointId(theirs.names[jid])]
            assert (mine.shortname(), mine.nq) == (other.shortname(), other.nq), theirs.names[jid]
            self.q_index[mine.idx_q : mine.idx_q + mine.nq] = np.arange(other.idx_q, other.idx_q + mine.nq)
            self.v_index[mine.idx_v : mine.idx_v + mine.nv] = np.arange(other.idx_v, other.idx_v + mine.nv)
        self.independent = np.array(
            [int(np.flatnonzero(self.v_index == i)[0]) for i in chain.independent_velocity_indices]
        )

    def q(self, q):
        return np.asarray(q)[..., self.q_index]

    def v(self, v):
        return np.asarray(v)[..., self.v_index]


@dataclasses.dataclass
class Case:
    fmt: str
    name: str
    chain: object
    file: FileModel
    map: StateMap

    def states(self, n: int, seed: int):
        """``n`` seeded states ``(x, u, F)`` around the file's closed pose."""
        chain = self.chain
        rng = np.random.default_rng(seed)
        x0 = chain.reference_coordinates()
        root = 6 if chain.floating_base is not None else 0
        slide = np.array([lin and i >= root for i, lin in enumerate(chain.linear_coordinates)])
        width = np.where(slide, 0.25 * STEP * chain.length_scale, STEP)
        xs = np.array([chain.integrate(x0, rng.uniform(-width, width), 1.0) for _ in range(n)])
        return xs, rng.uniform(-1.0, 1.0, (n, chain.nv)), rng.uniform(-1.0, 1.0, (n, chain.nv))

    def forces(self, F) -> np.ndarray:
        """Joint forces on the file's tree of the independent forces ``F``."""
        tau = np.zeros(self.file.model.nv)
        tau[self.map.independent] = F
        return tau


@pytest.fixture(scope="module", params=CASES, ids=[f"{fmt}-{name}" for fmt, name in CASES])
def case(request, tmp_path_factory) -> Case:
    fmt, name = request.param
    folder = tmp_path_factory.mktemp(f"{fmt}_{name}".replace("+", "p"))
    path = loaded_weld_copy(fmt, folder) if name == LOADED_WELD else file_of(fmt, name)
    chain = ppm_pin.load(path, **load_options(fmt, name))
    file = read_here(fmt, name, path, folder)
    return Case(fmt, name, chain, file, StateMap(chain, file))


MEASURED: dict[str, float] = {}
"""Largest error seen per check and format in this session (for the report)."""


def record(what: str, value: float) -> None:
    MEASURED[what] = max(MEASURED.get(what, 0.0), float(value))


def constrained_accelerations(file: FileModel, q, v, tau) -> np.ndarray:
    """``pin.constraintDynamics`` of the file's closures; with mimic couplings, the KKT system of
    Pinocchio's mass matrix, bias, constraint Jacobian and drift (``J a = -gamma`` read from
    ``constraintDynamics``) with the rows ``e_joint - ratio e_reference`` appended (as
    tests/test_sdformat.py does for gearboxes)."""
    model = file.model
    data = model.createData()
    cms = file.constraint_models()
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    pin.initConstraintDynamics(model, data, cms, cds)
    a = pin.constraintDynamics(model, data, q, v, tau, cms, cds, pin.ProximalSettings(*PROXIMAL))
    if not file.couplings:
        return np.array(a)
    J = pin.getConstraintsJacobian(model, data, cms, cds)
    gamma = -J @ a
    rows = []
    for joint, reference, ratio, _offset in file.couplings:
        row = np.zeros(model.nv)
        row[file.idx_v(joint)] += 1.0
        row[file.idx_v(reference)] -= ratio
        rows.append(row)
    A = np.vstack([J, *rows])
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, q, v)
    m = A.shape[0]
    kkt = np.block([[M, A.T], [A, np.zeros((m, m))]])
    rhs = np.concatenate([tau - h, -gamma, np.zeros(len(rows))])
    return np.linalg.lstsq(kkt, rhs, rcond=None)[0][: model.nv]


def rel_error(got, want, scale: float = 0.0) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return float(np.max(np.abs(got - want)) / max(float(np.max(np.abs(want))), scale, 1e-300))


# ------------------------------------------------------------------------ closure and dynamics
def test_the_loaded_states_close_the_files_closures(case):
    """The package's assembly of seeded states closes the closures read here (every point, hinge point,
    weld and mimic row), its velocities have no closing rate (Pinocchio's constraint Jacobian), and a
    perturbed configuration does open them."""
    file, rng = case.file, np.random.default_rng(SEED)
    xs, us, _ = case.states(N_STATES, SEED)
    model, data = file.model, file.model.createData()
    cms = file.constraint_models()
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    for x, u in zip(xs, us):
        q_pkg, v_pkg = case.chain.full_state(x, u)
        q, v = case.map.q(q_pkg), case.map.v(v_pkg)
        gap = float(np.max(file.residuals(q)))
        record(f"closure residual ({case.fmt})", gap)
        assert gap < CLOSED_ATOL, (case.fmt, case.name, file.residuals(q))
        pin.initConstraintDynamics(model, data, cms, cds)  # constraintDynamics fills the Jacobian's datas
        pin.constraintDynamics(
            model, data, q, v, np.zeros(model.nv), cms, cds, pin.ProximalSettings(*PROXIMAL)
        )
        J = pin.getConstraintsJacobian(model, data, cms, cds)
        rate = float(np.max(np.abs(J @ v))) / max(float(np.max(np.abs(J))) * float(np.max(np.abs(v))), 1e-300)
        record(f"closure rate ({case.fmt})", rate)
        assert rate < CLOSED_ATOL
        opened = pin.integrate(model, q, rng.uniform(-0.05, 0.05, model.nv))
        assert np.max(file.residuals(opened)) > OPENED_MIN


def test_forward_dynamics_equal_constraint_dynamics_of_the_file(case):
    """The package's full accelerations equal ``pin.constraintDynamics`` of the file's own closures on
    Pinocchio's own tree, at closed states with velocities and forces."""
    xs, us, Fs = case.states(N_STATES, SEED + 1)
    for x, u, F in zip(xs, us, Fs):
        q, v = (f(a) for f, a in zip((case.map.q, case.map.v), case.chain.full_state(x, u)))
        want = constrained_accelerations(case.file, q, v, case.forces(F))
        sol = case.chain.solve_constrained(x, u, F)
        err = rel_error(case.map.v(sol.a_tree), want)
        record(f"forward vs constraintDynamics ({case.fmt})", err)
        assert err < FORWARD_RTOL, (case.fmt, case.name, err)
        np.testing.assert_array_equal(sol.a, case.chain.forward_dynamics(x, u, F))


# ------------------------------------------------------------------------ MJCF: Pinocchio's reader, MuJoCo
MJCF_CASES = [c for c in CASES if c[0] == "mjcf" and c[1] != LOADED_WELD]
URDF_PLUS_CASES = [c for c in CASES if c[0] == "urdf+" and c[1] != LOADED_WELD]


def mjcf_case(name: str, folder: Path) -> Case:
    chain = ppm_pin.load(file_of("mjcf", name))
    file = read_mjcf_here(file_of("mjcf", name), folder)
    return Case("mjcf", name, chain, file, StateMap(chain, file))


@pytest.mark.parametrize(
    "name",
    [name for _, name in MJCF_CASES if "<connect" in file_of("mjcf", name).read_text(encoding="utf-8")],
)
def test_mjcf_connects_read_here_equal_pinocchios_reader(name, tmp_path):
    """Pinocchio's own MJCF constraint reader (``buildModelAndConstraintsFromMJCF``, on the single-root
    copy) gives every ``connect`` the joints and anchor placements parsed here. Welds are left out: on
    fourbar_weld it puts the world site ``ground_b`` (pos 0.22 0 0) at the world origin."""
    mine = read_mjcf_here(file_of("mjcf", name), tmp_path)
    _, points, _ = pin.buildModelAndConstraintsFromMJCF(str(tmp_path / file_of("mjcf", name).name))
    connects = [c for c in mine.constraints if c[1] == pin.ContactType.CONTACT_3D]
    assert len(points) == len(connects) > 0
    for theirs, (label, _kind, j1, p1, j2, p2) in zip(points, connects):
        assert (theirs.joint1_id, theirs.joint2_id) == (j1, j2), label
        for a, b in ((theirs.joint1_placement, p1), (theirs.joint2_placement, p2)):
            np.testing.assert_allclose(a.homogeneous, b.homogeneous, atol=PLACEMENT_ATOL, err_msg=label)


def stiff_copy(path: Path, folder: Path) -> Path:
    """The MJCF file with every equality as stiff as MuJoCo allows: ``solimp`` 0.9999 (its cap) and the
    ``solref`` time constant at two time steps (its floor without ``refsafe`` off)."""
    tree = etree.parse(str(path))
    option = tree.getroot().find("option")
    dt = float(option.get("timestep", "0.002")) if option is not None else 0.002
    for eq in tree.getroot().find("equality"):
        eq.set("solref", f"{2.0 * dt!r} 1")
        eq.set("solimp", "0.9999 0.9999 0.001 0.5 2")
    out = folder / f"stiff_{path.name}"
    tree.write(str(out))
    return out


def _equality_rows(rigid: MujocoRigid, qpos: np.ndarray) -> np.ndarray:
    mujoco, m, d = rigid.mj, rigid.m, rigid.d
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return d.efc_J[: d.nefc * m.nv].reshape(-1, m.nv)[rows].copy()


def mujoco_soft_forward(rigid: MujocoRigid, q, v, tau, h: float = 1e-6):
    """MuJoCo's ``mj_forward`` accelerations at the package's state (on the package's coordinates) and
    the acceleration error its soft constraints explain: with ``r = J qacc + Jdot v`` the equality rows'
    acceleration violation (``J`` MuJoCo's ``efc_J`` rows, ``Jdot v`` by central differences along the
    motion), the rigid solution differs from ``qacc`` by ``P r``, ``P = M^-1 J^T (J M^-1 J^T)^+`` (both
    solve ``M a = f + J^T lambda``); the bound returned is ``|P|_2 |r|_2`` (the 2-norm is kept by the
    free joint's change of frame)."""
    mujoco, m, d = rigid.mj, rigid.m, rigid.d
    rigid.set_state(q, v)
    qpos, qvel = d.qpos.copy(), d.qvel.copy()
    shifted = []
    for sign in (1.0, -1.0):
        moved = qpos.copy()
        mujoco.mj_integratePos(m, moved, qvel, sign * h)
        shifted.append(_equality_rows(rigid, moved))
    J = _equality_rows(rigid, qpos)
    d.qvel[:] = qvel
    d.ctrl[:] = 0.0
    d.qfrc_applied[:] = rigid.to_mujoco_force(q, tau)
    mujoco.mj_forward(m, d)
    qacc = d.qacc.copy()
    violation = J @ qacc + (shifted[0] - shifted[1]) @ qvel / (2.0 * h)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    Minv_Jt = np.linalg.solve(M, J.T)
    P = Minv_Jt @ np.linalg.pinv(J @ Minv_Jt)
    d.qfrc_applied[:] = 0.0
    return rigid.to_pinocchio_acceleration(q, v, qacc), np.linalg.norm(P, 2) * np.linalg.norm(violation)


SOFT_SLACK = 1e-8
"""Added to MuJoCo's explained error, relative to the accelerations: the central differences of Jdot v
(step 1e-6: ~1e-10 relative)."""
STIFF_RTOL = 1e-2
"""MuJoCo at its stiffest vs the package, relative to the largest acceleration (measured <= 2.0e-3 here,
3.6e-3 over other seeds; 2.0 at MuJoCo's defaults)."""
STIFFENING = 100.0
"""How much closer MuJoCo comes at its stiffest than at its defaults (measured >= 920)."""


@pytest.mark.parametrize("name", [name for _, name in MJCF_CASES])
def test_mujoco_forward_agrees_within_its_constraint_error(name, tmp_path):
    """``mj_forward`` on the file (default soft equalities) and on a stiff copy: the difference to the
    package's accelerations is within the error MuJoCo's measured constraint violation explains; at its
    stiffest MuJoCo is within STIFF_RTOL and STIFFENING times closer than at its defaults."""
    mujoco = pytest.importorskip("mujoco")
    assert tuple(int(p) for p in mujoco.__version__.split(".")[:2]) >= (3, 7)  # Jdot v in connect (NOTES)
    case = mjcf_case(name, tmp_path)
    chain = case.chain
    xs, us, Fs = case.states(N_STATES, SEED + 2)
    diffs = {}
    for label, path in (
        ("default", file_of("mjcf", name)),
        ("stiff", stiff_copy(file_of("mjcf", name), tmp_path)),
    ):
        rigid = MujocoRigid(path, chain.model)
        for i, (x, u, F) in enumerate(zip(xs, us, Fs)):
            q, v = chain.full_state(x, u)
            tau = np.zeros(chain.model.nv)
            tau[chain.independent_velocity_indices] = F
            ddq = chain.solve_constrained(x, u, F).a_tree
            soft, explained = mujoco_soft_forward(rigid, q, v, tau)
            scale = float(np.max(np.abs(ddq)))
            diff = float(np.linalg.norm(soft - ddq))
            record(f"MuJoCo {label} vs package (relative)", diff / scale)
            record(f"MuJoCo {label}: difference / explained", diff / explained)
            assert diff <= explained * (1.0 + 1e-6) + SOFT_SLACK * scale, (label, i, diff, explained)
            diffs[label, i] = diff
    for i in range(N_STATES):
        record("MuJoCo stiff / default difference", diffs["stiff", i] / diffs["default", i])
        assert diffs["stiff", i] * STIFFENING < diffs["default", i]
        assert diffs["stiff", i] < STIFF_RTOL * float(
            np.max(np.abs(chain.solve_constrained(xs[i], us[i], Fs[i]).a_tree))
        )


# ------------------------------------------------------------------------ URDF+: round trip, energy
def urdf_plus_case(name: str, path: Path | None = None) -> Case:
    path = file_of("urdf+", name) if path is None else path
    chain = ppm_pin.load(path, **load_options("urdf+", name))
    file = read_urdf_plus_here(path, floating("urdf+", name))
    return Case("urdf+", name, chain, file, StateMap(chain, file))


@pytest.mark.parametrize("name", [name for _, name in URDF_PLUS_CASES])
def test_urdf_plus_round_trip_through_pinocchio(name):
    """Forward by Pinocchio (``constraintDynamics`` of the file's loops), inverse by the package: the
    independent forces come back; and the package's own forward then inverse."""
    case = urdf_plus_case(name)
    chain = case.chain
    xs, us, Fs = case.states(N_STATES, SEED + 3)
    for x, u, F in zip(xs, us, Fs):
        q, v = (f(a) for f, a in zip((case.map.q, case.map.v), chain.full_state(x, u)))
        a = constrained_accelerations(case.file, q, v, case.forces(F))
        _, C = chain.dynamics(x, u)
        scale = max(float(np.max(np.abs(F))), float(np.max(np.abs(C))))
        back = chain.inverse_dynamics(x, u, a[case.map.independent])
        err = rel_error(back, F, scale)
        record("URDF+ round trip via Pinocchio", err)
        assert err < ROUND_TRIP_RTOL
        err = rel_error(chain.inverse_dynamics(x, u, chain.forward_dynamics(x, u, F)), F, scale)
        record("URDF+ round trip (package)", err)
        assert err < ROUND_TRIP_RTOL


DURATION = 1.0
"""Simulated time [s]."""
DT = 1e-3
"""The coarse RK4 step [s]; the fine run takes half of it. With 2e-3 the geared four-bar's motor (4 times
the crank's speed) is not yet in RK4's asymptotic range (balance 0.4 of the energy exchanged)."""
INITIAL_SPEED = 0.5
"""Largest initial independent speed of the energy runs [rad/s]."""
SLIDE_SPEED = 0.02
"""Largest initial speed of a slide over the length scale [1/s]: the tripod's held pose is unstable
(from 0.016 m/s it tips into a singular pose of its hinge-built ball joint after 0.87 s), from 5 mm/s
it stays clear for the second."""
DAMPING = 0.02
"""Viscous damping added to every movable joint of the damped copies [N m s/rad, N s/m]."""
ROUND_OFF = 1e-12
"""Energy error floor relative to the energies' size (kinetic plus the largest |potential|): about
1e-15 per step over 2000 steps."""


def simulate(chain, x0, u0, F, dt: float, n: int):
    """``n + 1`` states ``(x, u)`` of RK4 steps of the package's forward dynamics under the held force
    ``F``: ``chain.rk4_held``, or with a free-flyer root the same stages stepped on its Lie group
    (``chain.integrate`` from the step's start: second order on SE(3), measured ratio 4.0 per halving)."""
    if chain.floating_base is None:
        xs, us = chain.rk4_held(x0, u0, F, dt, n)
        return np.vstack([x0, xs]), np.vstack([u0, us])
    xs, us = [x0], [u0]
    x, u = x0, u0
    for _ in range(n):
        k1 = chain.forward_dynamics(x, u, F)
        u2 = u + 0.5 * dt * k1
        k2 = chain.forward_dynamics(chain.integrate(x, u, 0.5 * dt), u2, F)
        u3 = u + 0.5 * dt * k2
        k3 = chain.forward_dynamics(chain.integrate(x, u2, 0.5 * dt), u3, F)
        u4 = u + dt * k3
        k4 = chain.forward_dynamics(chain.integrate(x, u3, dt), u4, F)
        x = chain.integrate(x, (u + 2.0 * u2 + 2.0 * u3 + u4) / 6.0, dt)
        u = u + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us)


def energy_balance(case: Case, damping: dict[str, float], dt: float, seed: int):
    """``(E(T) - E(0) + W_d - W_F, scale, size, W_d)`` of one simulated second from the file's closed pose.

    ``E`` is the energy on the file's tree (``computeKineticEnergy`` + ``computePotentialEnergy``);
    ``W_d`` the dampers' work (``sum d v^2`` by composite Simpson over the steps, 4th order as RK4);
    ``W_F = F (x(T) - x(0))`` the exact work of the held force ``F``: on a fixed base the static force that
    holds the pose against gravity (else the leg rig folds into its singular knee and the tripod's legs
    pull apart within the second), none on the free-floating leg. ``scale`` is the energy exchanged
    (largest kinetic energy plus the range of the potential), ``size`` the energies' magnitude."""
    chain, file = case.chain, case.file
    n = int(round(DURATION / dt))
    rng = np.random.default_rng(seed)
    x0 = chain.reference_coordinates()
    root = 6 if chain.floating_base is not None else 0
    slide = np.array([lin and i >= root for i, lin in enumerate(chain.linear_coordinates)])
    u0 = rng.uniform(-1.0, 1.0, chain.nv) * np.where(slide, SLIDE_SPEED * chain.length_scale, INITIAL_SPEED)
    zero = np.zeros(chain.nv)
    F = zero if chain.floating_base is not None else chain.inverse_dynamics(x0, zero, zero)
    xs, us = simulate(chain, x0, u0, F, dt, n)
    states = [chain.full_state(x, u) for x, u in zip(xs, us)]
    q = case.map.q(np.array([s[0] for s in states]))
    v = case.map.v(np.array([s[1] for s in states]))
    data = file.model.createData()
    kinetic = np.array([pin.computeKineticEnergy(file.model, data, a, b) for a, b in zip(q, v)])
    potential = np.array([pin.computePotentialEnergy(file.model, data, a) for a in q])
    power = np.zeros(n + 1)
    for joint, d in damping.items():
        power += d * v[:, file.idx_v(joint)] ** 2
    weights = np.ones(n + 1)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    work_damping = dt / 3.0 * float(weights @ power)
    work_force = 0.0 if chain.floating_base is not None else float(F @ (xs[-1] - xs[0]))
    energy = kinetic + potential
    scale = float(kinetic.max() + potential.max() - potential.min())
    size = float(kinetic.max() + np.abs(potential).max())
    return float(energy[-1] - energy[0] + work_damping - work_force), scale, size, work_damping


def check_balance(case: Case, damping: dict[str, float], what: str) -> float:
    """The fine run's balance is within the integrator's error, measured by Richardson's estimate from
    the coarse run, ``|b_coarse - b_fine| / (2^p - 1)`` (p = 4 for RK4 and Simpson, 2 on the free
    flyer's Lie group; taken twice), or at round-off. Returns the dampers' work over that bound.
    Measured: |balance| <= 5.4e-8 of the energy exchanged undamped, 1.3e-6 damped (the ball rod, which
    exchanges 6.6e-5 J), at most 1.04 times the estimate."""
    coarse, scale, size, _ = energy_balance(case, damping, DT, SEED + 4)
    fine, _, _, work = energy_balance(case, damping, DT / 2.0, SEED + 4)
    order = 2 if case.chain.floating_base is not None else 4
    estimate = abs(coarse - fine) / (2**order - 1)
    floor = ROUND_OFF * size
    record(f"{what}: |balance| / exchanged", abs(fine) / scale)
    record(f"{what}: |balance| / integrator estimate", abs(fine) / max(estimate, floor))
    bound = max(2.0 * estimate, floor)
    assert abs(fine) <= bound, (fine, coarse, estimate, floor, scale)
    return work / bound


@pytest.mark.parametrize("name", [name for _, name in URDF_PLUS_CASES])
def test_urdf_plus_energy_is_conserved_over_a_second(name):
    """No input, no damping: the energy computed on Pinocchio's tree of the file stays constant to the
    integrator's measured error over one second."""
    check_balance(urdf_plus_case(name), {}, "energy")


DISSIPATED_MIN = 10.0
"""Smallest damper work over the balance's bound: leaving the work out must break the balance."""


def damped_copy(name: str, folder: Path) -> tuple[Path, dict[str, float]]:
    """The URDF+ file with ``<dynamics damping>`` on every movable joint, and the dampers."""
    tree = etree.parse(str(file_of("urdf+", name)))
    damping = {}
    for joint in tree.getroot().findall("joint"):
        if joint.get("type") != "fixed":
            assert joint.find("dynamics") is None
            etree.SubElement(joint, "dynamics", damping=repr(DAMPING))
            damping[joint.get("name")] = DAMPING
    out = folder / file_of("urdf+", name).name
    tree.write(str(out))
    return out, damping


@pytest.mark.parametrize("name", [name for _, name in URDF_PLUS_CASES])
def test_urdf_plus_damped_energy_balances_the_dissipated_power(name, tmp_path):
    """Joint dampers on every joint: the energy lost over one second equals the dampers' work
    ``int sum d v^2 dt`` to the integrator's measured error, and that work is not negligible."""
    path, damping = damped_copy(name, tmp_path)
    case = urdf_plus_case(name, path)
    assert {k: jd.damping for k, jd in case.chain.joint_dynamics.items()} == damping
    assert check_balance(case, damping, "damped energy") > DISSIPATED_MIN
