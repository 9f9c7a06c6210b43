"""The manipulator in MuJoCo: an MJCF generated from Parameters, behind the common interface.

MuJoCo is an optional peer (``pip install 'ppm_pin[mujoco]'``, 3.7.0 or newer),
used to compare against an independent, widely used simulator. The MJCF mirrors
the URDF of :mod:`ppm_pin.description` body for body::

    world ──slider1 (slide X)──> slider_1 ──hinge2 (hinge Z)──> link2
          ──slider3 (slide X)──> slider_3 ──hinge4 (hinge Z)──> link4
          ──platform_x, platform_y (slide X, slide Y)──> platform (mp, translation only)

with the same masses, COM offsets ``r2``, ``r4`` and inertias (``I_zz`` = I2, I4;
the slender-bar ``I_xx``, ``I_yy`` of the URDF), gravity along -Z, and the two
loop closures as ``connect`` equality constraints between a site at each link
tip (``x = l`` in the link frame) and the platform origin, the apex P. Joint
references (``ref``) put ``qpos0`` at the assembled middle of the actuator box,
so the model is assembled in its reference configuration. Two ``motor`` actuators (gear 1) drive
``slider1`` and ``slider3`` (``ctrl`` = ``[F1, F3]`` [N]); :class:`MujocoModel` applies the forces
through ``qfrc_applied`` and leaves ``ctrl`` at zero.

**MuJoCo's constraints are soft.** The constraint force solves a regularised
problem (impedance ``solimp``, reference dynamics ``solref``), so the
accelerations differ from the exact closed chain by an amount set by
``solimp``'s ``dmax`` (at most :data:`_MAX_IMPEDANCE`): about ``(1 - d)/d``
relative. :data:`DEFAULT_SOLIMP` / :data:`DEFAULT_SOLREF` are MuJoCo's own
defaults; :data:`STIFFEST_SOLIMP` / :data:`STIFFEST_SOLREF` the stiffest it
accepts. With equality constraints only, the constraint problem is
unconstrained and quadratic, so ``qdd`` is affine in ``F``: the reduced
``M`` and ``C`` of :meth:`MujocoModel.mass_matrix` and
:meth:`MujocoModel.bias` are those of the soft model, read from three
forward-dynamics calls.

MuJoCo before 3.7.0 leaves the ``Jdot v`` term of ``connect`` constraints out
(wrong accelerations at speed), hence the version floor.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..._arrays import as_state_array, broadcast_states
from ...errors import OptionalDependencyError
from ..kinematics import check_actuator_range
from ..parameters import Parameters
from ..urdf import JOINT_NAMES  # the MJCF's joints carry the URDF's names

__all__ = [
    "MujocoModel",
    "mjcf_string",
    "write_mjcf",
    "import_mujoco",
    "DEFAULT_SOLREF",
    "DEFAULT_SOLIMP",
    "STIFFEST_SOLREF",
    "STIFFEST_SOLIMP",
    "JOINT_NAMES",
]

_MIN_MUJOCO_VERSION = (3, 7, 0)
"""Oldest MuJoCo whose ``connect`` constraints include the ``Jdot v`` term."""

_MAX_IMPEDANCE = 0.9999
"""MuJoCo's cap on the constraint impedance (``mjMAXIMP``)."""

DEFAULT_SOLREF = (0.02, 1.0)
"""MuJoCo's default ``solref``: time constant [s], damping ratio [-]."""
DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
"""MuJoCo's default ``solimp``: d0, dwidth, width [m], midpoint, power."""
STIFFEST_TIMESTEP = 1e-4
"""Time step [s] of the MJCF option (0.1 ms); the stiffest ``solref`` is twice it (MuJoCo's floor)."""
STIFFEST_SOLREF = (2.0 * STIFFEST_TIMESTEP, 1.0)
"""The stiffest reference dynamics MuJoCo accepts with :data:`STIFFEST_TIMESTEP` (time constant 2 dt)."""
STIFFEST_SOLIMP = (_MAX_IMPEDANCE, _MAX_IMPEDANCE, 0.001, 0.5, 2.0)
"""Impedance at MuJoCo's cap everywhere: the least regularised (stiffest) constraint."""


_PIP_HINT = "pip install 'ppm_pin[mujoco]'"


def import_mujoco():
    """Import and return the ``mujoco`` module, or raise :class:`OptionalDependencyError`.

    Raises when MuJoCo is missing or older than :data:`_MIN_MUJOCO_VERSION`.
    """
    try:
        import mujoco
    except ImportError as exc:
        raise OptionalDependencyError(
            f"the MuJoCo model needs the optional package mujoco >= 3.7.0: {_PIP_HINT}"
        ) from exc
    version = tuple(int(x) for x in mujoco.__version__.split(".")[:3] if x.isdigit())
    if version < _MIN_MUJOCO_VERSION:
        raise OptionalDependencyError(
            f"mujoco {mujoco.__version__} is too old: versions before 3.7.0 leave the Jdot v term of "
            f"connect constraints out; {_PIP_HINT}"
        )
    return mujoco


def _vec(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _box_inertia(mass: float, size) -> tuple[float, float, float]:
    a, b, c = size
    return (mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12)


def _reference_pose(p: Parameters) -> dict[str, float]:
    """Assembled joint positions at the middle of the actuator box (MJCF ``ref`` values)."""
    d1 = 0.5 * (p.d1_min + p.d1_max)
    d3 = 0.5 * (p.d3_min + p.d3_max)
    theta = math.acos(0.5 * (d3 - d1) / p.l)
    return {
        "slider1": d1,
        "hinge2": theta,
        "slider3": d3,
        "hinge4": math.pi - theta,
        "platform_x": 0.5 * (d1 + d3),
        "platform_y": p.l * math.sin(theta),
    }


def mjcf_string(
    params: Parameters | None = None,
    solref: tuple[float, ...] = DEFAULT_SOLREF,
    solimp: tuple[float, ...] = DEFAULT_SOLIMP,
    timestep: float = STIFFEST_TIMESTEP,
) -> str:
    """The MJCF text of the manipulator for ``params`` (default Table I).

    Args:
        params: Physical parameters.
        solref: ``solref`` of both ``connect`` constraints (time constant [s], damping ratio).
        solimp: ``solimp`` of both ``connect`` constraints (5 numbers).
        timestep: ``<option timestep>`` [s] (only ``mj_step`` and MuJoCo's ``solref`` floor use it).

    Sliders carry the box inertias of the URDF's sliders, links the slender-bar
    inertia ``diag(0.05 I, I, I)`` at ``(r, 0, 0)``; the platform only translates, so
    its rotational inertia never enters. Geoms are visual only (no contacts).
    """
    p = Parameters.paper() if params is None else params
    ref = _reference_pose(p)
    slider_size = (0.020, 0.012, 0.010)
    platform_size = (0.020, 0.020, 0.004)

    def link(name, hinge, mass, r, izz):
        theta = ref[hinge]
        quat = (math.cos(0.5 * theta), 0.0, 0.0, math.sin(0.5 * theta))
        return f"""
        <body name="{name}" quat="{_vec(quat)}">
          <joint name="{hinge}" type="hinge" axis="0 0 1" ref="{theta!r}"/>
          <inertial pos="{_vec((r, 0, 0))}" mass="{mass!r}" diaginertia="{_vec((0.05 * izz, izz, izz))}"/>
          <geom type="capsule" fromto="0 0 0 {p.l!r} 0 0" size="0.003" rgba="0.95 0.55 0.1 1"/>
          <site name="{name}_tip" pos="{_vec((p.l, 0, 0))}"/>
        </body>"""

    def slider(name, joint, mass, child):
        return f"""
      <body name="{name}" pos="{_vec((ref[joint], 0, 0))}">
        <joint name="{joint}" type="slide" axis="1 0 0" ref="{ref[joint]!r}"/>
        <inertial pos="0 0 0" mass="{mass!r}" diaginertia="{_vec(_box_inertia(mass, slider_size))}"/>
        <geom type="box" size="{_vec(np.array(slider_size) / 2)}" rgba="0.1 0.35 0.85 1"/>{child}
      </body>"""

    eq = f'solref="{_vec(solref)}" solimp="{_vec(solimp)}"'
    return f"""<mujoco model="ppm">
  <!-- Generated by ppm_pin.paper.models.mujoco_model.mjcf_string from Parameters; do not edit by hand. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep!r}" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" density="0"/>
  </default>
  <worldbody>{slider("slider_1", "slider1", p.m1, link("link2", "hinge2", p.m2, p.r2, p.I2))}{
        slider("slider_3", "slider3", p.m3, link("link4", "hinge4", p.m4, p.r4, p.I4))
    }
      <body name="platform" pos="{_vec((ref["platform_x"], ref["platform_y"], 0))}">
        <joint name="platform_x" type="slide" axis="1 0 0" ref="{ref["platform_x"]!r}"/>
        <joint name="platform_y" type="slide" axis="0 1 0" ref="{ref["platform_y"]!r}"/>
        <inertial pos="0 0 0" mass="{p.mp!r}" diaginertia="{_vec(_box_inertia(p.mp, platform_size))}"/>
        <geom type="box" size="{_vec(np.array(platform_size) / 2)}" rgba="0.15 0.7 0.3 1"/>
        <site name="apex" pos="0 0 0"/>
      </body>
  </worldbody>
  <equality>
    <connect name="link2_tip_platform" site1="link2_tip" site2="apex" {eq}/>
    <connect name="link4_tip_platform" site1="link4_tip" site2="apex" {eq}/>
  </equality>
  <actuator>
    <motor name="slider1_motor" joint="slider1" gear="1"/>
    <motor name="slider3_motor" joint="slider3" gear="1"/>
  </actuator>
</mujoco>
"""


def write_mjcf(path, params: Parameters | None = None, *, overwrite: bool = False, **options) -> Path:
    """Write :func:`mjcf_string` (``options``: ``solref``, ``solimp``, ``timestep``) to ``path``; return it.

    Needs no MuJoCo: the file is plain XML (load it with ``mujoco.MjModel.from_xml_path``). An
    existing file is refused (:class:`~ppm_pin.errors.OutputExistsError`) unless ``overwrite=True``.
    Any loaded mechanism (not only the paper's) is written by :func:`ppm_pin.save`.
    """
    from ..._files import write_text_file

    return write_text_file(path, mjcf_string(params, **options), overwrite=overwrite, example="ppm.xml")


class MujocoModel:
    """Forward dynamics of the manipulator in MuJoCo (``mj_forward``), common model interface.

    Args:
        params: Physical parameters (default :meth:`Parameters.paper`).
        solref: ``solref`` of the closures (default MuJoCo's).
        solimp: ``solimp`` of the closures (default MuJoCo's); use
            :meth:`stiffest` for the least regularised model.
        check_range: Raise :class:`~ppm_pin.errors.ActuatorRangeError` outside the actuator box.

    Raises:
        OptionalDependencyError: ``mujoco`` (3.7.0 or newer) is not installed.

    The full state is assembled in closed form from eq. (1)'s geometry
    (``theta2 = acos((d3 - d1)/2l)``, the apex at ``((d1 + d3)/2, l sin theta2)``)
    with its exact velocity, so MuJoCo starts every query on the constraint
    manifold; the forces ``F = [F1, F3]`` [N] go into ``qfrc_applied`` of the
    two slide joints (along +X).
    """

    name = "mujoco"
    coordinates = ("d1", "d3")
    nq = nv = nu = 2

    def __init__(
        self,
        params: Parameters | None = None,
        solref: tuple[float, float] = DEFAULT_SOLREF,
        solimp: tuple[float, ...] = DEFAULT_SOLIMP,
        check_range: bool = True,
    ) -> None:
        self._mj = import_mujoco()
        self.params = Parameters.paper() if params is None else params
        self.check_range = check_range
        self.solref = tuple(float(x) for x in solref)
        self.solimp = tuple(float(x) for x in solimp)
        self.xml = mjcf_string(self.params, self.solref, self.solimp)
        self.model = self._mj.MjModel.from_xml_string(self.xml)
        self.data = self._mj.MjData(self.model)
        jid = {n: self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES}
        self._qadr = np.array([self.model.jnt_qposadr[jid[n]] for n in JOINT_NAMES])
        self._vadr = np.array([self.model.jnt_dofadr[jid[n]] for n in JOINT_NAMES])
        self._act = self._vadr[[0, 2]]  # slider1, slider3

    @classmethod
    def stiffest(cls, params: Parameters | None = None, check_range: bool = True) -> "MujocoModel":
        """The model with :data:`STIFFEST_SOLREF` and :data:`STIFFEST_SOLIMP` (least soft closures)."""
        return cls(params, STIFFEST_SOLREF, STIFFEST_SOLIMP, check_range)

    @property
    def version(self) -> str:
        """The MuJoCo version in use."""
        return self._mj.__version__

    # ------------------------------------------------------------ state
    def full_state(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """Assembled ``(qpos, qvel)`` in :data:`JOINT_NAMES` order for one state (closed form).

        .. math:: \\theta = \\arccos\\frac{d_3 - d_1}{2l},\\quad
                  \\dot\\theta = -\\frac{\\dot d_3 - \\dot d_1}{2 l \\sin\\theta},\\quad
                  P = \\left(\\tfrac{d_1 + d_3}{2},\\ l\\sin\\theta\\right)
        """
        d1, d3 = float(q[0]), float(q[1])
        v1, v3 = float(qd[0]), float(qd[1])
        l = self.params.l
        theta = math.acos(0.5 * (d3 - d1) / l)
        s, c = math.sin(theta), math.cos(theta)
        thetadot = -(v3 - v1) / (2.0 * l * s)
        qpos = np.array([d1, theta, d3, math.pi - theta, 0.5 * (d1 + d3), l * s])
        qvel = np.array([v1, thetadot, v3, -thetadot, 0.5 * (v1 + v3), l * c * thetadot])
        return qpos, qvel

    def set_state(self, q, qd, F) -> None:
        """Write one state and the actuator forces into ``self.data`` (no dynamics computed)."""
        qpos, qvel = self.full_state(q, qd)
        d = self.data
        d.qpos[self._qadr] = qpos
        d.qvel[self._vadr] = qvel
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._act] = F

    def _forward_one(self, q, qd, F) -> np.ndarray:
        self.set_state(q, qd, F)
        self._mj.mj_forward(self.model, self.data)
        return self.data.qacc[self._act].copy()

    # ------------------------------------------------------- interface
    def _batch(self, fn, arrays, names, out_shape):
        arrays = [as_state_array(a, n) for a, n in zip(arrays, names)]
        if self.check_range:
            check_actuator_range(arrays[0], self.params, name=names[0])
        if all(a.ndim == 1 for a in arrays):
            return np.asarray(fn(*arrays), dtype=float).reshape(out_shape)
        arrays = broadcast_states(*arrays, names=tuple(names))
        lead = arrays[0].shape[:-1]
        flat = [a.reshape(-1, 2) for a in arrays]
        out = np.empty((flat[0].shape[0],) + out_shape)
        for i in range(out.shape[0]):
            out[i] = fn(*(f[i] for f in flat))
        return out.reshape(lead + out_shape)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """``a`` [m/s^2] of the sliders from ``mj_forward`` (soft closures), shape ``(..., 2)``."""
        return self._batch(self._forward_one, (q, v, tau), ("q", "v", "tau"), (2,))

    def _affine_one(self, q, v):
        """``(M, C)`` of the soft model at one state: ``a = M^{-1} (tau - C)`` is affine in tau."""
        a0 = self._forward_one(q, v, np.zeros(2))
        Minv = np.column_stack([self._forward_one(q, v, e) - a0 for e in np.eye(2)])
        M = np.linalg.inv(Minv)
        return M, -M @ a0

    def mass_matrix(self, q) -> np.ndarray:
        """Reduced ``M(q)`` [kg] of the soft-constrained MuJoCo model, shape ``(..., 2, 2)``."""
        q = as_state_array(q, "q")
        return self._batch(lambda qi: self._affine_one(qi, np.zeros(2))[0], (q,), ("q",), (2, 2))

    def bias(self, q, v) -> np.ndarray:
        """Reduced ``C(q, v)`` [N] of the soft-constrained MuJoCo model, shape ``(..., 2)``."""
        return self._batch(lambda qi, vi: self._affine_one(qi, vi)[1], (q, v), ("q", "v"), (2,))

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """``(M, C)`` [kg], [N] of the soft-constrained MuJoCo model in one pass per state.

        The same numbers as :meth:`mass_matrix` and :meth:`bias` (``M`` does not depend
        on ``v``: ``a`` is affine in ``tau`` with slope ``M^{-1}`` at any velocity).
        """
        q = as_state_array(q, "q")
        M = self._batch(lambda qi: self._affine_one(qi, np.zeros(2))[0], (q,), ("q",), (2, 2))
        return M, self.bias(q, v)

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """``tau = M a + C`` [N] of the soft-constrained MuJoCo model, shape ``(..., 2)``."""

        def one(qi, vi, ai):
            M, C = self._affine_one(qi, vi)
            return M @ ai + C

        return self._batch(one, (q, v, a), ("q", "v", "a"), (2,))

    def closure_gap(self) -> float:
        """Largest ``connect`` residual [m] at the state in ``self.data`` (after a forward call)."""
        return float(np.max(np.abs(self.data.efc_pos))) if self.data.nefc else 0.0

    def __repr__(self) -> str:
        return f"MujocoModel(solref={self.solref}, solimp={self.solimp})"
