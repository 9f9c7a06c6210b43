"""Closed forms of mechanisms written for the tests, and their URDF+ files: users' models of ``validate --reference``.

Self-contained (numpy only), so ``ppm-pin validate --model tests/chain_closed_forms.py:NAME`` imports it
as a user's file. Each mechanism is planar in the x-z plane, every joint about +y (a rotation by
``theta`` about +y takes +x to ``u(theta) = (cos theta, 0, -sin theta)``), gravity 9.81 m/s^2 along
-z, bars of length ``L`` with their centre of mass at ``L/2`` on the bar's x axis.

The route is independent of Pinocchio's tree + numerical closure, written by hand: the loop is
closed in closed form (the dyad's circle intersection); a bar's angle and origin, their Jacobians
with respect to the coordinates ``t`` and their velocity-product accelerations (the accelerations at
``tdd = 0``) follow from the serial chain and from the dyad's velocity and acceleration equations
(a 2x2 solve); the dynamics from Jourdain's principle / the Lagrangian, ``M = sum m J^T J + I_y Jw^T Jw``,
``C = sum m J^T a0 + I_y Jw^T alpha0 + dV/dt`` (fixed base), and from the body-frame Kirchhoff
equations on a floating trunk.

- ``four_bar``: crank 0.10 (independent), coupler 0.26, rocker 0.19, ground 0.21; the coupler's
  and the rocker's tips closed by a URDF+ ``spherical`` loop (a point closure). 1 coordinate.
- ``six_bar``: one loop of five moving bars (l1 0.12 and l2 0.10 in series from the origin, l5
  0.14 from (0.22, 0, 0), then l3 0.16 from l2's tip and l4 0.15 from l5's tip, their tips closed
  by a URDF+ ``revolute`` loop about y). Independent: j1, j2 (l1 -> l2), j5. 3 coordinates.
- ``floating_four_bar``: the four-bar on a free-flying 2 kg trunk (URDF+ with a free-flyer root).
  7 velocity coordinates (the trunk's LOCAL linear and angular velocity, the crank rate), 8
  position coordinates (the trunk's position, its quaternion ``(x, y, z, w)``, the crank angle).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

G = 9.81  # [m/s^2], along -z


@dataclasses.dataclass(frozen=True)
class Bar:
    """A bar of the mechanism: its joint and where the joint sits."""

    name: str
    length: float  # [m]
    mass: float  # [kg]
    parent: str  # "base" (or the trunk) or another bar
    joint: str
    joint_at: float  # joint origin along the parent bar's x axis [m] (on the base: x of the pivot)

    @property
    def inertia(self) -> tuple[float, float, float]:
        """Principal moments about the centre of mass [kg m^2]: (along the bar, across, across)."""
        across = self.mass * self.length**2 / 12 + 5e-5 * self.mass
        return (1e-4 * self.mass, across, across)


def _u(theta):
    return np.stack([np.cos(theta), -np.sin(theta)], -1)


def _du(theta):
    return np.stack([-np.sin(theta), -np.cos(theta)], -1)


@dataclasses.dataclass(frozen=True)
class Pose:
    """A bar frame's origin ``O`` (N, 2) and angle ``th`` (N,), their Jacobians ``JO`` (N, 2, n) and
    ``Jth`` (N, n), and their velocity-product accelerations ``aO`` (N, 2), ``ath`` (N,) at the rates
    ``td`` (N, n)."""

    O: np.ndarray
    th: np.ndarray
    JO: np.ndarray
    Jth: np.ndarray
    aO: np.ndarray
    ath: np.ndarray
    td: np.ndarray

    def point(self, d: float) -> Pose:
        """The point ``d`` [m] along the bar's x axis (its angle's rows kept)."""
        w = np.einsum("ni,ni->n", self.Jth, self.td)
        return dataclasses.replace(
            self,
            O=self.O + d * _u(self.th),
            JO=self.JO + d * _du(self.th)[:, :, None] * self.Jth[:, None, :],
            aO=self.aO + d * (_du(self.th) * self.ath[:, None] - _u(self.th) * (w**2)[:, None]),
        )


def _serial(t, td, O, c):
    """A bar hinged at the fixed point ``O`` with angle ``c . t``."""
    n = t.shape[0]
    O = np.broadcast_to(np.asarray(O, float), (n, 2)).copy()
    J = np.broadcast_to(c, (n, c.size)).copy()
    return Pose(O, t @ c, np.zeros((n, 2, t.shape[1])), J, np.zeros((n, 2)), np.zeros(n), td)


def _hinged(at: Pose, t, c) -> Pose:
    """A bar hinged at the point ``at`` whose absolute angle is ``c . t``."""
    J = np.broadcast_to(c, at.Jth.shape).copy()
    return dataclasses.replace(at, th=t @ c, Jth=J, ath=np.zeros(len(t)))


def _dyad(P: Pose, E: Pose, l1: float, l2: float, sign: float) -> tuple[Pose, Pose]:
    """Bars of lengths ``l1`` from ``P`` and ``l2`` from ``E`` whose tips meet at ``J`` (``sign``: the side of
    P -> E, + at +90 degrees): positions by the circle intersection, then the loop's velocity and
    acceleration equations ``l1 u'(th1) w1 - l2 u'(th2) w2 = vE - vP`` and
    ``l1 u'(th1) a1 - l2 u'(th2) a2 = aE - aP + l1 u(th1) w1^2 - l2 u(th2) w2^2``."""
    td = P.td
    d = E.O - P.O
    dist = np.linalg.norm(d, axis=-1)
    e = d / dist[:, None]
    along = (l1**2 - l2**2 + dist**2) / (2 * dist)
    height = np.sqrt(l1**2 - along**2)
    n = np.stack([-e[:, 1], e[:, 0]], -1)
    J = P.O + along[:, None] * e + sign * height[:, None] * n
    th1 = np.arctan2(-(J - P.O)[:, 1], (J - P.O)[:, 0])
    th2 = np.arctan2(-(J - E.O)[:, 1], (J - E.O)[:, 0])
    A = np.stack([l1 * _du(th1), -l2 * _du(th2)], -1)  # (N, 2, 2)
    Jw = np.linalg.solve(A, E.JO - P.JO)  # (N, 2, n)
    w = np.einsum("nki,ni->nk", Jw, td)
    rhs = E.aO - P.aO + l1 * _u(th1) * (w[:, 0] ** 2)[:, None] - l2 * _u(th2) * (w[:, 1] ** 2)[:, None]
    aw = np.linalg.solve(A, rhs[:, :, None])[:, :, 0]
    one = Pose(P.O, th1, P.JO, Jw[:, 0], P.aO, aw[:, 0], td)
    two = Pose(E.O, th2, E.JO, Jw[:, 1], E.aO, aw[:, 1], td)
    return one, two


@dataclasses.dataclass(frozen=True)
class Planar:
    """A planar mechanism: its bars, its independent joints and the kinematics of their coordinates."""

    name: str
    bars: tuple[Bar, ...]
    independent: tuple[str, ...]  # joints whose relative angles are the coordinates t, in order
    closure: tuple  # (bar, x on it, bar, x on it, URDF+ loop type)
    t_reference: tuple[float, ...]  # a closed pose: the URDF's joint frames are turned to it
    kinematics: object  # (t (N, n), td (N, n)) -> {bar: Pose}

    @functools.cached_property
    def offsets(self) -> dict[str, float]:
        """Each joint's relative angle at the reference pose [rad]: the URDF's joint frames are turned
        by it, so the file's zero pose is closed and a joint's coordinate is its angle minus this."""
        t = np.array([self.t_reference])
        poses = self.kinematics(t, np.zeros_like(t))
        out = {}
        for b in self.bars:
            parent = poses[b.parent].th[0] if b.parent in poses else 0.0
            out[b.joint] = float(poses[b.name].th[0] - parent)
        return out

    def urdf(self, floating: bool = False) -> str:
        """The mechanism as URDF+ (``independent`` joints, one ``<loop>``)."""
        base = "trunk" if floating else "base"
        links = [f'<link name="{base}"/>'] if not floating else [_trunk_link()]
        joints = []
        for b in self.bars:
            ixx, iyy, izz = b.inertia
            links.append(
                f'<link name="{b.name}"><inertial><origin xyz="{b.length / 2} 0 0"/><mass value="{b.mass}"/>'
                f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>'
            )
            parent = base if b.parent == "base" else b.parent
            flag = "true" if b.joint in self.independent else "false"
            joints.append(
                f'<joint name="{b.joint}" type="revolute" independent="{flag}">'
                f'<origin xyz="{b.joint_at} 0 0" rpy="0 {self.offsets[b.joint]!r} 0"/>'
                f'<parent link="{parent}"/><child link="{b.name}"/><axis xyz="0 1 0"/>'
                '<limit lower="-10" upper="10" effort="100" velocity="100"/></joint>'
            )
        a, xa, b, xb, kind = self.closure
        loop = (
            f'<loop name="tip" type="{kind}"><predecessor link="{a}"><origin xyz="{xa} 0 0"/></predecessor>'
            f'<successor link="{b}"><origin xyz="{xb} 0 0"/></successor><axis xyz="0 1 0"/></loop>'
        )
        return f'<?xml version="1.0"?>\n<robot name="{self.name}">{"".join(links + joints)}{loop}</robot>\n'

    def t_of(self, q: np.ndarray) -> np.ndarray:
        """The coordinates ``t`` of the file's independent joint coordinates ``q`` (..., n)."""
        return q + np.array([self.offsets[j] for j in self.independent])

    def coms(self, t, td) -> list[tuple[Bar, Pose]]:
        """Each bar with the pose of its centre of mass."""
        poses = self.kinematics(t, td)
        return [(b, poses[b.name].point(b.length / 2)) for b in self.bars]


def four_bar() -> Planar:
    L1, L2, L3, Gx = 0.10, 0.26, 0.19, 0.21

    def kinematics(t, td):
        crank = _serial(t, td, (0.0, 0.0), np.array([1.0]))
        rocker_pivot = _serial(t, td, (Gx, 0.0), np.array([0.0]))
        coupler, rocker = _dyad(crank.point(L1), rocker_pivot, L2, L3, -1.0)
        return {"crank": crank, "coupler": coupler, "rocker": rocker}

    bars = (
        Bar("crank", L1, 0.2, "base", "crank_joint", 0.0),
        Bar("coupler", L2, 0.5, "crank", "coupler_joint", L1),
        Bar("rocker", L3, 0.4, "base", "rocker_joint", Gx),
    )
    return Planar(
        "four_bar", bars, ("crank_joint",), ("coupler", L2, "rocker", L3, "spherical"), (-1.2,), kinematics
    )


def six_bar() -> Planar:
    L1, L2, L3, L4, L5, Gx = 0.12, 0.10, 0.16, 0.15, 0.14, 0.22

    def kinematics(t, td):
        l1 = _serial(t, td, (0.0, 0.0), np.array([1.0, 0.0, 0.0]))
        l2 = _hinged(l1.point(L1), t, np.array([1.0, 1.0, 0.0]))
        l5 = _serial(t, td, (Gx, 0.0), np.array([0.0, 0.0, 1.0]))
        l3, l4 = _dyad(l2.point(L2), l5.point(L5), L3, L4, -1.0)
        return {"l1": l1, "l2": l2, "l3": l3, "l4": l4, "l5": l5}

    bars = (
        Bar("l1", L1, 0.30, "base", "j1", 0.0),
        Bar("l2", L2, 0.25, "l1", "j2", L1),
        Bar("l3", L3, 0.20, "l2", "j3", L2),
        Bar("l5", L5, 0.35, "base", "j5", Gx),
        Bar("l4", L4, 0.22, "l5", "j4", L5),
    )
    return Planar(
        "six_bar", bars, ("j1", "j2", "j5"), ("l3", L3, "l4", L4, "revolute"), (-1.3, 0.5, -1.9), kinematics
    )


def five_bar() -> Planar:
    """A planar five-bar (5R): cranks 0.10 from (0, 0) and (0.10, 0) (both independent), rods 0.15
    whose tips meet above (a URDF+ ``spherical`` loop). 2 coordinates."""
    L1, L2, Gx = 0.10, 0.15, 0.10

    def kinematics(t, td):
        crank_a = _serial(t, td, (0.0, 0.0), np.array([1.0, 0.0]))
        crank_b = _serial(t, td, (Gx, 0.0), np.array([0.0, 1.0]))
        rod_a, rod_b = _dyad(crank_a.point(L1), crank_b.point(L1), L2, L2, 1.0)
        return {"crank_a": crank_a, "rod_a": rod_a, "crank_b": crank_b, "rod_b": rod_b}

    bars = (
        Bar("crank_a", L1, 0.2, "base", "hip_a", 0.0),
        Bar("rod_a", L2, 0.3, "crank_a", "knee_a", L1),
        Bar("crank_b", L1, 0.2, "base", "hip_b", Gx),
        Bar("rod_b", L2, 0.3, "crank_b", "knee_b", L1),
    )
    return Planar(
        "five_bar",
        bars,
        ("hip_a", "hip_b"),
        ("rod_a", L2, "rod_b", L2, "spherical"),
        (-2.0, -1.0),
        kinematics,
    )


class PlanarClosedForm:
    """``M(q)`` and ``C(q, qd)`` of a fixed-base planar mechanism (Jourdain's principle, by hand).

    ``M = sum m J^T J + I_y Jw^T Jw``, ``C = sum m J^T a0 + I_y Jw^T alpha0 + m g J_z^T`` with ``J`` the
    Jacobian of a bar's centre of mass and ``Jw`` of its angle with respect to the coordinates,
    ``a0``, ``alpha0`` their accelerations at zero ``qdd``. ``drop`` leaves one part out on purpose (a
    planted error): ``("rotation_in_C", bar)`` the bar's ``I_y Jw^T alpha0``; ``("velocity", bar)`` the
    bar's velocity-product term ``m J^T a0`` (a dropped Coriolis/centrifugal term); ``("gravity_sign",)``
    gravity along +z (a swapped sign); ``("mass", bar, factor)`` the bar's mass times ``factor`` (a
    wrong mass, in ``M`` and ``C``); ``("M", i, j, factor)`` scales one entry of ``M``.
    """

    def __init__(self, mech: Planar, name: str | None = None, drop: tuple = ()):
        self.mech = mech
        self.name = name or f"{mech.name} closed form"
        self.coordinates = mech.independent
        self.drop = drop
        self.n = len(mech.independent)

    def dynamics(self, q, qd):
        q, qd = np.atleast_2d(np.asarray(q, float)), np.atleast_2d(np.asarray(qd, float))
        q, qd = np.broadcast_arrays(q, qd)
        count, n = q.shape[0], self.n
        M, C = np.zeros((count, n, n)), np.zeros((count, n))
        g = -G if self.drop[:1] == ("gravity_sign",) else G
        for bar, com in self.mech.coms(self.mech.t_of(q), qd):
            iy = bar.inertia[1]
            mass = bar.mass * (self.drop[2] if self.drop[:2] == ("mass", bar.name) else 1.0)
            M += mass * np.einsum("nki,nkj->nij", com.JO, com.JO) + iy * np.einsum(
                "ni,nj->nij", com.Jth, com.Jth
            )
            if self.drop[:2] != ("velocity", bar.name):
                C += mass * np.einsum("nki,nk->ni", com.JO, com.aO)
            if self.drop[:2] != ("rotation_in_C", bar.name):
                C += iy * com.Jth * com.ath[:, None]
            C += mass * g * com.JO[:, 1, :]
        if self.drop[:1] == ("M",):
            _, i, j, factor = self.drop
            M[:, i, j] *= factor
        return M, C

    def mass_matrix(self, q):
        return self.dynamics(q, np.zeros_like(np.atleast_2d(np.asarray(q, float))))[0]

    def bias(self, q, qd):
        return self.dynamics(q, qd)[1]


# ------------------------------------------------------------------------------------ floating base
TRUNK_MASS, TRUNK_COM, TRUNK_INERTIA = 2.0, (0.05, 0.01, 0.03), (0.02, 0.03, 0.025)  # [kg], [m], [kg m^2]


def _trunk_link() -> str:
    (cx, cy, cz), (ixx, iyy, izz) = TRUNK_COM, TRUNK_INERTIA
    return (
        f'<link name="trunk"><inertial><origin xyz="{cx} {cy} {cz}"/><mass value="{TRUNK_MASS}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>'
    )


def _skew(v):
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def _rot_y(theta):
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros(np.shape(theta) + (3, 3))
    R[..., 0, 0], R[..., 0, 2], R[..., 1, 1], R[..., 2, 0], R[..., 2, 2] = c, s, 1.0, -s, c
    return R


def _rotation(quat):
    x, y, z, w = (quat[..., i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


class FloatingClosedForm:
    """A planar 1-DoF linkage on a free-flying trunk, from the body-frame Kirchhoff equations.

    Velocity ``nu = (v, w, td)``: the trunk's LOCAL linear and angular velocity and the crank rate.
    Each body ``k`` has its centre of mass at ``r_k(t)`` in the trunk frame and turns at
    ``w + e_k td`` (``e_k = e_y dtheta_k/dt``), so with ``J_k = [I, -[r_k]x, r_k']`` and
    ``W_k = [0, I, e_k]``: ``M = sum m_k J_k^T J_k + W_k^T I_k W_k`` (``I_k`` turned into the trunk frame).
    With ``p = M nu = (p_v, p_w, p_t)``:

    .. math:: C = \\dot M \\nu + (w \\times p_v,\\; w \\times p_w + v \\times p_v,\\; -\\tfrac12 \\nu^T M_t \\nu) - Q_g,

    ``Mdot = M_t td``, ``M_t = dM/dt`` and ``Q_g = sum J_k^T R^T m_k g`` the gravity forces (``R`` the
    trunk's orientation). ``drop="v x p_v"`` leaves that term out of the angular rows (a planted error).
    """

    def __init__(
        self, mech: Planar | None = None, name: str = "floating four-bar closed form", drop: str = ""
    ):
        self.mech = mech or four_bar()
        self.name, self.drop = name, drop
        self.coordinates = ("root_joint", *self.mech.independent)

    def _bodies(self, a: np.ndarray):
        """Per body: mass, r, r', r'' (N, 3) in the trunk frame, theta, theta', theta'' (N,), inertia diag.

        With one coordinate and ``td = 1`` the Jacobians are the first derivatives and the
        velocity-product accelerations the second derivatives along it."""
        t = a[:, None]
        zero = np.zeros_like(a)
        out = [
            (
                TRUNK_MASS,
                np.broadcast_to(TRUNK_COM, a.shape + (3,)),
                *(np.zeros(a.shape + (3,)),) * 2,
                zero,
                zero,
                zero,
                TRUNK_INERTIA,
            )
        ]
        for bar, com in self.mech.coms(t, np.ones_like(t)):
            vec = [np.stack([v[:, 0], zero, v[:, 1]], -1) for v in (com.O, com.JO[:, :, 0], com.aO)]
            out.append((bar.mass, *vec, com.th, com.Jth[:, 0], com.ath, bar.inertia))
        return out

    def dynamics(self, x, u):
        x, u = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(u, float))
        count = x.shape[0]
        a = self.mech.t_of(x[:, 7:8])[:, 0]
        R = _rotation(x[:, 3:7])
        ey = np.array([0.0, 1.0, 0.0])
        Y = _skew(ey)
        M = np.zeros((count, 7, 7))
        Mt = np.zeros((count, 7, 7))
        Q = np.zeros((count, 7))
        gravity = np.einsum("nji,j->ni", R, np.array([0.0, 0.0, -G]))  # R^T g
        for m, r, r1, r2, th, th1, th2, diag in self._bodies(a):
            J = np.zeros((count, 3, 7))
            J[:, :, :3] = np.eye(3)
            J[:, :, 3:6] = -_skew(r)
            J[:, :, 6] = r1
            Jt = np.zeros((count, 3, 7))
            Jt[:, :, 3:6] = -_skew(r1)
            Jt[:, :, 6] = r2
            W = np.zeros((count, 3, 7))
            W[:, :, 3:6] = np.eye(3)
            W[:, :, 6] = th1[:, None] * ey
            Wt = np.zeros((count, 3, 7))
            Wt[:, :, 6] = th2[:, None] * ey
            Ry = _rot_y(th)
            Ik = Ry @ np.diag(diag) @ np.swapaxes(Ry, -1, -2)
            Ik_t = th1[:, None, None] * (Y @ Ik - Ik @ Y)
            JT, WT = np.swapaxes(J, -1, -2), np.swapaxes(W, -1, -2)
            M += m * JT @ J + WT @ Ik @ W
            Mt += m * (np.swapaxes(Jt, -1, -2) @ J + JT @ Jt)
            Mt += np.swapaxes(Wt, -1, -2) @ Ik @ W + WT @ Ik_t @ W + WT @ Ik @ Wt
            Q += np.einsum("nji,nj->ni", J, m * gravity)
        p = np.einsum("nij,nj->ni", M, u)
        v, w, td = u[:, :3], u[:, 3:6], u[:, 6]
        C = np.einsum("nij,nj->ni", Mt, u) * td[:, None] - Q
        C[:, :3] += np.cross(w, p[:, :3])
        C[:, 3:6] += np.cross(w, p[:, 3:6])
        if self.drop != "v x p_v":
            C[:, 3:6] += np.cross(v, p[:, :3])
        C[:, 6] -= 0.5 * np.einsum("ni,nij,nj->n", u, Mt, u)
        return M, C

    def mass_matrix(self, x):
        x = np.atleast_2d(np.asarray(x, float))
        return self.dynamics(x, np.zeros((x.shape[0], 7)))[0]

    def bias(self, x, u):
        return self.dynamics(x, u)[1]


# ---------------------------------------------------------------------- the CLI's --model NAME objects
def six_bar_model():
    return PlanarClosedForm(six_bar(), name="my six-bar")


def six_bar_with_a_slip():
    """M13 transcribed at half its value (M31 right): the planted error the CLI must name."""
    return PlanarClosedForm(six_bar(), name="my six-bar, M13 halved", drop=("M", 0, 2, 0.5))


def five_bar_model():
    return PlanarClosedForm(five_bar(), name="my five-bar")


def five_bar_with_a_wrong_mass():
    """rod_a's mass written 0.36 kg instead of 0.3 (a wrong mass): M and C are off."""
    return PlanarClosedForm(five_bar(), name="my five-bar, rod_a 20 % heavy", drop=("mass", "rod_a", 1.2))
