"""Mobility of a closed chain: closure rank, redundant equations, independent coordinates.

At a closed configuration ``q`` the closure Jacobian ``K`` (rows of
:mod:`ppm_pin.models.closures`) is scaled to be dimensionless,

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

import numpy as np

__all__ = ["Mobility", "RANK_RTOL", "numerical_rank", "select_idle"]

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


def numerical_rank(K: np.ndarray) -> tuple[int, np.ndarray]:
    """Rank (tolerance :data:`RANK_RTOL` relative to the largest singular value) and singular values."""
    if K.size == 0:
        return 0, np.zeros(0)
    sv = np.linalg.svd(K, compute_uv=False)
    if sv[0] == 0.0:
        return 0, sv
    return int(np.sum(sv > RANK_RTOL * sv[0])), sv


def select_idle(K: np.ndarray, multi: list[int], single: list[int], n_idle: int) -> list[int]:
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
