"""The Pinocchio reference model of the paper's manipulator.

:class:`ReferenceModel` is :class:`~ppm_pin.models.closed_chain.ClosedChainModel`
loaded from the URDF generated for a :class:`~ppm_pin.Parameters` (Table I by
default), reduced to the actuated coordinates ``q = [d1, d3]`` [m] of eq. (5),
with forces ``F = [F1, F3]`` [N] of eq. (4) both acting **along +X**:

.. math:: M_p(q)\\,\\ddot q + C_p(q, \\dot q) = F_p \\qquad \\text{(eq. (3))}

It is the truth every closed-form model is validated against.
"""

from __future__ import annotations

import math
import operator

import numpy as np
import pinocchio as pin

from ..._arrays import as_flag, as_state_array
from ...description.loops import read_loop_closures
from ...errors import (
    ActuatorRangeError,
    AssemblyError,
    DescriptionError,
    ImmutableModelError,
    InputShapeError,
)
from ...models.closed_chain import ClosedChainModel
from ..kinematics import RANGE_TOLERANCE, check_actuator_range
from ..parameters import Parameters, as_parameters
from ..urdf import ACTUATED_JOINTS, JOINT_NAMES, robot_urdf_string

__all__ = ["ReferenceModel", "END_EFFECTOR_FRAME"]

END_EFFECTOR_FRAME = "end_effector"


class ReferenceModel(ClosedChainModel):
    """Closed-chain dynamics of the manipulator from Pinocchio.

    Args:
        params: Physical parameters (default :meth:`Parameters.paper`).
        check_range: Raise :class:`~ppm_pin.errors.ActuatorRangeError` for
            actuator positions outside the ranges of ``params`` (default True).

    With ``check_range=False`` any ``q`` of the paper's assembly,
    ``0 < d3 - d1 < 2 l``, is accepted, also outside the actuator ranges. Both
    sliders run on the X axis (Section II, Fig. 1), so they cannot pass each
    other: ``d1 > d3`` (sliders crossed) and ``d3 - d1 > 2 l`` (the links
    cannot reach) raise :class:`~ppm_pin.errors.AssemblyError`, as in
    :mod:`ppm_pin.paper.kinematics` and the closed forms of :mod:`ppm_pin.paper.symbolic`
    (one answer for the whole package); the two singular poses between,
    ``d1 = d3`` (both links vertical: G cannot move in Y) and
    ``d3 - d1 = 2 l`` (both horizontal), raise
    :class:`~ppm_pin.errors.SingularConfigurationError`.

    Example:
        >>> import ppm_pin
        >>> ref = ppm_pin.ReferenceModel()
        >>> M = ref.mass_matrix([0.0795, 0.1395])      # 2x2 [kg]
        >>> C = ref.bias([0.0795, 0.1395], [0.1, -0.2])  # [N]
    """

    name = "pinocchio-reference"
    coordinates = ("d1", "d3")  # the paper's names of slider1, slider3 [m]
    warm_start = False  # the closed-form initial guess is exact: Newton only checks it

    def __init__(self, params: Parameters | None = None, check_range: bool = True) -> None:
        self.params = as_parameters(params)
        self._check_range = as_flag(check_range, "check_range")
        xml = robot_urdf_string(self.params)

        mid = np.array(
            [0.5 * (self.params.d1_min + self.params.d1_max), 0.5 * (self.params.d3_min + self.params.d3_max)]
        )
        model = pin.buildModelFromXML(xml)
        self._guess_index = {name: model.joints[model.getJointId(name)].idx_q for name in JOINT_NAMES}
        self._guess_slots = tuple(
            self._guess_index[name]
            for name in ("slider1", "slider3", "hinge2", "hinge4", "platform_x", "platform_y")
        )
        # the six joints of the generated URDF are the whole of q, so the guess sets every
        # coordinate and the kernel's seed is its values reordered into q's order
        if sorted(self._guess_slots) != list(range(model.nq)):
            raise DescriptionError(
                f"the generated URDF's joints {list(JOINT_NAMES)} do not make up its configuration "
                f"(nq = {model.nq}, their coordinates {sorted(self._guess_slots)})"
            )
        order = sorted(range(len(self._guess_slots)), key=self._guess_slots.__getitem__)
        self._seed_order = operator.itemgetter(*order)
        # The file's loops are revolute (axis) closures about Z; in this planar mechanism their
        # orientation rows vanish identically, so the point part is the whole constraint.
        closures = [c.as_point() for c in read_loop_closures(xml)]
        super().__init__(model, closures, ACTUATED_JOINTS, q_reference=None)
        self._set_q_reference(self.initial_guess(mid))
        self._lower = np.array(self.params.actuator_lower) - RANGE_TOLERANCE
        self._upper = np.array(self.params.actuator_upper) + RANGE_TOLERANCE
        self._box = (self._lower, self._upper)

    def _branch_error(self, d1: float, d3: float, index: int = 0) -> AssemblyError:
        return AssemblyError(
            f"q = [{d1!r}, {d3!r}] m (state {index}) is not an assembly of the paper's robot: both sliders "
            f"run on the X axis and cannot pass each other, so 0 <= d3 - d1 <= 2 l = {2.0 * self.params.l!r} m "
            f"is needed (d3 - d1 = {d3 - d1!r} m)"
        )

    def _guess_values(self, d1: float, d3: float) -> tuple[float, ...]:
        """``(d1, d3, hinge2, hinge4, platform_x, platform_y)`` of :meth:`initial_guess` [m, rad].

        Without the range check, a state off the paper's assembly ``0 <= d3 - d1 <= 2 l`` raises
        :class:`AssemblyError` here (inside the actuator box it always holds: Parameters checks it).
        """
        if not self._check_range and not 0.0 <= d3 - d1 <= 2.0 * self.params.l:
            raise self._branch_error(d1, d3)
        ratio = 0.5 * (d3 - d1) / self.params.l
        theta = math.acos(1.0 if ratio > 1.0 else (-1.0 if ratio < -1.0 else ratio))
        return d1, d3, theta, math.pi - theta, 0.5 * (d1 + d3), self.params.l * math.sin(theta)

    def initial_guess(self, q: np.ndarray) -> np.ndarray:
        """The branch with the apex above the rails (``hinge2 = theta2``, ``hinge4 = pi - theta2``).

        Taken from eq. (1) geometry; it only seeds Newton, which then solves
        and checks the closure with Pinocchio's frames.
        """
        q = as_state_array(q, "q", 2)
        if q.ndim != 1:
            raise InputShapeError(f"initial_guess takes one state q of shape (2,), got shape {q.shape}")
        if hasattr(self, "q_reference"):
            q_tree = self.q_reference.copy()
        else:
            q_tree = np.zeros(self.model.nq)
        for slot, value in zip(self._guess_slots, self._guess_values(float(q[0]), float(q[1]))):
            q_tree[slot] = value
        return q_tree

    def _seed(self, q: np.ndarray) -> list[float]:
        """:meth:`initial_guess` at one state ``q`` (2,) as a list of floats (the core's Newton seed)."""
        return list(self._seed_order(self._guess_values(*q.tolist())))

    def initial_guesses(self, q: np.ndarray) -> np.ndarray:
        """:meth:`initial_guess` of every row of ``q`` (n, 2), vectorised (the same numbers)."""
        q = as_state_array(q, "q", 2)
        if q.ndim != 2:
            raise InputShapeError(f"initial_guesses takes states q of shape (n, 2), got shape {q.shape}")
        d1, d3 = q[:, 0], q[:, 1]
        if not self._check_range:
            off = ~((d3 - d1 >= 0.0) & (d3 - d1 <= 2.0 * self.params.l))
            if np.any(off):
                row = int(np.argmax(off))
                raise self._branch_error(float(d1[row]), float(d3[row]), row)
        theta = np.arccos(np.clip(0.5 * (d3 - d1) / self.params.l, -1.0, 1.0))
        q_tree = np.tile(self.q_reference, (len(q), 1))
        i = self._guess_index
        q_tree[:, i["slider1"]], q_tree[:, i["slider3"]] = d1, d3
        q_tree[:, i["hinge2"]], q_tree[:, i["hinge4"]] = theta, np.pi - theta
        q_tree[:, i["platform_x"]] = 0.5 * (d1 + d3)
        q_tree[:, i["platform_y"]] = self.params.l * np.sin(theta)
        return q_tree

    def _out_of_box(self, x: np.ndarray, name: str) -> Exception:
        """The :class:`~ppm_pin.errors.ActuatorRangeError` of a state outside the actuator ranges."""
        try:
            check_actuator_range(x, self.params, name=name)
        except ActuatorRangeError as exc:
            return exc
        return super()._out_of_box(x, name)  # pragma: no cover - the core's box is the same

    @property
    def check_range(self) -> bool:
        """Raise :class:`~ppm_pin.errors.ActuatorRangeError` for ``q`` outside the actuator ranges.

        Fixed at construction (the model is shared between threads): ``ReferenceModel(params,
        check_range=False)`` is the model without the range check."""
        return self._check_range

    @check_range.setter
    def check_range(self, value: bool) -> None:
        flag = as_flag(value, "check_range")
        raise ImmutableModelError(
            f"{self.name}: check_range cannot be changed to {flag}, a model is immutable (threads share it); "
            f"ReferenceModel(params, check_range={flag}) is the model with that setting"
        )

    def _input_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The actuator box (widened by the range tolerance), when ranges are checked."""
        return self._box if self.check_range else None

    def end_effector(self, q) -> np.ndarray:
        """Position of G [m], ``(..., 2)``, from the Pinocchio frame of the assembled tree."""
        full = self.assemble(q)
        return self.frame_position(full, END_EFFECTOR_FRAME)[..., :2]

    def joint_positions(self, q_full) -> dict[str, np.ndarray]:
        """Tree coordinates by joint name at full configuration(s) ``q_full``."""
        q_full = as_state_array(q_full, "q_full", self.model.nq)
        return {
            name: q_full[..., self.model.joints[self.model.getJointId(name)].idx_q]
            for name in self.model.names[1:]
        }
