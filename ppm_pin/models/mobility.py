"""Mobility of a closed chain: closure rank, redundant equations, independent coordinates.

At a closed configuration ``q`` the closure Jacobian ``K`` (rows of
:mod:`ppm_pin.models.closed_chain`) is scaled to be dimensionless,

.. math:: \\tilde K = W_r K W_c,

with ``W_r`` = 1 on position rows [m] and ``L`` on angle rows [rad], ``W_c`` = 1 on
linear velocity coordinates [m/s] and ``1/L`` on angular ones [rad/s], ``L`` the
mechanism's length scale (:func:`length_scale`). Then

- ``rank`` = number of singular values of ``K~`` above :data:`RANK_RTOL` times the largest;
- ``redundant_equations = closure_equations - rank`` (e.g. the out-of-plane rows of a
  planar chain described in 3-D);
- ``mobility = tree_dof - rank`` (velocity degrees of freedom of the closed chain).

The independent velocity coordinates are the free-flyer root's 6 (if any), the
actuated joints, then ``mobility - 6 [root] - n_actuated`` idle joints picked among the
remaining 1-DoF joints by a rank-revealing (column-pivoted) QR of their columns of ``K~``
after the multi-DoF joints' columns are projected out: the columns the pivoting leaves
last are the ones the closure needs least, and become idle coordinates.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Mobility", "MobilityAnalysis", "RANK_RTOL", "LIMITED_PROBES", "LIMITED_SEARCH_MARGIN"]

RANK_RTOL = 1e-9
"""Singular values of the scaled closure Jacobian below this fraction of the largest count as zero."""


@dataclasses.dataclass(frozen=True, eq=False)
class Mobility:
    """Mobility analysis of a closed chain at a closed configuration.

    Attributes:
        tree_dof: Velocity dimension ``nv`` of the open tree.
        closure_equations: Scalar closure and coupling equations (3 per point, 5 per axis,
            6 per weld, 1 per coupling).
        rank: Rank of the closure Jacobian (tolerance :data:`RANK_RTOL`, relative, on the
            dimensionless Jacobian).
        redundant_equations: ``closure_equations - rank``.
        mobility: ``tree_dof - rank``: the number of independent velocity coordinates.
        independent_joints: Joints of the independent coordinates, in their order
            (root, actuated, idle).
        independent_velocity_indices: Their indices in the tree velocity ``v``.
        actuated_joints: The actuated joints.
        idle_joints: Unactuated independent 1-DoF joints (e.g. a ball-jointed rod's spin).
        floating_base: Name of the free-flyer root joint, or ``None``.
        dependent_joints: Joints whose velocities the closures determine.
        singular_values: Singular values of the scaled closure Jacobian at ``configuration``.
        configuration: The closed tree configuration the analysis was made at.
    """

    tree_dof: int
    closure_equations: int
    rank: int
    redundant_equations: int
    mobility: int
    independent_joints: tuple[str, ...]
    independent_velocity_indices: tuple[int, ...]
    actuated_joints: tuple[str, ...]
    idle_joints: tuple[str, ...]
    floating_base: str | None
    dependent_joints: tuple[str, ...]
    singular_values: np.ndarray
    configuration: np.ndarray

    def summary(self) -> str:
        """A few lines for a terminal."""
        lines = [
            f"tree DoF {self.tree_dof}, closure equations {self.closure_equations}, rank {self.rank} "
            f"(tolerance {RANK_RTOL:g} relative), redundant {self.redundant_equations}, mobility {self.mobility}",
            f"independent coordinates: {', '.join(self.independent_joints) or '-'}",
            f"  actuated: {', '.join(self.actuated_joints) or '-'}",
            f"  idle (unactuated): {', '.join(self.idle_joints) or '-'}",
        ]
        if self.floating_base:
            lines.append(f"  floating base: {self.floating_base} (6 unactuated velocity coordinates)")
        lines.append(f"dependent joints: {', '.join(self.dependent_joints) or '-'}")
        return "\n".join(lines)


def _numerical_rank(K: np.ndarray) -> tuple[int, np.ndarray]:
    """Rank (tolerance :data:`RANK_RTOL` relative to the largest singular value) and singular values."""
    if K.size == 0:
        return 0, np.zeros(0)
    sv = np.linalg.svd(K, compute_uv=False)
    if sv[0] == 0.0:
        return 0, sv
    return int(np.sum(sv > RANK_RTOL * sv[0])), sv


def _select_idle(K: np.ndarray, multi: list[int], single: list[int], n_idle: int) -> list[int]:
    """Columns of ``single`` to make idle so the rest (with ``multi``) keep ``K``'s rank.

    Args:
        K: Scaled closure Jacobian restricted to nothing (all tree columns).
        multi: Candidate dependent columns that cannot be idle (multi-DoF joints).
        single: Columns of 1-DoF joints (idle candidates).
        n_idle: How many to make idle.

    Returns the idle columns, sorted.
    """
    if n_idle == 0:
        return []
    A = K[:, single]
    if multi:
        Q, _ = np.linalg.qr(K[:, multi])
        A = A - Q @ (Q.T @ A)
    import scipy.linalg  # lazy: 0.2-0.3 s of imports, needed only when a loop has idle joints

    _, _, piv = scipy.linalg.qr(A, pivoting=True, mode="economic")
    n_dep = len(single) - n_idle
    return sorted(single[i] for i in piv[n_dep:])


# ---------------------------------------------------------------------------------------------
# The analysis of a closed chain: close its start pose, find a nonsingular closed reference,
# count its mobility and choose the idle coordinates. The closure rows and the damped Newton
# are those of the compiled core (ppm_pin.models._chain), through a provisional evaluator whose
# independent coordinates are the root and the actuated joints.

_REFERENCE_PROBES = 4  # perturbed closed configurations tried when the reference pose is singular
_SEED = 20240611
_SEARCH_AMPLITUDES = (0.1, 0.3, 1.0)
"""Probe steps of the reference search [rad, or length scales], smallest first."""
SEARCH_PROBES_PER_DOF = 2 * len(_SEARCH_AMPLITUDES)
LIMITED_PROBES = 32
"""Seeded poses within the joint limits tried when every single-joint probe closes singular."""
LIMITED_SEARCH_MARGIN = 10.0
"""A pose found within the joint limits must clear the singularity tolerance by this factor."""
_UNBOUNDED_WIDTH = 1e6  # limits wider than this (times the length scale for a length) are no limits
_LIMIT_SLACK = 1e-9  # relative slack of the inside-the-limits test
_SPIN_AXIS_TOLERANCE = 1e-6  # |a1 x a2| of a ball's free axis at two closed poses: a constant axis


class MobilityAnalysis:
    """The mobility analysis of one :class:`~ppm_pin.models.closed_chain.ClosedChainModel`.

    Args:
        chain: The model (its tree, actuation and closure rows).
        probe: A ``ChainData`` of a provisional compiled model of ``chain`` (root and actuated
            joints independent): closure rows and damped Newton.
        cm: That provisional ``ChainModel`` (row and column weights, linear coordinates).
        where: ``where(q)``, the text naming a closed configuration in messages (its independent
            coordinates).

    :meth:`run` returns ``(Mobility, idle joint names, how the reference was found)``.
    """

    def __init__(self, chain, probe, cm, where) -> None:
        self.chain = chain
        self.model = chain.model
        self.where = where
        self.act_v = [int(i) for i in chain.actuated_velocity_indices]
        self.pas_v = [int(i) for i in chain.passive_velocity_indices]
        self.probe = probe
        self.m = cm.m
        self.row_w = np.array(cm.row_weights)
        self.col_w = np.array(cm.column_weights)
        self.linear_v = np.array(cm.linear_v, dtype=bool)
        self.length_scale = float(cm.length_scale)
        self.floating = 1 if chain.floating_base else 0
        self.search = "the start pose closed by damped Newton"
        self._K = np.zeros((self.m, self.model.nv))

    # closure rows at q (weighted: the dimensionless K~ = W_r K W_c)
    def weighted(self, q: np.ndarray, cols=None) -> np.ndarray:
        _, K = self.probe.closure_terms(np.ascontiguousarray(q, dtype=float))
        Kt = (K * self.row_w[:, None]) * self.col_w
        return Kt if cols is None else Kt[:, cols]

    def close_all(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """Damped Newton on every joint but the root, from ``q``."""
        from ._chain import Failure

        cols = list(range(6 * self.floating, self.model.nv))
        if not np.all(np.isfinite(q)):
            return np.array(q, dtype=float), math.inf
        try:
            qc, r = self.probe.close(np.ascontiguousarray(q, dtype=float), cols)
        except Failure:  # the closure arithmetic overflowed (e.g. a 1e300 offset): this start does not close
            return np.array(q, dtype=float), math.inf
        return qc, float(r) if math.isfinite(r) else math.inf

    def closed(self, r: float) -> bool:
        from ._chain import ASSEMBLY_TOLERANCE

        return r < 10 * ASSEMBLY_TOLERANCE

    def run(self, q0: np.ndarray, probes: bool = True) -> tuple[Mobility, list[str], str]:
        """Mobility at a closed configuration near ``q0`` (generic rank over nearby closed poses).

        ``q0`` is closed by damped Newton on every joint but the root. If that pose is nonsingular
        and of the generic rank it is kept (the usual case); else a deterministic search
        (:meth:`search_reference`) starts from probes along each tree DoF and keeps the nearest
        closed nonsingular pose. This covers a start pose that is singular in a way minimisation
        cannot leave: a straight five-bar or four-bar, whose residual gradient ``K^T phi`` is zero
        (every joint moves the gap perpendicular to it).
        """
        from ..errors import AssemblyError
        from ._chain import MAX_DAMPED_STEPS

        model = self.model
        if not self.m:
            return self.finish(q0, 0, np.zeros(0))
        q, r = self.close_all(q0)
        closed = self.closed(r)
        candidates = [q] if closed else []
        ranks = [_numerical_rank(self.weighted(q))[0]] if closed else []
        if probes and closed:
            rng = np.random.default_rng(_SEED)
            for _ in range(_REFERENCE_PROBES):
                dv = rng.uniform(-0.05, 0.05, model.nv) * np.where(self.linear_v, self.length_scale, 1.0)
                dv[: 6 * self.floating] = 0.0
                qp, rp = self.close_all(pin_integrate(model, q, dv))
                if self.closed(rp):
                    candidates.append(qp)
                    ranks.append(_numerical_rank(self.weighted(qp))[0])
        generic = max(ranks, default=0)
        if closed and ranks[0] == generic and self.passive_sigma(q, generic) >= _singularity_tolerance():
            rank, sv = _numerical_rank(self.weighted(q))
            return self.finish(q, rank, sv)
        found = self.search_reference(q0, generic) if probes else None
        if found is None and probes:
            found = self.search_within_limits(q0, generic)
        if found is None:
            if not closed:
                raise AssemblyError(
                    f"mobility analysis: the loops cannot close near the reference configuration (residual "
                    f"{r:.3e} m after {MAX_DAMPED_STEPS} damped Newton steps, nor from {SEARCH_PROBES_PER_DOF} "
                    f"probes along each joint, nor from {LIMITED_PROBES} seeded poses within the joint limits); "
                    "check the closure placements, or give q_reference near a closed pose"
                )
            q = candidates[ranks.index(generic)]  # singular everywhere tried: finish() says so
        else:
            q = found
        rank, sv = _numerical_rank(self.weighted(q))
        return self.finish(q, rank, sv)

    def passive_sigma(self, q: np.ndarray, rank: int) -> float:
        """The ``rank``-th singular value of the scaled closure Jacobian's passive columns at ``q``.

        Zero when the closures do not determine the passive joints to that rank: the test of a
        nonsingular closed pose used by the reference search (with no idle joint it is exactly the
        smallest singular value that :data:`~ppm_pin.models.closed_chain.SINGULARITY_TOLERANCE`
        bounds)."""
        if rank == 0:
            return math.inf
        passive = [i for i in self.pas_v if i >= 6 * self.floating]
        sv = np.linalg.svd(self.weighted(q, passive), compute_uv=False) if passive else np.zeros(0)
        return float(sv[rank - 1]) if len(sv) >= rank else 0.0

    def search_reference(self, q0: np.ndarray, generic: int) -> np.ndarray | None:
        """The nearest closed, nonsingular configuration to ``q0`` among deterministic probes.

        Probes: ``q0`` moved along one tree DoF (not the root's) by ``+-a`` for each amplitude
        ``a`` of :data:`_SEARCH_AMPLITUDES` [rad; times the length scale for a length], smallest
        first, each closed by damped Newton. At the first amplitude that gives any closed pose
        whose passive closure Jacobian has the generic rank (the largest seen, at least
        ``generic``) with its singular value above the singularity tolerance, the pose nearest to
        ``q0`` (tangent-space norm, lengths over the length scale) is kept; of poses equally near
        (mirror images, e.g. a five-bar's apex up or down) the first probe's. Sets
        :attr:`search` to what was chosen. ``None`` if no probe qualifies.
        """
        import pinocchio as pin

        model = self.model
        tree = list(range(6 * self.floating, model.nv))
        scale = np.where(self.linear_v, self.length_scale, 1.0)
        tried = closed = 0
        for amplitude in _SEARCH_AMPLITUDES:
            found: list[tuple[float, str, np.ndarray, int]] = []
            for i in tree:
                for sign in (1.0, -1.0):
                    dv = np.zeros(model.nv)
                    dv[i] = sign * amplitude * scale[i]
                    tried += 1
                    qp, rp = self.close_all(pin_integrate(model, q0, dv))
                    if not self.closed(rp):
                        continue
                    closed += 1
                    rank = _numerical_rank(self.weighted(qp))[0]
                    j = _joint_of_velocity(model, i)
                    probe = f"{model.names[j]}[{i - model.joints[j].idx_v}] {sign * amplitude:+g}"
                    found.append(
                        (float(np.linalg.norm(pin.difference(model, q0, qp) / scale)), probe, qp, rank)
                    )
            best = max((f[3] for f in found), default=0)
            good = [
                f
                for f in found
                if f[3] >= max(best, generic) and self.passive_sigma(f[2], f[3]) >= _singularity_tolerance()
            ]
            if good:
                distance, probe, q, _ = min(
                    good, key=lambda f: round(f[0], 6)
                )  # ties: first probe (mirror poses)
                self.search = (
                    f"the start pose is unclosed or singular; nearest closed nonsingular pose of {len(good)} "
                    f"found from probes along each joint at {amplitude:g} rad (or {amplitude:g} length scales), "
                    f"{closed} of {tried} probes closed: from probe {probe}, {distance:.3g} away"
                )
                return q
        return None

    def search_within_limits(self, q0: np.ndarray, generic: int) -> np.ndarray | None:
        """A closed, nonsingular configuration from seeded poses spread over the joint limits.

        The last resort of :meth:`run`, for a start pose whose every nearby closed pose is
        singular: a symmetric mechanism whose single-joint probes all close back onto the
        singular set (the paper's manipulator at its zero pose closes with both sliders at the
        same place, ``d1 = d3``, both links folded along the rail, and every probe along one
        joint closes there again).

        Probes: first the *centre pose* (``q0`` with every joint that has finite position limits
        at the middle of them), then :data:`LIMITED_PROBES` - 1 poses drawn from a generator
        seeded with a fixed seed: a joint with finite limits uniformly within them, any other
        1-DoF joint ``q0 +- pi`` [rad] (or ``+-`` one length scale [m]), multi-DoF joints moved by a
        tangent step of up to ``pi/4`` per coordinate; the root is not moved. Each probe is closed
        by the damped Newton of the core. A closed probe qualifies when its closure Jacobian has
        the generic rank (the largest seen, at least ``generic``) and its passive columns' singular
        value (:meth:`passive_sigma`) is at least :data:`LIMITED_SEARCH_MARGIN` times the
        singularity tolerance. Of the qualifying poses, those inside the joint limits are preferred,
        and of those the one nearest the centre pose (tangent-space norm, lengths over the length
        scale; ties: the first probe's) is kept. Sets :attr:`search`. ``None`` if none qualifies.
        """
        import pinocchio as pin

        model = self.model
        nv = model.nv
        scale = np.where(self.linear_v, self.length_scale, 1.0)
        lower = np.asarray(model.lowerPositionLimit, dtype=float)
        upper = np.asarray(model.upperPositionLimit, dtype=float)
        bounded: list[tuple[int, int, float, float]] = []  # (idx_q, idx_v, lower, upper)
        for j in range(1 + self.floating, model.njoints):
            joint = model.joints[j]
            if joint.nq == 1 and joint.nv == 1:
                lo, hi = float(lower[joint.idx_q]), float(upper[joint.idx_q])
                width = hi - lo
                if math.isfinite(width) and 0.0 < width < _UNBOUNDED_WIDTH * scale[joint.idx_v]:
                    bounded.append((joint.idx_q, joint.idx_v, lo, hi))
        fixed_v = {iv for _, iv, _, _ in bounded}
        centre = np.array(q0, dtype=float)
        for iq, _, lo, hi in bounded:
            centre[iq] = 0.5 * (lo + hi)
        multi_v = np.zeros(nv, dtype=bool)
        for j in range(1 + self.floating, model.njoints):
            joint = model.joints[j]
            if joint.nv > 1:
                multi_v[joint.idx_v : joint.idx_v + joint.nv] = True
        amplitude = np.where(self.linear_v, self.length_scale, np.where(multi_v, 0.25 * math.pi, math.pi))
        rng = np.random.default_rng(_SEED + 2)
        found: list[tuple[bool, float, int, np.ndarray, int]] = []
        closed = 0
        for k in range(LIMITED_PROBES):
            draw = rng.uniform(-1.0, 1.0, nv)
            if k == 0:
                probe = centre
            else:
                dv = draw * amplitude
                dv[: 6 * self.floating] = 0.0
                dv[list(fixed_v)] = 0.0
                probe = pin_integrate(model, q0, dv)
                for iq, iv, lo, hi in bounded:
                    probe[iq] = lo + 0.5 * (draw[iv] + 1.0) * (hi - lo)
            qp, rp = self.close_all(probe)
            if not self.closed(rp):
                continue
            closed += 1
            rank = _numerical_rank(self.weighted(qp))[0]
            inside = all(
                lo - _LIMIT_SLACK * (hi - lo) <= qp[iq] <= hi + _LIMIT_SLACK * (hi - lo)
                for iq, _, lo, hi in bounded
            )
            distance = float(np.linalg.norm(pin.difference(model, centre, qp) / scale))
            found.append((inside, distance, k, qp, rank))
        best = max((f[4] for f in found), default=0)
        margin = LIMITED_SEARCH_MARGIN * _singularity_tolerance()
        good = [f for f in found if f[4] >= max(best, generic) and self.passive_sigma(f[3], f[4]) >= margin]
        if not good:
            return None
        inside, distance, k, q, _ = min(good, key=lambda f: (not f[0], round(f[1], 6), f[2]))
        where = "inside the joint limits" if inside else "outside the joint limits (none closed inside)"
        self.search = (
            f"the start pose and every probe along one joint close singular; closed nonsingular pose "
            f"{where} nearest the centre of the limits, of {len(good)} found from {LIMITED_PROBES} seeded poses "
            f"within the joint limits ({closed} closed): probe {k}, {distance:.3g} from the centre"
        )
        return q

    def finish(self, q: np.ndarray, rank: int, sv: np.ndarray) -> tuple[Mobility, list[str], str]:
        from ..errors import AssemblyError

        chain, model = self.chain, self.model
        nv = model.nv
        root = list(range(6)) if self.floating else []
        act = self.act_v
        passive = [i for i in range(nv) if i not in set(root) | set(act)]
        if self.m:
            Kt = self.weighted(q)
            rank_p = _numerical_rank(Kt[:, passive])[0] if passive else 0
            if rank_p < rank:
                raise AssemblyError(
                    f"velocity map at {self.where(q)}: the closures do not determine "
                    f"the passive joints (rank {rank_p} < {len(passive)} passive DoF) and constrain the "
                    f"actuated joints {list(chain.actuated_joints)} (closure rank {rank}): the actuated joints "
                    "are not independent coordinates; choose others"
                )
            multi: list[int] = []
            single: list[int] = []
            for i in passive:
                joint = model.joints[_joint_of_velocity(model, i)]
                (single if joint.nv == 1 and joint.nq in (1, 2) else multi).append(i)
            if multi and _numerical_rank(Kt[:, multi])[0] < len(multi):
                self.refuse_free_multi(q, Kt, multi)
            idle_cols = _select_idle(Kt, multi, single, len(passive) - rank)
        else:
            idle_cols = []
        idle = [model.names[_joint_of_velocity(model, i)] for i in idle_cols]
        mobility = Mobility(
            tree_dof=nv,
            closure_equations=self.m,
            rank=rank,
            redundant_equations=self.m - rank,
            mobility=nv - rank,
            independent_joints=(),  # filled by the chain once its coordinates are set
            independent_velocity_indices=(),
            actuated_joints=chain.actuated_joints,
            idle_joints=tuple(idle),
            floating_base=chain.floating_base,
            dependent_joints=(),
            singular_values=sv,
            configuration=q.copy(),
        )
        return mobility, idle, self.search

    def refuse_free_multi(self, q: np.ndarray, Kt: np.ndarray, multi: list[int]) -> None:
        """The closures leave a motion inside multi-DoF joints free: an idle ball spin, or refused.

        A ball joint (``JointModelSpherical``) whose own columns of the scaled closure Jacobian
        have a one-dimensional null space ``w`` spins freely about ``a = w / |w|`` (its velocity is
        the angular velocity in the child frame). If ``a`` is the same at a second closed pose
        nearby (a rod's own axis is), :class:`~ppm_pin.errors.IdleSpinError` is raised for
        :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.from_description` to rewrite the joint.

        **Shared by several balls.** A rod whose ball joints at both ends are tree joints (its far
        end's child held by a closure) spins about its axis only if the far ball turns back by the
        same angle: the free motion ``w`` is one null vector of the balls' columns together, and no
        ball is free alone. Then the first ball (in tree order) whose part ``w_j`` of ``w`` points
        along the same child-frame axis at both closed poses carries the spin: it is raised as an
        :class:`~ppm_pin.errors.IdleSpinError` and rewritten with that axis last. Its last revolute
        joint then moves along the free motion with the other balls absorbing it, so the mobility
        analysis makes it the idle coordinate and the other balls' motion dependent (their columns
        alone have full rank). If no involved ball turns about an axis constant in its own child
        frame, no rewriting of one ball makes the spin a tree coordinate, and the motion is refused,
        saying so. Any other free motion is refused.
        """
        from ..errors import DescriptionError

        model = self.model
        joints = sorted({_joint_of_velocity(model, i) for i in multi})
        names = [model.names[j] for j in joints]
        deficit = len(multi) - _numerical_rank(Kt[:, multi])[0]
        spins = []
        for j in joints:
            joint = model.joints[j]
            cols = np.arange(joint.idx_v, joint.idx_v + joint.nv)
            _, sv, Vt = np.linalg.svd(Kt[:, cols])
            n_free = joint.nv - int(np.sum(sv > RANK_RTOL * max(sv[0], 1e-300)))
            if n_free:
                spins.append((j, n_free, Vt[-1]))
        fits = (
            len(spins) == 1
            and spins[0][1] == 1
            and deficit == 1
            and model.joints[spins[0][0]].shortname() == "JointModelSpherical"
        )
        if fits:
            j, _, w = spins[0]
            joint = model.joints[j]
            cols = np.arange(joint.idx_v, joint.idx_v + joint.nv)
            K2 = self.second_closed_jacobian(q)
            constant = K2 is not None and _same_axis(w, np.linalg.svd(K2[:, cols])[2][-1])
            if constant:
                self.raise_spin(q, j, w, "")
        if not spins and deficit == 1:
            self.shared_spin(q, Kt, multi, joints)
        raise DescriptionError(
            f"the closures leave a motion inside the multi-DoF joint(s) {names} free (closure rank "
            f"{len(multi) - deficit} < {len(multi)} of their coordinates) that is not the spin of one ball "
            "joint about a constant axis of its child body; split the joint into 1-DoF joints"
        )

    def second_closed_jacobian(self, q: np.ndarray) -> np.ndarray | None:
        """The scaled closure Jacobian at a second closed pose near ``q`` (seeded), or None if it does not close."""
        model = self.model
        rng = np.random.default_rng(_SEED + 1)
        dv = rng.uniform(-0.1, 0.1, model.nv) * np.where(self.linear_v, self.length_scale, 1.0)
        dv[: 6 * self.floating] = 0.0
        q2, r2 = self.close_all(pin_integrate(model, q, dv))
        return self.weighted(q2) if self.closed(r2) else None

    def raise_spin(self, q: np.ndarray, j: int, w: np.ndarray, shared: str) -> None:
        import pinocchio as pin

        from ..errors import IdleSpinError

        joint = self.model.joints[j]
        name = self.model.names[j]
        axis = w / np.linalg.norm(w)
        axis = axis if axis[int(np.argmax(np.abs(axis)))] > 0 else -axis
        quat = q[joint.idx_q : joint.idx_q + 4]
        rotation = pin.Quaternion(quat).normalized().toRotationMatrix()
        raise IdleSpinError(
            f"the closures leave ball joint {name!r} free to spin about its child-frame axis "
            f"{np.round(axis, 9).tolist()}{shared}: an idle degree of freedom inside a 3-DoF joint; "
            "ClosedChainModel.from_description (ppm_pin.load) rewrites it as three revolute joints, the last "
            "of which is that spin (ppm_pin.models.spin_joints)",
            name,
            axis,
            rotation,
            q.copy(),
        )

    def shared_spin(self, q: np.ndarray, Kt: np.ndarray, multi: list[int], joints: list[int]) -> None:
        """Raise :class:`IdleSpinError` for the ball carrying a spin shared by several balls, if one does.

        Returns (for the caller's refusal) when the free motion involves a joint that is not a ball;
        raises :class:`DescriptionError` saying why when no involved ball turns about a constant
        axis of its child frame (see :meth:`refuse_free_multi`).
        """
        from ..errors import DescriptionError

        model = self.model
        cols = {
            j: np.arange(model.joints[j].idx_v, model.joints[j].idx_v + model.joints[j].nv) for j in joints
        }
        position = {int(c): k for k, c in enumerate(multi)}

        def parts(K: np.ndarray) -> dict[int, np.ndarray]:
            w = np.linalg.svd(K[:, multi])[2][-1]
            out = {j: w[[position[int(c)] for c in cols[j]]] for j in joints}
            return {j: v for j, v in out.items() if np.linalg.norm(v) > 1e-6}

        w1 = parts(Kt)
        if len(w1) < 2 or any(model.joints[j].shortname() != "JointModelSpherical" for j in w1):
            return
        balls = [model.names[j] for j in w1]
        K2 = self.second_closed_jacobian(q)
        w2 = parts(K2) if K2 is not None else {}
        for j, w in w1.items():
            if j in w2 and _same_axis(w, w2[j]):
                others = [n for n in balls if n != model.names[j]]
                self.raise_spin(
                    q,
                    j,
                    w,
                    f", the other ball joint(s) {others} turning with it (a spin shared by {balls}; once "
                    f"{model.names[j]!r} is rewritten, their motion is dependent)",
                )
        raise DescriptionError(
            f"the closures leave one motion shared by the ball joints {balls} free (closure rank "
            f"{len(multi) - 1} < {len(multi)} of their coordinates), but none of them turns about an axis "
            "constant in its own child frame (compared at two closed poses), so rewriting one ball as "
            "three revolute joints with the spin last cannot make it a coordinate of the tree; give the "
            "spin a joint of its own (e.g. a revolute joint about the rod's axis between a ball and the rod)"
            if K2 is not None
            else f"the closures leave one motion shared by the ball joints {balls} free, and no second closed "
            "pose near the reference was found to tell which ball carries it as a constant axis; give "
            "q_reference nearer a closed pose"
        )


def _joint_of_velocity(model, i: int) -> int:
    """The index of the joint of ``model`` whose velocity coordinates hold ``v[i]``."""
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.idx_v <= i < joint.idx_v + joint.nv:
            return j
    raise IndexError(f"velocity index {i} is not in 0..{model.nv - 1}")


def _same_axis(w1: np.ndarray, w2: np.ndarray) -> bool:
    a1, a2 = w1 / np.linalg.norm(w1), w2 / np.linalg.norm(w2)
    return float(np.linalg.norm(np.cross(a1, a2))) < _SPIN_AXIS_TOLERANCE


def _singularity_tolerance() -> float:
    from ._chain import SINGULARITY_TOLERANCE

    return float(SINGULARITY_TOLERANCE)


def pin_integrate(model, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """``q`` moved by the tangent step ``dv`` on the model's configuration space."""
    import pinocchio as pin

    return np.asarray(pin.integrate(model, q, dv), dtype=float)
