"""The Pinocchio reference model of the paper's manipulator.

:class:`ReferenceModel` is :class:`~ppm_pin.models.closed_chain.ClosedChainModel`
loaded from the URDF generated for a :class:`~ppm_pin.Parameters` (Table I by
default), reduced to the actuated coordinates ``q = [d1, d3]`` [m] of eq. (5),
with forces ``F = [F1, F3]`` [N] of eq. (4) both acting **along +X**:

.. math:: M_p(q)\\,\\ddot q + C_p(q, \\dot q) = F_p \\qquad \\text{(eq. (3))}

It is the truth every closed-form model is validated against.
"""

from __future__ import annotations

import numpy as np

from ..description.urdf import ACTUATED_JOINTS, urdf_string
from ..kinematics import check_actuator_range, link_angle
from ..parameters import Parameters
from .closed_chain import ClosedChainModel

__all__ = ["ReferenceModel", "END_EFFECTOR_FRAME"]

END_EFFECTOR_FRAME = "end_effector"


class ReferenceModel(ClosedChainModel):
    """Closed-chain dynamics of the manipulator from Pinocchio.

    Args:
        params: Physical parameters (default :meth:`Parameters.paper`).
        check_range: Raise :class:`~ppm_pin.errors.ActuatorRangeError` for
            actuator positions outside the ranges of ``params`` (default True).

    Example:
        >>> import ppm_pin
        >>> ref = ppm_pin.ReferenceModel()
        >>> M = ref.mass_matrix([0.0795, 0.1395])      # 2x2 [kg]
        >>> C = ref.bias([0.0795, 0.1395], [0.1, -0.2])  # [N]
    """

    name = "pinocchio-reference"

    def __init__(self, params: Parameters | None = None, check_range: bool = True) -> None:
        self.params = Parameters.paper() if params is None else params
        self.check_range = check_range
        xml = urdf_string(self.params)
        from ..description.loops import read_loop_closures
        import pinocchio as pin

        mid = np.array(
            [0.5 * (self.params.d1_min + self.params.d1_max), 0.5 * (self.params.d3_min + self.params.d3_max)]
        )
        super().__init__(
            pin.buildModelFromXML(xml), read_loop_closures(xml), ACTUATED_JOINTS, q_reference=None
        )
        self.q_reference = self._branch_guess(mid)

    def _branch_guess(self, q_a: np.ndarray) -> np.ndarray:
        """A tree configuration on the wanted branch (apex above the rails), not yet closed."""
        theta = float(link_angle(q_a, self.params))
        q = np.zeros(self.model.nq)
        values = {
            "slider1": q_a[0],
            "slider3": q_a[1],
            "hinge2": theta,
            "hinge4": np.pi - theta,
            "platform_x": 0.5 * (q_a[0] + q_a[1]),
            "platform_y": self.params.l * np.sin(theta),
        }
        for name, value in values.items():
            q[self.model.joints[self.model.getJointId(name)].idx_q] = value
        return q

    def _map(self, fn, arrays, names, out_shape):
        if self.check_range:
            check_actuator_range(arrays[0], self.params, name=names[0])
        return super()._map(fn, arrays, names, out_shape)

    def end_effector(self, q) -> np.ndarray:
        """Position of G [m], ``(..., 2)``, from the Pinocchio frame of the assembled tree."""
        full = self.assemble(q)
        return self.frame_position(full, END_EFFECTOR_FRAME)[..., :2]

    def joint_positions(self, q_full) -> dict[str, np.ndarray]:
        """Tree coordinates by joint name at full configuration(s) ``q_full``."""
        q_full = np.asarray(q_full, dtype=float)
        return {
            name: q_full[..., self.model.joints[self.model.getJointId(name)].idx_q]
            for name in self.model.names[1:]
        }
